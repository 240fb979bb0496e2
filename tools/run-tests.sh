#!/usr/bin/env bash
# The README's test command: installs what is needed (the Python tools' tests need PyTorch and NumPy), builds the
# tests and examples with warnings as errors and runs them with CTest (benchmarks are left to other builds: .ci/run
# compiles them separately). With CI set, a skipped test fails the run: only the bf16 kernels' tests may skip, on a
# processor without AVX512_BF16 (they say so).
# Usage: bash tools/run-tests.sh [BUILD_DIR]   (default build/)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh --python
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_WERROR=ON -DTRACK2ACT_BUILD_BENCHMARKS=OFF
cmake --build "$build" -j"$(nproc)"
log="$build/ctest.log"
ctest --test-dir "$build" --output-on-failure -j"$(nproc)" | tee "$log"
skipped=$(grep -E '\*\*\*Skipped|\(Skipped\)' "$log" | grep -v 'Bf16' | sort -u || true)
if [[ -n "${CI:-}" && -n "$skipped" ]]; then
  echo "run-tests: with CI set no test may skip (bf16 kernel tests excepted):" >&2
  echo "$skipped" >&2
  exit 1
fi
