#!/usr/bin/env bash
# Cross builds for the wheelchair's onboard computer, called by tools/test.sh after the native tests.
#   tools/ci/cross.sh [aarch64] [armhf]   the named parts, in that order (default: both)
#   aarch64: configure + build everything the native build builds except tools/bench (IPOPT,
#            Google Benchmark) and tools/estimate_region (needs bench), which are host-only, the
#            tests of the drive simulators (tests/drive_sim: they run only on the test host), and
#            the vcan0 tests (TCLF_VCAN_TESTS=OFF: they run in the native build's guest kernel);
#            with the ROS 2 DDS transport (TCLF_WITH_DDS: Debian's cyclonedds-dev:arm64 through
#            multiarch, the host's idlc); -O2 without debug info (the chair runs it stripped; the
#            build time it saves: docs/results/ci-run-time.md);
#            run the unit tests under qemu-aarch64 (ctest -LE vcan; the ros2 ones on loopback,
#            CYCLONEDDS_URI=tests/ros2/cyclonedds-loopback.xml), check the firmware's size,
#            and make the Debian packages tclf (arm64) and tclf-tools (tests/package/).
#   armhf:   configure + build the firmware and its libraries (preset armhf: no tests, no tools,
#            no DDS transport, -O2 without debug info: a 32-bit build and link check; -g made its compiles about 1.6 times
#            as long).
# Exits non-zero on any failure. Run from anywhere; works on the repo it lives in.
# Both presets build at -O2, the optimisation the native `ci` tests cover; GCC 12 at
# -O3 reports a false -Wrestrict inside libstdc++ (firmware/protocol/src/protocol_doc.cpp).
set -euo pipefail
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(aarch64 armhf)
for part in "${parts[@]}"; do
  case $part in
    aarch64 | armhf) ;;
    *) echo "tclf cross: unknown part $part (aarch64, armhf)" >&2; exit 2 ;;
  esac
done

top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh

tclf_ensure_packages "${TCLF_CROSS_PACKAGES[@]}"

start=$SECONDS
step() { printf '\n---- cross: %s (at %ds)\n' "$*" $((SECONDS - start)); }

aarch64() {
  step "aarch64: configure (preset aarch64)"
  cmake --preset aarch64 >/dev/null
  step "aarch64: build"
  cmake --build --preset aarch64 -j2
  # Every unit test but the vcan0 ones (they need a CAN kernel, see tools/ci/vcan.sh). Under qemu the
  # build gives each test TCLF_TEST_SCALE (0.05 of the random case counts, see
  # tests/support/test_scale.hpp) and a ctest timeout of at most 120 s: cache variables
  # TCLF_EMULATED_TEST_SCALE and TCLF_EMULATED_TEST_TIMEOUT_S (cmake/TclfTargets.cmake). The full
  # counts run natively in the first stage.
  step "aarch64: unit tests under qemu-aarch64 (ctest --preset aarch64 -LE vcan)"
  ctest_log=build/aarch64/cross-ctest.log
  ctest_status=0
  ctest --preset aarch64 -LE vcan --no-tests=error 2>&1 | tee "$ctest_log" || ctest_status=$?
  # The slowest tests, to see the margin left under the timeout (load: 1, 5, 15 min averages).
  echo "5 slowest tests under qemu-aarch64 (load average $(cut -d' ' -f1-3 /proc/loadavg)):"
  sed -nE 's/^ *[0-9]+\/[0-9]+ Test +#[0-9]+: ([^ ]+) .* ([0-9.]+) sec$/\2 s  \1/p' "$ctest_log" |
    sort -rn | head -n 5 | sed 's/^/  /'
  if [ "$ctest_status" != 0 ]; then
    echo "tclf cross: FAIL: unit tests under qemu-aarch64 (ctest status $ctest_status, $ctest_log)"
    exit "$ctest_status"
  fi
  step "aarch64: size budget of tclf-controller"
  tools/ci/size-budget.sh build/aarch64
  # The .debs for the chair from the binaries just built (the man pages run them under qemu-user),
  # checked as the native ctest package_lintian checks the amd64 ones.
  step "aarch64: Debian packages (cpack, lintian; tests/package/)"
  tests/package/build_package.sh build/aarch64
  tests/package/check_package.sh build/aarch64
}

armhf() {
  step "armhf: configure (preset armhf)"
  cmake --preset armhf >/dev/null
  step "armhf: build (firmware and libraries)"
  cmake --build --preset armhf -j2
}

for part in "${parts[@]}"; do
  "$part"
done
step "cross builds (${parts[*]}) passed in $((SECONDS - start)) s"
