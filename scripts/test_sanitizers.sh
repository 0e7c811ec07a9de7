#!/usr/bin/env bash
# The whole suite, the libtorch trainer included, under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan).
# Slower than CI's sanitizer step (which leaves the trainer out to stay within its time goal); run it before a
# release or after touching trainer/. Usage: scripts/test_sanitizers.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-passive}"
bash "$root/scripts/setup.sh"
bash "$root/scripts/build.sh" "$root/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" -DPSA_SANITIZE=ON -DPSA_BUILD_TRAINER=ON
cd "$root/build-asan"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions="$root/scripts/lsan.supp" UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --output-on-failure --parallel "$(nproc)" --timeout 1800
