#!/usr/bin/env bash
# Side-by-side per-frame statistics: synthetic v64 frames vs the real SemanticKITTI frames in ../shared/data/real.
# Usage: scripts/synth_stats.sh [BUILD_DIR] [DATASET_DIR]
#   Generates DATASET_DIR (default: a temporary folder) with the README's default command if it has no frames,
#   then prints a markdown table (docs/synthetic.md quotes its output). Set PER_FRAME=1 for one line per frame.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
data="${2:-}"
real_dir="${PSA_SHARED_DIR:-$root/../shared}/data/real"
for tool in psa-synth psa-synth-stats; do
  [ -x "$build/bin/$tool" ] || { echo "synth_stats: $build/bin/$tool not found; build first (scripts/build.sh)" >&2; exit 1; }
done
cleanup=""
if [ -z "$data" ]; then
  data="$(mktemp -d)"
  cleanup="$data"
fi
trap '[ -n "$cleanup" ] && rm -rf "$cleanup"' EXIT
if ! ls "$data"/sequences/*/velodyne/*.bin >/dev/null 2>&1; then
  "$build/bin/psa-synth" --out "$data" --sequences 2 --frames 20 --sensor v64 --seed 0 --quiet
fi
real=()
for f in "$real_dir"/semkitti_00_00000{0,1,2}.bin; do [ -f "$f" ] && real+=(--real "$f"); done
[ "${#real[@]}" -gt 0 ] || echo "synth_stats: no real frames under $real_dir; printing synthetic statistics only" >&2
extra=()
[ "${PER_FRAME:-0}" = "1" ] && extra+=(--per-frame)
"$build/bin/psa-synth-stats" --synth "$data" "${real[@]}" "${extra[@]}"
