#!/bin/bash
# Data-parallel pretraining over several nodes (docs/distributed.md): one task per GPU, rendezvous through a
# TCPStore on the first node. Slurm gives every task SLURM_PROCID / SLURM_NTASKS / SLURM_LOCALID, which
# psa-train reads when RANK / WORLD_SIZE / LOCAL_RANK are unset; MASTER_ADDR/PORT are set here.
#SBATCH --job-name=psa-pretrain
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --gpus-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=24:00:00
#SBATCH --output=%x-%j.out

set -euo pipefail
export MASTER_ADDR=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
export MASTER_PORT=$((20000 + SLURM_JOB_ID % 20000))
export OMP_NUM_THREADS=$SLURM_CPUS_PER_TASK
# Gloo (CPU collectives) needs the interface the nodes talk over when the hostname resolves elsewhere.
# export GLOO_SOCKET_IFNAME=ib0

DATA=/shared/psa/semantickitti
RUN=/shared/psa/runs/pretrain-$SLURM_JOB_ID

# --resume: a requeued job continues from the newest checkpoint in $RUN.
srun --kill-on-bad-exit=1 build-gpu/bin/psa-train \
  --dataset "$DATA/dataset" --clusters "$DATA/clusters" --boxes "$DATA/boxes" -o "$RUN" --resume \
  --device cuda --backend nccl
