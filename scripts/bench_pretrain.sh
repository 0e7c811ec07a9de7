#!/usr/bin/env bash
# Per-step pretraining time, SC vs PSA-SC at the same batch, on a synthetic dataset (paper: PSA-SC 33% faster per
# step because a beam-pattern view is sparser). Prints the data/forward/backward/step breakdown and the ratio.
# The first steps grow the heap (fresh pages fault in at ~10 us each on these VMs), so 3 warm-up steps come first;
# three rounds alternate the methods so that a slow spell of a shared VM hits both.
# Usage: scripts/bench_pretrain.sh [BUILD_DIR] [FRAMES] [WORK_DIR] [-- extra bench args, e.g. --set backbone=tiny]
#   defaults: build, 16 v64 frames, a temp dir; the backbone defaults to minkunet14, batch 4, 20000 voxels per view.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
frames="${2:-16}"
work="${3:-$(mktemp -d)}"
shift $(( $# < 3 ? $# : 3 ))
[ "${1:-}" = "--" ] && shift
bin="$build/bin"
echo "== $frames synthetic v64 frames, clusters and boxes in $work"
[ -d "$work/ds" ] || "$bin/psa-synth" --out "$work/ds" --sequences 1 --frames "$frames" --sensor v64 --seed 0 -q
[ -d "$work/clusters" ] || "$bin/psa-cluster" "$work/ds" --out "$work/clusters" -q
[ -d "$work/boxes" ] || "$bin/psa-fitboxes" "$work/ds" --clusters "$work/clusters" --out "$work/boxes" -q
echo "== bench_pretrain_step ($(nproc) CPUs)"
"$bin/bench_pretrain_step" --dataset "$work/ds" --clusters "$work/clusters" --boxes "$work/boxes" \
  --scratch "$work/runs" --steps 4 --warmup 3 --rounds 3 \
  --set backbone=minkunet14 --set optim.batch_size=4 --set run.workers=0 "$@"
