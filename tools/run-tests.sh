#!/usr/bin/env bash
# The README's test command: installs what is needed, builds the tests and examples with warnings as
# errors and runs them with CTest (benchmarks are left to other builds: .ci/run compiles them separately).
# Usage: bash tools/run-tests.sh [BUILD_DIR]   (default build/)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_WERROR=ON -DTRACK2ACT_BUILD_BENCHMARKS=OFF
cmake --build "$build" -j"$(nproc)"
ctest --test-dir "$build" --output-on-failure -j"$(nproc)"
