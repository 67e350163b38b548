#!/usr/bin/env bash
# End-to-end test of `vec-train sweep --emit slurm` against a real single-node Slurm cluster on
# this machine (Debian's slurm-wlm with munge; slurmctld and slurmd on localhost), started and
# stopped by this script (docs/design.md §T):
#   1. emit a small sweep (2 variants x 2 seeds of Acrobot) as a job array and submit it;
#   2. stop one running task with SIGTERM as Slurm does at a time limit: its run saves its state;
#   3. the report job waits on the whole array, so it never starts; cancel it;
#   4. submit the same job files again: completed runs are kept, the stopped one resumes;
#   5. the report job writes report.md over the four runs.
# Needs root (apt-get, the daemons). Usage: scripts/slurm-e2e.sh [WORKDIR]   (default: a temp dir)
# Env: BIN (default target/release/vec-train, built first), TOTAL_STEPS (per run, default 1500000).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
work=${1:-$(mktemp -d /tmp/vec-train-slurm.XXXXXX)}
mkdir -p "$work"
work=$(cd "$work" && pwd)
steps=${TOTAL_STEPS:-1500000}
if [ -z "${BIN:-}" ]; then cargo build --release --quiet; fi
bin=$(realpath "${BIN:-target/release/vec-train}")
trap 'echo "slurm-e2e: line $LINENO failed (exit $?)" >&2' ERR
say() { echo "== slurm-e2e $(date -u +%H:%M:%S): $*"; }
fail() { echo "slurm-e2e FAILED: $*" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge"
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null
fi

# --- a one-node cluster in $work/cluster ------------------------------------------------------
state=$work/cluster
mkdir -p "$state"/{ctld,spool,munge}
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
export SLURM_CONF=$state/slurm.conf
cat > "$SLURM_CONF" <<EOF
ClusterName=vectrain-e2e
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=e2e Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
# munge: a key of our own and a socket of our own, so an installed munged is left alone.
key=$state/munge/munge.key
dd if=/dev/urandom of="$key" bs=1024 count=1 status=none
chmod 400 "$key"
sock=$state/munge/munge.socket
export MUNGE_SOCKET=$sock

stop_cluster() {
  set +e
  for p in slurmd slurmctld; do
    [ -f "$state/$p.pid" ] && kill "$(cat "$state/$p.pid")" 2>/dev/null
  done
  [ -f "$state/munge/munged.pid" ] && kill "$(cat "$state/munge/munged.pid")" 2>/dev/null
  sleep 1
}
trap stop_cluster EXIT

say "starting munged, slurmctld, slurmd (logs in $state)"
munged --force --key-file="$key" --socket="$sock" --pid-file="$state/munge/munged.pid" \
  --log-file="$state/munge/munged.log" --seed-file="$state/munge/munged.seed"
# Slurm's daemons and clients reach munge through this socket (auth/munge's "socket=" option).
sed -i "s|^AuthType=auth/munge|AuthType=auth/munge\nAuthInfo=socket=$sock|" "$SLURM_CONF"
slurmctld -f "$SLURM_CONF" -i
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
  sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
  sleep 1
done
sinfo -h -o %T | grep -qE '^(idle|mixed|allocated)' || fail "the node did not come up: $(sinfo 2>&1)"
say "cluster up: $(sinfo -h -o '%P %D %c %T')"

# --- the sweep ---------------------------------------------------------------------------------
out=$work/out
jobs=$work/jobs
"$bin" sweep --configs "$repo/configs/acrobot-rb-dqn.toml,$repo/configs/acrobot-dqn-epsilon-greedy.toml" \
  --seeds 2 --envs 256 --total-steps "$steps" --backend cpu --out "$out" \
  --emit slurm "$jobs" --slurm-cpus 1 --slurm-time 00:20:00
# Emitting into the now non-empty folder again must refuse (exit 2) and change nothing.
rc=0
"$bin" sweep --configs "$repo/configs/acrobot-rb-dqn.toml" --seeds 2 --out "$out" \
  --emit slurm "$jobs" 2>"$work/refuse.txt" || rc=$?
[ "$rc" = 2 ] || fail "emitting into a non-empty folder exited $rc, not 2"
say "refused as it should: $(cat "$work/refuse.txt")"

wait_gone() { # job ids...: until none is pending or running
  for _ in $(seq 900); do
    [ -z "$(squeue -h -j "$(IFS=,; echo "$*")" -t PD,R,CG,CF -o %i 2>/dev/null)" ] && return 0
    sleep 1
  done
  fail "jobs $* still queued after 15 minutes"
}

t0=$(date +%s)
"$jobs/submit.sh"
read -r array report < "$jobs/submitted"
# Stop task 0 once its run has written its first metrics, as Slurm's time limit would.
stopped=$(awk -F'\t' '$1 == 0 {print $2}' "$jobs/plan.tsv")
for _ in $(seq 300); do
  [ -s "$stopped/metrics.csv" ] && [ "$(wc -l < "$stopped/metrics.csv")" -gt 3 ] && break
  sleep 0.2
done
# (scancel exits 1 here although the signal is delivered: the check is what the run wrote.)
scancel --batch --signal=TERM "${array}_0" || true
say "sent SIGTERM to task ${array}_0 ($stopped)"
wait_gone "$array"
[ -f "$stopped/resume.bin" ] || fail "the stopped task left no resume.bin in $stopped"
grep -q '"status": "interrupted"' "$stopped/summary.json" \
  || fail "the stopped run's summary.json does not say interrupted"
say "task 0 stopped with its state saved; the report job waits on a failed task: cancel it"
scancel "$report"
wait_gone "$report"
[ ! -f "$out/report.md" ] || fail "report.md was written although a task had not completed"

say "submitting the same job files again"
"$jobs/submit.sh"
read -r array2 report2 < "$jobs/submitted"
wait_gone "$array2" "$report2"
t1=$(date +%s)
grep -q "resuming" "$jobs/logs/task-0.out" || fail "task 0 did not resume (logs/task-0.out)"
[ "$(grep -c "completed earlier, kept" "$jobs"/logs/task-*.out | awk -F: '{s += $2} END {print s}')" = 3 ] \
  || fail "the three completed runs were not kept on the second submission"
[ -f "$out/report.md" ] || fail "no report.md (logs/report.out: $(cat "$jobs/logs/report.out" 2>&1))"
n=$(grep -l '"status": "completed"' "$out"/*/summary.json | wc -l)
[ "$n" = 4 ] || fail "$n of 4 runs completed"
grep -q "figures/" "$out/report.md" || fail "report.md links no figures"
say "PASS: 4 tasks, one stopped and resumed, report.md over $n runs in $((t1 - t0)) s"
sed -n '1,30p' "$out/report.md"
