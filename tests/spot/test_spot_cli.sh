#!/bin/sh
# t2a-spot's pipeline flags (the recommended ones by default; --refine, --no-align-goal, --max-residual-cm): accepted
# on the emulated path, and bad ones refused by name before anything connects, on the robot path too (no robot
# answers at 127.0.0.1:9).
# usage: test_spot_cli.sh SOURCE_DIR T2A_SPOT WORK_DIR
set -u
src="$1"; spot="$2"; work="$3"
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
task="$src/examples/sim/tasks/drawer_open.json"
model="$src/tests/data/models/track_untrained.safetensors"

# The main job's settings (the defaults) run through the adapter against the emulator (3 steps; success is not
# expected).
"$spot" --emulated "$task" --oracle-tracks --control-steps 3 --out "$work/emulated" >"$work/emulated.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "the main job's flags: exit $rc, $(cat "$work/emulated.txt")"
grep -q "^emulated " "$work/emulated.txt" || fail "no emulated episode line: $(cat "$work/emulated.txt")"
# The emulator's camera stands still between the goal and the start: the alignment measures no motion.
grep -q "^alignment .*the goal is used as it is" "$work/emulated.txt" \
  || fail "--align-goal: no alignment line: $(cat "$work/emulated.txt")"
"$spot" --emulated "$task" --oracle-tracks --control-steps 3 --no-align-goal --refine none --out "$work/plain" \
  >"$work/plain.txt" 2>&1 || [ $? -eq 3 ] || fail "--no-align-goal --refine none: $(cat "$work/plain.txt")"
! grep -q "^alignment" "$work/plain.txt" || fail "--no-align-goal still aligns: $(cat "$work/plain.txt")"

# Refused by name before connecting, on both paths: a bad trust region (exit 1), a refinement that does not exist
# and a renamed flag (exit 2, usage errors).
expect_refused() {  # NAME STATUS PATTERN ARGS...
  name="$1"; status="$2"; pattern="$3"; shift 3
  "$spot" "$@" >"$work/$name.txt" 2>&1; rc=$?
  [ $rc -eq "$status" ] && grep -q -- "$pattern" "$work/$name.txt" || fail "$name: exit $rc, $(cat "$work/$name.txt")"
  if grep -q "connect" "$work/$name.txt"; then fail "$name: it tried to connect: $(cat "$work/$name.txt")"; fi
}
expect_refused emulated_refine 2 "--refine: everything not in" --emulated "$task" --oracle-tracks --refine everything
expect_refused emulated_limit 1 "max-residual-cm" --emulated "$task" --oracle-tracks --max-residual-cm 0
expect_refused emulated_renamed 2 "--steps is now --control-steps" --emulated "$task" --oracle-tracks --steps 3
touch "$work/none.png"
robot="127.0.0.1 --port 9 --goal $work/none.png --track-weights $model --tool-reach 0.05"
# shellcheck disable=SC2086
expect_refused robot_refine 2 "--refine: everything not in" $robot --refine everything
# shellcheck disable=SC2086
expect_refused robot_limit 1 "max-residual-cm: .*'1,2'" $robot --max-residual-cm 1,2
# shellcheck disable=SC2086
expect_refused robot_renamed 2 "--refine-changes is now --refine changes" $robot --refine-changes
# shellcheck disable=SC2086
expect_refused robot_backoff 2 "--grasp-backoff is now --tool-reach" $robot --grasp-backoff 0.05
"$spot" --help >"$work/help.txt" 2>&1 && grep -q -- "--control-steps" "$work/help.txt" \
  || fail "t2a-spot --help: $(cat "$work/help.txt")"
echo "t2a-spot pipeline flags: ok"
