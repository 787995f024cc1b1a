#!/usr/bin/env bash
# A single-node Slurm cluster (Debian slurm-wlm and munge) runs the example sweep as a job array
# of 3 tasks and a merge job; the merged table must equal the one of the whole sweep in one run
# (byte for byte without the wall_s column). Needs root and the packages (scripts/install-deps.sh):
# it starts munged, slurmctld and slurmd with a private configuration (ports, state and spool
# folders under the work folder) and stops exactly those daemons at the end.
#   tests/sweep_slurm.sh <phev_study> <repo-root> <work-dir>
# Exit 0 pass, 1 fail, 77 skipped (with the reason).
set -uo pipefail
exe="$(readlink -f "$1")"
root="$(readlink -f "$2")"
work="$3/slurm"
rm -rf "$work" && mkdir -p "$work" && work="$(readlink -f "$work")"
sweep="$root/data/sweeps/capacity-x-final-drive.json"
fail() { echo "FAIL [slurm]: $*" >&2; exit 1; }
skip() { echo "SKIP [slurm]: $*" >&2; exit 77; }

[ "$(id -u)" = 0 ] || skip "needs root to start munged, slurmctld and slurmd"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  # CI (DPEMS_EXPECT_SLURM=1, set by scripts/run-tests.sh as root) must run this test
  [ "${DPEMS_EXPECT_SLURM:-0}" = 1 ] && fail "slurm-wlm and munge are not installed (scripts/install-deps.sh installs them)"
  skip "slurm-wlm and munge are not installed: run scripts/install-deps.sh as root"
fi

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  [ -f "$work/munged.pid" ] && kill "$(cat "$work/munged.pid")" 2>/dev/null
  return 0
}
trap cleanup EXIT

# munge: a private socket and key, run as the munge user
install -d -o munge -g munge -m 0700 "$work/munge"
install -o munge -g munge -m 0400 /dev/null "$work/munge/munge.key"
dd if=/dev/urandom bs=1 count=1024 2>/dev/null >"$work/munge/munge.key"
chown munge:munge "$work/munge/munge.key" && chmod 0400 "$work/munge/munge.key"
sock="$work/munge/munge.socket"
runuser -u munge -- munged --key-file="$work/munge/munge.key" --socket="$sock" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
  --seed-file="$work/munge/seed" --force >"$work/munged.out" 2>&1 ||
  { cat "$work/munged.out"; skip "munged did not start"; }
cp "$work/munge/munged.pid" "$work/munged.pid"

host="$(hostname -s)"
cpus="$(nproc)"
port=$((20000 + $$ % 20000))
mkdir -p "$work/state" "$work/spool" "$work/log"
cat >"$work/slurm.conf" <<EOF
ClusterName=dpems-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
SlurmctldPort=$port
SlurmdPort=$((port + 1))
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/builtin
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/slurm.conf"
slurmctld -D -f "$SLURM_CONF" >"$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 60); do
  sinfo -h -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed)' && break
  sleep 1
done
sinfo -h -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed)' || {
  tail -5 "$work"/log/*.log "$work"/log/*.out 2>/dev/null
  skip "the Slurm node did not come up (see $work/log)"
}

# the reference: the whole sweep in one run
"$exe" sweep "$sweep" --out "$work/whole" --merge --no-plots --quiet 2>"$work/whole.log" ||
  { cat "$work/whole.log"; fail "the whole sweep failed"; }
# the job array: 3 tasks, one core each; then the merge (computes nothing)
cd "$work" || exit 1
sbatch --wait --array=0-2 --cpus-per-task=1 -o "$work/task-%a.log" \
  --wrap "'$exe' sweep '$sweep' --out '$work/array' --jobs 1 --quiet" >"$work/sbatch.out" 2>&1 ||
  { cat "$work/sbatch.out" "$work"/task-*.log; fail "the job array failed"; }
for i in 0 1 2; do
  grep -q "shard $((i + 1))/3 (from SLURM_ARRAY_TASK_ID=$i of SLURM_ARRAY_TASK_COUNT=3, MIN=0)" \
    "$work/task-$i.log" || { cat "$work/task-$i.log"; fail "task $i did not take shard $((i + 1))/3"; }
done
sbatch --wait -o "$work/merge.log" \
  --wrap "'$exe' sweep '$sweep' --out '$work/array' --merge --no-plots --quiet" \
  >>"$work/sbatch.out" 2>&1 || { cat "$work/sbatch.out" "$work/merge.log"; fail "the merge job failed"; }
grep -q "computed 0 cases" "$work/merge.log" || { cat "$work/merge.log"; fail "the merge computed cases"; }
cmp -s <(sed 's/,[^,]*$//' "$work/array/sweep.csv") <(sed 's/,[^,]*$//' "$work/whole/sweep.csv") ||
  fail "the job array's merged table differs from the whole sweep's"
echo "PASS [slurm]: 3 array tasks and a merge job give the whole sweep's table"
