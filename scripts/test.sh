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

if [ "${PSA_SKIP_SANITIZERS:-0}" != "1" ]; then
  echo "== tests (AddressSanitizer + UndefinedBehaviorSanitizer) =="
  bash scripts/build.sh "$root/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPSA_SANITIZE=ON
  (cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
     ctest --output-on-failure --parallel "$(nproc)" --timeout 900)
fi
echo "test.sh: all suites passed in $(( $(date +%s) - start )) s"
