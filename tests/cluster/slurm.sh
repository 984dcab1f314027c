#!/usr/bin/env bash
# Runs the shipped Slurm array job on a real single-node Slurm cluster started on this machine
# (Debian's slurm-wlm and munge), merges the shards and checks that the merged tables are
# byte-identical to a single-process run of the same sweep. Stops the daemons it started.
#
#   bash tests/cluster/slurm.sh PATH/TO/driftsweep
set -euo pipefail
BIN=$(realpath "${1:?usage: slurm.sh PATH/TO/driftsweep}")
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "slurm: installing slurm-wlm and munge"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

TMP=$(mktemp -d /tmp/driftsweep-slurm.XXXXXX)
HOST=$(hostname -s)
PIDS=()
cleanup() {
    for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
    sleep 1
    for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done
    rm -rf "$TMP"
}
trap cleanup EXIT

# munge: a key and a socket of our own.
mkdir -p "$TMP/munge" "$TMP/state" "$TMP/spool" "$TMP/log"
dd if=/dev/urandom bs=1 count=1024 of="$TMP/munge/munge.key" 2>/dev/null
chmod 0400 "$TMP/munge/munge.key"
chmod 0700 "$TMP/munge"
munged --force --key-file="$TMP/munge/munge.key" --socket="$TMP/munge/munge.socket" \
    --pid-file="$TMP/munge/munged.pid" --log-file="$TMP/log/munged.log" --seed-file="$TMP/munge/munge.seed"
PIDS+=("$(cat "$TMP/munge/munged.pid")")

cat > "$TMP/slurm.conf" <<CONF
ClusterName=driftsweep
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$TMP/munge/munge.socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
StateSaveLocation=$TMP/state
SlurmdSpoolDir=$TMP/spool
SlurmctldPidFile=$TMP/slurmctld.pid
SlurmdPidFile=$TMP/slurmd.pid
SlurmctldLogFile=$TMP/log/slurmctld.log
SlurmdLogFile=$TMP/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$HOST CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$TMP/slurm.conf"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
sleep 1
PIDS+=("$(cat "$TMP/slurmctld.pid")" "$(cat "$TMP/slurmd.pid")")

for _ in $(seq 1 60); do
    if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then break; fi
    sleep 1
done
sinfo -h -o "%P %T %D" || { cat "$TMP/log/"*.log; exit 1; }

echo "slurm: submitting the 3-task array job"
RESULTS="$TMP/results/smoke"
mkdir -p "$RESULTS"
JOB=$(DRIFTSWEEP="$BIN" sbatch --parsable --wait --array=0-2 --chdir="$ROOT" \
    --output="$TMP/log/job-%A_%a.log" sweeps/cluster/slurm.sbatch sweeps/smoke.toml "$RESULTS") || {
    echo "slurm: the array job failed"; cat "$TMP/log/"job-*.log "$TMP/log/slurmd.log" || true; exit 1; }
echo "slurm: job $JOB finished"
for i in 0 1 2; do
    test -f "$RESULTS/shard-$i-of-3/manifest.json" || { echo "slurm: shard $i produced nothing"; cat "$TMP/log/"job-*.log; exit 1; }
done
"$BIN" merge "$RESULTS"/shard-0-of-3 "$RESULTS"/shard-1-of-3 "$RESULTS"/shard-2-of-3 --out "$RESULTS/merged"

echo "slurm: single-process reference run"
"$BIN" sweep sweeps/smoke.toml --out "$TMP/single" >/dev/null 2>&1
status=0
for f in episodes.csv cells.csv; do
    if cmp -s "$RESULTS/merged/$f" "$TMP/single/$f"; then
        echo "slurm: merged $f is identical to the single-process run"
    else
        echo "slurm: merged $f DIFFERS from the single-process run"; status=1
    fi
done
if [ $status -eq 0 ]; then echo "slurm integration: 1 passed, 0 failed"; else echo "slurm integration: 0 passed, 1 failed"; fi
exit $status
