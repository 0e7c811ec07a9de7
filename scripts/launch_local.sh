#!/usr/bin/env bash
# launch_local.sh N [--port P] -- CMD [ARGS...]
# Starts N ranks of CMD on this machine, torchrun style: each gets WORLD_SIZE=N, RANK=LOCAL_RANK=r,
# MASTER_ADDR=127.0.0.1 and MASTER_PORT (default 29500 + a per-user offset; --port overrides), and
# OMP_NUM_THREADS (default: the CPUs of this machine divided by N, at least 1) unless already set.
# Every output line is prefixed with "[rank r] ". When a rank fails, the others are killed; the exit status is
# the first failing rank's (0 when all succeed). Ctrl-C stops every rank.
set -u

usage() {
  echo "usage: $0 N [--port P] -- CMD [ARGS...]" >&2
  exit 2
}

[[ $# -ge 1 ]] || usage
world=$1
shift
[[ "$world" =~ ^[1-9][0-9]*$ ]] || { echo "$0: N must be a positive integer, got '$world'" >&2; exit 2; }
port=$((29500 + $(id -u) % 1000))
while [[ $# -gt 0 && "$1" != "--" ]]; do
  case "$1" in
    --port) [[ $# -ge 2 ]] || usage; port=$2; shift 2 ;;
    *) echo "$0: unknown option '$1'" >&2; usage ;;
  esac
done
[[ $# -ge 2 && "$1" == "--" ]] || usage
shift
[[ "$port" =~ ^[0-9]+$ && "$port" -ge 1 && "$port" -le 65535 ]] || { echo "$0: --port must lie in [1, 65535], got '$port'" >&2; exit 2; }

threads=${OMP_NUM_THREADS:-$(( $(nproc) / world > 0 ? $(nproc) / world : 1 ))}

pids=()
status_dir=$(mktemp -d)
cleanup() { rm -rf "$status_dir"; }
trap cleanup EXIT

kill_all() {
  for p in "${pids[@]}"; do
    # Each rank runs in its own process group (setsid), so its children go too.
    kill -TERM -- "-$p" 2>/dev/null || kill -TERM "$p" 2>/dev/null
  done
}
trap 'kill_all; exit 130' INT TERM

for ((r = 0; r < world; r++)); do
  # setsid: a process group per rank, so kill_all reaches the rank's children; the prefixing sed runs inside
  # it, and the rank's exit status is recorded before the pipe ends.
  setsid bash -c '
    r=$1; shift
    { "$@"; echo $? > "'"$status_dir"'/rank$r"; } 2>&1 | sed -u "s/^/[rank $r] /"
  ' launch_rank "$r" env WORLD_SIZE="$world" RANK="$r" LOCAL_RANK="$r" LOCAL_WORLD_SIZE="$world" \
      MASTER_ADDR=127.0.0.1 MASTER_PORT="$port" OMP_NUM_THREADS="$threads" "$@" &
  pids+=($!)
done

first_failure=0
remaining=$world
declare -A finished=()
while [[ $remaining -gt 0 ]]; do
  for ((r = 0; r < world; r++)); do
    [[ -n "${finished[$r]:-}" ]] && continue
    if ! kill -0 "${pids[$r]}" 2>/dev/null; then
      wait "${pids[$r]}" 2>/dev/null
      finished[$r]=1
      remaining=$((remaining - 1))
      code=$(cat "$status_dir/rank$r" 2>/dev/null || echo 1)
      if [[ "$code" != 0 && $first_failure == 0 ]]; then
        echo "launch_local.sh: rank $r exited with status $code; stopping the other ranks" >&2
        first_failure=$code
        kill_all
      fi
    fi
  done
  [[ $remaining -gt 0 ]] && sleep 0.1
done
exit "$first_failure"
