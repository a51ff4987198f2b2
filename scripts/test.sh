#!/usr/bin/env bash
# Installs what is missing, builds with warnings as errors, runs every test;
# then builds again with AddressSanitizer + UBSan and runs the tests there too.
# Usage: scripts/test.sh [--no-sanitize]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --test

jobs=$(nproc)
scripts/build.sh build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGIMBALCAL_WERROR=ON
ctest --test-dir build --output-on-failure --parallel "$jobs" --timeout 600

if [[ "${1:-}" != "--no-sanitize" ]]; then
  scripts/build.sh build-asan -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g -O1" -DGIMBALCAL_WERROR=ON -DGIMBALCAL_SANITIZE=ON \
    -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure --parallel "$jobs" --timeout 900 --label-exclude slow
fi
