#!/usr/bin/env bash
# Submits a whole library bake: an array of TASKS shards and a merge job that runs after all of them.
#   bash scripts/slurm/submit.sh TASKS LIBRARY OUT [bake options]
# Prints the two job ids ("<array> <merge>"). Extra sbatch options: SBATCH_* environment variables
# (e.g. SBATCH_PARTITION=gpu, SBATCH_TIMELIMIT=2:00:00), which sbatch reads itself.
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: submit.sh TASKS LIBRARY OUT [bake options]" >&2
  exit 2
fi
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
tasks=$1 library=$2 out=$3
shift 3
mkdir -p "$out"
array=$(sbatch --parsable --array="1-$tasks" --export="ALL,VOLSKIN_SHARDS=$tasks" \
  "$here/volskin-array.sbatch" "$library" "$out" "$@")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterany:$array" "$here/volskin-merge.sbatch" "$out")
echo "$array ${merge%%;*}"
