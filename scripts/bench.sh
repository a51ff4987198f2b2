#!/usr/bin/env bash
# Runs every benchmark, writes the medians to a JSON file and compares them with the
# committed bench/baseline.json: every change above 20 % is printed (regressions and
# improvements, with the ratio). It informs, it never fails: exit 0 except when a
# benchmark program or this script fails (1) or on a usage error (2).
#
#   scripts/bench.sh [BUILD_DIR] [--out FILE] [--quick] [--update-baseline] [--baseline FILE]
#   scripts/bench.sh --compare CURRENT.json BASELINE.json     (only the comparison)
#
# - every Google Benchmark program BUILD_DIR/bin/bench-* (default build/), with
#   --benchmark_repetitions=5 --benchmark_report_aggregates_only=true: the median CPU
#   time of each benchmark, in ns, keyed "PROGRAM/BENCHMARK" (bench-fit's
#   BM_FitAffine/600 is "fit/BM_FitAffine/600");
# - bench/fit_process.sh when hyperfine is installed ("fit_process/NAME_wall": the
#   median wall time of the whole imucal-fit process) and bench/python_bench.py when
#   BUILD_DIR/python holds the package ("python/NAME_wall"): wall times, not CPU;
# - --quick: 3 repetitions, --benchmark_min_time=0.01, the 5-minute soak only and a 1 s
#   control loop: a smoke test of the programs and of this script (its figures are
#   not comparable with the baseline's: do not --update-baseline from them);
# - --out FILE: where the medians go (default BUILD_DIR/bench-results.json);
# - --update-baseline: also copy them to the baseline (commit it with why);
# - --baseline FILE: compare with (and update) FILE instead of bench/baseline.json.
#
# The machine is shared: run when `uptime` shows a low load, and say which in the commit
# that changes the baseline.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
threshold=0.20

compare() {  # compare CURRENT BASELINE: print each change above the threshold
  python3 - "$1" "$2" "$threshold" <<'EOF'
import json, sys
cur_path, base_path, thr = sys.argv[1], sys.argv[2], float(sys.argv[3])
try:
    cur = json.load(open(cur_path))
    base = json.load(open(base_path))
except (OSError, ValueError) as e:
    sys.exit(f"bench.sh: {e}")
for name, d in (("current", cur), ("baseline", base)):
    if not isinstance(d, dict) or not all(isinstance(v, (int, float)) and v > 0 for v in d.values()):
        sys.exit(f"bench.sh: the {name} file is not {{name: median_ns > 0}}")
changes = 0
for k in sorted(set(cur) & set(base)):
    r = cur[k] / base[k]
    if r > 1 + thr:
        print(f"regression   {k}: {r:.2f} x ({base[k]:.4g} ns -> {cur[k]:.4g} ns)")
        changes += 1
    elif r < 1 - thr:
        print(f"improvement  {k}: {r:.2f} x ({base[k]:.4g} ns -> {cur[k]:.4g} ns)")
        changes += 1
for k in sorted(set(cur) - set(base)):
    print(f"new          {k}: {cur[k]:.4g} ns (not in the baseline)")
for k in sorted(set(base) - set(cur)):
    print(f"missing      {k}: in the baseline ({base[k]:.4g} ns), not measured")
common = len(set(cur) & set(base))
print(f"bench.sh: {common} benchmarks compared, {changes} changed by more than {thr:.0%}")
EOF
}

build=$src/build out="" quick=0 update=0 baseline=$src/bench/baseline.json
if [[ ${1:-} == --compare ]]; then
  [[ $# -eq 3 ]] || { echo "usage: bench.sh --compare CURRENT.json BASELINE.json" >&2; exit 2; }
  compare "$2" "$3"
  exit
fi
while [[ $# -gt 0 ]]; do
  case $1 in
    --out) [[ $# -ge 2 ]] || { echo "bench.sh: --out needs a file" >&2; exit 2; }; out=$2; shift ;;
    --baseline) [[ $# -ge 2 ]] || { echo "bench.sh: --baseline needs a file" >&2; exit 2; }; baseline=$2; shift ;;
    --quick) quick=1 ;;
    --update-baseline) update=1 ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "bench.sh: unknown option $1" >&2; exit 2 ;;
    *) build=$1 ;;
  esac
  shift
done
[[ -n $out ]] || out=$build/bench-results.json
shopt -s nullglob
benches=("$build"/bin/bench-*)
[[ ${#benches[@]} -gt 0 ]] || { echo "bench.sh: no bench-* in $build/bin (build with GIMBALCAL_BUILD_BENCHMARKS=ON)" >&2; exit 1; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
reps=5 extra=()
[[ $quick -eq 1 ]] && reps=3 extra=(--benchmark_min_time=0.01)
failed=0
for b in "${benches[@]}"; do
  name=${b##*/bench-}
  args=("--benchmark_repetitions=$reps" --benchmark_report_aggregates_only=true --benchmark_format=json "${extra[@]}")
  if [[ $quick -eq 1 ]]; then
    case $name in
      soak) args+=(--benchmark_filter=/5) ;;
      control_loop) args+=(--duration-s=1) ;;
    esac
  fi
  start=$SECONDS
  if "$b" "${args[@]}" >"$tmp/$name.json" 2>"$tmp/$name.err"; then
    echo "bench.sh: bench-$name done in $((SECONDS - start)) s" >&2
  else
    echo "bench.sh: bench-$name failed:" >&2
    sed 's/^/  /' "$tmp/$name.err" >&2
    failed=1
  fi
done

if [[ ! -x $build/bin/imucal-fit || ! -x $build/bin/imucal-synth ]]; then
  echo "bench.sh: imucal-fit or imucal-synth not built: bench/fit_process.sh skipped" >&2
elif command -v hyperfine >/dev/null; then
  runs=5
  [[ $quick -eq 1 ]] && runs=2
  if bash "$src/bench/fit_process.sh" "$build/bin" "$runs" >"$tmp/fit_process.txt" 2>"$tmp/fit_process.err"; then
    echo "bench.sh: fit_process.sh done" >&2
  else
    echo "bench.sh: bench/fit_process.sh failed:" >&2; sed 's/^/  /' "$tmp/fit_process.err" >&2; failed=1
  fi
else
  echo "bench.sh: hyperfine is not installed: bench/fit_process.sh skipped" >&2
fi
if [[ -d $build/python/gimbalcal ]]; then
  repeats=15
  [[ $quick -eq 1 ]] && repeats=3
  if PYTHONPATH=$build/python /usr/bin/python3 "$src/bench/python_bench.py" --repeats "$repeats" \
    >"$tmp/python.txt" 2>"$tmp/python.err"; then
    echo "bench.sh: python_bench.py done" >&2
  else
    echo "bench.sh: bench/python_bench.py failed:" >&2; sed 's/^/  /' "$tmp/python.err" >&2; failed=1
  fi
else
  echo "bench.sh: no Python package in $build/python: bench/python_bench.py skipped" >&2
fi

# The medians, one JSON object sorted by name.
python3 - "$tmp" "$out" <<'EOF'
import glob, json, os, re, sys
tmp, out = sys.argv[1], sys.argv[2]
to_ns = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
medians = {}
for path in sorted(glob.glob(os.path.join(tmp, "*.json"))):
    prog = os.path.basename(path)[:-5]
    try:
        runs = json.load(open(path)).get("benchmarks", [])
    except ValueError:
        continue  # the program failed: said above
    for r in runs:
        if r.get("aggregate_name") != "median" or r.get("error_occurred"):
            continue
        medians[f"{prog}/{r['run_name']}"] = r["cpu_time"] * to_ns[r.get("time_unit", "ns")]
# fit_process.sh: "default  median 1.234 s (min …"; python_bench.py: "NAME: median 12.3 ms".
if os.path.exists(os.path.join(tmp, "fit_process.txt")):
    for line in open(os.path.join(tmp, "fit_process.txt")):
        m = re.match(r"(\S+)\s+median ([0-9.]+) s", line)
        if m:
            medians[f"fit_process/{m.group(1)}_wall"] = float(m.group(2)) * 1e9
if os.path.exists(os.path.join(tmp, "python.txt")):
    names = {"Corrector.apply": "corrector_apply_1e6", "read_run_log 10 min (": "read_run_log_cpp",
             "read_run_log 10 min,": "read_run_log_gimbalcal"}
    for line in open(os.path.join(tmp, "python.txt")):
        m = re.search(r"median +([0-9.]+) ms", line)
        for prefix, key in names.items():
            if m and line.startswith(prefix):
                medians[f"python/{key}_wall"] = float(m.group(1)) * 1e6
if not medians:
    sys.exit("bench.sh: no benchmark result")
with open(out, "w") as f:
    json.dump(dict(sorted(medians.items())), f, indent=1)
    f.write("\n")
print(f"bench.sh: {len(medians)} medians written to {out}", file=sys.stderr)
EOF

if [[ -f $baseline ]]; then
  compare "$out" "$baseline" || failed=1
else
  echo "bench.sh: no baseline $baseline to compare with" >&2
fi
if [[ $update -eq 1 ]]; then
  if [[ $quick -eq 1 ]]; then
    echo "bench.sh: --quick figures are not a baseline; $baseline left as it is" >&2
  else
    cp "$out" "$baseline"
    echo "bench.sh: $baseline updated (commit it and say why, with the load of the machine)" >&2
  fi
fi
exit $failed
