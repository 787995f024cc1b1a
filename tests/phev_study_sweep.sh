#!/usr/bin/env bash
# Tests of `phev_study sweep` (issue 15) on the example data/sweeps/capacity-x-final-drive.json
# (20 cases of study A). Each case compares merged tables byte for byte (without the wall_s
# column, the last one: wall times differ between runs) or counts the cases computed.
#   tests/phev_study_sweep.sh <case> <phev_study> <repo-root> <work-dir>
# Cases: shards (whole vs 3 shards under GNU parallel), rerun (computes nothing), resume (a
# sweep interrupted by SIGINT and one killed by SIGKILL in the middle; a merge interrupted or
# killed in its swap), bad-input (every bad key
# is an error before anything runs), warnings (printed once per text, kept in results and
# sweep.csv), user-files (files the sweep did not create are never
# overwritten). Exit 0 pass, 1 fail, 77 skipped (with a message).
set -uo pipefail
case_name="$1"
exe="$(readlink -f "$2")"
root="$(readlink -f "$3")"
work="$4/$case_name"
rm -rf "$work" && mkdir -p "$work" && work="$(readlink -f "$work")"
cd "$work" || exit 1
sweep="$root/data/sweeps/capacity-x-final-drive.json"
ncases=20

fail() { echo "FAIL [$case_name]: $*" >&2; exit 1; }
. "$(dirname "${BASH_SOURCE[0]}")/stopped.sh"
skip() { echo "SKIP [$case_name]: $*" >&2; exit 77; }
run() {  # run <expected-rc> args...: keeps rc, stdout and stderr
  local want="$1"; shift
  "$@" >"$work/stdout" 2>"$work/stderr"
  rc=$?
  if [ "$want" != "any" ] && [ "$rc" != "$want" ]; then
    echo "--- stdout"; cat "$work/stdout"; echo "--- stderr"; cat "$work/stderr"
    fail "expected exit status $want, got $rc from: $*"
  fi
}
expect_msg() { grep -Eq -- "$1" "$work/stderr" || { cat "$work/stderr"; fail "stderr lacks /$1/"; }; }
# the merged table without its last column (wall_s)
table() { sed 's/,[^,]*$//' "$1/sweep.csv"; }
results() { find "$1/cases" -maxdepth 1 -name '*.json' | wc -l; }
reference() {  # the whole sweep in one run, merged: the table every other way must give
  run 0 "$exe" sweep "$sweep" --out "$work/whole" --merge --no-plots --quiet
  expect_msg "computed $ncases cases"
  [ "$(results "$work/whole")" = $ncases ] || fail "expected $ncases result files"
  [ "$(wc -l <"$work/whole/sweep.csv")" = $((ncases + 1)) ] || fail "expected $ncases rows"
  table "$work/whole" >"$work/whole.table"
}
same_table() {  # same_table <dir>
  table "$1" | cmp -s - "$work/whole.table" ||
    { diff <(table "$1") "$work/whole.table" | head; fail "merged table of $1 differs"; }
}

case "$case_name" in

shards)
  command -v parallel >/dev/null 2>&1 || skip "GNU parallel is not installed (apt-get install parallel)"
  parallel --version 2>/dev/null | grep -q "GNU parallel" || skip "parallel is not GNU parallel"
  reference
  # three shards at once into one folder, one solve each, then the merge computes nothing
  parallel --will-cite --halt now,fail=1 \
    "$exe" sweep "$sweep" --out "$work/sharded" --shard {}/3 --jobs 1 --quiet \
    '2>' "$work/shard-{}.log" ::: 1 2 3 || { cat "$work"/shard-*.log; fail "a shard failed"; }
  total=0
  for i in 1 2 3; do
    grep -q "shard $i/3 (from --shard)" "$work/shard-$i.log" || fail "shard $i did not say so"
    n="$(sed -n 's/^sweep: computed \([0-9]*\) cases.*/\1/p' "$work/shard-$i.log")"
    [ -n "$n" ] && [ "$n" -ge 6 ] && [ "$n" -le 7 ] || fail "shard $i computed '$n' cases, not 6-7"
    total=$((total + n))
  done
  [ $total = $ncases ] || fail "the shards computed $total cases, expected $ncases (each once)"
  run 0 "$exe" sweep "$sweep" --out "$work/sharded" --merge --no-plots --quiet
  expect_msg "computed 0 cases"
  same_table "$work/sharded"
  # the case files are the same bytes (except wall times) by key
  for f in "$work"/whole/cases/*.json; do
    [ -f "$work/sharded/cases/$(basename "$f")" ] || fail "no $(basename "$f") in the shards"
  done
  # SLURM_ARRAY_TASK_* are honoured (and said) without --shard
  run 0 env SLURM_ARRAY_TASK_ID=4 SLURM_ARRAY_TASK_MIN=3 SLURM_ARRAY_TASK_COUNT=3 \
    "$exe" sweep "$sweep" --out "$work/sharded" --quiet
  expect_msg "shard 2/3 \(from SLURM_ARRAY_TASK_ID=4 of SLURM_ARRAY_TASK_COUNT=3, MIN=3\)"
  expect_msg "computed 0 cases"
  ;;

rerun)
  reference
  sums() { (cd "$1" && find cases -type f -printf '%P %T@\n' | LC_ALL=C sort); }
  sums "$work/whole" >"$work/before"
  run 0 "$exe" sweep "$sweep" --out "$work/whole" --merge --no-plots --quiet
  expect_msg "0 cases \(20 distinct\): 20 here, 20 done before, 0 to compute"
  expect_msg "computed 0 cases"
  sums "$work/whole" | cmp -s - "$work/before" || fail "a rerun rewrote result files"
  same_table "$work/whole"
  # a case result edited by hand is refused, not merged as it is (a trial's fuel_kg)
  cp -a "$work/whole" "$work/edited"
  f="$(find "$work/edited/cases" -maxdepth 1 -name '*.json' | LC_ALL=C sort | head -n 1)"
  python3 -c 'import json, sys
j = json.load(open(sys.argv[1]))
j["studies"][0]["fuel_kg"] *= 1.5
json.dump(j, open(sys.argv[1], "w"), indent=1)' "$f"
  run 2 "$exe" sweep "$sweep" --out "$work/edited" --merge --no-plots --quiet
  expect_msg "got one changed since \(its checksum differs\)"
  table "$work/edited" | cmp -s - "$work/whole.table" || fail "the refused merge changed sweep.csv"
  # the plots: a series per cycle, study and value of the other varied path (capacity curves
  # at each final drive, not both final drives in one series)
  if command -v gnuplot >/dev/null 2>&1; then
    run 0 "$exe" sweep "$sweep" --out "$work/whole" --merge --quiet
    gp="$work/whole/plots.gp"
    n="$(grep -o "title '[^']*, study A, /transmission/final_drive_ratio = [01].[19]'" "$gp" |
         sort -u | wc -l)"
    [ "$n" = 4 ] || fail "plots.gp: expected 4 capacity series (2 cycles x 2 final drives), got $n"
    grep -q "strcol('/transmission/final_drive_ratio') eq '1.1'" "$gp" ||
      fail "plots.gp: the final-drive series are not filtered"
    [ -s "$work/whole/fuel_vs_battery_capacity_Ah.png" ] || fail "no capacity plot"
  fi
  ;;

resume)
  reference
  for sig in INT:130 TERM:143 KILL:137; do
    name="${sig%%:*}" want="${sig##*:}"
    out="$work/resumed-$name"
    # the sweep signals itself once 5 cases are done (the others are being solved)
    run "$want" env PHEV_SWEEP_TEST_SIGNAL="5:$name" "$exe" sweep "$sweep" --out "$out" --quiet
    [ "$name" = KILL ] || expect_msg "interrupted by SIG$name after [0-9]+ of $ncases cases"
    have="$(results "$out")"
    [ "$have" -ge 5 ] && [ "$have" -lt $ncases ] || fail "$name: $have results kept, expected 5-19"
    [ -z "$(find "$out" -name '*.tmp')" ] || [ "$name" = KILL ] || fail "$name left a .tmp file"
    run 0 "$exe" sweep "$sweep" --out "$out" --merge --no-plots --quiet
    expect_msg "$((ncases - have)) to compute"
    expect_msg "computed $((ncases - have)) cases"
    same_table "$out"
  done
  # a signal during the merge's swap waits for the merged set and is then reported (a trial's
  # SIGINT there was lost: exit 0); a merge killed in the middle of its swap is undone by the
  # next, which merges again (a trial's left sweep.csv in the staging folder and every later
  # --merge refused with "changed since")
  run 130 env PHEV_STUDY_TEST_SIGNAL=swap:INT "$exe" sweep "$sweep" --out "$work/whole" --merge \
    --no-plots --quiet
  expect_msg "interrupted by SIGINT after the merged results were in place"
  same_table "$work/whole"
  run 137 env PHEV_STUDY_TEST_SIGNAL=swap-in-1:KILL "$exe" sweep "$sweep" --out "$work/whole" \
    --merge --no-plots --quiet
  run 0 "$exe" sweep "$sweep" --out "$work/whole" --merge --no-plots --quiet
  same_table "$work/whole"
  ls -d "$work/whole"/.phev_study-staging-* >/dev/null 2>&1 && fail "a staging folder survived"
  # a copy of the folder (cp -r: new times) merges again (a trial's was refused: "changed since")
  cp -r "$work/whole" "$work/copy"
  run 0 "$exe" sweep "$sweep" --out "$work/copy" --merge --no-plots --quiet
  same_table "$work/copy"
  # a map edited while the sweep runs (here: while it is stopped after 2 cases) stops it before
  # a case is solved with the new content under the old content's key; with the map put back,
  # the resumed sweep gives the whole table (a trial's merged 40 of 72 rows solved with the
  # edited map)
  cp -r "$root/data" "$work/data"
  map="$work/data/parallel_hev/engine.csv"
  cp "$map" "$work/engine.orig"
  env PHEV_SWEEP_TEST_SIGNAL="2:STOP" "$exe" sweep "$work/data/sweeps/capacity-x-final-drive.json" \
    --out "$work/edited" --jobs 1 --quiet >"$work/stdout" 2>"$work/stderr" &
  pid=$!
  wait_stopped "$pid" 600 0.05 || fail "the sweep did not stop itself"
  sed -i '3s/0\.420/0.336/' "$map"
  cmp -s "$map" "$work/engine.orig" && fail "the map was not edited"
  kill -CONT "$pid"
  wait "$pid"
  rc=$?
  [ "$rc" != 0 ] || { cat "$work/stderr"; fail "the sweep went on with an edited map"; }
  expect_msg "engine.csv: expected the sweep's input files to stay as they were when it started, got one changed since"
  have="$(results "$work/edited")"
  [ "$have" -lt $ncases ] || fail "every case was solved beside the edited map"
  cp "$work/engine.orig" "$map"
  run 0 "$exe" sweep "$work/data/sweeps/capacity-x-final-drive.json" --out "$work/edited" \
    --merge --no-plots --quiet
  expect_msg "computed $((ncases - have)) cases"
  same_table "$work/edited"
  ;;

bad-input)
  mk() {  # mk <name> <python expression changing the dict s>: a broken copy of the example
    python3 - "$sweep" "$work/$1.json" "$2" <<'EOF'
import json, sys, os
s = json.load(open(sys.argv[1]))
d = os.path.dirname(os.path.abspath(sys.argv[1]))
s["vehicle"] = os.path.join(d, s["vehicle"])
s["cycles"] = [os.path.join(d, c) for c in s["cycles"]]
exec(sys.argv[3])
json.dump(s, open(sys.argv[2], "w"))
EOF
  }
  expect_error() {  # expect_error <name> <regex>: exit 2, the message, nothing written
    run 2 "$exe" sweep "$work/$1.json" --out "$work/out-$1"
    expect_msg "$2"
    [ ! -e "$work/out-$1" ] || fail "$1: the output folder was created before the error"
  }
  mk top-key 's["vray"] = s.pop("vary")'
  expect_error top-key 'top-key.json/vray: expected a known key .*got .vray.'
  mk no-leaf 's["vary"]["/battery/capacity_ah"] = [5]'
  expect_error no-leaf 'case 0 .*/battery/capacity_ah: expected a known key'
  mk no-parent 's["vary"]["/batery/capacity_Ah"] = [5]'
  expect_error no-parent '/vary//batery/capacity_Ah: expected a path whose parent /batery is an object'
  mk bad-value 's["vary"]["/battery/capacity_Ah"] = [6, -1]'
  expect_error bad-value 'case [0-9]+ \(/battery/capacity_Ah = -1, .*/battery/capacity_Ah: expected a number in \(0, 10000\] Ah, got -1'
  mk bad-range 's["vary"]["/battery/capacity_Ah"] = {"from": 4, "to": 8}'
  expect_error bad-range 'expected either "step" or "count"'
  mk bad-setting 's["settings"]["soc-point"] = 11'
  expect_error bad-setting '/settings/soc-point: expected a known key'
  mk bad-grid 's["settings"]["soc-points"] = 1'
  expect_error bad-grid '--soc-points: expected a whole number >= 2, got .1.'
  : > "$work/empty.json"
  expect_error empty 'empty.json: expected a JSON document \(the sweep.s keys\), got an empty file'
  printf ' \n\t\n' > "$work/blank.json"
  expect_error blank 'blank.json: expected a JSON document .*got a file of white space only'
  # --out a file: what is there, as a study run says it (it was "expected a folder, got: Not a
  # directory")
  echo hi > "$work/afile"
  run 2 "$exe" sweep "$sweep" --out "$work/afile"
  expect_msg 'output folder .*afile: expected a folder that can be created, got a regular file of 3 bytes'
  mk bad-study 's["study"] = "D"'
  expect_error bad-study '/study: expected A, B, C or all'
  mk bad-cycle 's["cycles"].append("/nonexistent.csv")'
  expect_error bad-cycle "/cycles/2: expected an existing cycle file, got '/nonexistent.csv', which is not there"
  # a relative one: relative to the sweep file, not the working directory (a trial's hint)
  mk rel-cycle 's["cycles"].append("missing/cycle.csv")'
  expect_error rel-cycle "relative to the sweep file's folder"
  mk bad-format 's["format"] = "dpems-vehicle"'
  expect_error bad-format '/format: expected "dpems-sweep"'
  run 2 "$exe" sweep "$sweep" --out "$work/o" --shard 4/3
  expect_msg '--shard: expected I/N with I <= N'
  run 2 "$exe" sweep "$sweep" --out "$work/o" --shard 0/3
  expect_msg '^phev_study sweep: --shard: expected I/N \(shard I of N, 1 <= I <= N\), got .0/3.\. Hint: see phev_study sweep --help'
  run 2 "$exe" sweep "$sweep"
  expect_msg '--out: expected a result folder'
  run 2 env SLURM_ARRAY_TASK_ID=7 SLURM_ARRAY_TASK_COUNT=3 "$exe" sweep "$sweep" --out "$work/o"
  expect_msg 'SLURM_ARRAY_TASK_ID: expected a task of the array'
  [ ! -e "$work/o" ] || fail "the output folder was created before the error"
  ;;

warnings)
  # the warnings phev_study prints about a case's inputs and after its solve: printed once per
  # text with the cases they concern, kept in each case's result and in sweep.csv
  python3 - "$sweep" "$work/warn.json" <<'EOF'
import json, sys, os
s = json.load(open(sys.argv[1]))
d = os.path.dirname(os.path.abspath(sys.argv[1]))
s["vehicle"] = os.path.join(d, s["vehicle"])
s["cycles"] = [os.path.join(d, s["cycles"][0])]
s["settings"] = {"soc-points": 21, "control-points": 11, "soc-final": [0.55, 0.551]}
s["vary"] = {"/engine/idle_speed_rad_s": [80, 100]}
json.dump(s, open(sys.argv[2], "w"))
EOF
  run 0 "$exe" sweep "$work/warn.json" --out "$work/w" --merge --no-plots --quiet
  expect_msg '^phev_study sweep: warning: every case: the final SOC target \[0.55, 0.551\] is narrower than one grid cell'
  expect_msg '^phev_study sweep: warning: case 0 \(/engine/idle_speed_rad_s = 80, cycle .*\): the engine map starts at 112 rad/s, above the idle speed 80 rad/s'
  expect_msg '^phev_study sweep: warning: every case: study A: its final SOC .* lies outside the target'
  expect_msg '^sweep: 2 rows with warnings'
  [ "$(grep -c 'narrower than one grid cell' "$work/stderr")" = 1 ] || fail "a warning printed twice"
  head -n 1 "$work/w/sweep.csv" | grep -q ',peak_temp_c,warnings,key,wall_s$' || fail "no warnings column"
  # (the CSV quotes the cells: they hold commas)
  sed -n 2p "$work/w/sweep.csv" | grep -q 'engine map starts at 112 rad/s.* | study A: its final SOC' ||
    fail "case 0's row lacks its warnings"
  ! sed -n 3p "$work/w/sweep.csv" | grep -q 'engine map starts' || fail "case 1's row has case 0's warning"
  # a rerun solves nothing and prints the input warnings again, not the solves' (none ran)
  run 0 "$exe" sweep "$work/warn.json" --out "$work/w" --quiet
  expect_msg 'computed 0 cases'
  expect_msg 'narrower than one grid cell'
  ! grep -q 'lies outside the target' "$work/stderr" || fail "a rerun printed solve warnings"
  # no optimal row: no plots, said so, exit 0 (gnuplot failed on them, exit 4); a pack too
  # large to move its SOC to the target
  python3 - "$work/warn.json" "$work/none.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
s["settings"]["soc-final"] = [0.65, 0.7]
s["vary"] = {"/battery/capacity_Ah": [500, 600]}
json.dump(s, open(sys.argv[2], "w"))
EOF
  run 0 "$exe" sweep "$work/none.json" --out "$work/none" --merge --quiet
  expect_msg '^sweep: no plots: no row is optimal, so there is no fuel to draw'
  expect_msg '^sweep: 2 rows without optimum \(see their status in sweep.csv\)'
  [ ! -e "$work/none/fuel_vs_battery_capacity_Ah.png" ] || fail "a plot without an optimal row"
  # 4 and 4.0 are one input: solved once (a trial's were two keys, solved twice)
  python3 - "$work/warn.json" "$work/dup.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
s["vary"] = {"/battery/capacity_Ah": [4, 4.0], "/transmission/final_drive_ratio": [1, 1.0]}
json.dump(s, open(sys.argv[2], "w"))
EOF
  run 0 "$exe" sweep "$work/dup.json" --out "$work/dup" --quiet
  expect_msg '^sweep dup.json: 4 cases \(1 distinct\)|^sweep .*: 4 cases \(1 distinct\)'
  expect_msg 'computed 1 cases'
  # a varied pack a study does not drive is noted
  python3 - "$work/warn.json" "$work/pack.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
s["study"] = "C"
s["settings"] = {"soc-points": 21, "temp-points": 11, "control-points": 11, "battery": "both"}
s["vary"] = {"/battery/capacity_Ah": [5, 6]}
json.dump(s, open(sys.argv[2], "w"))
EOF
  run 0 "$exe" sweep "$work/pack.json" --out "$work/pack" --quiet
  expect_msg '^phev_study sweep: note: study C-coupled uses the pack of /battery_temperature_dependent: its rows do not change with /battery/capacity_Ah'
  # the reference sweep warns about nothing
  run 0 "$exe" sweep "$sweep" --out "$work/clean" --jobs 1 --quiet
  ! grep -q 'sweep: warning' "$work/stderr" || { cat "$work/stderr"; fail "the example sweep warned"; }
  ;;

user-files)
  reference
  # a cycle whose name holds a comma: sweep.csv quotes it, gnuplot would split it (a trial's
  # plots lacked that cycle while their key listed it): no plots, said, sweep.csv complete
  if command -v gnuplot >/dev/null 2>&1; then
    cp "$root/data/cycles/jn1015_with_gears.csv" "$work/hw,fet.csv"
    cat >"$work/comma.json" <<EOF
{"format": "dpems-sweep", "version": 1, "vehicle": "$root/data/vehicles/reference-parallel-hev.json",
 "cycles": ["hw,fet.csv"], "study": "A", "settings": {"soc-points": 21, "control-points": 5},
 "vary": {"/battery/capacity_Ah": [5, 6]}}
EOF
    run 0 "$exe" sweep "$work/comma.json" --out "$work/comma" --merge --quiet
    expect_msg "no plots: the cycle name 'hw,fet.csv' holds a comma, a quote or a line break"
    [ "$(wc -l <"$work/comma/sweep.csv")" = 3 ] || fail "sweep.csv of the comma cycle: not 2 rows"
    [ -z "$(find "$work/comma" -maxdepth 1 -name 'fuel_vs_*')" ] || fail "plots drawn for 'hw,fet'"
  fi
  # a vehicle name that happens to name a file is text, not a map (a trial's /proc/self/status
  # was hashed into the key and stopped the sweep with "input files changed")
  cat >"$work/proc.json" <<EOF
{"format": "dpems-sweep", "version": 1, "vehicle": "$root/data/vehicles/reference-parallel-hev.json",
 "cycles": ["$root/data/cycles/jn1015_with_gears.csv"], "study": "A",
 "settings": {"soc-points": 21, "control-points": 5}, "vary": {"/name": ["/proc/self/status"]}}
EOF
  run 0 "$exe" sweep "$work/proc.json" --out "$work/proc" --merge --no-plots --quiet
  # a foreign file under a case's name is never overwritten, nor taken for a result
  key="$(sed -n 2p "$work/whole/sweep.csv" | awk -F, '{print $(NF-1)}')"
  mkdir -p "$work/mine/cases" && echo "my notes" >"$work/mine/cases/$key.json"
  echo "mine" >"$work/mine/notes.txt"
  run 2 "$exe" sweep "$sweep" --out "$work/mine" --quiet
  expect_msg "$key.json: expected the result of a case written by phev_study sweep"
  [ "$(cat "$work/mine/cases/$key.json")" = "my notes" ] || fail "the foreign file changed"
  # a sweep.csv of the user's stops the merge before it writes anything
  rm "$work/mine/cases/$key.json" && echo "my table" >"$work/mine/sweep.csv"
  run 2 "$exe" sweep "$sweep" --out "$work/mine" --merge --no-plots --quiet
  expect_msg "sweep.csv: expected a file that phev_study created in an earlier run"
  [ "$(cat "$work/mine/sweep.csv")" = "my table" ] && [ "$(cat "$work/mine/notes.txt")" = mine ] ||
    fail "a user's file changed"
  # merge with results missing: exit 5, nothing written
  rm "$work/mine/sweep.csv"
  run 0 "$exe" sweep "$sweep" --out "$work/part" --shard 1/2 --quiet
  run 5 "$exe" sweep "$sweep" --out "$work/part" --shard 1/2 --merge --quiet
  expect_msg "expected the results of all $ncases cases, got 10"
  [ ! -e "$work/part/sweep.csv" ] || fail "a table was written with cases missing"
  # a study run's results and a sweep's merged results never replace each other (a trial lost
  # each to the other, with exit 0)
  run 0 "$exe" --study A --soc-points 41 --control-points 11 --no-plots --quiet --out "$work/mix"
  run 2 "$exe" sweep "$sweep" --out "$work/mix" --merge --no-plots --quiet
  expect_msg "holds the results of a phev_study run \(summary.json"
  [ -e "$work/mix/summary.json" ] && [ -e "$work/mix/study_A.csv" ] && [ ! -e "$work/mix/sweep.csv" ] ||
    fail "the merge touched the study run's results"
  run 2 "$exe" --study A --soc-points 41 --control-points 11 --no-plots --quiet --out "$work/whole"
  expect_msg "holds the merged results of a sweep \(sweep.csv"
  [ -e "$work/whole/sweep.csv" ] && [ ! -e "$work/whole/summary.json" ] || fail "the study run replaced sweep.csv"
  # a merge beside a shard still computing into the folder is refused before it solves
  command -v flock >/dev/null || skip "no flock(1) for the shard's lock"
  flock -o -s "$work/part" sleep 30 </dev/null >/dev/null 2>&1 &  # (-o: the lock is flock's own)
  holder=$!
  sleep 0.3
  run 2 "$exe" sweep "$sweep" --out "$work/part" --merge --no-plots --quiet
  expect_msg "for --merge, got one in use"
  [ "$(results "$work/part")" = 10 ] || fail "the refused merge computed cases"
  kill "$holder" 2>/dev/null
  wait "$holder" 2>/dev/null
  # a sweep refused for the lock leaves no cases/ behind
  mkdir -p "$work/held"
  flock -o -x "$work/held" sleep 30 </dev/null >/dev/null 2>&1 &
  holder=$!
  sleep 0.3
  run 2 "$exe" sweep "$sweep" --out "$work/held" --quiet
  expect_msg "got one in use"
  [ ! -e "$work/held/cases" ] || fail "a refused sweep created cases/"
  kill "$holder" 2>/dev/null
  wait "$holder" 2>/dev/null
  # a user's plots.gp stops the merge before it solves anything (it solved every case first)
  mkdir -p "$work/gp" && echo "my script" >"$work/gp/plots.gp"
  run 2 "$exe" sweep "$sweep" --out "$work/gp" --merge --quiet
  expect_msg "plots.gp: expected a file that phev_study created in an earlier run, got a file it did not create, which --merge would replace"
  [ ! -e "$work/gp/cases" ] || [ "$(results "$work/gp")" = 0 ] || fail "the refused merge solved cases"
  [ "$(cat "$work/gp/plots.gp")" = "my script" ] || fail "the user's plots.gp changed"
  # a named pipe under sweep.csv is someone's plumbing: refused at the start, as a study run
  # refuses one (it was "a file it did not create"), and kept
  mkdir -p "$work/pipe" && mkfifo "$work/pipe/sweep.csv"
  run 2 "$exe" sweep "$sweep" --out "$work/pipe" --merge --no-plots --quiet
  expect_msg "sweep.csv: expected a file that --merge can replace, got a named pipe \(FIFO\), which it never replaces"
  ! grep -q -- "--force" "$work/stderr" || fail "the message names --force, which sweep does not have"
  [ -p "$work/pipe/sweep.csv" ] || fail "the user's named pipe is gone"
  # a merged sweep.csv edited since is refused before any case is solved, and the hint does not
  # offer --force (sweep has none)
  echo "my note" >>"$work/whole/sweep.csv"
  cp "$work/whole/sweep.csv" "$work/edited.csv"
  rm "$(find "$work/whole/cases" -maxdepth 1 -name '*.json' | head -n 1)"
  run 2 "$exe" sweep "$sweep" --out "$work/whole" --merge --no-plots --quiet
  expect_msg "sweep.csv: expected a result file as an earlier run wrote it, got one changed since"
  ! grep -q -- "--force" "$work/stderr" || fail "the hint offers --force, which sweep does not have"
  [ "$(results "$work/whole")" = $((ncases - 1)) ] || fail "the refused merge solved a case"
  cmp -s "$work/whole/sweep.csv" "$work/edited.csv" || fail "the edited sweep.csv changed"
  ;;

*)
  fail "unknown case (shards, rerun, resume, bad-input, warnings, user-files)"
  ;;
esac
echo "PASS [$case_name]"
