#!/usr/bin/env bash
# Builds the Spot C++ SDK's bosdyn_api and bosdyn_client (shared) from an unmodified checkout and installs them, with
# their headers, protos and a CMake package `bosdyn`, into a prefix. Debian 12 packages only (gRPC 1.51.1, Protobuf
# 3.21.12: the versions the SDK's quickstart names); installs them with apt-get when run as root.
#
#   bash tools/build-spot-sdk.sh SDK_CHECKOUT PREFIX [--build-dir DIR] [--jobs N] [--all]
#
# then configure track2act with -DTRACK2ACT_BUILD_SPOT=ON -DCMAKE_PREFIX_PATH=PREFIX. The checkout is read, never
# written (tools/spot-sdk/CMakeLists.txt says why the SDK's own CMakeLists is not used).
#
# By default only what t2a-spot and the Spot emulator link is compiled: 43 of the SDK's 152 protos (the import closure
# of the services they use) and 57 of its 136 client sources: 195 s on 2 quiet cores (the lists and why are in
# tools/spot-sdk/CMakeLists.txt). --all compiles every proto and client source
# (-DBOSDYN_BUILD_ALL=ON), for other programs that use the SDK. All headers and protos are installed either way.
set -euo pipefail
usage() { echo "usage: $0 SDK_CHECKOUT PREFIX [--build-dir DIR] [--jobs N] [--all]" >&2; exit 2; }
[ $# -ge 2 ] || usage
sdk=$(cd "$1" && pwd) || { echo "$0: no such folder: $1" >&2; exit 2; }
prefix=$2
shift 2
here=$(cd "$(dirname "$0")" && pwd)
build_dir=build-spot-sdk
jobs=$(nproc)
build_all=OFF
while [ $# -gt 0 ]; do
  case $1 in
    --build-dir) build_dir=${2:?--build-dir needs a folder}; shift 2 ;;
    --jobs) jobs=${2:?--jobs needs a number}; shift 2 ;;
    --all) build_all=ON; shift ;;
    *) usage ;;
  esac
done
if [ ! -f "$sdk/cpp/CMakeLists.txt" ] || [ ! -d "$sdk/protos/bosdyn/api" ]; then
  echo "$0: $sdk is not a spot-cpp-sdk checkout (it needs cpp/CMakeLists.txt and protos/bosdyn/api)" >&2
  exit 2
fi

packages="cmake g++ libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libeigen3-dev libcli11-dev"
# shellcheck source=tools/debian-packages.sh
. "$(dirname "$0")/debian-packages.sh"
ensure_debian_packages $packages

cmake -S "$here/spot-sdk" -B "$build_dir" -DSPOT_SDK_DIR="$sdk" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$prefix" -DBOSDYN_BUILD_ALL="$build_all" >/dev/null
cmake --build "$build_dir" -j"$jobs"
cmake --install "$build_dir" >/dev/null
version=$(sed -n 's/^project *(bosdyn VERSION \([0-9.]*\)).*/\1/p' "$sdk/cpp/CMakeLists.txt")
[ "$build_all" = ON ] && what="all of it" || what="what track2act uses"
echo "installed the Spot C++ SDK $version ($what) into $prefix"
