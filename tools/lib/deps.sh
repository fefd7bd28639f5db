# shellcheck shell=bash
# tclf_package_installed PKG: PKG (PKG:ARCH for another architecture) is installed. dpkg-query,
# not dpkg -s: with multiarch a bare name of a package installed for several architectures is
# ambiguous to dpkg -s; here it means the native (or arch: all) one.
tclf_package_installed() {
  local status want
  # Into a variable first: under pipefail, grep -q leaving early could fail the pipe.
  status=$(dpkg-query -W -f='${db:Status-Abbrev}|${Architecture}\n' "$1" 2>/dev/null) || true
  case $1 in
    *:*) want="^ii *\\|" ;;
    *) want="^ii *\\|($(dpkg --print-architecture)|all)\$" ;;
  esac
  grep -Eq "$want" <<<"$status"
}

# tclf_ensure_packages PKG...: as root, install the Debian packages that are missing.
# dpkg-query first; apt-get update only when something is missing. Not root: say what is missing.
# A PKG:ARCH adds ARCH to dpkg first (multiarch), so no caller can forget it on a fresh machine.
tclf_ensure_packages() {
  local missing=() arches=() pkg
  for pkg in $(printf '%s\n' "$@" | sort -u); do
    tclf_package_installed "$pkg" && continue
    missing+=("$pkg")
    case $pkg in *:*) arches+=("${pkg##*:}") ;; esac
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  [ ${#arches[@]} -eq 0 ] || tclf_ensure_foreign_architectures "${arches[@]}" || return 1
  if [ "$(id -u)" -eq 0 ]; then
    echo "tclf: installing missing Debian packages: ${missing[*]}"
    # tshark asks whether non-root users may capture: no (the tests that capture run as root).
    if printf '%s\n' "${missing[@]}" | grep -qx 'tshark'; then
      echo "wireshark-common wireshark-common/install-setuid boolean false" |
        debconf-set-selections
    fi
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "tclf: missing Debian packages: ${missing[*]}" >&2
    echo "tclf: run as root to install them, or: sudo apt-get install ${missing[*]}" >&2
    return 1
  fi
}

# tclf_ensure_foreign_architectures ARCH...: as root, add the dpkg architectures (multiarch) that
# are missing, so that tclf_ensure_packages can install PKG:ARCH (its apt-get update then reads
# their package lists). Not root: say what to run.
tclf_ensure_foreign_architectures() {
  local arch missing=()
  for arch in "$@"; do
    [ "$arch" = "$(dpkg --print-architecture)" ] && continue
    dpkg --print-foreign-architectures | grep -qx "$arch" || missing+=("$arch")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" -eq 0 ]; then
    for arch in "${missing[@]}"; do
      echo "tclf: adding the dpkg architecture $arch (multiarch)"
      dpkg --add-architecture "$arch"
    done
  else
    echo "tclf: dpkg does not know the architectures ${missing[*]}" >&2
    echo "tclf: run as root, or: sudo dpkg --add-architecture ${missing[*]} && sudo apt-get update" >&2
    return 1
  fi
}

# Packages for building and running the native tests. lld links the test binaries
# (TCLF_TEST_LINKER, cmake/TclfTargets.cmake). python3-canmatrix, and python3-bitstruct,
# python3-diskcache, python3-can and python3-typing-extensions for the cantools vendored in
# tests/third_party/python (Debian 12 has no cantools package): the third-party DBC libraries
# tests/tools/test_dbc_cross_decode.py checks tools/dbc's decoders against. help2man, dpkg-dev
# (dpkg-shlibdeps), xz-utils and lintian: the Debian packages and their checks
# (cmake/TclfPackage.cmake, tests/package/). cyclonedds-dev and cyclonedds-tools (idlc) build
# firmware/ros2 (TCLF_WITH_DDS); tshark reads its RTPS traffic in tests/ros2/test_ros2_wire.py.
# libsystemd-dev: sd_notify(3) of tclf-controller (firmware/service).
TCLF_BUILD_PACKAGES=(cmake g++ make lld libeigen3-dev libtomlplusplus-dev libboost-dev libgtest-dev
                     libgmock-dev googletest libbenchmark-dev coinor-libipopt-dev pkg-config
                     libsystemd-dev python3 python3-numpy python3-matplotlib python3-canmatrix
                     python3-bitstruct python3-diskcache python3-can python3-typing-extensions
                     help2man dpkg-dev xz-utils lintian cyclonedds-dev cyclonedds-tools tshark)

# Packages of tools/ci/cross.sh (aarch64 and armhf cross builds, the aarch64 unit tests under
# qemu-user, the arm64 .deb and its lintian check). The compiled libraries the targets link
# besides the toolchain's are the target's own, through multiarch (the :arm64 and :armhf ones
# below; the cross compilers search /usr/include and /usr/lib/<triplet>, the
# toolchains' PKG_CONFIG_LIBDIR holds the .pc files): libsystemd (both), and for the aarch64
# preset's ROS 2 transport cyclonedds-dev:arm64 (libddsc and its CMake config, which in a cross
# build runs the host's idlc from cyclonedds-tools: Multi-Arch foreign, the native one).
TCLF_CROSS_PACKAGES=(cmake make lld g++-aarch64-linux-gnu g++-arm-linux-gnueabihf
                     binutils-aarch64-linux-gnu qemu-user googletest libeigen3-dev
                     libtomlplusplus-dev libboost-dev pkg-config libsystemd-dev
                     libsystemd-dev:arm64 libsystemd-dev:armhf cyclonedds-dev:arm64
                     cyclonedds-tools help2man dpkg-dev xz-utils lintian)

# Packages of tools/ci/vcan.sh (the vcan0 tests in a user-mode Linux guest; python3-can: the HIL
# scenario library tools/tclf-hil), tools/ci/fuzz.sh (libFuzzer) and tools/ci/aarch64-system.sh
# (the stripped aarch64 binaries in qemu-system-aarch64; it builds them with the aarch64 preset,
# so it needs that preset's target libraries too).
TCLF_VCAN_PACKAGES=(user-mode-linux kmod iproute2 can-utils python3-can)
TCLF_FUZZ_PACKAGES=(clang libclang-rt-14-dev)
TCLF_AARCH64_SYSTEM_PACKAGES=(cmake make g++-aarch64-linux-gnu binutils-aarch64-linux-gnu
                              libeigen3-dev libtomlplusplus-dev libboost-dev pkg-config
                              libsystemd-dev libsystemd-dev:arm64 cyclonedds-dev:arm64
                              cyclonedds-tools qemu-system-arm cpio kmod file python3
                              python3-numpy python3-matplotlib)
