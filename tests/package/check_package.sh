#!/bin/sh
# check_package.sh BUILD_DIR: the .debs cpack made in BUILD_DIR/package/ (build_package.sh) are
# lintian-clean (--pedantic; what remains is overridden, with the reason, in
# firmware/deploy/debian/*.lintian-overrides) and hold what a chair needs: the programs and their
# man pages (BUILD_DIR/package-files/programs.txt, written by cmake/TclfPackage.cmake), the unit,
# the sysusers.d file, the udev rule, the networkd file, /etc/tclf/wheelchair.toml as a
# conffile, libsystemd0 and the package of every library tclf-controller loads among the
# Depends, the DBCs and decoders, and no other program; the sysusers.d file makes the user the
# unit runs as, and the installed decoder finds the installed DBC.
set -eu
build=$1
pkg=$build/package
fail=0
bad() { echo "check_package: $*" >&2; fail=1; }

controller=$(ls "$pkg"/tclf_*.deb)
tools=$(ls "$pkg"/tclf-tools_*_all.deb)
echo "packages: $(ls "$pkg"/*.deb | xargs -n1 basename | tr '\n' ' ')"
ls -l "$pkg"/*.deb

lintian_out=$(lintian --pedantic --fail-on error,warning,info,pedantic "$controller" "$tools" 2>&1) ||
  bad "lintian reports tags:"
printf '%s\n' "$lintian_out" | grep -v '^running with root privileges' || echo "lintian: no tags"

root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
dpkg-deb -x "$controller" "$root"
dpkg-deb -x "$tools" "$root"
has() { [ -e "$root/$1" ] || [ -L "$root/$1" ] || bad "missing $1"; }
while read -r program; do
  has "usr/bin/$program"
  has "usr/share/man/man1/$program.1.gz"
done <"$build/package-files/programs.txt"
for path in lib/systemd/system/tclf-controller.service lib/systemd/network/80-tclf-can0.network \
            lib/udev/rules.d/60-tclf-cpu-dma-latency.rules usr/lib/sysusers.d/tclf.conf \
            etc/tclf/wheelchair.toml etc/tclf/cyclonedds-robot.xml usr/share/doc/tclf/copyright \
            usr/share/doc/tclf/changelog.Debian.gz usr/share/doc/tclf/deploy-package.md \
            usr/share/tclf/dbc/tclf.dbc usr/share/tclf/dbc/odrive_cansimple_fw0_5.dbc \
            usr/share/tclf/dbc/odrive_cansimple_fw0_6.dbc; do
  has "$path"
done
for command in tclf-candump-decode tclf-odrive-candump-decode tclf-canopen-candump-decode; do
  has "usr/bin/$command"
  has "usr/share/man/man1/$command.1.gz"
done
# usr/bin holds those and nothing else: no research tool (TCLF_BUILD_RESEARCH_TOOLS), simulator
# or SIL ships.
expected=$( (cat "$build/package-files/programs.txt"
             echo tclf-candump-decode; echo tclf-odrive-candump-decode
             echo tclf-canopen-candump-decode) | sort | tr '\n' ' ')
actual=$(ls "$root/usr/bin" | sort | tr '\n' ' ')
[ "$actual" = "$expected" ] || bad "usr/bin holds '$actual', not '$expected'"

# tclf-controller links libsystemd (sd_notify(3)): dpkg-shlibdeps natively, cmake/TclfPackage.cmake
# in a cross build, must say so.
depends=$(dpkg-deb -f "$controller" Depends)
case ", $depends," in
  *", libsystemd0"[,\ ]*) ;;
  *) bad "Depends of $(basename "$controller") lacks libsystemd0: '$depends'" ;;
esac
# Every shared library tclf-controller loads (its NEEDED entries, e.g. libddsc.so.0debian of the
# ROS 2 transport) is in a package the Depends name: the installed package (of the .deb's
# architecture, multiarch) that holds /lib/<triplet>/SONAME or /usr/lib/<triplet>/SONAME.
arch=$(dpkg-deb -f "$controller" Architecture)
triplet=$(dpkg-architecture -a "$arch" -qDEB_HOST_MULTIARCH 2>/dev/null)
depends_names=" $(printf '%s\n' "$depends" | tr ',|' '\n' | sed -E 's/^ *([^ ]+).*/\1/' | tr '\n' ' ')"
for soname in $(readelf -d "$root/usr/bin/tclf-controller" | sed -nE 's/.*\(NEEDED\).*\[(.*)\]/\1/p'); do
  owners=$(dpkg -S "/lib/$triplet/$soname" "/usr/lib/$triplet/$soname" 2>/dev/null |
           sed -E 's/: \/.*//; s/, /\n/g' | sed 's/:.*//' | sort -u | tr '\n' ' ')
  owners=${owners% }
  named=no
  for owner in $owners; do
    case "$depends_names" in *" $owner "*) named=yes ;; esac
  done
  [ -n "$owners" ] || bad "tclf-controller needs $soname, which no installed $arch package holds"
  [ -z "$owners" ] || [ $named = yes ] ||
    bad "tclf-controller needs $soname (package $owners), which the Depends do not name: '$depends'"
done

conffiles=$(dpkg-deb --ctrl-tarfile "$controller" | tar -xOf - ./conffiles)
want_conffiles=$(printf '%s\n' /etc/tclf/wheelchair.toml /etc/tclf/cyclonedds-robot.xml)
[ "$conffiles" = "$want_conffiles" ] || bad "conffiles is '$conffiles', not '$want_conffiles'"

# The unit runs as the user the sysusers.d file makes (systemd-sysusers into the extracted root).
unit=$root/lib/systemd/system/tclf-controller.service
user=$(sed -n 's/^User=//p' "$unit")
if command -v systemd-sysusers >/dev/null 2>&1; then
  mkdir -p "$root/etc"
  systemd-sysusers --root="$root" "$root/usr/lib/sysusers.d/tclf.conf" ||
    bad "systemd-sysusers refuses usr/lib/sysusers.d/tclf.conf"
  grep -q "^$user:" "$root/etc/passwd" 2>/dev/null || bad "the sysusers.d file makes no user '$user'"
fi
# The unit's program and config are the ones in the package.
exec_start=$(sed -n 's/^ExecStart=//p' "$unit")
set -- $exec_start
[ -x "$root$1" ] || bad "ExecStart=$1 is not in the package"
case " $exec_start " in
  *" --config /etc/tclf/wheelchair.toml "*) ;;
  *) bad "ExecStart does not read the packaged config /etc/tclf/wheelchair.toml" ;;
esac
# systemd parses every line of the unit (a key it does not know or a value it cannot parse is
# only "ignored" at run time, so look for the words).
if command -v systemd-analyze >/dev/null 2>&1; then
  verify=$(systemd-analyze --man=no verify "$unit" 2>&1 || true)
  if printf '%s\n' "$verify" | grep -Ei 'unknown (key|section|lvalue)|failed to parse|invalid'; then
    bad "systemd-analyze verify: the unit has lines systemd ignores (above)"
  fi
fi
grep -q '^CPUScheduling' "$unit" && bad "the unit sets CPUScheduling* (the program sets SCHED_FIFO on its loop thread only)"

# The installed decoder finds the installed DBC (not the source tree's).
if [ "$(dpkg-deb -f "$controller" Architecture)" = "$(dpkg --print-architecture)" ]; then
  frame='(0.000000) vcan0 200#0000000000000000'
  out=$(echo "$frame" | python3 "$root/usr/share/tclf/tools/tclf_candump_decode.py" 2>&1) ||
    bad "tclf-candump-decode from the package failed: $out"
  case $out in
    *ControllerStatus*) ;;
    *) bad "tclf-candump-decode from the package did not decode ControllerStatus: $out" ;;
  esac
fi

[ $fail = 0 ] && echo "check_package: OK"
exit $fail
