#!/usr/bin/env bash
# Fuzz the CAN frame decoder and the E2E check with libFuzzer (clang, ASan + UBSan) for a bounded
# time. Fails on any crash, sanitizer report or property violation. Run from anywhere:
#   tools/ci/fuzz.sh                      60 s
#   TCLF_FUZZ_SECONDS=600 tools/ci/fuzz.sh
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh
tclf_ensure_packages "${TCLF_FUZZ_PACKAGES[@]}"

seconds=${TCLF_FUZZ_SECONDS:-60}
build=build/fuzz
jobs=${TCLF_FUZZ_BUILD_JOBS:-2}

cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DTCLF_BUILD_FUZZERS=ON -DTCLF_BUILD_TESTS=OFF -DTCLF_BUILD_TOOLS=OFF >/dev/null
# The top-level project also configures core/ and hal/: build only the fuzzer and its seeds.
cmake --build "$build" --target tclf_fuzz_protocol tclf_fuzz_seeds -j "$jobs"

fuzzer=$(find "$build" -type f -name tclf_fuzz_protocol -perm -u+x | head -n1)
seeds=$(find "$build" -type f -name tclf_fuzz_seeds -perm -u+x | head -n1)
corpus="$build/corpus/protocol"
artifacts="$build/artifacts/protocol/"
rm -rf "$corpus.seeds"
mkdir -p "$corpus" "$corpus.seeds" "$artifacts"
"$seeds" "$corpus.seeds"

echo "tclf fuzz: running $fuzzer for ${seconds}s (corpus $corpus, crashes in $artifacts)"
# New inputs go to $corpus (kept between runs); the generated seeds are read-only input.
"$fuzzer" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=1024 -print_final_stats=1 \
  -artifact_prefix="$artifacts" "$corpus" "$corpus.seeds"
echo "tclf fuzz: no crash in ${seconds}s"
