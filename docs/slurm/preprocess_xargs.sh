#!/usr/bin/env bash
# Preprocessing on one machine without Slurm: N shards as N processes with xargs -P, one thread each, then a
# verification that lists what is missing (exit 1) or confirms every frame (exit 0).
#   preprocess_xargs.sh DATASET OUT_DIR [N]
set -euo pipefail
dataset=$1 out=$2 n=${3:-$(nproc)}
seq 0 $((n - 1)) | xargs -P "$n" -I{} build/bin/psa-cluster "$dataset" -o "$out/clusters" -j 1 -q --shard "{}/$n"
build/bin/psa-inspect --verify "$dataset" --clusters "$out/clusters" --missing-list "$out/missing.txt"
