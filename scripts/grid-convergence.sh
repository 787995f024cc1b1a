#!/usr/bin/env bash
# Fuel of studies A and C as the SOC, temperature and control grids are refined, for
# docs/paper-reproduction.md. Needs a build of phev_study (scripts/run-study.sh makes one).
# Usage: scripts/grid-convergence.sh [path/to/phev_study]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exe="${1:-$root/build/release/examples/phev_study}"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
field() { grep -o "\"$1\": [^,}]*" | head -n "$2" | tail -n 1 | sed 's/.*: //'; }

echo "study A (SOC only): fuel in L/100 km by final-state method"
printf '%-10s %-8s %-14s %-12s %-14s %-12s\n' "SOC pts" "u pts" "boundary line" "level set" \
  "penalty auto" "penalty 1e10"
for n in 61 121 301 601 2001; do
  for u in 21 41; do
    row=()
    for m in boundary-line level-set penalty "penalty --infeasible-cost 1e10"; do
      # shellcheck disable=SC2086  # the method may carry an option
      row+=("$("$exe" --study A --soc-points "$n" --control-points "$u" --final-state $m \
        --out "$out/a" --quiet --no-plots --json | field fuel_l_per_100km 1)")
    done
    printf '%-10s %-8s %-14s %-12s %-14s %-12s\n' "$n" "$u" "${row[@]}"
  done
done

echo
echo "study C (SOC and temperature, level set): fuel in L/100 km, final and peak temperature in C"
printf '%-10s %-10s %-8s %-12s %-10s %-10s\n' "SOC pts" "temp pts" "u pts" "fuel" "final C" "peak C"
for g in "61 41 21" "121 41 21" "61 81 21" "61 41 41" "121 81 41" "241 81 41"; do
  set -- $g
  js=$("$exe" --study C --battery reference --final-state level-set --soc-points "$1" --temp-points "$2" --control-points "$3" --out "$out/c" --quiet --no-plots --json)
  printf '%-10s %-10s %-8s %-12s %-10s %-10s\n' "$1" "$2" "$3" "$(echo "$js" | field fuel_l_per_100km 1)" \
    "$(echo "$js" | field final_temp_c 1)" "$(echo "$js" | field peak_temp_c 1)"
done
