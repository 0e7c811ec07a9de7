#!/usr/bin/env bash
# Times psa-synth's renderer on one core (scene construction and file writing excluded) and the whole tool.
# Usage: scripts/bench_synth.sh [BUILD_DIR] [SENSOR]   (defaults: build/, v64)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
sensor="${2:-v64}"
[ -x "$build/bin/psa-synth-bench" ] || { echo "bench_synth: build first (scripts/build.sh)" >&2; exit 1; }
echo "== renderer, one thread, pinned to CPU 0 =="
taskset -c 0 "$build/bin/psa-synth-bench" --sensor "$sensor" --frames 10 --scenes 3
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
echo "== psa-synth end to end: 2 sequences x 20 frames, --jobs 1 =="
start=$(date +%s.%N)
taskset -c 0 "$build/bin/psa-synth" --out "$out" --sequences 2 --frames 20 --sensor "$sensor" --jobs 1 --quiet
end=$(date +%s.%N)
awk -v s="$start" -v e="$end" 'BEGIN { printf "40 frames in %.2f s = %.0f ms per frame (render + write)\n", e - s, (e - s) * 25 }'
