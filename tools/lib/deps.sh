# shellcheck shell=bash
# tclf_ensure_packages PKG...: as root, install the Debian packages that are missing.
# dpkg -s first; apt-get update only when something is missing. Not root: say what is missing.
tclf_ensure_packages() {
  local missing=() pkg
  for pkg in "$@"; do
    # A Multi-Arch: same package installed for two architectures (cyclonedds-dev for amd64
    # and arm64) is ambiguous without its architecture.
    dpkg -s "$pkg" >/dev/null 2>&1 || dpkg -s "$pkg:$(dpkg --print-architecture)" >/dev/null 2>&1 ||
      missing+=("$pkg")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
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

# Packages for building and running the native tests. lld links the test binaries
# (TCLF_TEST_LINKER, cmake/TclfTargets.cmake). python3-canmatrix, and python3-bitstruct,
# python3-diskcache, python3-can and python3-typing-extensions for the cantools vendored in
# tests/third_party/python (Debian 12 has no cantools package): the third-party DBC libraries
# tests/tools/test_dbc_cross_decode.py checks tools/dbc's decoders against. help2man, dpkg-dev
# (dpkg-shlibdeps), xz-utils and lintian: the Debian packages and their checks
# (cmake/TclfPackage.cmake, tests/package/). cyclonedds-dev and cyclonedds-tools (idlc) build
# firmware/ros2 (TCLF_WITH_DDS); tshark reads its RTPS traffic in tests/ros2/test_ros2_wire.py.
TCLF_BUILD_PACKAGES=(cmake g++ make lld libeigen3-dev libtomlplusplus-dev libboost-dev libgtest-dev
                     libgmock-dev googletest libbenchmark-dev coinor-libipopt-dev pkg-config
                     python3 python3-numpy python3-matplotlib python3-canmatrix
                     python3-bitstruct python3-diskcache python3-can python3-typing-extensions
                     help2man dpkg-dev xz-utils lintian cyclonedds-dev cyclonedds-tools tshark)

# Packages of tools/ci/cross.sh (aarch64 and armhf cross builds, the aarch64 unit tests under
# qemu-user, the arm64 .deb and its lintian check).
TCLF_CROSS_PACKAGES=(cmake make lld g++-aarch64-linux-gnu g++-arm-linux-gnueabihf
                     binutils-aarch64-linux-gnu qemu-user googletest libeigen3-dev
                     libtomlplusplus-dev libboost-dev help2man dpkg-dev xz-utils lintian)

# Packages of tools/ci/vcan.sh (the vcan0 tests in a user-mode Linux guest; python3-can: the HIL
# scenario library tools/tclf-hil), tools/ci/fuzz.sh (libFuzzer) and tools/ci/aarch64-system.sh
# (the stripped aarch64 binaries in qemu-system-aarch64).
TCLF_VCAN_PACKAGES=(user-mode-linux kmod iproute2 can-utils python3-can)
TCLF_FUZZ_PACKAGES=(clang libclang-rt-14-dev)
TCLF_AARCH64_SYSTEM_PACKAGES=(cmake make g++-aarch64-linux-gnu binutils-aarch64-linux-gnu
                              libeigen3-dev libtomlplusplus-dev libboost-dev qemu-system-arm cpio
                              kmod file python3 python3-numpy python3-matplotlib)
