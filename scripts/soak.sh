#!/usr/bin/env bash
# Soak test of the preprocessing chain: psa-synth (FRAMES frames) -> psa-cluster -> psa-fitboxes, each with
# --jobs 2. For every stage it reports throughput per 100-frame window (from the output files' modification
# times) and peak RSS (polling /proc/<pid>/status), and checks that the last 100 frames run within 10 % of the
# first 100 in both peak RSS and throughput (a leak or a slowdown that grows with the run shows up as a drift).
#
#   scripts/soak.sh [FRAMES]          (default 1000; rounded up to whole sequences of 100 frames)
#   env: PSA_SOAK_BUILD (build dir with the tools, default build-d), PSA_SOAK_DIR (work dir, default a new
#        /tmp/psa-soak.XXXX, removed at the end unless PSA_SOAK_KEEP=1), PSA_SOAK_SENSOR (default nusc32: a
#        32-beam sensor, ~4x smaller frames than v64, to fit the run into minutes), PSA_SOAK_TOLERANCE (0.10)
# Writes <build dir>/soak-report.json and prints a table. Exit status 1 if a check fails.
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-1000}
bin=${PSA_SOAK_BUILD:-build-d}/bin
sensor=${PSA_SOAK_SENSOR:-nusc32}
tolerance=${PSA_SOAK_TOLERANCE:-0.10}
work=${PSA_SOAK_DIR:-$(mktemp -d /tmp/psa-soak.XXXX)}
mkdir -p "$work"
per_seq=100
sequences=$(((frames + per_seq - 1) / per_seq))
frames=$((sequences * per_seq))
[[ ${PSA_SOAK_KEEP:-0} == 1 ]] || trap 'rm -rf "$work"' EXIT

# monitor STAGE PATTERN DIR -- COMMAND...: runs COMMAND, samples "seconds rss_kb" every 0.2 s into
# $work/STAGE.rss, and afterwards lists "mtime_ns" of each output matching PATTERN in $work/STAGE.done.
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
    sleep 0.2
  done
  wait "$pid"
  local end
  end=$(date +%s.%N)
  find "$dir" -name "$pattern" -printf '%T@\n' >"$work/$stage.done"
  echo "$start $end" >"$work/$stage.span"
}

echo "soak: $frames frames ($sequences sequences x $per_seq, sensor $sensor) in $work; load: $(cut -d' ' -f1-3 /proc/loadavg)"
monitor synth '*.bin' "$work/ds" -- "$bin/psa-synth" --out "$work/ds" --sequences "$sequences" --frames "$per_seq" \
  --sensor "$sensor" --jobs 2 -q
monitor cluster '*.clu' "$work/clu" -- "$bin/psa-cluster" "$work/ds" --out "$work/clu" --jobs 2 -q
monitor fitboxes '*.box' "$work/box" -- "$bin/psa-fitboxes" "$work/ds" --clusters "$work/clu" --out "$work/box" \
  --jobs 2 -q

python3 - "$work" "$frames" "$tolerance" "${PSA_SOAK_BUILD:-build-d}/soak-report.json" <<'PY'
import json, sys
work, frames, tol = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
report, ok = {"frames": frames, "tolerance": tol, "stages": {}}, True
print(f"{'stage':9} {'frames':>6} {'wall s':>7} {'fr/s':>6} {'first100 fr/s':>13} {'last100 fr/s':>12} "
      f"{'peak RSS MB':>11} {'first100 MB':>11} {'last100 MB':>10}  check")
for stage in ("synth", "cluster", "fitboxes"):
    done = sorted(float(t) for t in open(f"{work}/{stage}.done"))
    start, end = (float(x) for x in open(f"{work}/{stage}.span").read().split())
    rss = [tuple(float(v) for v in line.split()) for line in open(f"{work}/{stage}.rss") if line.strip()]
    n = len(done)
    windows = []
    for i in range(0, n - n % 100, 100):
        t0 = start if i == 0 else done[i - 1]
        t1 = done[i + 99]
        windows.append(100 / max(t1 - t0, 1e-9))
    # Peak RSS while the first / last 100 outputs were being produced.
    def peak(t0, t1):
        vals = [kb for t, kb in rss if t0 <= t <= t1]
        return max(vals) / 1024 if vals else float("nan")
    first_rss = peak(start, done[99]) if n >= 100 else float("nan")
    last_rss = peak(done[n - 101], end) if n >= 101 else float("nan")
    peak_all = max((kb for _, kb in rss), default=0) / 1024
    # The first window includes start-up (reading the dataset list, thread pools), which makes it the slower one.
    thr_first, thr_last = (windows[0], windows[-1]) if windows else (float("nan"),) * 2
    rss_drift = abs(last_rss - first_rss) / first_rss if first_rss == first_rss and first_rss > 0 else float("nan")
    thr_drift = abs(thr_last - thr_first) / thr_first if thr_first == thr_first else float("nan")
    checks = {"count": n == frames, "rss": rss_drift <= tol, "throughput": thr_drift <= tol}
    ok &= all(checks.values())
    verdict = "ok" if all(checks.values()) else "FAIL " + ",".join(k for k, v in checks.items() if not v)
    print(f"{stage:9} {n:6d} {end - start:7.1f} {n / (end - start):6.1f} {thr_first:13.1f} {thr_last:12.1f} "
          f"{peak_all:11.1f} {first_rss:11.1f} {last_rss:10.1f}  {verdict}")
    print("          fr/s per 100-frame window: " + " ".join(f"{w:.1f}" for w in windows))
    report["stages"][stage] = {"frames": n, "wall_s": end - start, "windows_fps": windows,
                               "peak_rss_mb": peak_all, "first100_peak_rss_mb": first_rss,
                               "last100_peak_rss_mb": last_rss, "rss_drift": rss_drift,
                               "throughput_drift": thr_drift, "checks": checks}
out = sys.argv[4]
json.dump(report, open(out, "w"), indent=1)
print("report:", out)
sys.exit(0 if ok else 1)
PY
