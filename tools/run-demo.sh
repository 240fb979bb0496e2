#!/usr/bin/env bash
# The README's main-job command. Installs what is needed, builds the examples and runs the pipeline on the
# simulated robot. Usage: bash tools/run-demo.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bash tools/setup-debian.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DTRACK2ACT_BUILD_TESTS=OFF -DTRACK2ACT_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null

model=models/track_small_mw4.safetensors
policy=models/residual_small_mw.safetensors
cat <<'BANNER'
==========================================================================================
 track2act main job: the full pipeline with the small demo models trained on CPU
 (models/README.md). The goal image is first registered onto the first image's view
 where the camera moved between them (its motion measured from the two images and the
 depth; a still camera leaves the goal as it is). The track model predicts tracks from
 the first image and the goal;
 they are refined against the goal image (ends moved to their patch's match, patches
 turned where needed, each object's matched points lending their motion to its other
 points; points whose place the goal shows unchanged stay, points whose place changed
 are looked for); Algorithm 1 (robust PnP), SE(3) smoothing (Ceres), a planar refit (unless
 the tracks show the object leaving the table), the grasp at the object's points off the
 table and the open-loop plan follow; the residual policy corrects the plan in closed loop (its
 translation held to 2 mm through the approach and the grasp, 5 mm in the move),
 through the safety layer, on the MuJoCo-simulated robot. Measured (10 episodes per
 task, docs/results.md): 85 of 90 episodes solved open loop and 89 of 90 with the
 residual policy (MG 30, G 19, CG 20, TG 20), and 85 and 85 on seeds 100..109; the
 policy is at least open loop at every level on both.
 The track model alone: moving-point delta 0.657 (0.526 on the unseen kinds).
 The last table plans from the simulator's exact tracks (ORACLE) instead, open loop and
 with the residual policy, to show the rest of the pipeline with perfect tracks
 (measured: 89 of 90 episodes open loop and 89 of 90 with the policy).
==========================================================================================
BANNER
# Every program's defaults are the main job's configuration (pipeline::PipelineConfig::recommended(): the goal
# aligned, the tracks refined against it, planar motion unless the tracks leave the table, the residual's trust
# region of 2 mm through the approach and the grasp and 5 mm in the move; DDPM-250), so only the models and where
# to write are passed. One thread: the tables were measured so, and the sampler's sums then come out bit for bit
# the same.
track=(--track-weights "$model" --threads 1)
# Exact tracks need no refinement: the oracle rows plan from them as they are.
oracle=(--oracle-tracks --refine none)
echo "--- every task's start, goal and ground-truth tracks (t2a-demo-out/sim/contact_sheet.png)"
"$build/examples/t2a-sim" --out t2a-demo-out/sim
echo "--- one episode from predicted tracks with the residual policy, every frame saved (t2a-demo-out/run/):"
echo "    drawer_open_wide, seed 0 (t2a-eval's episode 0 of the task: it ends 0.4 cm from the goal with the policy,"
echo "    0.6 cm open loop)"
"$build/examples/t2a-run" --task examples/sim/tasks/drawer_open_wide.json "${track[@]}" --seed 0 \
  --policy-weights "$policy" --out t2a-demo-out/run --frames \
  || echo "(the episode did not succeed: see t2a-demo-out/run/log.jsonl)"
echo "--- every task, 3 episodes each (start positions jittered by 2 cm), open loop and residual, from predicted tracks"
"$build/examples/t2a-eval" "${track[@]}" --policy-weights "$policy" --episodes 3 \
  --json t2a-demo-out/eval.json
echo "--- the same episodes from ORACLE tracks (the simulator's exact tracks at the same grid points), open loop and residual"
"$build/examples/t2a-eval" "${oracle[@]}" --policy-weights "$policy" --episodes 3 \
  --json t2a-demo-out/eval_oracle.json
