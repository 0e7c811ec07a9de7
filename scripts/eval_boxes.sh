#!/usr/bin/env bash
# Box fitting quality per method and class (docs/boxes.md): synthetic frames with exact GT boxes
# (psa-synth), then the real KITTI and nuScenes frames of ../shared/data/real. Each dataset is clustered
# once with psa-cluster, then boxes are fitted with every method and scored with psa-fitboxes --eval.
# Usage: scripts/eval_boxes.sh [BUILD_DIR] [WORK_DIR]   (env: SEQUENCES, FRAMES, SEED, FILTERS, JOBS)
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
work=${2:-$(mktemp -d /tmp/psa-eval-boxes.XXXXXX)}
bin=$build/bin
shared=${PSA_SHARED_DIR:-$root/../shared}
sequences=${SEQUENCES:-2}
frames=${FRAMES:-10}
seed=${SEED:-7}
filters=${FILTERS:-modest}
jobs=${JOBS:-0}
methods="lshape-closeness lshape-area lshape-variance minarea pca"

for t in psa-synth psa-cluster psa-fitboxes; do
  [[ -x $bin/$t ]] || { echo "eval_boxes: $bin/$t not built" >&2; exit 1; }
done
command -v jq >/dev/null || { echo "eval_boxes: needs jq" >&2; exit 1; }
mkdir -p "$work"
echo "work folder: $work" >&2

# evaluate NAME DATASET: cluster once, fit and score with every method, print one table row per class.
evaluate() {
  local name=$1 dataset=$2
  "$bin/psa-cluster" "$dataset" --out "$work/$name/clusters" -q -j "$jobs"
  for m in $methods; do
    "$bin/psa-fitboxes" "$dataset" --clusters "$work/$name/clusters" --out "$work/$name/boxes-$m" \
      --method "$m" --filters "$filters" --eval -q -j "$jobs" --summary "$work/$name/summary-$m.json"
    jq -r --arg data "$name" --arg m "$m" '.eval | to_entries[] |
      "| \($data) | \($m) | \(.key) | \(.value.objects) | \(.value.accepted) | \(.value.median_bev_iou * 1000 | round / 1000) | \(.value.median_yaw_error_mod180_deg * 100 | round / 100) | \(.value.median_yaw_error_mod90_deg * 100 | round / 100) |"' \
      "$work/$name/summary-$m.json"
  done
}

echo "| data | method | class | objects | accepted | median BEV IoU | median yaw err mod 180 (deg) | mod 90 (deg) |"
echo "|---|---|---|---:|---:|---:|---:|---:|"
"$bin/psa-synth" --out "$work/synth/data" --sequences "$sequences" --frames "$frames" --sensor v64 --seed "$seed" -q
evaluate synth "$work/synth/data"
for f in kitti_obj_000008_fov.bin nuscenes_LIDAR_TOP_1532402927647951.pcd.bin; do
  if [[ -f $shared/data/real/$f ]]; then
    evaluate "${f%%.*}" "$shared/data/real/$f"
  else
    echo "eval_boxes: $shared/data/real/$f not found, skipped" >&2
  fi
done
