#!/usr/bin/env bash
# Installs what is missing, builds with warnings as errors, runs every test; then
# builds again with AddressSanitizer + UBSan and runs the tests there too; then a
# small ThreadSanitizer build runs the threaded parts' tests (ctest label `threads`);
# finally each libFuzzer target runs for a bounded time (scripts/fuzz.sh, clang 16; 4 × 25 s).
# Between the first ctest and the sanitizers, the libraries alone are built as shared
# objects and examples/consumer is built and run against them installed.
# Prints the time of each stage at the end.
# Usage: scripts/test.sh [--no-shared] [--no-sanitize] [--no-tsan] [--no-fuzz] [--fuzz-seconds N]
set -euo pipefail
cd "$(dirname "$0")/.."
shared=1 sanitize=1 tsan=1 fuzz=1 fuzz_secs=25
while [[ $# -gt 0 ]]; do
  case $1 in
    --no-shared) shared=0 ;;
    --no-sanitize) sanitize=0 ;;
    --no-tsan) tsan=0 ;;
    --no-fuzz) fuzz=0 ;;
    --fuzz) fuzz=1 ;;
    --fuzz-seconds) fuzz_secs=$2; shift ;;
    *) echo "test.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done

times=()
stage_start=$SECONDS
stage_done() { times+=("$(printf '%-28s %4d s' "$1" $((SECONDS - stage_start)))"); stage_start=$SECONDS; }
report() { [[ ${#times[@]} -gt 0 ]] && printf 'test.sh: stage times\n' && printf '  %s\n' "${times[@]}"; }
trap report EXIT

scripts/install-deps.sh --test
stage_done "install-deps"

jobs=$(nproc)
scripts/build.sh build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGIMBALCAL_WERROR=ON
stage_done "build (GCC, -Werror)"
ctest --test-dir build --output-on-failure --parallel "$jobs" --timeout 600
stage_done "ctest"

if [[ $shared -eq 1 ]]; then
  # A program linking the shared libraries sees only what they export (symbols are hidden
  # by default): a public member without its export macro fails the consumer's link. The
  # multiarch libdir checks the pkg-config files' relative prefix at depth three. -O0
  # without debug info: this build checks links, not speed. Uncached on 2 cores at a load
  # of 4: RelWithDebInfo 17 min (10.3 min CPU), -O0 8 min (6.8 min CPU); cached 17 s.
  multiarch=$(c++ -print-multiarch 2>/dev/null || true)
  cmake -S . -B build-shared -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-O0 -DGIMBALCAL_WERROR=ON -DBUILD_SHARED_LIBS=ON \
    -DGIMBALCAL_BUILD_TESTS=OFF -DGIMBALCAL_BUILD_TOOLS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF \
    -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_BUILD_PYTHON=OFF "-DCMAKE_INSTALL_LIBDIR=lib/${multiarch:-multiarch}" >/dev/null
  cmake --build build-shared --parallel "$jobs"
  bash tests/install/consumer_test.sh build-shared examples/consumer
  stage_done "shared libraries + consumer"
fi

# The sanitized builds leave the Python package out (-DGIMBALCAL_BUILD_PYTHON=OFF): a plain
# python3 cannot load an extension built with -fsanitize.
if [[ $sanitize -eq 1 ]]; then
  scripts/build.sh build-asan -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g -O1" -DGIMBALCAL_WERROR=ON -DGIMBALCAL_SANITIZE=ON \
    -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF -DGIMBALCAL_BUILD_PYTHON=OFF
  stage_done "build (ASan+UBSan)"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure --parallel "$jobs" --timeout 900 --label-exclude slow
  stage_done "ctest (ASan+UBSan)"
fi

if [[ $tsan -eq 1 ]]; then
  # Only what the `threads` tests run: the gimbal unit tests and the two tools of the CLI tests.
  cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g -O1" -DGIMBALCAL_WERROR=ON \
    -DGIMBALCAL_SANITIZE=thread -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF -DGIMBALCAL_INSTALL=OFF -DGIMBALCAL_BUILD_PYTHON=OFF >/dev/null
  cmake --build build-tsan --parallel "$jobs" --target gimbal_tests gimbal-ctl gimbal-sim
  stage_done "build (TSan, threaded parts)"
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 GIMBALCAL_TEST_SLOW=1 \
    ctest --test-dir build-tsan --output-on-failure --parallel "$jobs" --timeout 900 --label-regex threads
  stage_done "ctest (TSan, label threads)"
fi

if [[ $fuzz -eq 1 ]]; then
  scripts/fuzz.sh "$fuzz_secs"
  stage_done "fuzz (build + 4 x ${fuzz_secs} s)"
fi
