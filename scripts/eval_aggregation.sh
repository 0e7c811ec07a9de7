#!/usr/bin/env bash
# Multi-frame box targets against single-frame ones (docs/boxes.md, "Boxes from several frames"): fresh psa-synth
# sequences (v64 and v32), clustered once with psa-cluster, boxes fitted by psa-fitboxes without and with
# --aggregate K, both scored with --eval against the exact GT boxes; then the per-frame time of both modes on one
# thread, measured in this run, with their ratio.
# Usage: scripts/eval_aggregation.sh [BUILD_DIR] [WORK_DIR]   (env: SEQUENCES [4], FRAMES [20], SEED [7100], K [3],
#        SENSORS ["v64 v32"], EXTRA: more psa-fitboxes arguments for the aggregated run)
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
work=${2:-$(mktemp -d /tmp/psa-eval-aggregation.XXXXXX)}
bin=$build/bin
sequences=${SEQUENCES:-4}
frames=${FRAMES:-20}
seed=${SEED:-7100}
k=${K:-3}
sensors=${SENSORS:-v64 v32}

# The tools this needs, and jq for the tables.
missing=""
for t in "$bin/psa-synth" "$bin/psa-cluster" "$bin/psa-fitboxes" jq; do command -v "$t" >/dev/null || missing+=" $t"; done
[[ -z $missing ]] || { echo "eval_aggregation: not found:$missing (scripts/build.sh; apt-get install jq)" >&2; exit 1; }
mkdir -p "$work" && echo "work folder: $work" >&2

# fit NAME OUT ARGS...: one psa-fitboxes run on one thread, scored; prints its wall seconds.
fit() {
  local name=$1 out=$2; shift 2
  local t0 t1
  t0=$(date +%s.%N)
  "$bin/psa-fitboxes" "$work/$name/data" --clusters "$work/$name/clusters" --out "$out" --force --eval -q -j 1 \
    --summary "$out.json" "$@"
  t1=$(date +%s.%N)
  echo "$t0 $t1" | awk '{printf "%.3f", $2 - $1}'
}

echo "| data | class | GT objects | accepted, 1 frame | accepted, --aggregate $k | median BEV IoU, 1 frame | median BEV IoU, --aggregate $k |"
echo "|---|---|---:|---:|---:|---:|---:|"
timing=""
for sensor in $sensors; do
  name=synth-$sensor
  [[ -d $work/$name/data ]] || "$bin/psa-synth" -q --out "$work/$name/data" --sequences "$sequences" --frames "$frames" \
    --sensor "$sensor" --seed "$seed" --jobs 1
  [[ -d $work/$name/clusters ]] || "$bin/psa-cluster" -q "$work/$name/data" --out "$work/$name/clusters" -j 1
  single_s=$(fit "$name" "$work/$name/boxes-1")
  # shellcheck disable=SC2086
  aggregated_s=$(fit "$name" "$work/$name/boxes-$k" --aggregate "$k" ${EXTRA:-})
  jq -r --arg data "$name" --slurpfile agg "$work/$name/boxes-$k.json" '.eval | to_entries[] |
    . as $e | ($agg[0].eval[$e.key]) as $a |
    "| \($data) | \($e.key) | \($e.value.objects) | \($e.value.accepted) | \($a.accepted) | \($e.value.median_bev_iou * 1000 | round / 1000) | \($a.median_bev_iou * 1000 | round / 1000) |"' \
    "$work/$name/boxes-1.json"
  n=$((sequences * frames))
  timing+=$(awk -v d="$name" -v n="$n" -v a="$single_s" -v b="$aggregated_s" -v k="$k" \
    'BEGIN { printf "%s: %d frames, 1 frame %.2f ms/frame, --aggregate %d %.2f ms/frame, ratio %.2f\n", d, n, 1000 * a / n, k, 1000 * b / n, b / a }')
  timing+=$'\n'
done
echo
echo "psa-fitboxes wall time per frame on one thread (reading, fitting, scoring and writing; this run):"
printf "%s" "$timing"
