#!/usr/bin/env bash
# The detection experiment on synthetic data (docs/detection.md, docs/experiments.md): psa-synth scenes in the KITTI
# object layout, the detector trained from scratch and from psa-train backbones on labelled splits of the training
# scenes, scored on held-out scenes with psa-eval --task detection (KITTI AP R40 and R11), summarised per method
# and split over the training seeds.
#
# Usage: scripts/experiment_detection.sh [--out DIR] [--bin DIR] [STAGE ...]
#   STAGE      any of: data train predict eval table (default: all, in that order)
#   --out DIR  work folder (default: datasets/experiment-detection, git-ignored)
#   --bin DIR  folder of the built tools (default: build/bin)
# Environment (defaults in brackets):
#   TRAIN_SCENES, TRAIN_FRAMES  training pool [60 2]; TEST_SCENES, TEST_FRAMES  held-out set [10 2]
#   SPLITS     labelled splits: "all" or a percentage of the pool's frames, taken as its first frames (whole
#              scenes when the count allows) ["all"]
#   SEEDS      training seeds (train.seed) per method and split ["0"]
#   RUNS       "NAME=BACKBONE_PT[,BACKBONE_PT...]|none ..." [scratch=none]; seed k uses the (k mod n)-th backbone
#   STEPS      training steps [1500]; BATCH  frames per step [2]; BACKBONE  MinkUNet variant without a backbone [cpu]
#   WARMUP     first steps with the backbone frozen [0]; THREADS  per process [1]; JOBS  trainings at once [1]
#   EXTRA      more --set arguments for psa-detect train
# Runs are RUN=NAME-SPLIT-sSEED under OUT/runs, predictions under OUT/preds/RUN, scores under OUT/eval/RUN. Every
# stage skips finished work; an interrupted training continues with --resume. Logs in OUT/runs/RUN/run.log, wall
# times in OUT/times.tsv, the summary in OUT/table.md.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/datasets/experiment-detection"
bin="$root/build/bin"
stages=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    -h|--help) sed -n '2,23p' "$0"; exit 0 ;;
    data|train|predict|eval|table) stages+=("$1") ;;
    *) echo "experiment_detection.sh: unknown argument '$1' (stages: data train predict eval table)" >&2; exit 2 ;;
  esac
  shift
done
[ ${#stages[@]} -gt 0 ] || stages=(data train predict eval table)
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
splits="${SPLITS:-all}"
seeds="${SEEDS:-0}"
threads="${THREADS:-1}"
jobs="${JOBS:-1}"
train_split="$out/train/kitti/training"
test_split="$out/test/kitti/training"
all_frames="$out/train/kitti/ImageSets/train.txt"

if has_stage data; then
  [ -e "$out/train/.done" ] || { timed data-train "$bin/psa-synth" -q --kitti --out "$out/train" --sequences "${TRAIN_SCENES:-60}" \
    --frames "${TRAIN_FRAMES:-2}" --seed 8000 -j 2 && touch "$out/train/.done"; }
  [ -e "$out/test/.done" ] || { timed data-test "$bin/psa-synth" -q --kitti --out "$out/test" --sequences "${TEST_SCENES:-10}" \
    --frames "${TEST_FRAMES:-2}" --seed 9000 --first-sequence 100 -j 2 && touch "$out/test/.done"; }
fi

split_file() {  # split_file SPLIT: the frames file of a labelled split (written on first use)
  local split="$1" f
  if [ "$split" = all ]; then echo "$all_frames"; return; fi
  case "$split" in *[!0-9]*|'') echo "experiment_detection.sh: split '$split' is neither 'all' nor a whole percentage" >&2; exit 2 ;; esac
  f="$out/splits/train-${split}pct.txt"
  if [ ! -e "$f" ]; then
    local total per_scene count
    total=$(grep -c . "$all_frames")
    per_scene="${TRAIN_FRAMES:-2}"
    count=$(( (total * split + 99) / 100 ))                              # ceil(total x split %)
    count=$(( (count + per_scene - 1) / per_scene * per_scene ))         # up to whole scenes
    mkdir -p "$out/splits"
    head -n "$count" "$all_frames" > "$f.tmp" && mv "$f.tmp" "$f"
  fi
  echo "$f"
}

one_run() {  # one_run RUN PRETRAINED FRAMES SEED: train, predict, score
  local run="$1" pretrained="$2" frames="$3" seed="$4" d="$out/runs/$1"
  if has_stage train && [ ! -e "$d/model.pt" ]; then
    mkdir -p "$d"
    local resume=""; [ -e "$d/config.yaml" ] && resume="--resume"
    # shellcheck disable=SC2086
    timed "train-$run" nice -n 10 "$bin/psa-detect" train -q --threads "$threads" --dataset "$train_split" --frames "$frames" \
      --out "$d" --pretrained "$pretrained" --set model.backbone="${BACKBONE:-cpu}" --set train.max_steps="${STEPS:-1500}" \
      --set train.batch_size="${BATCH:-2}" --set train.warmup_steps="${WARMUP:-0}" --set train.seed="$seed" \
      --set train.checkpoint_every=100 ${EXTRA:-} $resume >> "$d/run.log" 2>&1
  fi
  if has_stage predict && [ -e "$d/model.pt" ] && [ ! -e "$out/preds/$run/.done" ]; then
    timed "predict-$run" nice -n 10 "$bin/psa-detect" predict -q --threads "$threads" --model "$d/model.pt" --dataset "$test_split" \
      --out "$out/preds/$run" && touch "$out/preds/$run/.done"
  fi
  if has_stage eval && [ -e "$out/preds/$run/.done" ] && [ ! -e "$out/eval/$run/metrics.json" ]; then
    "$bin/psa-eval" -q --task detection --gt "$test_split" --pred "$out/preds/$run" --out "$out/eval/$run" > /dev/null
  fi
}

if has_stage train || has_stage predict || has_stage eval; then
  [ -e "$all_frames" ] || { echo "experiment_detection.sh: no training pool at $all_frames (run the data stage)" >&2; exit 1; }
  failed=0
  for split in $splits; do
    frames="$(split_file "$split")"
    for seed in $seeds; do
      for entry in $runs; do
        name="${entry%%=*}"
        IFS=, read -r -a backbones <<< "${entry#*=}"
        pretrained="${backbones[$(( seed % ${#backbones[@]} ))]}"
        while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || failed=1; done
        one_run "$name-$split-s$seed" "$pretrained" "$frames" "$seed" &
      done
    done
  done
  while [ "$(jobs -rp | wc -l)" -gt 0 ]; do wait -n || failed=1; done
  [ "$failed" = 0 ] || { echo "experiment_detection.sh: a run failed (see its run.log)" >&2; exit 1; }
fi
if has_stage table; then
  python3 "$root/scripts/experiment_detection_table.py" "$out" > "$out/table.md.tmp" && mv "$out/table.md.tmp" "$out/table.md"
  cat "$out/table.md"
fi
echo "experiment_detection.sh: done; results in $out/eval (ap.txt, metrics.json) and $out/table.md, times in $out/times.tsv"
