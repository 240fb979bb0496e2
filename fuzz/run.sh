#!/usr/bin/env bash
# Runs one fuzzer for SECONDS from a copy of its committed seed corpus; fails on any finding.
# Usage: bash fuzz/run.sh FUZZ_BIN_DIR NAME SECONDS     (NAME: safetensors | tracks_json | image | image16 | points | task)
set -euo pipefail
bin_dir=$1 name=$2 seconds=$3
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
cp "$here/corpus/$name/"* "$work/"
artifacts=$(mktemp -d)
"$bin_dir/t2a_fuzz_$name" -max_total_time="$seconds" -max_len=65536 -malloc_limit_mb=512 -rss_limit_mb=2048 \
  -timeout=10 -print_final_stats=1 -artifact_prefix="$artifacts/" "$work" 2>"$work.log" || {
  tail -40 "$work.log"; echo "fuzz $name: FINDING (artifacts in $artifacts)"; exit 1; }
runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work.log" | grep -o '[0-9]*$')
rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$work.log" | grep -o '[0-9]*$')
cov=$(grep -o 'cov: [0-9]* ft: [0-9]*' "$work.log" | tail -1)
echo "fuzz $name: no finding in ${seconds} s, $runs executions ($rate per second), $cov"
