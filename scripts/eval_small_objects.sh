#!/usr/bin/env bash
# Small-object sampling (docs/augment.md): person/cyclist-sized boxes that survive into the pretraining views (more
# than 20 points after the beam-pattern re-rendering and the view pipeline, the loader's min_box_points), per view,
# without and with --small-objects, over psa-synth frames with their cluster and box caches and several seeds; the
# ratio of the two means, measured in this run. psa-augment's database is the frame's own objects (psa-train's is
# built from up to 200 training frames).
# Usage: scripts/eval_small_objects.sh [BUILD_DIR] [WORK_DIR]   (env: SEQUENCES [2], FRAMES [10], SEED [7300], SEEDS ["0 1 2"], SENSOR [v64])
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
work=${2:-$(mktemp -d /tmp/psa-eval-small-objects.XXXXXX)}
bin=$build/bin
for t in psa-synth psa-cluster psa-fitboxes psa-augment; do
  [[ -x $bin/$t ]] || { echo "eval_small_objects: $bin/$t not built" >&2; exit 1; }
done
command -v jq >/dev/null || { echo "eval_small_objects: needs jq" >&2; exit 1; }
mkdir -p "$work"
[[ -d $work/data ]] || "$bin/psa-synth" -q --out "$work/data" --sequences "${SEQUENCES:-2}" --frames "${FRAMES:-10}" \
  --sensor "${SENSOR:-v64}" --seed "${SEED:-7300}" --jobs 1
[[ -d $work/clusters ]] || "$bin/psa-cluster" -q "$work/data" --out "$work/clusters" -j 1
[[ -d $work/boxes ]] || "$bin/psa-fitboxes" -q "$work/data" --clusters "$work/clusters" --out "$work/boxes" -j 1
declare -A sum=([off]=0 [on]=0) views=([off]=0 [on]=0)
pasted=0
for f in "$work"/data/sequences/*/velodyne/*.bin; do
  seq=$(basename "$(dirname "$(dirname "$f")")"); id=$(basename "$f" .bin)
  for seed in ${SEEDS:-0 1 2}; do
    for mode in off on; do
      flag=""; [[ $mode == on ]] && flag="--small-objects"
      # shellcheck disable=SC2086
      json=$("$bin/psa-augment" -q "$f" -o "$work/png" --clusters "$work/clusters/$seq/$id.clu" --boxes "$work/boxes/$seq/$id.box" \
        --frame-id "$seq/$id" --seed "$seed" $flag)
      n=$(jq '.views.query.small_boxes + .views.key.small_boxes' <<<"$json")
      sum[$mode]=$((sum[$mode] + n)); views[$mode]=$((views[$mode] + 2))
      [[ $mode == on ]] && pasted=$((pasted + $(jq '.pasted_objects' <<<"$json")))
    done
  done
done
awk -v a="${sum[off]}" -v b="${sum[on]}" -v n="${views[off]}" -v p="$pasted" \
  'BEGIN { printf "views: %d per mode; person/cyclist-sized boxes with > 20 points per view: %.2f without, %.2f with small-object sampling (ratio %.2f); %.2f objects pasted per scene\n", n, a / n, b / n, b / a, 2 * p / n }'
