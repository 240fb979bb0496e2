#!/bin/sh
# The README's simulated-robot program (cut out of README.md at configure time) prints what t2a-run prints for the
# main job's episode (tools/run-demo.sh: drawer_open_wide, seed 0, the shipped models, one thread): the same
# outcome and the same distance to the goal, to the printed millimetre.
# usage: test_readme_episode.sh SOURCE_DIR README_EPISODE T2A_RUN WORK_DIR
set -u
src="$1"; snippet="$2"; run="$3"; work="$4"
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
cd "$src" || fail "no $src"
got="$("$snippet" 2>"$work/snippet.err")" || fail "the README's program failed: $(cat "$work/snippet.err")"
"$run" --task examples/sim/tasks/drawer_open_wide.json --track-weights models/track_small_mw4.safetensors \
  --threads 1 --seed 0 --policy-weights models/residual_small_mw.safetensors --out "$work/run" >"$work/run.txt" 2>&1
rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "t2a-run exited $rc: $(cat "$work/run.txt")"
metres="$(sed -n 's/^object *joint error \([0-9.]*\) .*/\1/p' "$work/run.txt")"
[ -n "$metres" ] || fail "no joint error in t2a-run's output: $(cat "$work/run.txt")"
outcome="not solved"
grep -q "^success *yes" "$work/run.txt" && outcome="solved"
expected="$outcome, $(awk "BEGIN { printf \"%.1f\", 100 * $metres }") cm from the goal"
echo "README's program: $got"
echo "t2a-run:          $expected"
[ "$got" = "$expected" ] || fail "the README's program and t2a-run disagree"
