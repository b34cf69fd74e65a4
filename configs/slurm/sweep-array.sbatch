#!/usr/bin/env bash
# slidefric-gpu sweep as a SLURM job array: one shard per array task, then a
# merge job. Submit both from the project folder:
#
#   J=$(sbatch --parsable --array=1-8 configs/slurm/sweep-array.sbatch CONFIG OUT)
#   sbatch --dependency=afterok:$J --kill-on-invalid-dep=yes --export=ALL,MODE=merge configs/slurm/sweep-array.sbatch CONFIG OUT
#
# Array task K of N runs `slidefric-gpu sweep CONFIG --shard K/N --resume`
# into OUT/shard-K (a requeued task picks up where it stopped); the merge job
# combines OUT/shard-* into OUT, identical to an unsharded sweep, and fails
# when a shard is missing or unfinished. --array may be any one range, also
# stepped (--array=0-14:2). Extra
# arguments after OUT go to `sweep` (e.g. --backend vulkan, --set k=v).
# SLIDEFRIC_BIN names the binary (default: slidefric-gpu on PATH).
#
#SBATCH --job-name=slidefric-sweep
#SBATCH --output=slidefric-%A_%a.out
#SBATCH --ntasks=1
set -euo pipefail

if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=1-N $0 CONFIG OUT [sweep args…]" >&2
  exit 2
fi
CONFIG=$1
OUT=$2
shift 2
BIN=${SLIDEFRIC_BIN:-slidefric-gpu}

if [ "${MODE:-shard}" = merge ]; then
  # The merge is a function of the shards alone: a requeued merge job may
  # replace the result of an earlier attempt.
  exec "$BIN" merge --overwrite --out "$OUT" "$OUT"/shard-*
fi

# Array task ids may start anywhere and step (--array=1-8, 0-7, 0-14:2):
# shard K (1-based) is the task's place in the range.
ID=${SLURM_ARRAY_TASK_ID:-1}
MIN=${SLURM_ARRAY_TASK_MIN:-1}
MAX=${SLURM_ARRAY_TASK_MAX:-$ID}
STEP=${SLURM_ARRAY_TASK_STEP:-1}
N=${SLURM_ARRAY_TASK_COUNT:-1}
if [ "$STEP" -lt 1 ] || [ $(( MIN + (N - 1) * STEP )) -ne "$MAX" ] || [ $(( (ID - MIN) % STEP )) -ne 0 ]; then
  echo "sweep-array.sbatch: --array must be one range, e.g. --array=1-8 or --array=0-14:2 (got ids $MIN..$MAX step $STEP, $N tasks)" >&2
  exit 2
fi
K=$(( (ID - MIN) / STEP + 1 ))
# Exit status 3 means the shard finished with some runs failed (an unstable
# point, say): their errors are results too, recorded in runs.csv, so the
# task succeeds and the merge goes ahead; every other failure fails the task.
rc=0
"$BIN" sweep "$CONFIG" --out "$OUT/shard-$K" --shard "$K/$N" --resume -q "$@" || rc=$?
if [ "$rc" -eq 3 ]; then
  echo "shard $K/$N: some runs failed; see $OUT/shard-$K/runs.csv" >&2
  exit 0
fi
exit "$rc"
