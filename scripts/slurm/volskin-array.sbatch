#!/usr/bin/env bash
# One shard of an animation library per Slurm array task: task I of an array 1-N bakes shard I/N
# (`volskin batch --shard I/N`), writing OUT/<asset>/… and OUT/batch-IofN.json. Then run
# volskin-merge.sbatch (or `volskin batch --merge OUT`) once every task has ended.
#
#   sbatch --array=1-100 scripts/slurm/volskin-array.sbatch LIBRARY OUT [bake options]
#
# N, the number of shards, is the array's largest index. To run some tasks again (the others'
# results are kept; resume skips what is done), give it explicitly:
#   sbatch --array=7,42 --export=ALL,VOLSKIN_SHARDS=100 scripts/slurm/volskin-array.sbatch …
# VOLSKIN=/path/to/volskin when volskin is not on the compute nodes' PATH. LIBRARY and OUT must be
# on a file system every node sees, under the same path. Threads per task: --cpus-per-task.
#SBATCH --job-name=volskin
#SBATCH --cpus-per-task=2
#SBATCH --output=volskin-%A_%a.out
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=1-N volskin-array.sbatch LIBRARY OUT [bake options]" >&2
  exit 2
fi
library=$1 out=$2
shift 2
shard=${SLURM_ARRAY_TASK_ID:?"run as an array job: sbatch --array=1-N"}
shards=${VOLSKIN_SHARDS:-${SLURM_ARRAY_TASK_MAX:?"run as an array job: sbatch --array=1-N"}}
# exec: Slurm's SIGTERM (scancel, time limit) reaches volskin, which stops cleanly (exit 143).
exec "${VOLSKIN:-volskin}" batch "$library" -o "$out" --shard "$shard/$shards" -j "${SLURM_CPUS_PER_TASK:-1}" "$@"
