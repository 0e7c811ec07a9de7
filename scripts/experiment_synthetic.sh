#!/usr/bin/env bash
# The few-label segmentation experiment on synthetic data (docs/experiments.md): does self-supervised pretraining
# (SC, PSA-SC, DC, PSA-DC and the PSA-SC ablations) give a better backbone than random initialisation, measured by a
# linear probe and by low-label fine-tuning on held-out psa-synth scenes, same-sensor and cross-sensor?
#
# Usage: scripts/experiment_synthetic.sh [--quick] [--out DIR] [--bin DIR] [STAGE ...]
#   STAGE       any of: data labels views ladder pretrain probe finetune frozen table (default: all, in that order)
#   --quick     minutes: tiny sets and few steps (a smoke check of the script, not a result)
#   --out DIR   work folder (default: datasets/experiment-synthetic[-quick] under the project root, git-ignored)
#   --bin DIR   folder of the built tools (default: build/bin)
# Environment (defaults in brackets; docs/experiments.md has the sizes and the measured wall times):
#   METHODS       pretraining rows [sc psa-sc dc psa-dc psa-sc-nolpa psa-sc-nobox psa-sc-oracle]; also sc-fresh and
#                 psa-sc-fresh (a 256-key queue, see pt_extra)
#   PT_SEEDS      pretraining seeds of sc psa-sc dc psa-dc [0 1]; ABL_PT_SEEDS for the ablation rows [0]
#   PT_STEPS      pretraining steps per run [300]
#   RAND_SEEDS    initialisation seeds of the random-init probe rows [0 1 2]
#   PROBE_SENSORS target sensors of the probe [v64 v32 nusc32]
#   FT_METHODS    fine-tuning rows besides scratch [sc psa-sc dc psa-dc]
#   FT_SENSORS    fine-tuning target sensors [v64]
#   FT_SEEDS      fine-tuning seeds [0 1 2]; seed k fine-tunes the backbone of PT_SEEDS[k mod n]
#   FT_SPLITS     labelled scenes per split: frame 0 of scenes 0..N-1 of the fine-tuning set [10]
#   FT_STEPS      fine-tuning steps [120]; LADDER_STEPS for the all-labels scratch rung [1500]
#   THREADS       compute threads per process [1]; PARALLEL processes at once [2]
#   FROZEN_METHODS pretraining runs (seed 0) whose checkpoints the frozen stage re-measures [sc dc]
# Every stage skips work whose output exists and resumes interrupted runs (--resume), so rerun after a kill.
# Logs: each run's stdout/stderr in RUN/run.log; wall time per run in OUT/times.tsv.
set -euo pipefail
# Runs take hours: execute a private copy, so that editing this file meanwhile cannot change a running instance.
if [ -z "${PSA_EXPERIMENT_COPY:-}" ]; then
  copy="$(mktemp "${TMPDIR:-/tmp}/experiment_synthetic.XXXXXX.sh")"
  cp "$0" "$copy"
  PSA_EXPERIMENT_COPY="$copy" PSA_EXPERIMENT_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)" exec bash "$copy" "$@"
fi
root="$PSA_EXPERIMENT_ROOT"
trap 'rm -f "$PSA_EXPERIMENT_COPY"' EXIT
quick=0
out=""
bin="$root/build/bin"
stages=()
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1 ;;
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    data|labels|views|ladder|pretrain|probe|finetune|frozen|table) stages+=("$1") ;;
    *) echo "experiment_synthetic.sh: unknown argument '$1' (stages: data labels views ladder pretrain probe finetune frozen table)" >&2; exit 2 ;;
  esac
  shift
done
[ ${#stages[@]} -gt 0 ] || stages=(data labels views ladder pretrain probe finetune frozen table)
if [ -z "$out" ]; then out="$root/datasets/experiment-synthetic$([ $quick = 1 ] && echo -quick || true)"; fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
cfg="$root/trainer/configs"
for tool in psa-synth psa-cluster psa-fitboxes psa-augment psa-train psa-finetune psa-eval psa-probe psa-plot-log; do
  [ -x "$bin/$tool" ] || { echo "experiment_synthetic.sh: $bin/$tool is not built (scripts/build.sh)" >&2; exit 1; }
done
export OMP_WAIT_POLICY=passive  # libgomp's spinning costs several-fold when processes share the cores

threads="${THREADS:-1}"
parallel="${PARALLEL:-2}"
methods="${METHODS:-sc psa-sc dc psa-dc psa-sc-nolpa psa-sc-nobox psa-sc-oracle}"
pt_seeds="${PT_SEEDS:-0 1}"
abl_pt_seeds="${ABL_PT_SEEDS:-0}"
rand_seeds="${RAND_SEEDS:-0 1 2}"
probe_sensors="${PROBE_SENSORS:-v64 v32 nusc32}"
ft_methods="${FT_METHODS:-sc psa-sc dc psa-dc}"
ft_sensors="${FT_SENSORS:-v64}"
ft_seeds="${FT_SEEDS:-0 1 2}"
ft_splits="${FT_SPLITS:-10}"
if [ $quick = 1 ]; then
  pre=(2 3); ft=(2 2); test_size=(1 2)                  # sequences, frames
  pt_steps="${PT_STEPS:-3}"; ft_steps="${FT_STEPS:-2}"; ladder_steps="${LADDER_STEPS:-2}"
  variant=tiny
  pt_common="backbone=tiny optim.batch_size=2 model.queue_size=256 data.max_voxels=4000 model.moco_momentum=0.99"
  ft_common="--set model.variant=tiny --set data.max_points=4000"
  probe_epochs=2
else
  pre=(200 1); ft=(40 4); test_size=(8 4)
  pt_steps="${PT_STEPS:-300}"; ft_steps="${FT_STEPS:-120}"; ladder_steps="${LADDER_STEPS:-1500}"
  variant=cpu
  pt_common="backbone=cpu optim.batch_size=4 optim.lr=0.015 model.queue_size=4096 data.max_voxels=20000 model.moco_momentum=0.99"
  ft_common="--set model.variant=cpu --set data.max_points=0"
  probe_epochs=15                                       # the probe's loss is flat after ~10 epochs (docs/experiments.md)
fi
declare -A sensor_seed=([v64]=2000 [v32]=4000 [nusc32]=6000)

has_stage() { local s; for s in "${stages[@]}"; do [ "$s" = "$1" ] && return 0; done; return 1; }
failures="$out/failures.txt"
: > "$failures"
# run NAME DIR CMD...: runs CMD with its output in DIR/run.log unless DIR/.done exists; records the wall time.
run() {
  local name="$1" dir="$2"; shift 2
  [ -e "$dir/.done" ] && return 0
  mkdir -p "$dir"
  local t0; t0=$(date +%s)
  if nice "$@" >> "$dir/run.log" 2>&1; then
    printf '%s\t%s\t%d\n' "$name" "$(date -u +%FT%TZ)" $(( $(date +%s) - t0 )) >> "$out/times.tsv"
    touch "$dir/.done"
  else
    echo "$name failed (exit $?); see $dir/run.log" | tee -a "$failures" >&2
  fi
}
# At most PARALLEL runs at once.
spawn() { while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do wait -n || true; done; run "$@" & }
drain() {
  wait
  if [ -s "$failures" ]; then echo "experiment_synthetic.sh: failed runs:" >&2; cat "$failures" >&2; exit 1; fi
}
stage_time() { printf 'stage:%s\t%s\t%d\n' "$1" "$(date -u +%FT%TZ)" $(( $(date +%s) - $2 )) >> "$out/times.tsv"; }

# ---------------------------------------------------------------------------------------------------------------
if has_stage data; then
  t=$(date +%s); echo "== data (psa-synth): each set its own seed, so no scene repeats between sets =="
  synth() {  # synth NAME SENSOR SEQUENCES FRAMES SEED FIRST
    [ -e "$out/$1/.done" ] && return 0
    "$bin/psa-synth" -q --out "$out/$1" --sensor "$2" --sequences "$3" --frames "$4" --seed "$5" --first-sequence "$6" -j 2
    touch "$out/$1/.done"
  }
  synth pretrain_v64 v64 "${pre[0]}" "${pre[1]}" 1000 0
  for s in $(printf '%s\n' $probe_sensors $ft_sensors | sort -u); do
    synth "finetune_$s" "$s" "${ft[0]}" "${ft[1]}" "${sensor_seed[$s]}" 0
    synth "test_$s" "$s" "${test_size[0]}" "${test_size[1]}" $(( ${sensor_seed[$s]} + 1000 )) 50
  done
  stage_time data "$t"
fi

if has_stage labels; then
  t=$(date +%s); echo "== pseudo-labels on the pretraining set: psa-cluster, psa-fitboxes (fitted and GT oracle) =="
  run psa-cluster "$out/clusters" "$bin/psa-cluster" "$out/pretrain_v64" --out "$out/clusters" -q -j 2
  run psa-fitboxes "$out/boxes" "$bin/psa-fitboxes" "$out/pretrain_v64" --clusters "$out/clusters" --out "$out/boxes" -j 2 \
    --eval --summary "$out/boxes/summary.json"
  run psa-fitboxes-oracle "$out/boxes_oracle" "$bin/psa-fitboxes" "$out/pretrain_v64" --clusters "$out/clusters" \
    --out "$out/boxes_oracle" -j 2 --oracle-gt --summary "$out/boxes_oracle/summary.json"
  drain
  stage_time labels "$t"
fi

if has_stage views; then
  t=$(date +%s); echo "== the two views psa-train builds (psa-augment): points and boxes kept, with and without LPA =="
  views="$out/views.tsv"
  if [ ! -e "$views" ]; then
    : > "$views.new"
    n=0
    for f in $(find "$out/pretrain_v64/sequences" -name '*.bin' | sort | awk 'NR % 4 == 1'); do
      id="$(basename "$(dirname "$(dirname "$f")")")/$(basename "$f" .bin)"
      for mode in lpa no-lpa; do
        flag=""; [ $mode = no-lpa ] && flag="--no-beam"
        # shellcheck disable=SC2086
        "$bin/psa-augment" -q "$f" --clusters "$out/clusters/$id.clu" --boxes "$out/boxes/$id.box" -o "$out/views-png" --seed $n \
          --frame-id "$id" $flag | python3 -c 'import json,sys; d=json.load(sys.stdin); v=d["views"]; print(sys.argv[1], sys.argv[2], v["original"]["points"], v["query"]["points"], v["key"]["points"], v["original"]["boxes"], v["query"]["boxes"], v["key"]["boxes"], sep="\t")' "$id" $mode >> "$views.new"
      done
      n=$((n + 1))
    done
    mv "$views.new" "$views"
  fi
  stage_time views "$t"
fi

ft_base=(--config "$cfg/finetune.yaml" --config "$cfg/finetune_small.yaml")
if has_stage ladder; then
  t=$(date +%s); echo "== sanity rung: scratch on every label of finetune_v64, then psa-eval on test_v64 =="
  d="$out/ladder-scratch-all-v64"
  resume=""; [ -e "$d/config.yaml" ] && resume="--resume"
  # shellcheck disable=SC2086
  run ladder "$d" "$bin/psa-finetune" -q --threads "$threads" --dataset "$out/finetune_v64" --pretrained none --labels-percent 100 \
    --out "$d" "${ft_base[@]}" $ft_common --set train.max_steps="$ladder_steps" --set train.batch_size=2 --set train.checkpoint_every=250 $resume
  run ladder-eval "$d/eval" "$bin/psa-eval" -q --threads 2 --model "$d/model.pt" --dataset "$out/test_v64" --split all \
    --no-label-files --out "$d/eval"
  run ladder-eval-train "$d/eval-train" "$bin/psa-eval" -q --threads 2 --model "$d/model.pt" --dataset "$out/finetune_v64" --split all \
    --max-frames 40 --no-label-files --out "$d/eval-train"
  drain
  "$bin/psa-plot-log" -q "$d/log.jsonl" --keys loss,cross_entropy,lovasz --name loss_smoothed --smooth 0.95 || true
  stage_time ladder "$t"
fi

# The pretraining rows: base configuration, ablation overlay, box cache.
pt_config() {
  case "$1" in
    sc|dc|psa-sc|psa-dc) echo "--config $cfg/$1.yaml" ;;
    psa-sc-nolpa) echo "--config $cfg/psa-sc.yaml --config $cfg/ablations/no-lpa.yaml" ;;
    psa-sc-nobox) echo "--config $cfg/psa-sc.yaml --config $cfg/ablations/no-box-reg.yaml" ;;
    psa-sc-oracle) echo "--config $cfg/psa-sc.yaml" ;;
    sc-fresh) echo "--config $cfg/sc.yaml" ;;
    psa-sc-fresh) echo "--config $cfg/psa-sc.yaml" ;;
    *) echo "experiment_synthetic.sh: unknown method '$1'" >&2; return 1 ;;
  esac
}
# Scene pooling gives one key per scene (4 per step): the paper's 8152-key queue would never fill in a run of a few
# hundred steps, and any queue longer than the 200-frame pretraining set holds the query's own frame again (an
# earlier epoch's view of it) as a false negative. 128 keys are full after 32 steps and span 128 frames.
# The -fresh rows hold only the keys of the last ~1.5 steps (about 170 cluster keys a step): every negative then comes
# from nearly the current key encoder (the frozen stage showed that older keys are easy to tell apart).
pt_extra() { case "$1" in dc|psa-dc) echo "model.queue_size=128" ;; sc-fresh|psa-sc-fresh) echo "model.queue_size=256" ;; esac; }
pt_boxes() { [ "$1" = psa-sc-oracle ] && echo "$out/boxes_oracle" || echo "$out/boxes"; }
seeds_of() { case "$1" in sc|dc|psa-sc|psa-dc) echo "$pt_seeds" ;; *) echo "$abl_pt_seeds" ;; esac; }
sets() { local s; for s in $1; do printf -- '--set %s ' "$s"; done; }

if has_stage pretrain; then
  t=$(date +%s); echo "== pretraining ($pt_steps steps each): $methods =="
  for m in $methods; do
    for s in $(seeds_of "$m"); do
      d="$out/pretrain-$m-s$s"
      resume=""; [ -e "$d/config.yaml" ] && resume="--resume"
      # shellcheck disable=SC2046,SC2086
      spawn "pretrain-$m-s$s" "$d" "$bin/psa-train" $(pt_config "$m") $(sets "$pt_common $(pt_extra "$m") optim.max_steps=$pt_steps run.seed=$s data.seed=$s run.workers=1 run.checkpoint_every=100") \
        --dataset "$out/pretrain_v64" --clusters "$out/clusters" --boxes "$(pt_boxes "$m")" --out "$d" --threads "$threads" $resume -q
    done
  done
  drain
  for m in $methods; do for s in $(seeds_of "$m"); do
    d="$out/pretrain-$m-s$s"
    [ -e "$d/loss.png" ] || "$bin/psa-plot-log" -q "$d/log.jsonl" || true
    [ -e "$d/accuracy.png" ] || "$bin/psa-plot-log" -q "$d/log.jsonl" --keys accuracy --name accuracy --smooth 0.9 || true
    [ -e "$d/losses.png" ] || "$bin/psa-plot-log" -q "$d/log.jsonl" --keys loss_contrastive,loss_box --name losses --smooth 0.9 || true
  done; done
  stage_time pretrain "$t"
fi

if has_stage probe; then
  t=$(date +%s); echo "== linear probe: random init vs every pretrained backbone, per target sensor =="
  for sensor in $probe_sensors; do
    for r in $rand_seeds; do
      d="$out/probe-$sensor-random-s$r"
      spawn "probe-$sensor-random-s$r" "$d" "$bin/psa-probe" -q --threads "$threads" --backbone none --variant "$variant" \
        --init-seed "$r" --train "$out/finetune_$sensor" --labels-percent 25 --test "$out/test_$sensor" --epochs "$probe_epochs" --max-train-voxels 10000 --out "$d"
    done
    # The supervised reference: the backbone of the sanity rung (fine-tuned on all 160 labelled v64 frames).
    if [ -e "$out/ladder-scratch-all-v64/model.pt" ]; then
      spawn "probe-$sensor-supervised-s0" "$out/probe-$sensor-supervised-s0" "$bin/psa-probe" -q --threads "$threads" \
        --backbone "$out/ladder-scratch-all-v64/model.pt" --train "$out/finetune_$sensor" --labels-percent 25 --test "$out/test_$sensor" \
        --epochs "$probe_epochs" --max-train-voxels 10000 --out "$out/probe-$sensor-supervised-s0"
    fi
    for m in $methods; do for s in $(seeds_of "$m"); do
      d="$out/probe-$sensor-$m-s$s"
      [ -e "$out/pretrain-$m-s$s/backbone.pt" ] || { echo "note: no backbone for $m seed $s; probe skipped" >&2; continue; }
      spawn "probe-$sensor-$m-s$s" "$d" "$bin/psa-probe" -q --threads "$threads" --backbone "$out/pretrain-$m-s$s/backbone.pt" \
        --train "$out/finetune_$sensor" --labels-percent 25 --test "$out/test_$sensor" --epochs "$probe_epochs" --max-train-voxels 10000 --out "$d"
    done; done
  done
  drain
  stage_time probe "$t"
fi

if has_stage finetune; then
  t=$(date +%s); echo "== low-label fine-tuning: frame 0 of the first N scenes (N in $ft_splits); scratch and $ft_methods =="
  read -r -a pt_seed_list <<< "$pt_seeds"
  for sensor in $ft_sensors; do
    for n in $ft_splits; do
      if [ $quick = 1 ]; then sequences="[0]"; else sequences="[$(seq -s, 0 $((n - 1)))]"; fi
      for m in scratch $ft_methods; do
        k=0
        for f in $ft_seeds; do
          p="${pt_seed_list[$(( k % ${#pt_seed_list[@]} ))]}"; k=$((k + 1))
          if [ "$m" = scratch ]; then pretrained=none; name="ft-$sensor-n$n-scratch-f$f"
          else pretrained="$out/pretrain-$m-s$p/backbone.pt"; name="ft-$sensor-n$n-$m-p$p-f$f"
            [ -e "$pretrained" ] || { echo "note: no backbone for $m seed $p; $name skipped" >&2; continue; }
          fi
          d="$out/$name"
          resume=""; [ -e "$d/config.yaml" ] && resume="--resume"
          # shellcheck disable=SC2086
          spawn "$name" "$d" env EVAL="$bin/psa-eval" T="$threads" D="$d" TEST="$out/test_$sensor" bash -c \
            '"$@" && "$EVAL" -q --threads "$T" --model "$D/model.pt" --dataset "$TEST" --split all --no-label-files --out "$D/eval"' \
            _ "$bin/psa-finetune" -q --threads "$threads" --dataset "$out/finetune_$sensor" --pretrained "$pretrained" --labels-percent 25 \
            --out "$d" "${ft_base[@]}" $ft_common --set "data.train_sequences=$sequences" --set train.max_steps="$ft_steps" \
            --set train.batch_size=2 --set train.seed="$f" --set train.checkpoint_every=100 $resume
        done
      done
    done
  done
  drain
  stage_time finetune "$t"
fi

if has_stage frozen; then
  # The pretext re-measured on frozen weights: each checkpoint of a pretraining run (and its random init) runs
  # again with learning rate 0 and key momentum 1, on the same frames for every checkpoint, until the queue has been
  # rewritten by that checkpoint's own key encoder. This separates a representation that gets worse at the pretext
  # from a loss that rises because the negatives in the queue became consistent (the training-time queue mixes
  # keys of older encoders). The -m0 run copies the query encoder into the key encoder first (no EMA lag).
  t=$(date +%s); echo "== frozen pretext: checkpoints of ${FROZEN_METHODS:-sc dc} (seed 0) at lr 0 =="
  for m in ${FROZEN_METHODS:-sc dc}; do
    src="$out/pretrain-$m-s0"
    [ -e "$src/backbone.pt" ] || { echo "note: no finished pretrain-$m-s0; frozen $m skipped" >&2; continue; }
    # Steps: until the queue is rewritten once (SC ~160 cluster keys a step, DC 4 scene keys) and as long again.
    case "$m" in dc|psa-dc) fsteps=64 ;; *) fsteps=52 ;; esac
    [ $quick = 1 ] && fsteps=3
    points="0"
    for c in $(seq 100 100 "$pt_steps"); do [ -e "$src/checkpoints/step-$(printf %08d "$c").ckpt" ] && points="$points $c"; done
    last="${points##* }"
    for at in $points m0-$last; do
      momentum=1; c="$at"
      case "$at" in m0-*) momentum=0; c="${at#m0-}" ;; esac
      init=""; [ "$c" != 0 ] && init="--init-from $src/checkpoints/step-$(printf %08d "$c").ckpt"
      d="$out/frozen-$m-s0-at$at"
      resume=""; [ -e "$d/config.yaml" ] && resume="--resume"
      # shellcheck disable=SC2046,SC2086
      spawn "frozen-$m-s0-at$at" "$d" "$bin/psa-train" $(pt_config "$m") $(sets "$pt_common $(pt_extra "$m") optim.lr=0 model.moco_momentum=$momentum optim.max_steps=$fsteps run.seed=0 data.seed=9 run.workers=1 run.checkpoint_every=0") \
        --dataset "$out/pretrain_v64" --clusters "$out/clusters" --boxes "$(pt_boxes "$m")" --out "$d" --threads "$threads" $init $resume -q
    done
  done
  drain
  stage_time frozen "$t"
fi

if has_stage table; then
  echo "== tables =="
  python3 "$root/scripts/experiment_table.py" "$out" | tee "$out/table.md"
fi
echo "experiment_synthetic.sh: done; results in $out (table.md, times.tsv)"
