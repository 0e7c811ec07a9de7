#!/bin/bash
# The same job with a FileStore rendezvous (a new file on a filesystem every node sees) instead of a TCP port:
# useful where compute nodes may not open ports to each other before the job starts.
#SBATCH --job-name=psa-pretrain-fs
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --gpus-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=24:00:00

set -euo pipefail
export OMP_NUM_THREADS=$SLURM_CPUS_PER_TASK
RDZV=/shared/psa/rendezvous/$SLURM_JOB_ID
mkdir -p "$(dirname "$RDZV")"
rm -f "$RDZV"   # must not exist from an earlier attempt
# Gloo binds to this interface on every node (a FileStore says nothing about addresses).
export GLOO_SOCKET_IFNAME=${GLOO_SOCKET_IFNAME:-eth0}
srun --kill-on-bad-exit=1 build-gpu/bin/psa-train --rendezvous-file "$RDZV" \
  --dataset /shared/psa/kitti/dataset --clusters /shared/psa/kitti/clusters --boxes /shared/psa/kitti/boxes \
  -o /shared/psa/runs/pretrain-$SLURM_JOB_ID --resume --device cuda --backend nccl
