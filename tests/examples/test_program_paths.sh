#!/bin/sh
# Every program that the scripts in tools/ and the docs run as build/examples/NAME is built there (examples/ once
# moved into folders and its programs with it, and nothing failed until a user ran tools/run-demo.sh).
# t2a-spot, t2a-spot-emulator and t2a-spot-soak are built only with the Spot SDK (their own CLI tests run them). Usage:
# test_program_paths.sh SOURCE BUILD
set -u
src=$1 build=$2
names=$(grep -ho 'examples/t2a-[a-z-]*' "$src"/tools/*.sh "$src"/README.md "$src"/docs/*.md "$src"/models/README.md \
  "$src"/examples/README.md "$src"/examples/*/README.md | sed 's|examples/||' | sort -u)
[ -n "$names" ] || { echo "no build/examples/ program named in the scripts or docs: the pattern is stale"; exit 1; }
status=0
for name in $names; do
  case "$name" in t2a-spot | t2a-spot-emulator | t2a-spot-soak) continue ;; esac
  if [ -x "$build/examples/$name" ]; then
    echo "ok: build/examples/$name"
  else
    echo "missing: build/examples/$name (named in tools/ or the docs)"
    status=1
  fi
done
exit $status
