#!/usr/bin/env bash
# The few-label segmentation experiment on synthetic data (docs/experiments.md), in the form of the paper's
# Table 1: pretrain on one set of psa-synth sequences, fine-tune on a low-label split of another, evaluate on
# held-out sequences with other seeds; scratch vs SC vs PSA-SC (and DC vs PSA-DC), several fine-tuning seeds,
# mean ± std mIoU; plus a cross-sensor row (pretrain on v64-like scans, fine-tune and test on v32-like ones).
#
# Usage: scripts/experiment_synthetic.sh [--quick] [--out DIR] [--bin DIR]
#   --quick     minutes: tiny sets, 2 fine-tuning seeds, a few steps (a smoke check, not a result)
#   --out DIR   work folder (default: datasets/experiment-synthetic[-quick] under the project root, git-ignored)
#   --bin DIR   folder of the built tools (default: build/bin)
# Environment:
#   METHODS="sc psa-sc dc psa-dc"   pretraining methods = trainer/configs/<method>.yaml
#   PRETRAIN_SET="k=v ..."           extra --set for psa-train (e.g. the epoch count and the backbone variant)
#   FINETUNE_SET="k=v ..."           extra --set for psa-finetune
#   SEEDS="0 1 2"                    fine-tuning seeds
#   THREADS=2                        compute threads per process
# Full mode is sized for <= 2 hours on the 2-core development VM with the tiny backbone (docs/experiments.md has
# the measured times); pretraining dominates and is skipped, with the rows marked, while psa-train is absent.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
quick=0
out=""
bin="$root/build/bin"
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1 ;;
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
    *) echo "experiment_synthetic.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
  shift
done
if [ -z "$out" ]; then out="$root/datasets/experiment-synthetic$([ $quick = 1 ] && echo -quick)"; fi
mkdir -p "$out"
threads="${THREADS:-2}"
methods="${METHODS:-sc psa-sc dc psa-dc}"
for tool in psa-synth psa-finetune psa-eval; do
  [ -x "$bin/$tool" ] || { echo "experiment_synthetic.sh: $bin/$tool is not built (scripts/build.sh)" >&2; exit 1; }
done
have_pretrain=1
for tool in psa-train psa-cluster psa-fitboxes; do
  [ -x "$bin/$tool" ] || { echo "note: $bin/$tool is not built; the pretrained rows are skipped" >&2; have_pretrain=0; }
done

# Sizes. Sequences differ by seed; the test sets are never seen in pretraining or fine-tuning.
if [ $quick = 1 ]; then
  seeds="${SEEDS:-0 1}"
  pre_seqs=1; pre_frames=4; ft_seqs=1; ft_frames=4; test_frames=2
  percent=50                         # 2 of 4 frames
  ft_sets="--set train.max_steps=4 --set data.max_points=6000 --set train.batch_size=2"
  pre_sets="${PRETRAIN_SET:-backbone=tiny optim.max_steps=4 optim.batch_size=2 model.queue_size=256 data.max_voxels=6000 run.workers=1 run.checkpoint_every=0}"
else
  seeds="${SEEDS:-0 1 2}"
  pre_seqs=4; pre_frames=40; ft_seqs=4; ft_frames=40; test_frames=10
  percent=5                          # every 20th frame: 2 per sequence, 8 labelled frames
  ft_sets="--set train.epochs=25"
  pre_sets="${PRETRAIN_SET:-backbone=tiny optim.epochs=3 optim.batch_size=4 model.queue_size=4096 data.max_voxels=20000 run.workers=1}"
fi
ft_sets="$ft_sets ${FINETUNE_SET:-}"
synth() {  # synth NAME SENSOR SEQUENCES FRAMES SEED [FIRST]
  [ -e "$out/$1/.done" ] && return 0
  "$bin/psa-synth" -q --out "$out/$1" --sensor "$2" --sequences "$3" --frames "$4" --seed "$5" --first-sequence "${6:-0}"
  touch "$out/$1/.done"
}
sets() { local s; for s in $1; do printf -- '--set %s ' "$s"; done; }

start=$(date +%s)
echo "== data (psa-synth) =="
synth pretrain_v64 v64 $pre_seqs $pre_frames 1000
synth finetune_v64 v64 $ft_seqs $ft_frames 2000
synth test_v64 v64 1 $test_frames 3000 8
synth finetune_v32 v32 $ft_seqs $ft_frames 4000
synth test_v32 v32 1 $test_frames 5000 8

declare -A backbone=([scratch]=none)
if [ $have_pretrain = 1 ]; then
  echo "== pseudo-labels (psa-cluster, psa-fitboxes) on the pretraining set =="
  [ -e "$out/clusters/.done" ] || { "$bin/psa-cluster" "$out/pretrain_v64" --out "$out/clusters" -q -j "$threads"; touch "$out/clusters/.done"; }
  [ -e "$out/boxes/.done" ] || { "$bin/psa-fitboxes" "$out/pretrain_v64" --clusters "$out/clusters" --out "$out/boxes" -q -j "$threads"; touch "$out/boxes/.done"; }
  for m in $methods; do
    cfg="$root/trainer/configs/$m.yaml"
    if [ ! -f "$cfg" ]; then echo "note: $cfg missing; row $m skipped" >&2; continue; fi
    run="$out/pretrain-$m"
    echo "== pretrain $m =="
    resume=""; [ -e "$run/config.yaml" ] && resume="--resume"
    if [ ! -e "$run/backbone.pt" ]; then
      # shellcheck disable=SC2046
      "$bin/psa-train" --config "$cfg" $(sets "$pre_sets") --dataset "$out/pretrain_v64" --clusters "$out/clusters" \
        --boxes "$out/boxes" --out "$run" --threads "$threads" $resume -q
    fi
    backbone[$m]="$run/backbone.pt"
  done
fi

# finetune_and_eval ROW METHOD FT_SET TEST_SET: one fine-tuning + evaluation per seed; prints the mIoUs.
results="$out/results.tsv"
: > "$results.new"
finetune_and_eval() {
  local row="$1" method="$2" ft="$3" test="$4" seed run
  for seed in $seeds; do
    run="$out/ft-$row-$method-s$seed"
    if [ ! -e "$run/model.pt" ]; then
      local resume=""; [ -e "$run/config.yaml" ] && resume="--resume"
      # shellcheck disable=SC2046
      "$bin/psa-finetune" -q --threads "$threads" --dataset "$out/$ft" --pretrained "${backbone[$method]}" \
        --labels-percent $percent --out "$run" --config "$root/trainer/configs/finetune.yaml" \
        --config "$root/trainer/configs/finetune_small.yaml" --set train.seed=$seed $ft_sets $resume
    fi
    [ -e "$run/eval/metrics.json" ] || "$bin/psa-eval" -q --threads "$threads" --model "$run/model.pt" --dataset "$out/$test" \
      --split all --no-label-files --out "$run/eval" > /dev/null
    python3 -c 'import json,sys; m=json.load(open(sys.argv[1])); print(sys.argv[2], sys.argv[3], sys.argv[4], m["miou"])' \
      "$run/eval/metrics.json" "$row" "$method" "$seed" >> "$results.new"
  done
}

for method in scratch $methods; do
  [ -n "${backbone[$method]:-}" ] || continue
  echo "== fine-tune + eval: $method (v64 -> v64) =="
  finetune_and_eval same-sensor "$method" finetune_v64 test_v64
done
for method in scratch sc psa-sc; do
  [ -n "${backbone[$method]:-}" ] || continue
  echo "== fine-tune + eval: $method (pretrained v64 -> v32) =="
  finetune_and_eval cross-sensor "$method" finetune_v32 test_v32
done
mv "$results.new" "$results"

echo "== table (mIoU %, mean ± std over fine-tuning seeds; $percent % labels) =="
python3 - "$results" "$methods" <<'PY' | tee "$out/table.md"
import statistics, sys
rows = {}
for line in open(sys.argv[1]):
    row, method, seed, miou = line.split()
    rows.setdefault(row, {}).setdefault(method, []).append(100 * float(miou))
methods = ["scratch"] + sys.argv[2].split()
print("| setting | " + " | ".join(methods) + " |")
print("|---" * (len(methods) + 1) + "|")
for row in ("same-sensor", "cross-sensor"):
    cells = []
    for m in methods:
        v = rows.get(row, {}).get(m)
        if not v:
            cells.append("n/a")
        else:
            sd = statistics.stdev(v) if len(v) > 1 else 0.0
            cells.append(f"{statistics.mean(v):.2f} ± {sd:.2f} (n={len(v)})")
    print(f"| {row} | " + " | ".join(cells) + " |")
PY
echo "experiment_synthetic.sh: done in $(( $(date +%s) - start )) s; results in $out (results.tsv, table.md)"
