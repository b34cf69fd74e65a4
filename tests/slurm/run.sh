#!/usr/bin/env bash
# Starts a one-node SLURM on localhost (SLURM-NOTES.md), runs a small sweep
# with configs/slurm/sweep-array.sbatch as a 3-task stepped array (ids 0, 2,
# 4: shards 1, 2, 3) plus the merge job,
# and leaves the merged result in $1/merged. Called by tests/slurm.rs.
set -euo pipefail
WORK=$1
BIN=$2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
NAME=$(hostname -s)
S=$WORK/slurm
mkdir -p "$S"/{state,spool,log} /run/munge
chown munge:munge /run/munge
chmod 0755 /run/munge
if [ ! -s /etc/munge/munge.key ]; then
  mungekey --create >/dev/null 2>&1 || true
fi
chown munge:munge /etc/munge/munge.key
chmod 0400 /etc/munge/munge.key
export SLURM_CONF=$S/slurm.conf
cat > "$SLURM_CONF" <<CONF
ClusterName=slidefric
SlurmctldHost=$NAME(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SchedulerParameters=batch_sched_delay=0
ReturnToService=2
StateSaveLocation=$S/state
SlurmdSpoolDir=$S/spool
SlurmctldPidFile=$S/slurmctld.pid
SlurmdPidFile=$S/slurmd.pid
SlurmctldLogFile=$S/log/slurmctld.log
SlurmdLogFile=$S/log/slurmd.log
NodeName=$NAME NodeAddr=127.0.0.1 CPUs=$(nproc)
PartitionName=main Nodes=$NAME Default=YES MaxTime=INFINITE State=UP
CONF
setpriv --reuid=munge --regid=munge --init-groups -- /usr/sbin/munged -F >"$S/log/munged.log" 2>&1 &
MUNGED=$!
cleanup() {
  scontrol shutdown >/dev/null 2>&1 || true
  sleep 1
  kill "$MUNGED" 2>/dev/null || true
}
trap cleanup EXIT
sleep 1
slurmctld -D -f "$SLURM_CONF" >"$S/log/ctld.out" 2>&1 &
slurmd -D -N "$NAME" -f "$SLURM_CONF" >"$S/log/d.out" 2>&1 &
for _ in $(seq 100); do
  [ "$(sinfo -h -n "$NAME" -o %T 2>/dev/null)" = idle ] && break
  sleep 0.2
done
[ "$(sinfo -h -n "$NAME" -o %T)" = idle ] || { echo "slurmd never became idle"; cat "$S"/log/*; exit 1; }

cd "$ROOT"
CFG=$WORK/sweep.toml
OUT=$WORK/out
export SLIDEFRIC_BIN=$BIN NODEVICE_SELECT=1
J=$(sbatch --parsable --array=0-4:2 --chdir="$WORK" configs/slurm/sweep-array.sbatch "$CFG" "$OUT" --backend cpu --threads 1)
M=$(sbatch --parsable --dependency=afterok:"$J" --kill-on-invalid-dep=yes --export=ALL,MODE=merge --chdir="$WORK" configs/slurm/sweep-array.sbatch "$CFG" "$OUT")
for _ in $(seq 600); do
  [ -z "$(squeue -h -j "$J","$M" 2>/dev/null)" ] && break
  sleep 0.5
done
cat "$WORK"/slidefric-*.out 2>/dev/null || true
test -s "$OUT/sweep.json" || { echo "no merged sweep.json"; exit 1; }
echo "slurm sweep done"
