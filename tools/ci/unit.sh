#!/usr/bin/env bash
# CI stage: every unit test of the native build (preset ci), that is every CTest test but the
# vcan0 ones (those run in a guest kernel, tools/ci/vcan.sh). Run from the repo root after
# `cmake --build --preset ci` (tools/test.sh does).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
ctest --preset ci -j2 -LE vcan --no-tests=error
