#!/usr/bin/env bash
# Installs what is missing, builds with warnings as errors, runs every test;
# then builds again with AddressSanitizer + UBSan and runs the tests there too.
# With --fuzz, finally runs each libFuzzer target for a bounded time (clang-16 build;
# not yet part of CI: its full build has not been verified on a clean machine).
# Usage: scripts/test.sh [--no-sanitize] [--fuzz]
set -euo pipefail
cd "$(dirname "$0")/.."
sanitize=1 fuzz=0
for a in "$@"; do
  case $a in
    --no-sanitize) sanitize=0 ;;
    --fuzz) fuzz=1 ;;
    *) echo "test.sh: unknown option $a" >&2; exit 2 ;;
  esac
done

scripts/install-deps.sh --test

jobs=$(nproc)
scripts/build.sh build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGIMBALCAL_WERROR=ON
ctest --test-dir build --output-on-failure --parallel "$jobs" --timeout 600

if [[ $sanitize -eq 1 ]]; then
  scripts/build.sh build-asan -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g -O1" -DGIMBALCAL_WERROR=ON -DGIMBALCAL_SANITIZE=ON \
    -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure --parallel "$jobs" --timeout 900 --label-exclude slow
fi

if [[ $fuzz -eq 1 ]]; then
  scripts/fuzz.sh 15
fi
