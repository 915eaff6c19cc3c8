#!/usr/bin/env bash
# Merges the shard reports of a volskin array job into OUT/batch.json, checking that every asset of
# the library was done exactly once. Exit 0: all baked; 1: some assets failed (listed in
# batch.json); 2: a shard is missing or inconsistent (the message names it).
#
#   sbatch --dependency=afterany:<array job id> scripts/slurm/volskin-merge.sbatch OUT
#SBATCH --job-name=volskin-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=volskin-merge-%j.out
set -euo pipefail
if [ $# -ne 1 ]; then
  echo "usage: sbatch volskin-merge.sbatch OUT" >&2
  exit 2
fi
exec "${VOLSKIN:-volskin}" batch --merge "$1"
