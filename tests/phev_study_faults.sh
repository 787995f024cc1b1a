#!/usr/bin/env bash
# Fault-injection suite of phev_study (issue 13): the environment fights back. Each case asserts
# the exit status, the message and the exact set of files left in the output folder.
#   tests/phev_study_faults.sh <case> <phev_study> <data-dir> <work-dir>
# Cases: shell, user-files, gnuplot-fails, disk-full, endless-inputs, signals, concurrent,
# process-limit, manifest, validate-first, hostile. Exit 0 pass, 1 fail, 77 skipped (with a message).
set -uo pipefail
case_name="$1"
exe="$(readlink -f "$2")"
data="$(readlink -f "$3")"
work="$4/$case_name"
rm -rf "$work" && mkdir -p "$work" && work="$(readlink -f "$work")"
cd "$work" || exit 1
# a small, fast run: studies A and B, with plots when gnuplot is installed
# (a final SOC band at least one cell of the 11-point grid wide: no "narrower than one grid cell"
# warning, so that a warning-free stderr means what the shell case checks)
small=(--study B --soc-points 11 --soc-final 0.52,0.58 --control-points 5 --quiet)
have_gnuplot=0
command -v gnuplot >/dev/null 2>&1 && have_gnuplot=1

fail() { echo "FAIL [$case_name]: $*" >&2; exit 1; }
. "$(dirname "${BASH_SOURCE[0]}")/stopped.sh"
skip() { echo "SKIP [$case_name]: $*" >&2; exit 77; }
# run <expected-rc> <out-var-prefix> args...: runs phev_study, keeps rc, stdout and stderr
run() {
  local want="$1"; shift
  "$@" >"$work/stdout" 2>"$work/stderr"
  rc=$?
  if [ "$want" != "any" ] && [ "$rc" != "$want" ]; then
    echo "--- stdout"; cat "$work/stdout"; echo "--- stderr"; cat "$work/stderr"
    fail "expected exit status $want, got $rc from: $*"
  fi
}
expect_msg() {  # expect_msg <extended regex>
  grep -Eq -- "$1" "$work/stderr" || { cat "$work/stderr"; fail "stderr lacks /$1/"; }
}
# the files (and folders) in a folder, sorted, one per line, hidden ones included
listing() { (cd "$1" && find . -mindepth 1 -printf '%P\n' | LC_ALL=C sort); }
expect_files() {  # expect_files <dir> <name>...
  local want have
  want="$(printf '%s\n' "${@:2}" | LC_ALL=C sort)"
  have="$(listing "$1")"
  [ "$want" = "$have" ] || fail "files in $1: expected
$want
got
$have"
}
sums() { (cd "$1" && find . -type f -printf '%P\n' | LC_ALL=C sort | xargs -r -d '\n' md5sum); }
# the result set of a successful small run (with plots when gnuplot is there)
small_set=(.phev_study-manifest study_A.csv study_B.csv summary.json)
if [ $have_gnuplot = 1 ]; then
  small_set+=(plots.gp cycle.png cycle.svg soc.png soc.svg split.png split.svg temperature.png
              temperature.svg)
fi
# an earlier result set of study A only, to check that a failed run leaves it whole
a_set=(.phev_study-manifest study_A.csv summary.json)
earlier() {  # earlier <dir>: writes the earlier set (study A, no plots) into dir
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$1"
  expect_files "$1" "${a_set[@]}"
  sums "$1" >"$work/earlier.sums"
}
expect_earlier() {  # the earlier set, byte for byte, and nothing else
  expect_files "$1" "${a_set[@]}" "${@:2}"
  diff <(sums "$1" | grep -E ' (\.phev_study-manifest|study_A\.csv|summary\.json)$') \
    "$work/earlier.sums" >/dev/null || fail "the earlier result set in $1 changed"
}

case "$case_name" in

shell)
  # shell metacharacters in every path argument: --out, --cycle, --data-dir. With system() the
  # first ran "touch PWNED" and exited 0; "Bob's results" broke plotting.
  for name in "x'; touch PWNED; echo '" "Bob's results" '$(touch PWNED)' '`touch PWNED`' \
              'a b;c|d&e>f<g*h?' '"; touch PWNED; "'; do
    d="$work/data $name"
    mkdir -p "$d" && cp -r "$data/cycles" "$data/parallel_hev" "$d/"
    cp "$data/cycles/jn1015_with_gears.csv" "$work/cycle $name.csv"
    out="$work/out $name"
    run 0 "$exe" "${small[@]}" --data-dir "$d" --cycle "$work/cycle $name.csv" --out "$out"
    [ ! -e PWNED ] && [ ! -e "$out/PWNED" ] && [ ! -e /tmp/PWNED ] || fail "a command ran: $name"
    expect_files "$out" "${small_set[@]}"
    [ ! -s "$work/stderr" ] || { cat "$work/stderr"; fail "warnings for '$name'"; }
  done
  # a path that is not UTF-8 still gives valid JSON (the bad bytes become U+FFFD)
  bad="$work/$(printf 'caf\xe9 \xff')"
  cp "$data/cycles/jn1015_with_gears.csv" "$bad.csv"
  run 0 "$exe" "${small[@]}" --no-plots --cycle "$bad.csv" --out "$bad"
  python3 -c 'import json,sys; j=json.load(open(sys.argv[1], encoding="utf-8")); \
assert "\ufffd" in j["cycle"]["file"], j["cycle"]["file"]' "$bad/summary.json" ||
    fail "summary.json is not valid JSON for a non-UTF-8 path"
  ;;

user-files)
  # a user's plots.log was deleted and *.png.part files overwritten and renamed
  out="$work/out"
  mkdir -p "$out"
  echo "my log" >"$out/plots.log"
  echo "my part" >"$out/cycle.png.part"
  echo "my notes" >"$out/notes.txt"
  run 0 "$exe" "${small[@]}" --out "$out"
  expect_files "$out" "${small_set[@]}" plots.log cycle.png.part notes.txt
  [ "$(cat "$out/plots.log")" = "my log" ] && [ "$(cat "$out/cycle.png.part")" = "my part" ] ||
    fail "a file phev_study did not create was changed"
  # a second run replaces the whole set: study A only now, B's files go, the user's stay
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$out"
  expect_files "$out" "${a_set[@]}" plots.log cycle.png.part notes.txt
  # a file it did not create is refused before any solve, and kept
  echo "mine" >"$out/study_B.csv"
  run 2 "$exe" "${small[@]}" --out "$out"
  expect_msg "study_B.csv: expected a file that phev_study created in an earlier run, got a file it did not create"
  [ "$(cat "$out/study_B.csv")" = "mine" ] || fail "study_B.csv overwritten"
  # a folder in place of an output file is refused even with --force
  rm "$out/study_B.csv" && mkdir "$out/study_B.csv"
  run 2 "$exe" "${small[@]}" --out "$out" --force
  expect_msg "study_B.csv: expected a file that phev_study can replace, got a folder"
  # a named pipe under a result name (someone's plumbing) is refused alike, and kept: no hang on
  # it, and not "a file it did not create" or "changed since"
  rm -r "$out/study_B.csv" && mkfifo "$out/study_B.csv"
  run 2 timeout 60 "$exe" "${small[@]}" --out "$out" --force
  expect_msg "study_B.csv: expected a file that phev_study can replace, got a named pipe \(FIFO\), which it never replaces, not even with --force"
  [ -p "$out/study_B.csv" ] || fail "the named pipe study_B.csv was replaced"
  rm "$out/study_B.csv" && mkdir "$out/study_B.csv"
  expect_files "$out" "${a_set[@]}" plots.log cycle.png.part notes.txt study_B.csv
  # --out a link in a loop of links: said so (it said the link's target does not exist)
  ln -s loop2 "$work/loop1" && ln -s loop1 "$work/loop2"
  run 2 "$exe" "${small[@]}" --out "$work/loop1"
  expect_msg "a symbolic link to loop2, one of a loop of links that never reaches a folder"
  # a result file the user edited after the run is neither overwritten ...
  out="$work/edited"
  run 0 "$exe" "${small[@]}" --no-plots --out "$out"
  echo "my note" >>"$out/study_A.csv"
  cp "$out/study_A.csv" "$work/edited_A.csv"
  run 2 "$exe" "${small[@]}" --no-plots --out "$out"
  expect_msg "study_A.csv: expected a result file as an earlier run wrote it, got one changed since"
  cmp -s "$out/study_A.csv" "$work/edited_A.csv" || fail "the edited study_A.csv was overwritten"
  # ... nor removed with a set that no longer has it: kept, outside the results
  echo "my note" >>"$out/study_B.csv"
  cp "$out/study_B.csv" "$work/edited_B.csv"
  rm "$out/study_A.csv"
  run 0 "$exe" --study A --soc-points 11 --soc-final 0.52,0.58 --control-points 5 --quiet \
    --no-plots --out "$out"
  expect_msg "kept .*study_B.csv: it changed \(or was made read-only\) since an earlier run wrote it"
  cmp -s "$out/study_B.csv" "$work/edited_B.csv" || fail "the edited study_B.csv was lost"
  grep -q "^study_B.csv" "$out/.phev_study-manifest" && fail "study_B.csv still in the manifest"
  # --force overwrites an edited result as it overwrites a user's file
  echo "my note" >>"$out/study_A.csv"
  run 0 "$exe" --study A --soc-points 11 --soc-final 0.52,0.58 --control-points 5 --quiet \
    --no-plots --force --out "$out"
  grep -q "my note" "$out/study_A.csv" && fail "--force kept the edit"
  # a result made read-only (chmod a-w: the user keeps it) is not replaced, even as root ...
  out="$work/readonly"
  run 0 "$exe" "${small[@]}" --no-plots --out "$out"
  chmod a-w "$out/study_A.csv"
  cp "$out/study_A.csv" "$work/readonly_A.csv"
  run 2 "$exe" --study B --soc-points 11 --soc-final 0.53,0.57 --control-points 5 --quiet --no-plots \
    --out "$out"
  expect_msg "study_A.csv: expected a result file that phev_study may replace, got one made read-only"
  cmp -s "$out/study_A.csv" "$work/readonly_A.csv" || fail "the read-only study_A.csv was replaced"
  # --force replaces it
  run 0 "$exe" --study B --soc-points 11 --soc-final 0.53,0.57 --control-points 5 --quiet --no-plots \
    --force --out "$out"
  cmp -s "$out/study_A.csv" "$work/readonly_A.csv" && fail "--force kept the read-only study_A.csv"
  # ... and a read-only result the new set no longer has is kept, outside the results
  chmod a-w "$out/study_B.csv"
  run 0 "$exe" --study A --soc-points 11 --soc-final 0.53,0.57 --control-points 5 --quiet \
    --no-plots --out "$out"
  expect_msg "kept .*study_B.csv: it changed \(or was made read-only\)"
  [ -f "$out/study_B.csv" ] || fail "the read-only study_B.csv was removed"
  # the run's own input under a result name is never written over, not even with --force
  # (a trial's --cycle study_A.csv in --out was overwritten by its own result)
  out="$work/inputs"
  mkdir -p "$out"
  cp "$data/cycles/jn1015.csv" "$out/study_A.csv"
  cp "$out/study_A.csv" "$work/input_A.csv"
  run 2 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots \
    --cycle "$out/study_A.csv" --out "$out" --force
  expect_msg "study_A.csv: expected a file that phev_study may replace, got one of this run's inputs"
  cmp -s "$out/study_A.csv" "$work/input_A.csv" || fail "the input study_A.csv was overwritten"
  # ... also through a hard link (the same file under another name)
  rm "$out/study_A.csv" && ln "$work/input_A.csv" "$out/summary.json"
  run 2 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots \
    --cycle "$work/input_A.csv" --out "$out" --force
  expect_msg "summary.json: expected a file that phev_study may replace, got one of this run's inputs"
  cmp -s "$work/input_A.csv" "$data/cycles/jn1015.csv" || fail "the hard-linked input changed"
  ;;

gnuplot-fails)
  # a failing gnuplot is reported (exit 4) and its log kept; the CSV and JSON set is complete
  mkdir -p bin
  printf '#!/bin/sh\necho "gnuplot: broken on purpose" >&2\nexit 1\n' >bin/gnuplot
  chmod +x bin/gnuplot
  out="$work/out"
  run 4 env PATH="$work/bin:$PATH" "$exe" "${small[@]}" --out "$out"
  expect_msg "plotting failed: gnuplot failed with exit status 1; it drew no plot; see .*/plots.log"
  expect_files "$out" .phev_study-manifest study_A.csv study_B.csv summary.json plots.gp plots.log
  grep -q "broken on purpose" "$out/plots.log" || fail "plots.log lacks gnuplot's message"
  # a user's plots.log is not replaced by the log
  echo "my log" >"$out/user.tmp" && rm -rf "$out"/* "$out"/.phev_study-manifest
  echo "my log" >"$out/plots.log"
  run 4 env PATH="$work/bin:$PATH" "$exe" "${small[@]}" --out "$out"
  expect_msg "its messages are not kept: .*plots.log is a file phev_study did not create"
  [ "$(cat "$out/plots.log")" = "my log" ] || fail "the user's plots.log was replaced"
  # a gnuplot that exits 0 after its writes failed (a full disk): the cut-off plots are not
  # kept, and the run says so (exit 4)
  mkdir -p bin-cut
  printf '#!/bin/sh\nprintf "<svg><g>" >split.svg.part\nprintf "\\211PNG" >soc.png.part\nexit 0\n' \
    >bin-cut/gnuplot
  chmod +x bin-cut/gnuplot
  run 4 env PATH="$work/bin-cut:$PATH" "$exe" "${small[@]}" --out "$work/out-cut"
  expect_msg "gnuplot exited normally but wrote incomplete plots, not kept: soc.png \(4 bytes\), split.svg \(8 bytes\)"
  expect_msg "hint: free space in the output folder or raise the file-size limit"
  [ -e "$work/out-cut/split.svg" ] || [ -e "$work/out-cut/soc.png" ] && fail "a cut-off plot was kept"
  # a gnuplot killed by the file-size limit is named as such; the plots it finished are kept,
  # the one it was writing is not
  mkdir -p bin-xfsz
  printf '#!/bin/sh\nprintf "<svg></svg>\\n" >cycle.svg.part\nprintf "<svg><g>" >soc.svg.part\nkill -XFSZ $$\n' \
    >bin-xfsz/gnuplot
  chmod +x bin-xfsz/gnuplot
  run 4 env PATH="$work/bin-xfsz:$PATH" "$exe" "${small[@]}" --out "$work/out-xfsz"
  expect_msg "gnuplot was killed by signal 25 \(.*: the file-size limit, ulimit -f, was reached\)"
  expect_msg "the whole plots are kept \(cycle.svg\), not the cut-off soc.svg \(8 bytes\); not drawn: cycle.png, soc.png,"
  [ -f "$work/out-xfsz/cycle.svg" ] || fail "the whole plot gnuplot finished before it was killed was dropped"
  [ -e "$work/out-xfsz/soc.svg" ] && fail "a cut-off plot was kept"
  grep -q "^cycle.svg	" "$work/out-xfsz/.phev_study-manifest" || fail "the kept plot is not in the manifest"
  # it printed nothing: no empty plots.log to be sent to (a trial's message said "see plots.log")
  expect_msg "gnuplot printed no message"
  ! grep -q "see .*plots.log" "$work/stderr" || fail "the message sends the user to an empty plots.log"
  [ ! -e "$work/out-xfsz/plots.log" ] || fail "an empty plots.log was kept"
  # a gnuplot that exits 0 without writing some plots: named, exit 4
  mkdir -p bin-none
  printf '#!/bin/sh\nexit 0\n' >bin-none/gnuplot
  chmod +x bin-none/gnuplot
  run 4 env PATH="$work/bin-none:$PATH" "$exe" "${small[@]}" --out "$work/out-none"
  expect_msg "gnuplot exited normally but did not write cycle.png, cycle.svg, soc.png"
  # a file-size limit on phev_study's own writes: a failed write (exit 2), the earlier set kept
  out="$work/out-fsize"
  earlier "$out"
  run 2 bash -c 'ulimit -f 8 && exec "$@"' _ "$exe" "${small[@]}" --no-plots --out "$out"
  expect_msg "File too large. Hint: raise the file-size limit \(ulimit -f\)"
  expect_earlier "$out"
  # into a new folder: there are no earlier results to call unchanged, and no folder is left
  run 2 bash -c 'ulimit -f 8 && exec "$@"' _ "$exe" "${small[@]}" --no-plots --out "$work/out-new"
  expect_msg "File too large. Hint: .*; this run wrote no results"
  ! grep -q "earlier results" "$work/stderr" || fail "earlier results named where there were none"
  [ ! -e "$work/out-new" ] || fail "the failed run left the folder it created"
  # no gnuplot at all: a warning, exit 0
  run 0 env PATH=/nonexistent "$exe" "${small[@]}" --out "$work/out2"
  expect_msg "warning: gnuplot not found"
  expect_files "$work/out2" .phev_study-manifest study_A.csv study_B.csv summary.json plots.gp
  ;;

disk-full)
  # a small tmpfs; runs with less and less free space: each either writes the whole new set
  # (exit 0) or fails with ENOSPC (exit 2) leaving the earlier set byte for byte, never a
  # temporary file; after freeing space the next run works.
  [ "$(id -u)" = 0 ] || skip "needs root to mount a tmpfs (CI runs as root)"
  mnt="$work/mnt"
  mkdir -p "$mnt"
  mount -t tmpfs -o size=2m tmpfs "$mnt" 2>"$work/mount.err" ||
    skip "cannot mount a tmpfs here: $(cat "$work/mount.err")"
  trap 'umount "$mnt"' EXIT
  out="$mnt/out"
  earlier "$out"
  full=0 ok=0
  for kb in $(seq 1960 -40 1000); do
    rm -f "$mnt/filler"
    head -c $((kb * 1024)) /dev/zero >"$mnt/filler" 2>/dev/null
    run any "$exe" "${small[@]}" --no-plots --out "$out"
    if [ "$rc" = 2 ]; then
      expect_msg "No space left on device"
      expect_msg "the earlier results in .* are unchanged"
      expect_earlier "$out"
      full=$((full + 1))
    elif [ "$rc" = 0 ]; then
      expect_files "$out" .phev_study-manifest study_A.csv study_B.csv summary.json
      ok=$((ok + 1))
      # back to the earlier set for the next step
      rm -f "$mnt/filler"
      earlier "$out"
    else
      cat "$work/stderr"; fail "exit status $rc with $kb KiB filled"
    fi
  done
  [ $full -gt 0 ] && [ $ok -gt 0 ] || fail "the sizes did not cover both outcomes ($full full, $ok ok)"
  rm -f "$mnt/filler"
  run 0 "$exe" "${small[@]}" --no-plots --out "$out"
  expect_files "$out" .phev_study-manifest study_A.csv study_B.csv summary.json
  echo "disk-full: $full runs hit ENOSPC, $ok fitted"
  ;;

endless-inputs)
  # /dev/zero was read until bad_alloc, a FIFO without writer blocked forever, a directory was
  # "an empty file"; also as a data file
  mkfifo "$work/fifo.csv"
  out="$work/out"
  earlier "$out"
  for input in /dev/zero "$work/fifo.csv" "$work"; do
    run 2 timeout 20 "$exe" "${small[@]}" --cycle "$input" --out "$out"
    case "$input" in
      /dev/zero) expect_msg "/dev/zero: expected a regular file, got a character device" ;;
      *fifo.csv) expect_msg "fifo.csv: expected a regular file, got a named pipe \(FIFO\)" ;;
      *) expect_msg ": expected a regular file, got a folder" ;;
    esac
    expect_earlier "$out"
  done
  d="$work/data" && mkdir -p "$d" && cp -r "$data/cycles" "$data/parallel_hev" "$d/"
  rm "$d/parallel_hev/engine.csv" && mkfifo "$d/parallel_hev/engine.csv"
  run 2 timeout 20 "$exe" "${small[@]}" --data-dir "$d" --out "$out"
  expect_msg "engine.csv: expected a regular file, got a named pipe \(FIFO\)"
  expect_earlier "$out"
  # a file above the 64 MiB limit names the limit
  head -c $((65 * 1024 * 1024)) /dev/zero >"$work/big.csv"
  run 2 timeout 20 "$exe" "${small[@]}" --cycle "$work/big.csv" --out "$out"
  expect_msg "expected a file of at most 67108864 bytes \(64 MiB\), got 68157440 bytes"
  expect_earlier "$out"
  ;;

signals)
  # SIGINT and SIGTERM in every phase: exit 130/143, the earlier set whole, no staging folder.
  # The hook PHEV_STUDY_TEST_SIGNAL=<phase>:<sig> sends the signal when the phase begins.
  out="$work/out"
  earlier "$out"
  phases=(backward forward writing commit)
  [ $have_gnuplot = 1 ] && phases+=(plotting)
  for sig in INT TERM; do
    want=130 && [ $sig = TERM ] && want=143
    for ph in "${phases[@]}"; do
      run $want env PHEV_STUDY_TEST_SIGNAL="$ph:$sig" "$exe" "${small[@]}" --out "$out"
      expect_msg "interrupted by SIG$sig"
      expect_earlier "$out"
    done
    # during the swap itself the signal waits: the new set is whole, the exit still 128+sig
    run $want env PHEV_STUDY_TEST_SIGNAL="swap:$sig" "$exe" "${small[@]}" --out "$out"
    expect_msg "interrupted by SIG$sig after the new results were in place"
    expect_files "$out" "${small_set[@]}"
    earlier "$out"
  done
  # a real, asynchronous SIGTERM into a long backward pass
  run 143 timeout --preserve-status -s TERM 2 "$exe" --study C --battery reference --soc-points 801 \
    --temp-points 301 --control-points 41 --out "$out" --quiet --no-plots
  expect_msg "interrupted by SIGTERM during the backward pass"
  expect_earlier "$out"
  # and a real SIGINT while gnuplot runs (a slow gnuplot stand-in)
  mkdir -p bin
  printf '#!/bin/sh\nsleep 30\n' >bin/gnuplot && chmod +x bin/gnuplot
  env PATH="$work/bin:$PATH" "$exe" "${small[@]}" --out "$out" >"$work/stdout" 2>"$work/stderr" &
  pid=$!
  for _ in $(seq 100); do pgrep -f "$work/bin/gnuplot" >/dev/null && break; sleep 0.1; done
  kill -INT $pid
  wait $pid
  rc=$?
  [ $rc = 130 ] || { cat "$work/stderr"; fail "expected 130 after SIGINT while plotting, got $rc"; }
  expect_msg "interrupted by SIGINT during plotting"
  expect_earlier "$out"
  pgrep -f "$work/bin/gnuplot" >/dev/null && fail "gnuplot still runs"
  ;;

concurrent)
  # two runs into one folder: the second is refused at start (before solving) with a clear
  # message; the first completes; the folder holds exactly its set.
  out="$work/out"
  "$exe" --study C --battery reference --soc-points 301 --temp-points 101 --control-points 21 \
    --quiet --no-plots --out "$out" >"$work/first.out" 2>"$work/first.err" &
  first=$!
  for _ in $(seq 100); do
    ls -d "$out"/.phev_study-staging-* >/dev/null 2>&1 && break
    sleep 0.05
  done
  start=$(date +%s%N)
  run 2 "$exe" "${small[@]}" --out "$out"
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  expect_msg "expected a folder no other run is writing to, got one in use by another phev_study run"
  [ $ms -lt 2000 ] || fail "the second run took $ms ms to be refused (it must not solve first)"
  wait $first
  rc=$?
  [ $rc = 0 ] || { cat "$work/first.err"; fail "the first run failed with $rc"; }
  expect_files "$out" .phev_study-manifest study_C.csv summary.json
  # after both, the next run works
  run 0 "$exe" "${small[@]}" --out "$out"
  expect_files "$out" "${small_set[@]}"
  ;;

process-limit)
  # with a process limit gnuplot cannot start (exit 4, the results complete) and extra threads
  # cannot start (exit 2, a hint, the earlier set whole). Root ignores RLIMIT_NPROC, so the runs
  # are made as the user nobody.
  [ $have_gnuplot = 1 ] || skip "gnuplot is not installed"
  if [ "$(id -u)" = 0 ]; then
    command -v setpriv >/dev/null || skip "needs setpriv to drop root (RLIMIT_NPROC binds users only)"
    as_user=(setpriv --reuid=65534 --regid=65534 --clear-groups --)
  else
    as_user=()
  fi
  chmod 777 "$work"
  out="$work/out"
  "${as_user[@]}" "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots \
    --out "$out" 2>/dev/null || skip "nobody cannot run $exe here (permissions of the build folder)"
  sums "$out" >"$work/earlier.sums"
  # the current count of nobody's processes + 1: this process may exist, no child or thread
  limit() { echo $(( $(ps -u 65534 -L --no-headers 2>/dev/null | wc -l) + 1 )); }
  run 4 "${as_user[@]}" bash -c "ulimit -u $(limit) && exec \"\$0\" \"\$@\"" "$exe" "${small[@]}" \
    --threads 1 --out "$out"
  expect_msg "plotting failed: cannot start gnuplot: Resource temporarily unavailable \(the process limit"
  expect_files "$out" .phev_study-manifest study_A.csv study_B.csv summary.json plots.gp
  "${as_user[@]}" "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$out"
  sums "$out" >"$work/earlier.sums"
  # threads that cannot start: the backward pass runs on those it got and says so (exit 0,
  # the new result set in place)
  run 0 "${as_user[@]}" bash -c "ulimit -u $(limit) && exec \"\$0\" \"\$@\"" "$exe" --study A \
    --soc-points 2001 --control-points 21 --threads 4 --quiet --no-plots --out "$out"
  expect_msg "study A ran on 1 of the 4 threads asked for: the system refused to start more"
  expect_files "$out" .phev_study-manifest study_A.csv summary.json
  # without a limit, a grid of one segment a stage runs on one thread, which is no refusal (it
  # was said to be one, "a process limit, ulimit -u?", for the default study A at --threads 2)
  run 0 "$exe" --study A --threads 4 --quiet --no-plots --out "$work/one"
  ! grep -q "refused" "$work/stderr" || { cat "$work/stderr"; fail "a one-segment grid was called refused threads"; }
  grep -q '"threads": 1,' "$work/one/summary.json" || fail "study A at 61 points did not run on one thread"
  ;;

manifest)
  # a folder in place of the manifest, found before the solve; an unreadable manifest is not
  # "a file it did not create"
  out="$work/out"
  earlier "$out"
  rm "$out/.phev_study-manifest" && mkdir "$out/.phev_study-manifest"
  run 2 timeout 20 "$exe" --study A --soc-points 200001 --control-points 21 --out "$out"
  expect_msg "manifest: expected the manifest of phev_study \(a regular file\), got a folder"
  rmdir "$out/.phev_study-manifest" && rm "$out/study_A.csv" "$out/summary.json"
  earlier "$out"
  if [ "$(id -u)" = 0 ]; then
    chmod 777 "$work" "$out"
    as_user=(setpriv --reuid=65534 --regid=65534 --clear-groups --)
    chmod 644 "$out"/* && chmod 000 "$out/.phev_study-manifest"
  else
    as_user=()
    chmod 000 "$out/.phev_study-manifest"
  fi
  run 2 "${as_user[@]}" "$exe" "${small[@]}" --out "$out"
  expect_msg "manifest: expected a readable manifest of the files phev_study created, got: Permission denied"
  chmod 644 "$out/.phev_study-manifest"
  expect_earlier "$out"
  ;;

validate-first)
  # settings and inputs of study C are checked before study A is solved (A at 200001 SOC
  # points would take minutes: a check after A would hit the timeout)
  out="$work/out"
  earlier "$out"
  big=(--soc-points 200001 --control-points 21 --quiet --no-plots --out "$out")
  run 2 timeout 20 "$exe" "${big[@]}" --temp-final 40,50
  expect_msg "temp_final: expected a final temperature target that overlaps the temperature grid \\[10, 30\\], got \\[40, 50\\]. Hint: the target is --temp-final"
  run 2 timeout 20 "$exe" "${big[@]}" --soc-final 0.85,0.9
  expect_msg "soc_final: expected a final SOC target that overlaps the SOC grid"
  run 2 timeout 20 "$exe" "${big[@]}" --soc-final 55,56
  expect_msg "soc_final: .*got \\[55, 56\\]. Hint: the SOC is a fraction \\(0.55\\), not a percentage"
  run 2 timeout 20 "$exe" "${big[@]}" --soc0 0.95
  expect_msg "soc0: expected a start inside the SOC grid \\[0.4, 0.7\\], got 0.95. Hint: the start is --soc0"
  run 2 timeout 20 "$exe" "${big[@]}" --final-state boundary-line
  expect_msg "study C: final-state method: expected boundary-line only for one state"
  run 2 timeout 20 "$exe" "${big[@]}" --temp-points 1000000
  expect_msg "study C: expected an estimated peak memory within the limit"
  d="$work/data" && mkdir -p "$d" && cp -r "$data/cycles" "$data/parallel_hev" "$d/"
  sed -i '3s/^\(\([^,]*,\)\{5\}\)[^,]*/\1-0.002/' "$d/parallel_hev/li_ion_cell_by_temperature.csv"
  run 2 timeout 20 "$exe" "${big[@]}" --data-dir "$d"
  expect_msg "li_ion_cell_by_temperature.csv:3: expected positive resistances"
  # a gear beyond the transmission's is an input error, not "target_unreachable at stage 0"
  sed 's/^5,\(.*\),1$/5,\1,9/' "$data/cycles/jn1015_with_gears.csv" >"$work/gear9.csv"
  grep -q ',9$' "$work/gear9.csv" || fail "test setup: no gear 9 in gear9.csv"
  run 2 timeout 20 "$exe" "${big[@]}" --cycle "$work/gear9.csv"
  expect_msg "gear9.csv stage 5: expected a gear in 0..6 \(the transmission's gears\), got 9"
  expect_earlier "$out"
  # a run refused for its input leaves no --out folder it created (a trial's left an empty one
  # for a bad cycle, none for a bad vehicle); a folder that was there stays
  run 2 "$exe" "${small[@]}" --no-plots --cycle "$work/gear9.csv" --out "$work/new/sub"
  [ ! -e "$work/new" ] || fail "a refused run left the folders it created: $(ls -R "$work/new")"
  mkdir -p "$work/mine"
  run 2 "$exe" "${small[@]}" --no-plots --cycle "$work/gear9.csv" --out "$work/mine/sub"
  [ -d "$work/mine" ] && [ ! -e "$work/mine/sub" ] || fail "a refused run removed a folder it did not create"
  # --infeasible-cost far below the cycle's fuel: a warning
  run any "$exe" "${small[@]}" --no-plots --infeasible-cost 1e-6 --out "$work/out2"
  expect_msg "warning: --infeasible-cost 1e-06 is below the cycle's plausible fuel cost"
  # a final SOC target narrower than one cell of the grid: a warning with the band solved for
  run 0 "$exe" --study A --soc-points 26 --control-points 5 --no-plots --quiet --out "$work/out4"
  expect_msg "warning: the final SOC target \[0.55, 0.56\] is narrower than one grid cell \(0.012\): the DP solves for \[0.549, 0.561\]"
  expect_msg "Hint: use --soc-points 31 or more"
  # ... kept in summary.json too (a trial's 98.8 degC pack read as plain optimal there)
  python3 - "$work/out4/summary.json" <<'EOF' || fail "summary.json lacks the warnings stderr showed"
import json, sys
j = json.load(open(sys.argv[1]))
assert any("narrower than one grid cell" in w for w in j["warnings"]), j["warnings"]
assert all(isinstance(s["warnings"], list) for s in j["studies"])
EOF
  # --json: stdout is the JSON alone, the table goes to stderr
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --no-plots --json --out "$work/out3"
  python3 -c 'import json,sys; json.load(open(sys.argv[1]))' "$work/stdout" ||
    fail "--json without --quiet: stdout is not JSON alone"
  expect_msg "fuel L/100km"
  ;;

hostile)
  # session 20's hostile file system trial. A table or --json that cannot reach stdout (a full
  # disk behind a redirect, a closed stdout) ran to exit 0 with an empty result.json.
  out="$work/out"
  run 2 bash -c '"$@" >/dev/full' _ "$exe" "${small[@]}" --no-plots --json --out "$out"
  expect_msg "expected to write the output \(the table, or --json\) to standard output, got No space left on device"
  expect_files "$out" .phev_study-manifest study_A.csv study_B.csv summary.json
  run 2 bash -c '"$@" >&-' _ "$exe" "${small[@]}" --no-plots --json --out "$out"
  expect_msg "got a closed standard output \(>&-\)"
  # (the closed stdout's descriptor did not become a result file's)
  python3 -c 'import json,sys; json.load(open(sys.argv[1]))' "$out/summary.json" ||
    fail "summary.json is not JSON after a run with stdout closed"
  # a run killed in the middle of swapping result sets in: the next run undoes the swap (the
  # earlier set whole; a trial's recovery mixed the two sets and then refused every run with
  # "changed since"), and a swap killed after its manifest was in place keeps the new set
  for hook in swap-aside-1 swap-in-1 swap-in-2 swap-done; do
    out="$work/kill-$hook"
    earlier "$out"
    run 137 env PHEV_STUDY_TEST_SIGNAL=$hook:KILL "$exe" --study A --soc-points 21 \
      --control-points 5 --quiet --no-plots --out "$out"
    ls -d "$out"/.phev_study-staging-* >/dev/null 2>&1 || fail "$hook: no staging folder left"
    sums "$out" | grep -E ' (\.phev_study-manifest|study_A\.csv|summary\.json)$' >"$work/killed.sums"
    # (a run stopped before its own swap: the folder as the recovery left it)
    run 130 env PHEV_STUDY_TEST_SIGNAL=commit:INT "$exe" --study A --soc-points 11 \
      --control-points 5 --quiet --no-plots --out "$out"
    if [ $hook = swap-done ]; then
      expect_files "$out" "${a_set[@]}"
      diff <(sums "$out" | grep -E ' (\.phev_study-manifest|study_A\.csv|summary\.json)$') \
        "$work/killed.sums" >/dev/null || fail "$hook: the new result set was not kept"
    else
      expect_earlier "$out"
    fi
    run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$out"
    expect_files "$out" "${a_set[@]}"
  done
  # a copy of a result folder (cp -r: new modification times) is not a user's edit: the
  # manifest's content hashes tell (a trial's copy was refused with "changed since")
  cp -r "$work/kill-swap-in-1" "$work/copy"
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$work/copy"
  echo "my note" >>"$work/copy/study_A.csv"
  run 2 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$work/copy"
  expect_msg "study_A.csv: expected a result file as an earlier run wrote it, got one changed since \(its size or content differ\)"
  # a folder of the user's under the staging prefix is not phev_study's to remove
  out="$work/nested/out"
  mkdir -p "$out/.phev_study-staging-mine" "$out/.phev_study-staging-abc123"
  echo thesis >"$out/.phev_study-staging-mine/thesis.tex"
  echo notes >"$out/.phev_study-staging-abc123/notes.txt"
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet --no-plots --out "$out"
  expect_files "$out" "${a_set[@]}" .phev_study-staging-mine .phev_study-staging-mine/thesis.tex \
    .phev_study-staging-abc123 .phev_study-staging-abc123/notes.txt
  # an --out of 4080 characters: the path of its staging folder is over PATH_MAX, so that folder
  # is made, gnuplot started in it and its plots read relative to the folder's descriptor (a
  # trial's such run said "check permissions and free space"; by path, gnuplot "could not start:
  # File name too long" and every plot was "incomplete, 0 bytes")
  long="$work/long"
  while [ $((${#long} + 100)) -lt 4000 ]; do long="$long/$(printf 'd%.0s' $(seq 99))"; done
  long="$long/$(printf 'e%.0s' $(seq $((4079 - ${#long}))))"
  [ ${#long} -eq 4080 ] || fail "the long --out has ${#long} characters, not 4080"
  plots=(--no-plots) drawn=()
  [ "$have_gnuplot" = 1 ] &&
    plots=() drawn=(plots.gp cycle.png cycle.svg soc.png soc.svg split.png split.svg)
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet "${plots[@]}" --out "$long"
  expect_files "$long" "${a_set[@]}" "${drawn[@]}"
  run 0 "$exe" --study A --soc-points 11 --control-points 5 --quiet "${plots[@]}" --out "$long"
  expect_files "$long" "${a_set[@]}" "${drawn[@]}"
  # a relative --out in a working folder deleted while the shell was in it: said so (it was
  # "got the error: No such file or directory")
  mkdir -p "$work/gone"
  run 2 bash -c 'cd "$1" && rmdir "$1" && shift && exec "$@"' _ "$work/gone" "$exe" "${small[@]}" \
    --no-plots --out res
  expect_msg "output folder res: expected a folder that can be created, got a path relative to the working folder, which no longer exists"
  # the output folder deleted while the run writes its results (stopped there, the folder
  # removed, continued): said so (a trial's said "with free space ... Hint: free space")
  PHEV_STUDY_TEST_SIGNAL=writing:STOP "$exe" "${small[@]}" --no-plots --out "$work/doomed" \
    >"$work/stdout" 2>"$work/stderr" &
  pid=$!
  wait_stopped "$pid" 100 0.1 || fail "the run did not stop at its writing phase"
  rm -rf "$work/doomed"
  kill -CONT "$pid"
  rc=0 && wait "$pid" || rc=$?
  [ "$rc" = 2 ] || { cat "$work/stderr"; fail "a run whose output folder was deleted exited $rc, not 2"; }
  expect_msg "expected the output folder $work/doomed to stay in place while the run writes its results, got it deleted during the run"
  [ ! -e "$work/doomed" ] || fail "the deleted output folder came back"
  # a staged result removed during the swap (an rm -rf of the folder running beside it, which
  # removes the files first): said so, not only "No such file or directory"
  earlier "$work/raced"
  PHEV_STUDY_TEST_SIGNAL=swap:STOP "$exe" "${small[@]}" --no-plots --out "$work/raced" \
    >"$work/stdout" 2>"$work/stderr" &
  pid=$!
  wait_stopped "$pid" 100 0.1 || fail "the run did not stop at its swap"
  rm -f "$work"/raced/.phev_study-staging-*/study_B.csv
  kill -CONT "$pid"
  rc=0 && wait "$pid" || rc=$?
  [ "$rc" = 2 ] || { cat "$work/stderr"; fail "a run whose staged file was removed exited $rc, not 2"; }
  expect_msg "study_B.csv into .*: No such file or directory. Hint: a file of this run was removed while it ran"
  expect_msg "the earlier results in .*raced are unchanged"
  expect_earlier "$work/raced"
  # a vehicle whose map folder this user may not search: said so (a trial's was "expected an
  # existing file ... copy the maps beside it"). Root searches any folder: run as nobody.
  as_user=()
  [ "$(id -u)" = 0 ] && command -v setpriv >/dev/null &&
    as_user=(setpriv --reuid=65534 --regid=65534 --clear-groups --)
  if [ "$(id -u)" != 0 ] || [ ${#as_user[@]} -gt 0 ]; then
    v="$work/veh"
    mkdir -p "$v/vehicles" "$v/out"
    cp -r "$data/parallel_hev" "$v/parallel_hev"
    cp "$data/vehicles/reference-parallel-hev.json" "$v/vehicles/v.json"
    chmod -R a+rX "$work" && chmod 777 "$v/out" && chmod a-x "$v/parallel_hev"
    if "${as_user[@]}" "$exe" --help >/dev/null 2>&1; then
      run 2 "${as_user[@]}" "$exe" --vehicle "$v/vehicles/v.json" --study A --soc-points 11 \
        --control-points 5 --quiet --no-plots --out "$v/out/o"
      expect_msg "/engine/map: expected a file this user can reach, got permission denied on the way to .*engine.csv. Hint: the folder .*/parallel_hev has no search permission \(x\) for this user"
    fi
    chmod a+x "$v/parallel_hev"
  fi
  ;;

*)
  fail "unknown case"
  ;;
esac
# no staging folder survives, whatever happened
if ls -d "$work"/*/.phev_study-staging-* "$work"/.phev_study-staging-* >/dev/null 2>&1; then
  fail "a staging folder survived"
fi
echo "PASS [$case_name]"
