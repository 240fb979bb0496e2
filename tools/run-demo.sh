#!/usr/bin/env bash
# The README's main-job command. Installs what is needed, builds the examples and runs the pipeline on the
# simulated robot. Usage: bash tools/run-demo.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_BUILD_TESTS=OFF -DTRACK2ACT_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null

cat <<'BANNER'
==========================================================================================
 track2act main job -- PARTIAL: no trained track model or residual policy is shipped yet,
 so the tracks below are the simulator's exact ground-truth tracks (ORACLE), not predicted
 ones. Everything after the track model is the real pipeline: Algorithm 1 (robust PnP),
 SE(3) smoothing (Ceres), grasp heuristic and open-loop plan, the closed-loop executor
 through the safety layer, on the MuJoCo-simulated robot.
==========================================================================================
BANNER
echo "--- every task's start, goal and ground-truth tracks (t2a-demo-out/sim/contact_sheet.png)"
"$build/examples/t2a-sim" --out t2a-demo-out/sim
echo "--- one episode, every frame saved (t2a-demo-out/run/)"
"$build/examples/t2a-run" --task examples/sim/tasks/drawer_open.json --oracle-tracks --out t2a-demo-out/run --frames \
  || echo "(the episode did not succeed: see t2a-demo-out/run/log.jsonl)"
echo "--- every task, 3 episodes each (start positions jittered by 2 cm), open loop"
"$build/examples/t2a-eval" --oracle-tracks --episodes 3 --json t2a-demo-out/eval.json
