#!/bin/sh
# t2a-spot against t2a-spot-emulator, a server process of its own, exactly as against a robot: an address, a port, the
# server's root certificate and the credentials from the environment, and the flags the server prints for its scene
# (the hand camera's capture pose, the policy's frame). Capture at the capture pose and the move test, then the main
# job's pipeline (DPM-Solver++-10 for time) on the drawer from the hand camera, open loop (the shipped policy was
# trained on a fixed camera), which the server then judges solved; a wrong password is refused.
# usage: test_spot_server.sh SOURCE_DIR T2A_SPOT T2A_SPOT_EMULATOR WORK_DIR
set -u
src="$1"; spot="$2"; server="$3"; work="$4"
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; [ -f "$work/server.txt" ] && cat "$work/server.txt"; exit 1; }
export BOSDYN_CLIENT_USERNAME=t2a-test BOSDYN_CLIENT_PASSWORD=server-test

"$server" "$src/examples/sim/tasks/drawer_open.json" --ca-out "$work/ca.pem" --goal-out "$work/goal.png" \
  --client-flags-out "$work/flags" --port-file "$work/port" --seconds 240 >"$work/server.txt" 2>&1 &
pid=$!
i=0
while [ ! -s "$work/port" ]; do
  i=$((i + 1)); [ $i -le 100 ] || fail "the server did not start"; sleep 0.1
done
port=$(cat "$work/port")
connect="127.0.0.2 --port $port --root-cert $work/ca.pem --own-estop $(cat "$work/flags")"
grep -q -- "--capture-pose .*--corrector-base " "$work/flags" || fail "no client flags: $(cat "$work/flags")"

# shellcheck disable=SC2086
"$spot" $connect --move-test --out "$work/capture" >"$work/capture.txt" 2>&1 || fail "capture: $(cat "$work/capture.txt")"
grep -q "^capture    at the capture pose" "$work/capture.txt" || fail "capture pose: $(cat "$work/capture.txt")"
grep -q "^move back: done" "$work/capture.txt" || fail "move test: $(cat "$work/capture.txt")"
[ -s "$work/capture/rgb.png" ] || fail "no rgb.png"

BOSDYN_CLIENT_PASSWORD=wrong "$spot" $connect --out "$work/wrong" >"$work/wrong.txt" 2>&1 && fail "a wrong password was accepted"
grep -qi "password\|auth" "$work/wrong.txt" || fail "wrong password: $(cat "$work/wrong.txt")"

# shellcheck disable=SC2086
"$spot" $connect --goal "$work/goal.png" --tool-reach 0.06 --threads 1 --sampler dpmpp \
  --track-weights "$src/models/track_small_mw4.safetensors" --policy-weights "$src/models/residual_small_mw.safetensors" \
  --out "$work/run" >"$work/run.txt" 2>&1 || fail "pipeline: exit $?, $(cat "$work/run.txt")"
grep -q "^episode    completed: 50 steps" "$work/run.txt" || fail "pipeline: $(cat "$work/run.txt")"
grep -q "^camera     start image at the capture pose" "$work/run.txt" || fail "no capture pose: $(cat "$work/run.txt")"
grep -q "^open loop  the corrector was trained on a fixed camera" "$work/run.txt" || fail "corrector: $(cat "$work/run.txt")"

kill -INT "$pid"
wait "$pid" || fail "the server exited with $?"
grep -q "^success    yes" "$work/server.txt" || fail "the drawer is not open"
grep -q "lease free" "$work/server.txt" || fail "the lease was not returned"
echo "t2a-spot against t2a-spot-emulator: ok"
