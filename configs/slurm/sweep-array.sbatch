#!/usr/bin/env bash
# slidefric-gpu sweep as a SLURM job array: one shard per array task, then a
# merge job. Submit both from the project folder:
#
#   J=$(sbatch --parsable --array=1-8 configs/slurm/sweep-array.sbatch CONFIG OUT)
#   sbatch --dependency=afterok:$J --kill-on-invalid-dep=yes --export=ALL,MODE=merge configs/slurm/sweep-array.sbatch CONFIG OUT
#
# Array task K of N runs `slidefric-gpu sweep CONFIG --shard K/N --resume`
# into OUT/shard-K (a requeued task picks up where it stopped); the merge job
# combines OUT/shard-* into OUT, identical to an unsharded sweep. Extra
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
  exec "$BIN" merge --out "$OUT" "$OUT"/shard-*
fi

# Array task ids may start anywhere (--array=0-7 or 1-8): shard K is 1-based.
MIN=${SLURM_ARRAY_TASK_MIN:-1}
K=$(( ${SLURM_ARRAY_TASK_ID:-1} - MIN + 1 ))
N=${SLURM_ARRAY_TASK_COUNT:-1}
exec "$BIN" sweep "$CONFIG" --out "$OUT/shard-$K" --shard "$K/$N" --resume -q "$@"
