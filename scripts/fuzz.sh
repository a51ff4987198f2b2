#!/usr/bin/env bash
# Builds the libFuzzer targets with clang 16 (only the parser sources each one needs,
# ASan+UBSan, through ccache when installed) and runs each for a bounded time on a
# scratch copy of its seed corpus plus its regressions. Prints per target the
# executions per second and the coverage reached (libFuzzer's final cov:/ft:).
# A crash, a leak, undefined behaviour or a timeout fails the run (exit 1); the
# input is copied to tests/fuzz/regressions/<target>/ so that, once committed
# with its fix, ctest's fuzz.replay.<target> replays it in every build.
# clang 16, not 14: clang 14 cannot compile libstdc++ 12's <expected>.
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 25; 4 targets)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-25}
cxx=$(command -v clang++-16 || true)
if [[ -z "$cxx" ]]; then echo "fuzz.sh: clang++-16 not found (scripts/install-deps.sh --test installs it)" >&2; exit 1; fi
build=build-fuzz
cmake -S . -B "$build" -G Ninja -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DGIMBALCAL_BUILD_FUZZERS=ON -DGIMBALCAL_BUILD_TOOLS=OFF -DGIMBALCAL_BUILD_EXAMPLES=OFF \
  -DGIMBALCAL_BUILD_BENCHMARKS=OFF -DGIMBALCAL_INSTALL=OFF -DGIMBALCAL_BUILD_PYTHON=OFF >/dev/null
targets=$(cd tests/fuzz && ls *_fuzz.cpp | sed 's/_fuzz.cpp//')
start=$SECONDS
cmake --build "$build" --parallel "$(nproc)" --target $(for t in $targets; do printf 'fuzz-%s ' "$t"; done) >"$build/build.log" 2>&1 \
  || { tail -40 "$build/build.log" >&2; echo "fuzz.sh: build failed" >&2; exit 1; }
echo "fuzz: built $(wc -w <<<"$targets") targets in $((SECONDS - start)) s"
crashes=$build/crashes
rm -rf "$crashes" && mkdir -p "$crashes"
status=0
for t in $targets; do
  work=$(mktemp -d)
  cp -r tests/fuzz/corpus/"$t"/. tests/fuzz/regressions/"$t"/. "$work"/ 2>/dev/null || true
  rm -f "$work"/.keep
  log=$build/fuzz-$t.log
  # -timeout: one input may take at most 10 s; -rss_limit_mb: an input may not make it balloon.
  if ! ASAN_OPTIONS=detect_leaks=1 "$build"/bin/fuzz-"$t" "$work" -max_total_time="$secs" -print_final_stats=1 \
       -artifact_prefix="$crashes/$t-" -timeout=10 -rss_limit_mb=2048 >"$log" 2>&1; then
    status=1
    mkdir -p tests/fuzz/regressions/"$t"
    for f in "$crashes/$t"-*; do
      [[ -e $f ]] || continue
      cp "$f" tests/fuzz/regressions/"$t"/
      echo "fuzz $t: FAILED on $(basename "$f") — kept as tests/fuzz/regressions/$t/$(basename "$f")" >&2
    done
    grep -E -A12 '^==[0-9]+==ERROR|runtime error|deadly signal|ALARM|out-of-memory' "$log" | head -40 >&2 || tail -30 "$log" >&2
  fi
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  rate=$(grep -oE 'stat::average_exec_per_sec: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  final=$(grep -E '^#[0-9]+[[:space:]]+(DONE|NEW|REDUCE|pulse|INITED)' "$log" | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' <<<"$final" | grep -oE '[0-9]+' || echo 0)
  ft=$(grep -oE 'ft: [0-9]+' <<<"$final" | grep -oE '[0-9]+' || echo 0)
  corp=$(grep -oE 'corp: [0-9]+' <<<"$final" | grep -oE '[0-9]+' || echo 0)
  printf 'fuzz %-17s %9s runs in %ss, %6s exec/s, cov %5s edges, ft %5s features, corpus %s inputs\n' \
    "$t" "$execs" "$secs" "$rate" "$cov" "$ft" "$corp"
  rm -rf "$work"
done
if [[ $status -ne 0 ]]; then
  echo "fuzz.sh: a fuzz target failed; fix the bug and commit the input(s) under tests/fuzz/regressions/ with the fix" >&2
fi
exit $status
