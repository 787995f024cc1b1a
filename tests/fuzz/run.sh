#!/usr/bin/env bash
# Runs every fuzz target for FUZZ_SECONDS (default 30) seconds from a seed corpus of the
# repository's data files, as many at once as there are cores. A crash leaves its input in the
# work folder (crash-*) and fails.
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
# as many targets at once as there are cores (FUZZ_JOBS overrides); each writes its own log,
# printed when it ends, and a crash of any fails the run after all have ended
jobs="${FUZZ_JOBS:-$(nproc)}"
fuzz_one() {  # fuzz_one <target>: runs it, prints the end of its log, returns its status
  local status=0
  (cd "$work" && "$build/tests/fuzz/fuzz_$1" -max_total_time="$secs" -max_len=65536 \
     -print_final_stats=0 "$work/$1" > "$work/$1.log" 2>&1) || status=$?
  # one write, so that two targets ending together do not interleave their lines
  printf 'fuzz_%s: %s s, exit %s\n%s\n' "$1" "$secs" "$status" "$(tail -n 3 "$work/$1.log")"
  return "$status"
}
failed=0
running=0
for t in csv cycle engine motor battery battery_by_temp args; do
  fuzz_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || failed=1
    running=$((running - 1))
  fi
done
while [ "$running" -gt 0 ]; do
  wait -n || failed=1
  running=$((running - 1))
done
if [ "$failed" -ne 0 ]; then
  echo "fuzzing: a target crashed (its input is in $work, crash-*)" >&2
  exit 1
fi
echo "fuzzing: no crash in any target"
