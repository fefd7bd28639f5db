#!/usr/bin/env bash
# size-budget.sh [BUILD_DIR]: fail when the stripped aarch64 tclf-controller outgrows its budget.
# Strips a copy (the build tree keeps its symbols) and prints the measured size.
# While tclf-controller is not yet a target of the build, it skips with a visible note.
set -euo pipefail
build_dir=${1:-build/aarch64}
strip_tool=${TCLF_STRIP:-aarch64-linux-gnu-strip}

# What is budgeted: the code and data the binary loads (text + data + bss of `size`, Berkeley
# format), not the file: the file also holds the padding of the read-write segment to its
# 64 KiB alignment (aarch64 binaries run on 64 KiB-page kernels too), so its size moves in
# 64 KiB steps: 613,184 bytes at aebb8e0 and 678,720 at e02ae58 for 4 KB more .text.
# Budget: 621,896 bytes measured at e02ae58 on 2026-12-24 (aarch64, preset aarch64 = -O2, unity
# batches, sections collected by the linker, stripped, libstdc++ and libddsc dynamic; text
# 574,024, data 38,896, bss 8,976) plus ~10 % headroom, rounded: 685000 bytes (668 KiB). About
# 45 KB of .text is the ROS 2 transport (firmware/ros2: participant, codecs, front end, the
# idlc-generated type descriptors, nm -S); Cyclone DDS itself is the shared libddsc. Growth
# beyond it means a heavy dependency or a lot of code crept in; look (nm --size-sort) before
# raising it.
budget_bytes=${TCLF_SIZE_BUDGET_BYTES:-685000}
size_tool=${TCLF_SIZE_TOOL:-aarch64-linux-gnu-size}

if [ ! -f "$build_dir/CMakeCache.txt" ]; then
  echo "size-budget: $build_dir is not a configured build directory" >&2
  exit 1
fi
# The CMake target is tclf_controller (firmware/app/), its file tclf-controller; accept either name.
targets=$(cmake --build "$build_dir" --target help 2>/dev/null || true)
if ! grep -qwE 'tclf[-_]controller' <<<"$targets"; then
  echo "size-budget: NOTE: skipped, tclf-controller is not a target of $build_dir yet" \
       "(firmware/app/ has no CMakeLists.txt or does not define it)"
  exit 0
fi
binary=$(find "$build_dir" -type f -name tclf-controller -perm -u+x -print -quit)
if [ -z "$binary" ]; then
  echo "size-budget: tclf-controller is a target but was not built in $build_dir;" \
       "run: cmake --build $build_dir --target tclf_controller" >&2
  exit 1
fi

stripped=$(mktemp)
trap 'rm -f "$stripped"' EXIT
"$strip_tool" -o "$stripped" "$binary"
file_bytes=$(stat -c %s "$stripped")
# Berkeley format: text data bss dec hex filename; dec is their sum.
size_bytes=$("$size_tool" "$stripped" | awk 'NR == 2 { print $4 }')
printf 'size-budget: tclf-controller (%s, stripped): %d bytes of code and data (%d KiB; the file %d bytes); budget %d bytes (%d KiB)\n' \
  "$binary" "$size_bytes" $((size_bytes / 1024)) "$file_bytes" "$budget_bytes" \
  $((budget_bytes / 1024))
if [ "$size_bytes" -gt "$budget_bytes" ]; then
  echo "size-budget: FAIL: tclf-controller is $((size_bytes - budget_bytes)) bytes over budget." \
       "Find what grew (aarch64-linux-gnu-nm -C --size-sort $binary | tail), or raise the" \
       "budget in tools/ci/size-budget.sh with the reason" >&2
  exit 1
fi
