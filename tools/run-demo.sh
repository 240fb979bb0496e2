#!/usr/bin/env bash
# The README's main-job command. Installs what is needed, builds the examples and runs the pipeline on the
# simulated robot. Usage: bash tools/run-demo.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_BUILD_TESTS=OFF -DTRACK2ACT_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null

model=models/track_small.safetensors
cat <<'BANNER'
==========================================================================================
 track2act main job -- PARTIAL: the track model is the small demo model trained on CPU
 (models/track_small.safetensors, models/README.md). With DDPM-250 it solves 23 of 90
 evaluation episodes open loop: 22 of the 30 drawer episodes and one door episode; the
 boxes and the unseen object kinds not yet. No residual policy is shipped yet, so the
 episodes run open loop. The last table plans from the simulator's exact tracks (ORACLE) instead, to
 show what the rest of the pipeline does with perfect tracks: Algorithm 1 (robust PnP),
 SE(3) smoothing (Ceres), grasp heuristic and open-loop plan, the closed-loop executor
 through the safety layer, on the MuJoCo-simulated robot.
==========================================================================================
BANNER
# One thread: the README's tables were measured so, and the sampler's sums then come out bit for bit the same.
track=(--track-weights "$model" --sampler ddpm --sampling-steps 250 --threads 1)
echo "--- every task's start, goal and ground-truth tracks (t2a-demo-out/sim/contact_sheet.png)"
"$build/examples/t2a-sim" --out t2a-demo-out/sim
echo "--- one episode from predicted tracks, every frame saved (t2a-demo-out/run/): drawer_open, seed 4"
echo "    (t2a-eval's episode 4 of the task; the model solves 8 of its 10 seeds, not 0 or 9)"
"$build/examples/t2a-run" --task examples/sim/tasks/drawer_open.json "${track[@]}" --jitter 0.02 --seed 4 \
  --out t2a-demo-out/run --frames || echo "(the episode did not succeed: see t2a-demo-out/run/log.jsonl)"
echo "--- every task, 3 episodes each (start positions jittered by 2 cm), open loop, from predicted tracks"
"$build/examples/t2a-eval" "${track[@]}" --episodes 3 --json t2a-demo-out/eval.json
echo "--- the same episodes from ORACLE tracks (the simulator's exact tracks at the same grid points)"
"$build/examples/t2a-eval" --oracle-tracks --episodes 3 --json t2a-demo-out/eval_oracle.json
