#!/usr/bin/env bash
# Throughput of `phev_study sweep` (docs/sweeps.md): a 64-case study-A sweep (battery capacity
# 4..11 Ah x final drive 0.9..1.2 x JN-1015 and HWFET) solved one case at a time (--jobs 1, one
# stage thread) and two at a time (--jobs 2, one stage thread each), and one at a time with two
# stage threads (PHEV_SWEEP_STAGE_THREADS=2). Prints the wall times and
#   ratio = T(--jobs 2) / (T(--jobs 1) / 2)     (the claim: <= 1.1)
#   usage: scripts/sweep-throughput.sh <phev_study> [work-dir]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exe="$(readlink -f "$1")"
work="${2:-$(mktemp -d)}"
mkdir -p "$work"
cat >"$work/sweep64.json" <<JSON
{ "format": "dpems-sweep", "version": 1, "name": "throughput, 64 cases",
  "vehicle": "$root/data/vehicles/reference-parallel-hev.json",
  "cycles": ["$root/data/cycles/jn1015_with_gears.csv", "$root/data/cycles/hwfet.csv"],
  "study": "A", "settings": { "soc-points": 61, "control-points": 21 },
  "vary": { "/battery/capacity_Ah": { "from": 4, "to": 11, "step": 1 },
            "/transmission/final_drive_ratio": [0.9, 1.0, 1.1, 1.2] } }
JSON
t() {  # t <out> <stage threads> <jobs>: wall seconds of the sweep into a fresh folder
  rm -rf "$work/$1"
  local s e
  s=$(date +%s.%N)
  PHEV_SWEEP_STAGE_THREADS="$2" "$exe" sweep "$work/sweep64.json" --out "$work/$1" --jobs "$3" \
    --quiet 2>"$work/$1.log"
  e=$(date +%s.%N)
  grep -q "computed 64 cases" "$work/$1.log" || { cat "$work/$1.log"; exit 1; }
  python3 -c "print(f'{$e - $s:.2f}')"
}
t1=$(t serial 1 1)
t2=$(t two 1 2)
t12=$(t serial-2threads 2 1)
echo "64 cases, 1 solve at a time, 1 stage thread:   $t1 s ($(python3 -c "print(f'{$t1/64:.3f}')") s a case)"
echo "64 cases, 2 solves at a time, 1 stage thread:  $t2 s"
echo "64 cases, 1 solve at a time, 2 stage threads:  $t12 s"
echo "ratio T(2 solves) / (T(1 solve) / 2) = $(python3 -c "print(f'{$t2/($t1/2):.3f}')") (claim: <= 1.1)"
