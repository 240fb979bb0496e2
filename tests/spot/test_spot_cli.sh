#!/bin/sh
# t2a-spot's pipeline flags (--planar-motion, --refine-*, --align-goal, --max-residual-cm): accepted on the emulated
# path, and bad ones refused by name before anything connects, on the robot path too (no robot answers at
# 127.0.0.1:9).
# usage: test_spot_cli.sh SOURCE_DIR T2A_SPOT WORK_DIR
set -u
src="$1"; spot="$2"; work="$3"
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
task="$src/examples/sim/tasks/drawer_open.json"
model="$src/tests/data/models/track_untrained.safetensors"

# The main job's settings run through the adapter against the emulator (3 steps; success is not expected).
"$spot" --emulated "$task" --oracle-tracks --planar-motion --refine-changes --align-goal \
  --max-residual-cm 0.2,0.2,0.5 --steps 3 --out "$work/emulated" >"$work/emulated.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "the main job's flags: exit $rc, $(cat "$work/emulated.txt")"
grep -q "^emulated " "$work/emulated.txt" || fail "no emulated episode line: $(cat "$work/emulated.txt")"
# The emulator's camera stands still between the goal and the start: the alignment measures no motion.
grep -q "^alignment .*the goal is used as it is" "$work/emulated.txt" \
  || fail "--align-goal: no alignment line: $(cat "$work/emulated.txt")"

# Refused by name, exit 1, before connecting: two refinements, a bad trust region; on both paths.
expect_refused() {  # NAME PATTERN ARGS...
  name="$1"; pattern="$2"; shift 2
  "$spot" "$@" >"$work/$name.txt" 2>&1; rc=$?
  [ $rc -eq 1 ] && grep -q -- "$pattern" "$work/$name.txt" || fail "$name: exit $rc, $(cat "$work/$name.txt")"
  if grep -q "connect" "$work/$name.txt"; then fail "$name: it tried to connect: $(cat "$work/$name.txt")"; fi
}
expect_refused emulated_two "at most one of --refine" --emulated "$task" --oracle-tracks --refine-groups --refine-changes
expect_refused emulated_limit "max-residual-cm" --emulated "$task" --oracle-tracks --max-residual-cm 0
robot="127.0.0.1 --port 9 --goal $work/none.png --track-weights $model --grasp-backoff 0.05"
# shellcheck disable=SC2086
expect_refused robot_two "at most one of --refine" $robot --refine-endpoints --refine-changes
# shellcheck disable=SC2086
expect_refused robot_limit "max-residual-cm: .*'1,2'" $robot --max-residual-cm 1,2

# An unknown --refine-* switch is a usage error (exit 2).
"$spot" --emulated "$task" --oracle-tracks --refine-everything >"$work/unknown.txt" 2>&1; rc=$?
[ $rc -eq 2 ] && grep -q "unknown option '--refine-everything'" "$work/unknown.txt" \
  || fail "--refine-everything: exit $rc, $(cat "$work/unknown.txt")"
echo "t2a-spot pipeline flags: ok"
