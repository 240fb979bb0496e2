#!/usr/bin/env bash
# The robustness protocol (docs/results.md, "Scene and sensor variation"): the main job's configuration on every
# shipped task, once clean, once per variation factor (t2a-eval --vary FACTOR at its realistic level) and once with
# every factor together (--vary realistic). Each row runs twice: with every stage of the main job (open loop and
# residual) and with the track model alone (no refinement against the goal image, open loop).
# Writes OUT/ROW.main.json, OUT/ROW.alone.json and OUT/ROW.*.log, then prints the table (tools/robustness_table.py).
# Usage: bash tools/eval-robustness.sh [--build DIR] [--out DIR] [--episodes K] [--first-seed S] [--jobs J]
#                                      [--rows clean,light,...,realistic] [--kinds main,alone]
#                                      [--main-flags "FLAGS"]   (added to the main rows' flags, e.g. an option tried)
# A row is a factor list as --vary takes it (camera-motion=5, noise,jpeg) or clean.
set -euo pipefail
cd "$(dirname "$0")/.."
build=build out=t2a-robustness episodes=10 first_seed=0 jobs=$(nproc) kinds=main,alone main_flags=""
rows=clean,light,background,textures,distractors,lookalikes,camera,exposure,noise,jpeg,camera-motion,depth,realistic
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --first-seed) first_seed=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --rows) rows=$2; shift 2 ;;
    --kinds) kinds=$2; shift 2 ;;
    --main-flags) main_flags=$2; shift 2 ;;
    *) echo "eval-robustness: unknown option '$1'" >&2; exit 2 ;;
  esac
done
eval_bin="$build/examples/t2a-eval"
[[ -x "$eval_bin" ]] || { echo "eval-robustness: no $eval_bin (build the examples first: tools/run-demo.sh)" >&2; exit 1; }
mkdir -p "$out"

run_row() {  # ROW KIND: one t2a-eval run (xargs starts them, --jobs at a time)
  local row=$1 kind=$2
  # The main job (tools/run-demo.sh: the programs' defaults are its configuration), one thread per run: the runs
  # share the cores. The track model alone: the same without the goal alignment and the refinement, open loop.
  local track=(--track-weights models/track_small_mw4.safetensors --threads 1)
  local stages=(--policy-weights models/residual_small_mw.safetensors)
  # shellcheck disable=SC2206  # the extra flags are words
  stages+=($main_flags)
  [[ "$kind" == alone ]] && stages=(--refine none --no-align-goal)
  local vary=()
  [[ "$row" != clean ]] && vary=(--vary "$row")
  "$eval_bin" "${track[@]}" "${stages[@]}" "${vary[@]}" --episodes "$episodes" --first-seed "$first_seed" \
    --json "$out/$row.$kind.json" >"$out/$row.$kind.log" 2>&1 ||
    { echo "FAILED: $row $kind (see $out/$row.$kind.log)"; return 1; }
  echo "done: $row $kind"
}
export -f run_row
export eval_bin out episodes first_seed main_flags
# Rows are separated by ';' where a row lists several factors, else by ','.
if [[ "$rows" == *";"* ]]; then sep=';'; else sep=','; fi
tr "$sep" '\n' <<<"$rows" | while read -r row; do
  for kind in ${kinds//,/ }; do printf '%s %s\n' "$row" "$kind"; done
done |
  xargs -P "$jobs" -L 1 bash -c 'run_row "$0" "$1"'
python3 tools/robustness_table.py "$out" --rows "$rows"
