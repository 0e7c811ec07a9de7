#!/usr/bin/env bash
# Soak test of the preprocessing chain: psa-cluster then psa-fitboxes over FRAMES frames, each with --jobs 2.
# The dataset is one psa-synth sequence of 100 frames, hard-linked into FRAMES / 100 sequence folders: every
# 100-frame window then holds the same scans, so a difference between the first and the last window is drift
# (a leak, a slowdown that grows with the run), not a difference between scenes. For each stage it reports
# throughput per 100-frame window (from the output files' modification times; the first window starts at the
# first output, so start-up is reported on its own) and peak RSS per window (polling /proc/<pid>/status every
# 0.1 s), and checks that the last 100 frames run within 10 % of the first 100 in both.
#
#   scripts/soak.sh [FRAMES]          (default 1000; rounded up to whole sequences of 100 frames)
#   env: PSA_SOAK_BUILD (build dir with the tools, default build), PSA_SOAK_DIR (work dir, default a new
#        /dev/shm/psa-soak.XXXX, else /tmp/psa-soak.XXXX; removed at the end unless PSA_SOAK_KEEP=1), PSA_SOAK_SENSOR (default v64: ~120k
#        points per frame, the issue's frame size), PSA_SOAK_TOLERANCE (0.10)
# Writes <build dir>/soak-report.json and prints a table. Exit status 1 if a check fails.
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-1000}
build=${PSA_SOAK_BUILD:-build}
bin=$build/bin
sensor=${PSA_SOAK_SENSOR:-v64}
tolerance=${PSA_SOAK_TOLERANCE:-0.10}
# In memory by default: the soak measures our processes, and the kernel writing back ~0.5 GB of caches to a
# virtual disk (it starts 30 s after the first write) steals CPU from the 2-job run in some windows and not others.
default_parent=/tmp
[[ -d /dev/shm && -w /dev/shm ]] && default_parent=/dev/shm
work=${PSA_SOAK_DIR:-$(mktemp -d "$default_parent/psa-soak.XXXX")}
mkdir -p "$work"
per_seq=100
sequences=$(((frames + per_seq - 1) / per_seq))
frames=$((sequences * per_seq))
[[ ${PSA_SOAK_KEEP:-0} == 1 ]] || trap 'rm -rf "$work"' EXIT
for tool in psa-synth psa-cluster psa-fitboxes; do
  [[ -x $bin/$tool ]] || { echo "soak.sh: $bin/$tool is not built" >&2; exit 1; }
done

# monitor STAGE PATTERN DIR -- COMMAND...: runs COMMAND, samples "seconds rss_kb" every 0.1 s into
# $work/STAGE.rss, and afterwards lists "mtime" of each output matching PATTERN in $work/STAGE.done.
monitor() {
  local stage=$1 pattern=$2 dir=$3
  shift 4
  local start
  start=$(date +%s.%N)
  "$@" &
  local pid=$!
  : >"$work/$stage.rss"
  while kill -0 "$pid" 2>/dev/null; do
    local rss
    rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
    [[ -n $rss ]] && echo "$(date +%s.%N) $rss" >>"$work/$stage.rss"
    sleep 0.1
  done
  wait "$pid"
  local end
  end=$(date +%s.%N)
  find "$dir" -name "$pattern" -printf '%T@\n' >"$work/$stage.done"
  echo "$start $end" >"$work/$stage.span"
}

echo "soak: $frames frames ($sequences copies of one $per_seq-frame sequence, sensor $sensor) in $work;" \
  "load: $(cut -d' ' -f1-3 /proc/loadavg)"
synth_start=$(date +%s.%N)
"$bin/psa-synth" --out "$work/ds" --sequences 1 --frames "$per_seq" --sensor "$sensor" --jobs 2 -q
for ((s = 1; s < sequences; ++s)); do
  cp -al "$work/ds/sequences/00" "$work/ds/sequences/$(printf %02d "$s")"
done
echo "dataset: $(find "$work/ds" -name '*.bin' | wc -l) frames in $(awk -v a="$synth_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }') s"
# Each stage starts with the page cache written back (sync): the previous stage's ~0.5 GB of fresh outputs
# would otherwise be flushed while the next stage's first windows run and slow them down.
sync
monitor cluster '*.clu' "$work/clu" -- "$bin/psa-cluster" "$work/ds" --out "$work/clu" --jobs 2 -q
sync
monitor fitboxes '*.box' "$work/box" -- "$bin/psa-fitboxes" "$work/ds" --clusters "$work/clu" --out "$work/box" \
  --jobs 2 -q

python3 - "$work" "$frames" "$tolerance" "$build/soak-report.json" <<'PY'
import json, sys
work, frames, tol = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
report, ok = {"frames": frames, "tolerance": tol, "stages": {}}, True
print(f"{'stage':9} {'frames':>6} {'wall s':>7} {'start-up s':>10} {'fr/s':>6} {'first100 fr/s':>13} "
      f"{'last100 fr/s':>12} {'peak RSS MB':>11} {'first100 MB':>11} {'last100 MB':>10}  check")
for stage in ("cluster", "fitboxes"):
    done = sorted(float(t) for t in open(f"{work}/{stage}.done"))
    start, end = (float(x) for x in open(f"{work}/{stage}.span").read().split())
    rss = [tuple(float(v) for v in line.split()) for line in open(f"{work}/{stage}.rss") if line.strip()]
    n = len(done)
    # Window w covers outputs 100w .. 100w+99 and starts when output 100w-1 was written; the first starts at the
    # first output (so it measures 99 frames), which keeps process start-up out of the comparison.
    windows, rss_windows = [], []
    for i in range(0, n - n % 100, 100):
        t0 = done[0] if i == 0 else done[i - 1]
        t1 = done[i + 99]
        windows.append((99 if i == 0 else 100) / max(t1 - t0, 1e-9))
        lo = start if i == 0 else done[i - 1]
        hi = end if i + 100 >= n else done[i + 99]
        vals = [kb for t, kb in rss if lo <= t <= hi]
        rss_windows.append(max(vals) / 1024 if vals else float("nan"))
    peak_all = max((kb for _, kb in rss), default=0) / 1024
    nan = float("nan")
    thr_first, thr_last = (windows[0], windows[-1]) if windows else (nan, nan)
    rss_first, rss_last = (rss_windows[0], rss_windows[-1]) if rss_windows else (nan, nan)
    rss_drift = abs(rss_last - rss_first) / rss_first if rss_first == rss_first and rss_first > 0 else nan
    thr_drift = abs(thr_last - thr_first) / thr_first if thr_first == thr_first else nan
    startup = done[0] - start if done else nan
    checks = {"count": n == frames, "rss": rss_drift <= tol, "throughput": thr_drift <= tol}
    ok &= all(checks.values())
    verdict = "ok" if all(checks.values()) else "FAIL " + ",".join(k for k, v in checks.items() if not v)
    print(f"{stage:9} {n:6d} {end - start:7.1f} {startup:10.2f} {n / (end - start):6.1f} {thr_first:13.2f} "
          f"{thr_last:12.2f} {peak_all:11.1f} {rss_first:11.1f} {rss_last:10.1f}  {verdict}"
          f"  (drift: RSS {100 * rss_drift:+.1f} %, throughput {100 * thr_drift:.1f} %)")
    print("          fr/s per 100-frame window:     " + " ".join(f"{w:.2f}" for w in windows))
    print("          peak RSS MB per 100-frame window: " + " ".join(f"{w:.1f}" for w in rss_windows))
    report["stages"][stage] = {"frames": n, "wall_s": end - start, "startup_s": startup, "windows_fps": windows,
                               "windows_peak_rss_mb": rss_windows, "peak_rss_mb": peak_all,
                               "first100_peak_rss_mb": rss_first, "last100_peak_rss_mb": rss_last,
                               "rss_drift": rss_drift, "throughput_drift": thr_drift, "checks": checks}
out = sys.argv[4]
json.dump(report, open(out, "w"), indent=1)
print("report:", out)
sys.exit(0 if ok else 1)
PY
