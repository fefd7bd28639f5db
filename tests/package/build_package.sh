#!/bin/sh
# build_package.sh BUILD_DIR: build what the packages install (target tclf_package_inputs) and
# make the .debs with cpack into BUILD_DIR/package/ (cmake/TclfPackage.cmake). The ctest
# package_build runs it; so does tools/ci/cross.sh for the aarch64 build.
set -eu
build=$1
nice cmake --build "$build" --target tclf_package_inputs -j2
# cpack works in a folder of its own; the .debs are then renamed into BUILD_DIR/package/, so a
# reader at the same time (installed_vcan.sh in a guest, beside the unit tests that run this)
# finds the old package or the new one, whole, never half of one.
mkdir -p "$build/package"
work=$(mktemp -d "$build/package-cpack.XXXXXX")
trap 'rm -rf "$work"' EXIT
cpack --config "$build/CPackConfig.cmake" -B "$work" >"$build/package-cpack.log" 2>&1 ||
  { cat "$build/package-cpack.log" >&2; echo "build_package: cpack failed" >&2; exit 1; }
for deb in "$build"/package/*.deb; do  # another version's
  [ -e "$deb" ] && [ ! -e "$work/${deb##*/}" ] && rm -f "$deb"
done
for deb in "$work"/*.deb; do
  mv -f "$deb" "$build/package/"
done
ls -l "$build"/package/*.deb
