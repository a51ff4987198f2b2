#!/usr/bin/env bash
# scripts/bench.sh without running a benchmark (they never run in ctest): its comparison
# on two small JSON files (every change above 20 %, both ways, with the ratio; new and
# missing names), and a whole run on fake bench-* programs that print Google Benchmark's
# JSON: the medians picked and converted to ns, the options passed, --update-baseline,
# a failing program. Usage: bench_script.sh BIN_DIR (unused)
set -uo pipefail
source "$(dirname "$0")/lib/common.bash"
bench=$(cd "$(dirname "$0")/../.." && pwd)/scripts/bench.sh

printf '{"a": 130, "b": 100, "c": 70, "d": 119, "e": 50}\n' >"$tmp/cur.json"
printf '{"a": 100, "b": 100, "c": 100, "d": 100, "f": 10}\n' >"$tmp/base.json"
bash "$bench" --compare "$tmp/cur.json" "$tmp/base.json" >"$tmp/cmp.txt" 2>&1
check "--compare exits 0 with regressions" 0 $?
expect_text "a +30 % is a regression, with the ratio" "$tmp/cmp.txt" "^regression +a: 1\.30 x \(100 ns -> 130 ns\)$"
expect_text "c -30 % is an improvement" "$tmp/cmp.txt" "^improvement +c: 0\.70 x \(100 ns -> 70 ns\)$"
expect_text "a name only measured now" "$tmp/cmp.txt" "^new +e: 50 ns"
expect_text "a name only in the baseline" "$tmp/cmp.txt" "^missing +f: in the baseline"
expect_text "the summary counts 4 compared, 2 changed" "$tmp/cmp.txt" "4 benchmarks compared, 2 changed by more than 20%"
[[ $(grep -cE '^(regression|improvement) +[bd]:' "$tmp/cmp.txt") -eq 0 ]]
check "unchanged and +19 % are not printed" 0 $?

printf '{"a": 1' >"$tmp/broken.json"
bash "$bench" --compare "$tmp/broken.json" "$tmp/base.json" >/dev/null 2>"$tmp/broken.err"
check "a malformed file is a tool error" 1 $?
bash "$bench" --compare "$tmp/cur.json" >/dev/null 2>&1
check "--compare with one file is a usage error" 2 $?

# A build folder with fake programs. bench-alpha prints repetitions' aggregates (mean,
# median, stddev) in ms and us, slower by $FAKE_FACTOR; it logs its arguments.
mkdir -p "$tmp/build/bin"
cat >"$tmp/build/bin/bench-alpha" <<'FAKE'
#!/usr/bin/env bash
echo "$*" >>"${0%/*}/../alpha.args"
f=${FAKE_FACTOR:-1}
cat <<JSON
{"context": {}, "benchmarks": [
 {"name": "BM_Fit/60_mean", "run_name": "BM_Fit/60", "run_type": "aggregate", "aggregate_name": "mean",
  "real_time": 9.0, "cpu_time": $((9 * f)).0, "time_unit": "ms"},
 {"name": "BM_Fit/60_median", "run_name": "BM_Fit/60", "run_type": "aggregate", "aggregate_name": "median",
  "real_time": 8.5, "cpu_time": $((8 * f)).5, "time_unit": "ms"},
 {"name": "BM_Fit/60_stddev", "run_name": "BM_Fit/60", "run_type": "aggregate", "aggregate_name": "stddev",
  "real_time": 0.1, "cpu_time": 0.1, "time_unit": "ms"},
 {"name": "BM_Decode_median", "run_name": "BM_Decode", "run_type": "aggregate", "aggregate_name": "median",
  "real_time": 2.0, "cpu_time": 2.25, "time_unit": "us"}
]}
JSON
FAKE
chmod +x "$tmp/build/bin/bench-alpha"
bash "$bench" "$tmp/build" --quick --out "$tmp/quick.json" --baseline "$tmp/none.json" >"$tmp/quick.txt" 2>&1
check "--quick on the fake programs" 0 $?
expect_text "--quick: 3 repetitions, aggregates only, JSON, a short min time" "$tmp/build/alpha.args" \
  "^--benchmark_repetitions=3 --benchmark_report_aggregates_only=true --benchmark_format=json --benchmark_min_time=0\.01$"
python3 - "$tmp/quick.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
sys.exit(d != {"alpha/BM_Fit/60": 8.5e6, "alpha/BM_Decode": 2250.0})
PY
check "the medians' CPU times in ns, named PROGRAM/BENCHMARK, nothing else" 0 $?

bash "$bench" "$tmp/build" --out "$tmp/full.json" --baseline "$tmp/baseline.json" --update-baseline >"$tmp/full.txt" 2>&1
check "a full run writing the baseline" 0 $?
expect_text "a full run: 5 repetitions" <(tail -1 "$tmp/build/alpha.args") \
  "^--benchmark_repetitions=5 --benchmark_report_aggregates_only=true --benchmark_format=json$"
cmp -s "$tmp/full.json" "$tmp/baseline.json"
check "--update-baseline copies the medians" 0 $?

FAKE_FACTOR=2 bash "$bench" "$tmp/build" --out "$tmp/slow.json" --baseline "$tmp/baseline.json" >"$tmp/slow.txt" 2>&1
check "a slower run still exits 0" 0 $?
expect_text "twice as slow is printed against the baseline" "$tmp/slow.txt" \
  "^regression +alpha/BM_Fit/60: 1\.94 x \(8\.5e\+06 ns -> 1\.65e\+07 ns\)$"
[[ $(grep -c 'BM_Decode' "$tmp/slow.txt") -eq 0 ]]
check "the unchanged benchmark is not printed" 0 $?

printf '#!/bin/sh\necho "bench-broken: cannot run" >&2\nexit 3\n' >"$tmp/build/bin/bench-broken"
chmod +x "$tmp/build/bin/bench-broken"
bash "$bench" "$tmp/build" --out "$tmp/broken_run.json" --baseline "$tmp/baseline.json" >"$tmp/br.txt" 2>&1
check "a failing program is a tool error" 1 $?
expect_text "it is named, with its message" "$tmp/br.txt" "bench-broken failed"
expect_text "the others are still written" "$tmp/broken_run.json" '"alpha/BM_Fit/60"'

[[ $fails -eq 0 ]] && echo "bench_script.sh: all checks passed" || echo "bench_script.sh: $fails checks failed"
exit $(( fails > 0 ))
