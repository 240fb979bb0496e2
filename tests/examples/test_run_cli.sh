#!/bin/sh
# t2a-run and t2a-eval end to end with the committed untrained weights (tests/data/models), and their bad input.
# usage: test_run_cli.sh SOURCE_DIR T2A_RUN T2A_EVAL WORK_DIR
set -u
src="$1"; run="$2"; eval_="$3"; work="$4"
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
models="$src/tests/data/models"
task="$src/examples/sim/tasks/box_push.json"

# The whole pipeline with the track model and the residual policy: runs to the end (success is not expected
# from untrained weights; exit 0 = success, 3 = the task was not solved).
"$run" --task "$task" --track-weights "$models/track_untrained.safetensors" \
  --policy-weights "$models/policy_untrained.safetensors" --mode residual --control-steps 6 --sampling-steps 3 \
  --out "$work/run" >"$work/run.txt" 2>&1
rc=$?
cat "$work/run.txt"
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "t2a-run exited $rc"
grep -q "UNTRAINED" "$work/run.txt" || fail "no warning about untrained weights"
grep -q "^episode " "$work/run.txt" || fail "no episode line"
grep -q "^success " "$work/run.txt" || fail "no success line"
[ -s "$work/run/goal.png" ] || fail "no goal.png"

# The oracle-tracks pipeline solves the task and writes its log, one JSON line per step.
"$run" --task "$task" --oracle-tracks --control-steps 40 --out "$work/oracle" >"$work/oracle.txt" 2>&1 || fail "oracle run failed: $(cat "$work/oracle.txt")"
grep -q "ORACLE" "$work/oracle.txt" || fail "the oracle run does not say so"
[ "$(wc -l < "$work/oracle/log.jsonl")" -eq 40 ] || fail "log.jsonl does not hold 40 lines"
# The planner says how it modelled the motion (the default, auto: a slide stays on the table), and the whole pose
# is judged.
grep -q "^motion      planar (auto: it stays on the table" "$work/oracle.txt" || fail "no motion line: $(cat "$work/oracle.txt")"
grep -q "rotation error .* deg" "$work/oracle.txt" || fail "no rotation error: $(cat "$work/oracle.txt")"
"$run" --task "$task" --oracle-tracks --control-steps 2 --motion full >"$work/full.txt" 2>&1 || [ $? -eq 3 ] \
  || fail "--motion full failed: $(cat "$work/full.txt")"
grep -q "^motion      full$" "$work/full.txt" || fail "--motion full: $(cat "$work/full.txt")"
"$run" --task "$task" --oracle-tracks --control-steps 2 --planar-motion >"$work/planar.txt" 2>&1 || [ $? -eq 3 ] \
  || fail "--planar-motion failed: $(cat "$work/planar.txt")"
grep -q "^motion      planar$" "$work/planar.txt" || fail "--planar-motion: $(cat "$work/planar.txt")"
"$run" --task "$task" --oracle-tracks --motion sideways >"$work/bad_motion.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "sideways" "$work/bad_motion.txt" || fail "--motion sideways: exit $rc, $(cat "$work/bad_motion.txt")"
# The grasp: a weld by default (no line), the fingers' friction alone with --grasp contact; nothing else.
"$run" --task "$task" --oracle-tracks --control-steps 2 --grasp contact >"$work/contact.txt" 2>&1 || [ $? -eq 3 ] \
  || fail "--grasp contact failed: $(cat "$work/contact.txt")"
grep -q "^grasp       contact (at the centre of the object's footprint, carried 1 cm above the table)$" "$work/contact.txt" || fail "--grasp contact: $(cat "$work/contact.txt")"
grep -q "^grasp" "$work/oracle.txt" && fail "a weld grasp printed a grasp line: $(cat "$work/oracle.txt")"
"$run" --task "$task" --oracle-tracks --grasp glue >"$work/bad_grasp.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "glue" "$work/bad_grasp.txt" || fail "--grasp glue: exit $rc, $(cat "$work/bad_grasp.txt")"
# ... and so it does from change-focused queries.
"$run" --task "$task" --oracle-tracks --queries change --out "$work/change" >"$work/change.txt" 2>&1 \
  || fail "oracle run at change-focused queries failed: $(cat "$work/change.txt")"

# The table: every task once, open loop and residual.
"$eval_" --tasks "$src/examples/sim/tasks" --episodes 1 --oracle-tracks \
  --policy-weights "$models/policy_untrained.safetensors" --control-steps 45 --json "$work/eval.json" >"$work/eval.txt" 2>&1 \
  || fail "t2a-eval failed: $(cat "$work/eval.txt")"
cat "$work/eval.txt" | tail -6
grep -q "^open-loop" "$work/eval.txt" || fail "no open-loop row"
grep -q "^residual" "$work/eval.txt" || fail "no residual row"

# The track model alone (--delta): a table row per baseline and sampler (one task folder, one episode).
mkdir -p "$work/one_task" && cp "$task" "$work/one_task/"
"$eval_" --tasks "$work/one_task" --episodes 1 --track-weights "$models/track_untrained.safetensors" \
  --delta ddim:2,dpmpp:2 --json "$work/delta.json" >"$work/delta.txt" 2>&1 || fail "t2a-eval --delta failed: $(cat "$work/delta.txt")"
tail -5 "$work/delta.txt"
for row in "no motion" "linear to GT" "ddim-2" "dpmpp-2"; do
  grep -q "^$row " "$work/delta.txt" || fail "no '$row' row in the --delta table"
done
grep -q '"delta_moving"' "$work/delta.json" || fail "no per-episode scores in delta.json"

# --skip-open-loop: only the policy rows.
"$eval_" --tasks "$work/one_task" --episodes 1 --oracle-tracks --skip-open-loop \
  --policy-weights "$models/policy_untrained.safetensors" --control-steps 5 >"$work/skip.txt" 2>&1 \
  || fail "t2a-eval --skip-open-loop failed: $(cat "$work/skip.txt")"
grep -q "^residual" "$work/skip.txt" || fail "--skip-open-loop: no residual row"
! grep -q "^open-loop" "$work/skip.txt" || fail "--skip-open-loop: an open-loop row"

# --first-seed S: episode k uses seed S + k, so seeds 1..2 repeat the second episode of seeds 0..1.
"$eval_" --tasks "$work/one_task" --episodes 2 --oracle-tracks --control-steps 8 --json "$work/seeds0.json" \
  >"$work/seeds0.txt" 2>&1 || fail "t2a-eval --episodes 2 failed: $(cat "$work/seeds0.txt")"
"$eval_" --tasks "$work/one_task" --episodes 2 --first-seed 1 --oracle-tracks --control-steps 8 --json "$work/seeds1.json" \
  >"$work/seeds1.txt" 2>&1 || fail "t2a-eval --first-seed 1 failed: $(cat "$work/seeds1.txt")"
grep -q "#2 " "$work/seeds1.txt" || fail "--first-seed 1 --episodes 2: no episode of seed 2 in the log"
! grep -q "#0 " "$work/seeds1.txt" || fail "--first-seed 1: an episode of seed 0"
line0="$(grep "open-loop #1 " "$work/seeds0.txt")"; line1="$(grep "open-loop #1 " "$work/seeds1.txt")"
[ -n "$line0" ] && [ "$line0" = "$line1" ] || fail "--first-seed: seed 1's episode differs ('$line0', '$line1')"
grep -q '"seed": 2' "$work/seeds1.json" || fail "--first-seed 1: no seed 2 in the JSON records"
# --max-residual-cm: the residual's trust region, by phase; every step's log line says whether it applied.
"$run" --task "$task" --oracle-tracks --policy-weights "$models/policy_untrained.safetensors" --mode residual \
  --control-steps 4 --max-residual-cm 0.5,0.2,none --out "$work/limited" >"$work/limited.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "t2a-run --max-residual-cm exited $rc: $(cat "$work/limited.txt")"
[ "$(grep -c '"residual_limited"' "$work/limited/log.jsonl")" -eq 4 ] || fail "log.jsonl lacks residual_limited"
grep -q "at most pre-grasp 0.5 cm, grasp 0.2 cm, move none" "$work/limited.txt" || fail "t2a-run does not name the limits"
for v in 0 -1 1,2 abc 0.2,,1 101; do
  "$run" --task "$task" --oracle-tracks --max-residual-cm "$v" >"$work/bad13.txt" 2>&1; rc=$?
  [ $rc -eq 1 ] && grep -q "max-residual-cm" "$work/bad13.txt" || fail "--max-residual-cm '$v': exit $rc, $(cat "$work/bad13.txt")"
done
# --refine changes (the default): the goal-image refinement with the goal's changes; t2a-run says what it did to the
# tracks, and t2a-eval --delta scores the refined tracks too. --refine none: no refinement, and no line about it.
"$run" --task "$task" --oracle-tracks --control-steps 2 --refine changes --out "$work/changes" >"$work/changes.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "t2a-run --refine changes exited $rc: $(cat "$work/changes.txt")"
grep -q "^refinement .* matched in the goal" "$work/changes.txt" || fail "--refine changes: no refinement line: $(cat "$work/changes.txt")"
"$eval_" --tasks "$work/one_task" --episodes 1 --track-weights "$models/track_untrained.safetensors" \
  --delta ddim:2 --refine changes >"$work/delta_changes.txt" 2>&1 || fail "t2a-eval --delta --refine changes failed: $(cat "$work/delta_changes.txt")"
grep -q "^ddim-2+ref " "$work/delta_changes.txt" || fail "--delta --refine changes: no refined row"
"$run" --task "$task" --oracle-tracks --control-steps 2 --refine none --no-align-goal --out "$work/plain" \
  >"$work/plain.txt" 2>&1 || [ $? -eq 3 ] || fail "t2a-run --refine none failed: $(cat "$work/plain.txt")"
! grep -q "^refinement\|^alignment" "$work/plain.txt" || fail "--refine none --no-align-goal still refines or aligns"
# --refine-regions: the region stage (on in --refine changes), which needs the change rules; refused with another
# refinement, by name.
"$run" --task "$task" --oracle-tracks --control-steps 2 --refine-regions --out "$work/regions" >"$work/regions.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "t2a-run --refine-regions exited $rc: $(cat "$work/regions.txt")"
"$run" --task "$task" --oracle-tracks --refine groups --refine-regions >"$work/bad15.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "refine-regions needs --refine changes" "$work/bad15.txt" \
  || fail "--refine groups --refine-regions: exit $rc, $(cat "$work/bad15.txt")"
# ... and turning it off is no request for it: --no-refine-regions goes with any refinement.
"$run" --task "$task" --oracle-tracks --control-steps 2 --refine groups --no-refine-regions --out "$work/noregions" \
  >"$work/noregions.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "--refine groups --no-refine-regions exited $rc: $(cat "$work/noregions.txt")"
"$run" --task "$task" --oracle-tracks --refine everything >"$work/bad14.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "^t2a-run: --refine: everything not in {none,endpoints,groups,changes}" "$work/bad14.txt" \
  || fail "--refine everything: exit $rc, $(cat "$work/bad14.txt")"
"$run" --task "$task" --oracle-tracks --refine-changes >"$work/bad15.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "refine-changes is now --refine changes" "$work/bad15.txt" \
  || fail "a renamed flag: exit $rc, $(cat "$work/bad15.txt")"
"$eval_" --tasks "$work/one_task" --oracle-tracks --first-seed -1 >"$work/bad12.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "first-seed" "$work/bad12.txt" || fail "--first-seed -1: exit $rc, $(cat "$work/bad12.txt")"

# Bad input: clear errors, exit 1 or 2, never a crash.
"$eval_" --tasks "$work/one_task" --oracle-tracks --skip-open-loop >"$work/bad11.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "leaves no mode" "$work/bad11.txt" || fail "--skip-open-loop alone: exit $rc"
"$eval_" --oracle-tracks --delta ddim:2 >"$work/bad7.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "needs --track-weights" "$work/bad7.txt" || fail "--delta without a model: exit $rc"
"$eval_" --track-weights "$models/track_untrained.safetensors" --delta ddim >"$work/bad8.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "SAMPLER:STEPS" "$work/bad8.txt" || fail "--delta without steps: exit $rc, $(cat "$work/bad8.txt")"
"$eval_" --track-weights "$models/track_untrained.safetensors" --delta euler:5 >"$work/bad9.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "unknown sampler" "$work/bad9.txt" || fail "--delta unknown sampler: exit $rc"
"$run" --task "$work/missing.json" --oracle-tracks >"$work/bad1.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "missing.json" "$work/bad1.txt" || fail "missing task: exit $rc, $(cat "$work/bad1.txt")"
"$run" --task "$task" --oracle-tracks --mode residual >"$work/bad2.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "policy-weights" "$work/bad2.txt" || fail "residual without weights: exit $rc"
"$run" --task "$task" >"$work/bad3.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "exactly one of" "$work/bad3.txt" || fail "no plan source: exit $rc"
"$run" --task "$task" --oracle-tracks --control-steps zero >"$work/bad4.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "control-steps" "$work/bad4.txt" || fail "bad --control-steps: exit $rc, $(cat "$work/bad4.txt")"
"$run" --task "$task" --track-weights "$src/tests/data/policy/policy_small_ref.safetensors" >"$work/bad5.txt" 2>&1; rc=$?
[ $rc -eq 1 ] || fail "a file that is not a track model: exit $rc, $(cat "$work/bad5.txt")"
"$run" --task "$task" --oracle-tracks --queries everywhere >"$work/bad10.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "queries" "$work/bad10.txt" || fail "bad --queries: exit $rc, $(cat "$work/bad10.txt")"
"$run" --task "$task" --oracle-tracks --frobnicate 1 >"$work/bad6.txt" 2>&1; rc=$?
[ $rc -eq 2 ] || fail "unknown option: exit $rc"
# --vary: a run under every factor at its realistic level names it; bad factors and levels are refused by name.
"$run" --task "$task" --oracle-tracks --control-steps 3 --vary realistic,noise=3 >"$work/vary.txt" 2>&1 \
  || [ $? -eq 3 ] || fail "t2a-run --vary realistic failed: $(cat "$work/vary.txt")"
"$eval_" --tasks "$work/one_task" --episodes 1 --oracle-tracks --control-steps 3 --vary camera-motion=2,depth \
  >"$work/vary_eval.txt" 2>&1 || fail "t2a-eval --vary failed: $(cat "$work/vary_eval.txt")"
grep -q "variation camera-motion=2,depth=1" "$work/vary_eval.txt" || fail "t2a-eval does not name its variation"
# --align-goal (the default): a goal from a moved camera is registered onto the start's view and t2a-run says so; from a still
# camera the goal is used as it is.
"$run" --task "$task" --oracle-tracks --control-steps 2 --vary camera-motion --align-goal --seed 1 --out "$work/align" \
  >"$work/align.txt" 2>&1 || [ $? -eq 3 ] || fail "t2a-run --align-goal failed: $(cat "$work/align.txt")"
grep -q "^alignment   camera moved: .* px median shift" "$work/align.txt" && [ -f "$work/align/goal_aligned.png" ] \
  || fail "--align-goal under camera motion: $(cat "$work/align.txt")"
"$run" --task "$task" --oracle-tracks --control-steps 2 --align-goal --out "$work/align_still" >"$work/align_still.txt" 2>&1 \
  || [ $? -eq 3 ] || fail "t2a-run --align-goal (still camera) failed: $(cat "$work/align_still.txt")"
grep -q "^alignment .*the goal is used as it is" "$work/align_still.txt" && [ ! -f "$work/align_still/goal_aligned.png" ] \
  || fail "--align-goal with a still camera: $(cat "$work/align_still.txt")"
"$run" --task "$task" --oracle-tracks --vary glare >"$work/bad11.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "unknown factor 'glare'" "$work/bad11.txt" || fail "--vary glare: exit $rc, $(cat "$work/bad11.txt")"
"$eval_" --oracle-tracks --vary noise=50 >"$work/bad12.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "noise = 50 outside 0..20" "$work/bad12.txt" || fail "--vary noise=50: exit $rc"
"$eval_" --oracle-tracks --vary camera-motion=9 >"$work/bad13.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "camera-motion = 9 outside 0..5" "$work/bad13.txt" || fail "--vary camera-motion=9: exit $rc"
"$eval_" --help >"$work/help.txt" 2>&1 && grep -q "camera-motion" "$work/help.txt" || fail "t2a-eval --help lists no factors"
"$run" --help >"$work/run_help.txt" 2>&1 && grep -q -- "--refine TEXT:{none,endpoints,groups,changes}=changes" "$work/run_help.txt" \
  || fail "t2a-run --help does not show the recommended refinement: $(cat "$work/run_help.txt")"
# The task files that once crashed t2a-run or were accepted (fuzz/corpus/task): exit 1 and the field named.
corpus="$src/fuzz/corpus/task"
check_bad_task() {
  "$run" --task "$corpus/$1" --oracle-tracks >"$work/bad_$1.txt" 2>&1; rc=$?
  [ $rc -eq 1 ] && grep -qF "$2" "$work/bad_$1.txt" || fail "$1: exit $rc, $(cat "$work/bad_$1.txt")"
}
check_bad_task task-description-object-aborts.json "description: expected a string, found an object"
check_bad_task task-kind-array-aborts.json "scene.objects[0].kind: expected a string, found an array"
check_bad_task task-object-50m-away-accepted.json "scene.objects[0].position: the box 'box' at (50, -0.1) m is not on the table"
check_bad_task task-goal-15m-accepted.json "goal.translation: moves the box to (0.5, 14.9) m, off the table"
echo "all t2a-run / t2a-eval checks passed"
