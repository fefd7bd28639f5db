#!/usr/bin/env bash
# tools/lib/deps.sh with fake dpkg, dpkg-query, apt-get and id in PATH: what a fresh Debian
# machine would be told to do, with no package touched on this one.
set -uo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/tclf-deps-test.XXXXXX")
trap 'rm -rf "$work"' EXIT
# shellcheck source=tests/support/check.sh
source "$top/tests/support/check.sh"

# A machine with amd64 only, where "cmake" alone is installed. Every call is logged in order.
mkdir -p "$work/bin"
cat >"$work/bin/dpkg" <<'F'
#!/bin/sh
echo "dpkg $*" >>"$FAKE_LOG"
case $1 in
  --print-architecture) echo amd64 ;;
  --print-foreign-architectures) cat "$FAKE_ARCHES" 2>/dev/null ;;
  --add-architecture) echo "$2" >>"$FAKE_ARCHES" ;;
esac
F
cat >"$work/bin/dpkg-query" <<'F'
#!/bin/sh
for a; do pkg=$a; done
[ "$pkg" = cmake ] && echo "ii |amd64"
exit 0
F
cat >"$work/bin/apt-get" <<'F'
#!/bin/sh
echo "apt-get $*" >>"$FAKE_LOG"
F
cat >"$work/bin/id" <<'F'
#!/bin/sh
echo "${FAKE_UID:-0}"
F
cat >"$work/bin/debconf-set-selections" <<'F'
#!/bin/sh
cat >/dev/null
F
chmod +x "$work/bin/"*

run() {  # run UID PKG...: tclf_ensure_packages in a fresh shell on the fake machine
  local uid=$1
  shift
  : >"$work/log"
  rm -f "$work/arches"
  env PATH="$work/bin:$PATH" FAKE_LOG="$work/log" FAKE_ARCHES="$work/arches" FAKE_UID="$uid" \
    bash -c 'source "$1/tools/lib/deps.sh"; shift; tclf_ensure_packages "$@"' deps "$top" "$@" \
    >"$work/out" 2>&1
}
changed_nothing() { ! grep -qv -e '--print-' "$work/log"; }  # queries only
line_of() { grep -n -m1 -F -- "$1" "$work/log" | cut -d: -f1; }

# The defect this guards: a PKG:ARCH asked for before dpkg knew ARCH, so apt-get could not find it.
run 0 cmake libfoo-dev:arm64 libbar-dev:armhf libfoo-dev:arm64
check "exit 0 as root" test $? = 0
check "arm64 added" grep -qx 'dpkg --add-architecture arm64' "$work/log"
check "armhf added" grep -qx 'dpkg --add-architecture armhf' "$work/log"
add=$(line_of 'dpkg --add-architecture arm64')
update=$(line_of 'apt-get update')
check "architectures added before apt-get update" test "${add:-99}" -lt "${update:-0}"
check "installed once each, not the one already there" \
  grep -qx 'apt-get install -y -qq --no-install-recommends libbar-dev:armhf libfoo-dev:arm64' "$work/log"

run 0 cmake
check "nothing missing: nothing changed" changed_nothing

run 1000 libfoo-dev:arm64
check "not root: fails" test $? != 0
check "not root: says what to run" grep -q 'dpkg --add-architecture arm64' "$work/out"
check "not root: nothing changed" changed_nothing

[ "$failures" = 0 ] || { echo "$failures failed"; exit 1; }
echo "all passed"
