#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/targets) with clang + ASan + UBSan in build-fuzz and runs each for a
# bounded time, growing a working corpus per target (build-fuzz/fuzz-corpus/<target>, seeded from
# tests/fuzz/corpus/<target>). Crashers land in build-fuzz/fuzz-artifacts/<target>/; copy each one, once fixed,
# to tests/fuzz/regressions/<target>/ so the gcc build replays it (test_fuzz_replay).
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]     (default 60 s, every target)
#   env: PSA_FUZZ_BUILD (build dir, default build-fuzz), PSA_FUZZ_RSS_MB (default 2048),
#        PSA_FUZZ_TIMEOUT (seconds per input, default 10), PSA_FUZZ_BUILD_JOBS (ninja -j, default 2)
# Prints, and writes to <build>/fuzz-report.tsv, one line per target: executions, exec/s, coverage (edges),
# features, corpus size and whether a crash was found. Exit status 1 if any target crashed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
build=${PSA_FUZZ_BUILD:-build-fuzz}
rss=${PSA_FUZZ_RSS_MB:-2048}
per_input=${PSA_FUZZ_TIMEOUT:-10}
# Readers that take a path get each input through a scratch file: keep those in memory when possible.
if [[ -z ${TMPDIR:-} && -w /dev/shm ]]; then export TMPDIR=/dev/shm; fi
flags="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1"

if [[ ! -f $build/build.ninja ]]; then
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DPSA_FUZZ=ON -DPSA_BUILD_TRAINER=OFF -DPSA_BUILD_TESTS=ON >/dev/null
fi
ninja -C "$build" -j "${PSA_FUZZ_BUILD_JOBS:-2}" fuzz_targets

if [[ $# -gt 0 ]]; then
  targets=("$@")
else
  targets=()
  for src in tests/fuzz/targets/fuzz_*.cpp; do
    t=$(basename "$src" .cpp)
    targets+=("${t#fuzz_}")
  done
fi

report=$build/fuzz-report.tsv
[[ -f $report ]] || printf 'date\ttarget\tseconds\texecs\texec_per_s\tcov\tft\tcorpus\tcrash\n' >"$report"
printf '%-20s %8s %12s %10s %7s %7s %7s %s\n' target seconds execs exec/s cov ft corpus crash
status=0
for t in "${targets[@]}"; do
  exe=$build/bin/fuzz_$t
  work=$build/fuzz-corpus/$t
  artifacts=$build/fuzz-artifacts/$t
  mkdir -p "$work" "$artifacts"
  log=$build/fuzz-logs/$t.log
  mkdir -p "$(dirname "$log")"
  dict=()
  [[ -f tests/fuzz/dicts/$t.dict ]] && dict=(-dict=tests/fuzz/dicts/$t.dict)
  before=$(ls "$artifacts" | wc -l)
  # The seed and regression folders are read-only inputs; new units go to the working corpus only.
  seeds=(tests/fuzz/corpus/$t)
  [[ -d tests/fuzz/regressions/$t ]] && seeds+=(tests/fuzz/regressions/$t)
  set +e
  "$exe" -max_total_time="$seconds" -rss_limit_mb="$rss" -timeout="$per_input" -print_final_stats=1 \
    -artifact_prefix="$artifacts/" "${dict[@]}" "$work" "${seeds[@]}" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(sed -n 's/.*cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.*ft: \([0-9]*\).*/\1/p' <<<"$last")
  corpus=$(ls "$work" | wc -l)
  after=$(ls "$artifacts" | wc -l)
  crash=no
  if [[ $rc -ne 0 || $after -gt $before ]]; then
    crash="yes (rc $rc, see $log, artifacts in $artifacts)"
    status=1
  fi
  printf '%-20s %8s %12s %10s %7s %7s %7s %s\n' "$t" "$seconds" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" \
    "$corpus" "$crash"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$t" "$seconds" "${execs:-}" "${rate:-}" \
    "${cov:-}" "${ft:-}" "$corpus" "$crash" >>"$report"
done
exit $status
