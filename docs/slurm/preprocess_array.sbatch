#!/bin/bash
# Preprocessing as a job array: task i of N clusters shard i/N of the dataset (psa-cluster --shard hashes each
# frame id, so the N shards cover every frame exactly once and keep their frames when frames are added).
# Afterwards, check and re-run what is missing:
#   psa-inspect --verify $DATA/dataset --clusters $DATA/clusters --missing-list missing.txt || \
#     psa-cluster $DATA/dataset -o $DATA/clusters --frames missing.txt
#SBATCH --job-name=psa-cluster
#SBATCH --array=0-31
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=%x-%A_%a.out

set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:-32}
DATA=/shared/psa/semantickitti
# Resumable: a re-run of a task skips frames whose cache is fresh.
build/bin/psa-cluster "$DATA/dataset" -o "$DATA/clusters" -j "$SLURM_CPUS_PER_TASK" \
  --shard "$SLURM_ARRAY_TASK_ID/$N" --summary "$DATA/logs/cluster-$SLURM_ARRAY_TASK_ID.json"
# Boxes for the same shard (the cluster caches of these frames are complete once the line above returns).
build/bin/psa-fitboxes "$DATA/dataset" --clusters "$DATA/clusters" -o "$DATA/boxes" -j "$SLURM_CPUS_PER_TASK" \
  --shard "$SLURM_ARRAY_TASK_ID/$N"
