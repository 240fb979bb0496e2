#!/usr/bin/env bash
# Builds PoseLib (the robust-PnP peer of benchmarks/bench_pnp.cpp) from an unmodified checkout and installs it, with
# its CMake package `PoseLib`, into a prefix outside the repository:
#
#   bash tools/build-poselib.sh POSELIB_CHECKOUT PREFIX [--build-dir DIR] [--jobs N]
#
# then configure track2act with -DTRACK2ACT_BUILD_BENCHMARKS=ON -DCMAKE_PREFIX_PATH=PREFIX: bench_pnp then has
# PoseLib rows (without it they say they are skipped). The checkout is read, never written: the build uses a copy of
# the tree whose top CMakeLists.txt has -Werror removed, because GCC 12's AVX-512 false-positive warnings otherwise
# stop the build. Built at -O3 -march=native (PoseLib's MARCH_NATIVE), its own best configuration. About 10 minutes
# on one quiet core.
set -euo pipefail
usage() { echo "usage: $0 POSELIB_CHECKOUT PREFIX [--build-dir DIR] [--jobs N]" >&2; exit 2; }
[ $# -ge 2 ] || usage
src=$(cd "$1" && pwd) || { echo "$0: no such folder: $1" >&2; exit 2; }
prefix=$2
shift 2
build_dir=build-poselib
jobs=$(nproc)
while [ $# -gt 0 ]; do
  case $1 in
    --build-dir) build_dir=${2:?--build-dir needs a folder}; shift 2 ;;
    --jobs) jobs=${2:?--jobs needs a number}; shift 2 ;;
    *) usage ;;
  esac
done
if [ ! -f "$src/CMakeLists.txt" ] || [ ! -f "$src/PoseLib/robust.h" ]; then
  echo "$0: $src is not a PoseLib checkout (it needs CMakeLists.txt and PoseLib/robust.h)" >&2
  exit 2
fi
packages="cmake g++ libeigen3-dev"
# shellcheck source=tools/debian-packages.sh
. "$(dirname "$0")/debian-packages.sh"
ensure_debian_packages $packages

mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd)
tree=$build_dir/source
rm -rf "$tree"
cp -r "$src" "$tree"
chmod -R u+w "$tree"
sed -i 's/ -Werror / /' "$tree/CMakeLists.txt"
cmake -S "$tree" -B "$build_dir/build" -DCMAKE_BUILD_TYPE=Release -DMARCH_NATIVE=ON -DPYTHON_PACKAGE=OFF \
  -DWITH_BENCHMARK=OFF -DBUILD_TESTS=OFF -DCMAKE_INSTALL_PREFIX="$prefix" >/dev/null
cmake --build "$build_dir/build" -j "$jobs"
cmake --install "$build_dir/build" >/dev/null
echo "PoseLib $(cat "$src/VERSION.txt") installed into $prefix (configure with -DCMAKE_PREFIX_PATH=$prefix)"
