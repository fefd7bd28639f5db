#!/usr/bin/env bash
# Cross builds for the wheelchair's onboard computer, called by tools/test.sh after the native tests.
#   aarch64: configure + build everything the native build builds except tools/bench (IPOPT,
#            Google Benchmark) and tools/estimate_region (needs bench), which are host-only;
#            run the unit tests under qemu-aarch64 (ctest -LE vcan), check the firmware's size.
#   armhf:   configure + build the firmware and its libraries (preset armhf: no tests, no tools).
# Exits non-zero on any failure. Run from anywhere; works on the repo it lives in.
# Both presets are RelWithDebInfo (-O2), the optimisation the native `ci` tests cover; GCC 12 at
# -O3 reports a false -Wrestrict inside libstdc++ (firmware/protocol/src/protocol_doc.cpp).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh

tclf_ensure_packages cmake make g++-aarch64-linux-gnu g++-arm-linux-gnueabihf \
  binutils-aarch64-linux-gnu qemu-user googletest libeigen3-dev libtomlplusplus-dev libboost-dev

start=$SECONDS
step() { printf '\n---- cross: %s (at %ds)\n' "$*" $((SECONDS - start)); }

step "aarch64: configure (preset aarch64)"
cmake --preset aarch64 >/dev/null
step "aarch64: build"
cmake --build --preset aarch64 -j2
# Every unit test but: the vcan0 ones (need a CAN kernel, see tools/ci/vcan.sh); the two longest
# core sweeps, which take 3-5 min each under qemu (test_minimizing_input, test_core_no_allocation;
# TCLF_CROSS_ALL_TESTS=1 runs them too; both run natively in the first stage).
skip='^(test_minimizing_input|test_core_no_allocation)$'
[ "${TCLF_CROSS_ALL_TESTS:-0}" = 1 ] && skip='^$'
step "aarch64: unit tests under qemu-aarch64 (ctest --preset aarch64 -LE vcan -E '$skip')"
ctest --preset aarch64 -LE vcan -E "$skip" --no-tests=error
step "aarch64: size budget of tclf-controller"
tools/ci/size-budget.sh build/aarch64

step "armhf: configure (preset armhf)"
cmake --preset armhf >/dev/null
step "armhf: build (firmware and libraries)"
cmake --build --preset armhf -j2

step "cross builds passed in $((SECONDS - start)) s"
