#!/usr/bin/env bash
# size-budget.sh [BUILD_DIR]: fail when the stripped aarch64 tclf-controller outgrows its budget.
# Strips a copy (the build tree keeps its symbols) and prints the measured size.
# While tclf-controller is not yet a target of the build, it skips with a visible note.
set -euo pipefail
build_dir=${1:-build/aarch64}
strip_tool=${TCLF_STRIP:-aarch64-linux-gnu-strip}

# Budget: 612928 bytes measured on 2026-12-24 (aarch64, preset aarch64 = -O2, unity batches,
# sections collected by the linker, stripped, libstdc++ and libddsc dynamic) plus ~10 %
# headroom, rounded: 675000 bytes (659 KiB). Of the file, about 590 KB are code and data (.text
# 362 KB, .rodata 71 KB, .eh_frame 60 KB, .rela.dyn 48 KB); the rest is the read-write segment's
# 64 KiB file alignment (aarch64 binaries run on 64 KiB-page kernels too), so the size moves in
# steps. The last rise (from 546800 bytes at b802d44, without it: +59 KB .text, +9 KB .rodata)
# is mostly the ROS 2 transport, in the binary since the aarch64 preset builds with
# TCLF_WITH_DDS (firmware/ros2: participant, codecs, front end, the idlc-generated type
# descriptors; about 45 KB of .text in its own symbols, nm -S); Cyclone DDS itself is the
# shared libddsc. Growth beyond it means a heavy dependency or a lot of code crept in; look
# (nm --size-sort) before raising it.
budget_bytes=${TCLF_SIZE_BUDGET_BYTES:-675000}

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
size_bytes=$(stat -c %s "$stripped")
printf 'size-budget: tclf-controller (%s, stripped): %d bytes (%d KiB); budget %d bytes (%d KiB)\n' \
  "$binary" "$size_bytes" $((size_bytes / 1024)) "$budget_bytes" $((budget_bytes / 1024))
if [ "$size_bytes" -gt "$budget_bytes" ]; then
  echo "size-budget: FAIL: tclf-controller is $((size_bytes - budget_bytes)) bytes over budget." \
       "Find what grew (aarch64-linux-gnu-nm -C --size-sort $binary | tail), or raise the" \
       "budget in tools/ci/size-budget.sh with the reason" >&2
  exit 1
fi
