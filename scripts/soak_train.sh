#!/usr/bin/env bash
# Soak test of psa-train (docs/reliability.md): STEPS steps (default 500) of psa-sc with the tiny backbone on a
# small psa-synth dataset (many epochs, so every frame, view and checkpoint path repeats), sampling the trainer's
# RSS and the number of logged steps every 0.5 s. Reports peak RSS and step rate per 100-step window and checks
# that the last window stays within TOLERANCE of the second (the first holds the one-off growth of the caches
# and of the heap that keep_freed_memory_for_reuse keeps for reuse): a leak that grows with the step count, or
# a slowdown, shows as a drift.
#
#   scripts/soak_train.sh [STEPS]
#   env: PSA_SOAK_BUILD (build dir with psa-synth/psa-cluster/psa-fitboxes/psa-train, default build),
#        PSA_SOAK_DIR (work dir, default a new /tmp/psa-soak-train.XXXX, removed unless PSA_SOAK_KEEP=1),
#        PSA_SOAK_TOLERANCE (0.10), PSA_SOAK_THREADS (1), PSA_SOAK_SET (extra "k=v ..." for psa-train)
# Writes <build dir>/soak-train-report.json and prints a table. Exit status 1 if a check fails.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-500}
build=${PSA_SOAK_BUILD:-build}
bin=$build/bin
tolerance=${PSA_SOAK_TOLERANCE:-0.10}
threads=${PSA_SOAK_THREADS:-1}
work=${PSA_SOAK_DIR:-$(mktemp -d /tmp/psa-soak-train.XXXX)}
mkdir -p "$work"
[[ ${PSA_SOAK_KEEP:-0} == 1 ]] || trap 'rm -rf "$work"' EXIT
for tool in psa-synth psa-cluster psa-fitboxes psa-train; do
  [[ -x $bin/$tool ]] || { echo "soak_train.sh: $bin/$tool is not built" >&2; exit 1; }
done
if ((steps < 300)); then echo "soak_train.sh: need at least 300 steps (3 windows of 100)" >&2; exit 2; fi

echo "soak-train: $steps steps in $work; load: $(cut -d' ' -f1-3 /proc/loadavg)"
"$bin/psa-synth" --out "$work/ds" --sequences 2 --frames 10 --sensor v32 --seed 11 -q
"$bin/psa-cluster" "$work/ds" --out "$work/clu" -q
"$bin/psa-fitboxes" "$work/ds" --clusters "$work/clu" --out "$work/box" -q

extra=()
for kv in ${PSA_SOAK_SET:-}; do extra+=(--set "$kv"); done
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-passive}
"$bin/psa-train" -q --config trainer/configs/psa-sc.yaml --dataset "$work/ds" --clusters "$work/clu" \
  --boxes "$work/box" --out "$work/run" --threads "$threads" \
  --set backbone=tiny --set optim.max_steps="$steps" --set optim.batch_size=2 --set model.queue_size=1024 \
  --set data.max_voxels=6000 --set run.workers=1 --set run.checkpoint_every=50 --set run.keep_checkpoints=2 \
  "${extra[@]}" &
pid=$!
: >"$work/samples"
while kill -0 "$pid" 2>/dev/null; do
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  done_steps=$( (wc -l <"$work/run/log.jsonl") 2>/dev/null || echo 0)
  [[ -n $rss ]] && echo "$(date +%s.%N) $rss $done_steps" >>"$work/samples"
  sleep 0.5
done
wait "$pid"

python3 - "$work" "$steps" "$tolerance" "$build/soak-train-report.json" <<'PY'
import json, sys
work, steps, tol, report_file = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
samples = [tuple(float(v) for v in line.split()) for line in open(f"{work}/samples") if len(line.split()) == 3]
log = [json.loads(line) for line in open(f"{work}/run/log.jsonl")]
assert len(log) == steps, f"log has {len(log)} steps, expected {steps}"
windows = []
for first in range(0, steps, 100):
    last = min(first + 100, steps)
    rss = [s[1] for s in samples if first < s[2] <= last]
    ms = sum(r["ms_data"] + r["ms_forward"] + r["ms_backward"] + r["ms_step"] for r in log[first:last])
    windows.append({"steps": f"{first + 1}-{last}", "peak_rss_mb": max(rss) / 1024 if rss else None,
                    "steps_per_s": (last - first) / (ms / 1000)})
print(f"{'steps':>9} {'peak RSS MB':>11} {'steps/s':>8}")
for w in windows:
    rss = f"{w['peak_rss_mb']:.1f}" if w["peak_rss_mb"] is not None else "n/a"
    print(f"{w['steps']:>9} {rss:>11} {w['steps_per_s']:>8.2f}")
base, end = windows[1], windows[-1]
checks = {}
if base["peak_rss_mb"] and end["peak_rss_mb"]:
    checks["rss"] = end["peak_rss_mb"] / base["peak_rss_mb"]
checks["throughput"] = end["steps_per_s"] / base["steps_per_s"]
ok = all(abs(v - 1) <= tol for v in checks.values()) and "rss" in checks
overall_peak = max(s[1] for s in samples) / 1024
print(f"overall peak RSS {overall_peak:.1f} MB; last/second window: " +
      ", ".join(f"{k} {v:.3f}" for k, v in checks.items()) + f" (tolerance {tol:.0%}) -> {'OK' if ok else 'FAIL'}")
json.dump({"steps": steps, "tolerance": tol, "windows": windows, "ratios": checks, "peak_rss_mb": overall_peak,
           "ok": ok}, open(report_file, "w"), indent=1)
sys.exit(0 if ok else 1)
PY
