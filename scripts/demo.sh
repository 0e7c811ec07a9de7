#!/usr/bin/env bash
# The project's main job on the bundled synthetic default dataset (README): installs dependencies, builds,
# generates the default synthetic dataset and runs every pipeline stage that exists in this version.
# Usage: scripts/demo.sh [OUT_DIR]   (default: datasets/ in the project root, git-ignored)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-$root/datasets}"
bin="$root/build/bin"

bash scripts/setup.sh
bash scripts/build.sh "$root/build"

echo "== 1. psa-synth: default synthetic dataset (2 sequences x 20 frames, v64) =="
"$bin/psa-synth" --out "$out/synthetic" --sequences 2 --frames 20 --sensor v64 --seed 0

if [ -x "$bin/psa-cluster" ]; then
  echo "== 2. psa-cluster: ground segmentation + HDBSCAN =="
  "$bin/psa-cluster" "$out/synthetic" --out "$out/clusters" --eval
fi
if [ -x "$bin/psa-fitboxes" ]; then
  echo "== 3. psa-fitboxes: filters + L-shape boxes =="
  "$bin/psa-fitboxes" "$out/synthetic" --clusters "$out/clusters" --out "$out/boxes" --eval
fi
if [ -x "$bin/psa-view" ]; then
  echo "== bird's-eye view of frame 00/000000 (clusters, boxes, GT) =="
  "$bin/psa-view" "$out/synthetic" --frame 00/000000 --clusters "$out/clusters" --boxes "$out/boxes" \
    --out "$out/view_00_000000.png"
fi
if [ -x "$bin/psa-train" ]; then
  echo "== 4. psa-train: short PSA-SC pretraining =="
  "$bin/psa-train" --config "$root/trainer/configs/psa-sc-demo.yaml" --dataset "$out/synthetic" \
    --clusters "$out/clusters" --boxes "$out/boxes" --out "$out/run-psa-sc" --resume
  # --resume: a rerun of the demo continues (or, when finished, keeps) the run instead of refusing the folder.
  if [ -x "$bin/psa-plot-log" ]; then
    "$bin/psa-plot-log" "$out/run-psa-sc/log.jsonl"  # loss.png, lr.png, timing.png beside the log
  fi
fi
echo "demo.sh: done; outputs under $out"
