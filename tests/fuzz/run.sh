#!/usr/bin/env bash
# Runs every fuzz target for FUZZ_SECONDS (default 30) seconds from a seed corpus of the
# repository's data files. A crash leaves its input in the build folder (crash-*) and fails.
# Usage: tests/fuzz/run.sh <build-dir-with-fuzzers>
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
build="$(cd "$1" && pwd)"
secs="${FUZZ_SECONDS:-30}"
work="$build/fuzz-work"
rm -rf "$work"
mkdir -p "$work"
seed() {  # seed <target> <files...>
  mkdir -p "$work/$1"
  for f in "${@:2}"; do cp "$f" "$work/$1/"; done
}
d="$root/data"
seed csv "$d"/cycles/*.csv "$d"/parallel_hev/*.csv
seed cycle "$d"/cycles/*.csv "$root"/tests/fuzz/regressions/cycle-*
seed engine "$d/parallel_hev/engine.csv"
# the motor target reads the map from the first half and the limit from the second
mkdir -p "$work/motor"
cat "$d/parallel_hev/motor_efficiency.csv" > "$work/motor/seed"
seed battery "$d/parallel_hev/battery_pack.csv"
seed battery_by_temp "$d/parallel_hev/li_ion_cell_by_temperature.csv"
seed args "$root"/tests/fuzz/seeds/args/*
for t in csv cycle engine motor battery battery_by_temp args; do
  echo "fuzz_$t: ${secs} s"
  (cd "$work" && "$build/tests/fuzz/fuzz_$t" -max_total_time="$secs" -max_len=65536 \
     -print_final_stats=0 "$work/$t" 2>&1 | tail -n 3)
done
echo "fuzzing: no crash in any target"
