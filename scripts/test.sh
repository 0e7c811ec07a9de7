#!/usr/bin/env bash
# The project's test command (README, .ci/run): installs dependencies, builds in Release and runs every
# CTest test; then, unless PSA_SKIP_SANITIZERS=1, rebuilds with AddressSanitizer + UBSan and runs the
# suite again. Exits non-zero if anything fails.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
start=$(date +%s)
# libgomp's default spin-waiting makes multi-threaded libtorch code crawl when the cores are shared (seen up to
# 25x on this 2-core VM); passive waiting costs nothing when they are not.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-passive}"

bash scripts/setup.sh
bash scripts/build.sh "$root/build"
echo "== tests (Release) =="
(cd build && ctest --output-on-failure --parallel "$(nproc)" --timeout 600)

# The sanitizer pass rebuilds everything, so CI (2 cores, a 40-minute goal) runs it without the libtorch trainer,
# whose ~90 translation units would double its cost; PSA_SANITIZE_TRAINER=1 (scripts/test_sanitizers.sh) includes
# it. -O1 -g1 (line tables: enough for the reports' file:line) compiles in about 56 % of the time of -O2 -g
# (psa_inspect.cpp under ASan: 94 s against 168 s, same machine). It is skipped when the Release pass alone has used PSA_SANITIZER_BUDGET_S (default 1500 s) of the budget.
elapsed=$(( $(date +%s) - start ))
if [ "${PSA_SKIP_SANITIZERS:-0}" != "1" ] && [ "$elapsed" -gt "${PSA_SANITIZER_BUDGET_S:-1500}" ]; then
  echo "test.sh: skipping the sanitizer pass: the Release pass took ${elapsed} s (budget ${PSA_SANITIZER_BUDGET_S:-1500} s);" \
       "run scripts/test_sanitizers.sh"
elif [ "${PSA_SKIP_SANITIZERS:-0}" != "1" ]; then
  echo "== tests (AddressSanitizer + UndefinedBehaviorSanitizer) =="
  trainer=OFF
  if [ "${PSA_SANITIZE_TRAINER:-0}" = "1" ]; then trainer=ON; fi
  bash scripts/build.sh "$root/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" -DPSA_SANITIZE=ON -DPSA_BUILD_TRAINER=$trainer
  (cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions="$root/scripts/lsan.supp" UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
     ctest --output-on-failure --parallel "$(nproc)" --timeout 900)
fi
echo "test.sh: all suites passed in $(( $(date +%s) - start )) s"
