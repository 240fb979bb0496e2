#!/usr/bin/env bash
# The README's main-job command. Installs what is needed, builds the examples and runs the most
# complete part of the pipeline that exists today. Usage: bash tools/run-demo.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_BUILD_TESTS=OFF -DTRACK2ACT_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null

cat <<'BANNER'
==========================================================================================
 track2act main job -- PARTIAL: the full pipeline (track prediction -> rigid transforms ->
 plan -> closed loop on the simulated robot) does not exist yet. What runs below is the most
 complete part there is today: the simulated robot's tasks with exact ground-truth tracks,
 and the weights/track file layer that every stage stands on.
==========================================================================================
BANNER
echo "--- the simulated robot (MuJoCo, headless EGL): every task's start, goal and ground-truth tracks"
"$build/examples/t2a-sim" --out t2a-demo-out
echo "--- tensors written by PyTorch, read back by track2act (tests/data/safetensors/torch.safetensors)"
"$build/examples/t2a-inspect" tests/data/safetensors/torch.safetensors --values 4
