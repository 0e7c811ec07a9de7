#!/usr/bin/env bash
# psa-cluster throughput on a synthetic dataset: frames/s with 1 and 2 jobs (ground + HDBSCAN + cache write),
# the scaling ratio, and the quality figures (ground F1, ARI of clusters vs GT instances) from --eval.
# Usage: scripts/bench_cluster.sh [BUILD_DIR] [FRAMES] [WORK_DIR]   (defaults: build, 100, a temp dir)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
frames="${2:-100}"
work="${3:-$(mktemp -d)}"
bin="$build/bin"
seqs=$(( (frames + 49) / 50 ))
per_seq=$(( (frames + seqs - 1) / seqs ))
echo "== generating $((seqs * per_seq)) synthetic v64 frames in $work/ds"
"$bin/psa-synth" --out "$work/ds" --sequences "$seqs" --frames "$per_seq" --sensor v64 --seed 0 -q
for jobs in 1 2; do
  rm -rf "$work/c$jobs"
  "$bin/psa-cluster" "$work/ds" --out "$work/c$jobs" -j "$jobs" -q --summary "$work/s$jobs.json"
done
cmp -s <(cd "$work/c1" && find . -type f -exec md5sum {} + | sort -k2) \
       <(cd "$work/c2" && find . -type f -exec md5sum {} + | sort -k2) \
  && echo "caches of -j 1 and -j 2 are byte-identical" || { echo "caches differ between -j 1 and -j 2"; exit 1; }
"$bin/psa-cluster" "$work/ds" --out "$work/ceval" -j 2 -q --eval --summary "$work/seval.json"
/usr/bin/env python3 - "$work" <<'PY'
import json, sys
w = sys.argv[1]
s1, s2, se = (json.load(open(f"{w}/{n}.json")) for n in ("s1", "s2", "seval"))
print(f"frames: {s1['done']}, points per frame: {s1['stats']['points']['mean']:.0f}, "
      f"clusters per frame: {s1['stats']['clusters']['mean']:.1f}")
print("stage ms per frame (1 job): " + ", ".join(f"{k} {v['mean']:.1f}" for k, v in s1["ms"].items()))
f1, f2 = s1["frames_per_s"], s2["frames_per_s"]
print(f"throughput: 1 job {f1:.2f} frames/s, 2 jobs {f2:.2f} frames/s, ratio {f2 / f1:.2f}x")
st = se["stats"]
print(f"ground F1 strict {st['ground_f1_strict']['mean']:.4f} (min {st['ground_f1_strict']['min']:.4f}), "
      f"patchwork {st['ground_f1_patchwork']['mean']:.4f}; ARI clusters vs GT instances: mean {st['instance_ari']['mean']:.4f}, "
      f"median {st['instance_ari']['median']:.4f}")
PY
