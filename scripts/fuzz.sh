#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for a bounded time on a
# scratch copy of its seed corpus. Prints executions per second and coverage;
# a crash stops with exit 1 and leaves the input in build-fuzz/crashes/ (add it
# to tests/fuzz/regressions/<target>/ so it is replayed by ctest forever).
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 25)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-25}
cxx=$(command -v clang++-16 || true)
if [[ -z "$cxx" ]]; then echo "fuzz.sh: clang++-16 not found (scripts/install-deps.sh --test installs it)" >&2; exit 1; fi
cmake -S . -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DGIMBALCAL_BUILD_FUZZERS=ON -DGIMBALCAL_BUILD_TOOLS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF \
  -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_INSTALL=OFF >/dev/null
targets=$(cd tests/fuzz && ls *_fuzz.cpp | sed 's/_fuzz.cpp//')
cmake --build build-fuzz --parallel "$(nproc)" --target $(for t in $targets; do printf 'fuzz-%s ' "$t"; done) >/dev/null
mkdir -p build-fuzz/crashes
status=0
for t in $targets; do
  work=$(mktemp -d)
  cp -r tests/fuzz/corpus/"$t"/. "$work"/ 2>/dev/null || true
  log=build-fuzz/fuzz-$t.log
  if ! build-fuzz/bin/fuzz-"$t" "$work" -max_total_time="$secs" -print_final_stats=1 \
       -artifact_prefix=build-fuzz/crashes/"$t"- -timeout=10 -rss_limit_mb=2048 >"$log" 2>&1; then
    echo "fuzz $t: FAILED — see $log and build-fuzz/crashes/" >&2
    tail -30 "$log" >&2
    status=1
  fi
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || echo 0)
  ft=$(grep -oE 'ft: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || echo 0)
  echo "fuzz $t: $execs runs in ${secs}s ($((execs / secs)) exec/s), coverage $cov edges, $ft features"
  rm -rf "$work"
done
exit $status
