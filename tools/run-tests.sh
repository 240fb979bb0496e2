#!/usr/bin/env bash
# The README's test command: installs what is needed, builds the tests with warnings as errors
# and runs them with CTest. Usage: bash tools/run-tests.sh [BUILD_DIR]   (default build/)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_WERROR=ON
cmake --build "$build" -j"$(nproc)"
ctest --test-dir "$build" --output-on-failure -j"$(nproc)"
