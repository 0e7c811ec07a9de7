#!/usr/bin/env bash
# The detection experiment on synthetic data (docs/detection.md): psa-synth scenes in the KITTI object layout, the
# detector trained from scratch (and, with PRETRAINED, from psa-train backbones), scored on held-out scenes with
# psa-eval --task detection (KITTI AP R40 and R11).
#
# Usage: scripts/experiment_detection.sh [--out DIR] [--bin DIR] [STAGE ...]
#   STAGE      any of: data train predict eval (default: all, in that order)
#   --out DIR  work folder (default: datasets/experiment-detection, git-ignored)
#   --bin DIR  folder of the built tools (default: build/bin)
# Environment (defaults in brackets):
#   TRAIN_SCENES, TRAIN_FRAMES  training set size [60 2]; TEST_SCENES, TEST_FRAMES  held-out set [10 2]
#   STEPS      training steps [1500]; BATCH  frames per step [2]; BACKBONE  MinkUNet variant [cpu]; WARMUP  frozen steps [0]
#   RUNS       "NAME=BACKBONE_PT|none ..." [scratch=none]; THREADS  per process [1]; EXTRA  more --set arguments
# Every stage skips finished work; an interrupted training continues with --resume. Logs in RUN/run.log, wall
# times in OUT/times.tsv.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/datasets/experiment-detection"
bin="$root/build/bin"
stages=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    data|train|predict|eval) stages+=("$1") ;;
    *) echo "experiment_detection.sh: unknown argument '$1' (stages: data train predict eval)" >&2; exit 2 ;;
  esac
  shift
done
[ ${#stages[@]} -gt 0 ] || stages=(data train predict eval)
for tool in psa-synth psa-detect psa-eval; do
  [ -x "$bin/$tool" ] || { echo "experiment_detection.sh: $bin/$tool is not built (scripts/build.sh)" >&2; exit 1; }
done
mkdir -p "$out"
export OMP_WAIT_POLICY=passive
has_stage() { local s; for s in "${stages[@]}"; do [ "$s" = "$1" ] && return 0; done; return 1; }
timed() {  # timed NAME command...: runs it, appends its wall time to times.tsv
  local name="$1" t; shift
  t=$(date +%s)
  "$@"
  printf '%s\t%s\t%d\n' "$name" "$(date -u +%FT%TZ)" $(( $(date +%s) - t )) >> "$out/times.tsv"
}
runs="${RUNS:-scratch=none}"
threads="${THREADS:-1}"
train_split="$out/train/kitti/training"
test_split="$out/test/kitti/training"

if has_stage data; then
  [ -e "$out/train/.done" ] || { timed data-train "$bin/psa-synth" -q --kitti --out "$out/train" --sequences "${TRAIN_SCENES:-60}" \
    --frames "${TRAIN_FRAMES:-2}" --seed 8000 -j 2 && touch "$out/train/.done"; }
  [ -e "$out/test/.done" ] || { timed data-test "$bin/psa-synth" -q --kitti --out "$out/test" --sequences "${TEST_SCENES:-10}" \
    --frames "${TEST_FRAMES:-2}" --seed 9000 --first-sequence 100 -j 2 && touch "$out/test/.done"; }
fi
for entry in $runs; do
  name="${entry%%=*}"; pretrained="${entry#*=}"
  d="$out/runs/$name"
  if has_stage train && [ ! -e "$d/model.pt" ]; then
    mkdir -p "$d"
    resume=""; [ -e "$d/config.yaml" ] && resume="--resume"
    # shellcheck disable=SC2086
    timed "train-$name" nice -n 10 "$bin/psa-detect" train -q --threads "$threads" --dataset "$train_split" --out "$d" \
      --pretrained "$pretrained" --set model.backbone="${BACKBONE:-cpu}" --set train.max_steps="${STEPS:-1500}" \
      --set train.batch_size="${BATCH:-2}" --set train.warmup_steps="${WARMUP:-0}" --set train.checkpoint_every=100 ${EXTRA:-} $resume \
      >> "$d/run.log" 2>&1
  fi
  if has_stage predict && [ -e "$d/model.pt" ] && [ ! -e "$out/preds/$name/.done" ]; then
    timed "predict-$name" "$bin/psa-detect" predict -q --threads "$threads" --model "$d/model.pt" --dataset "$test_split" \
      --out "$out/preds/$name" && touch "$out/preds/$name/.done"
  fi
  if has_stage eval && [ -e "$out/preds/$name/.done" ]; then
    "$bin/psa-eval" -q --task detection --gt "$test_split" --pred "$out/preds/$name" --out "$out/eval/$name" > /dev/null
    echo "== $name"; sed -n '1,7p' "$out/eval/$name/ap.txt"
  fi
done
echo "experiment_detection.sh: done; results in $out/eval (ap.txt, metrics.json), times in $out/times.tsv"
