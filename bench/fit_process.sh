#!/usr/bin/env bash
# Whole-process time of the default fit, from CSV: a 10-minute 250 Hz synthetic run
# with a 2 deg encoder error (generated once, not timed), fitted by imucal-fit on one
# core (taskset). Prints hyperfine's medians for the default (automatic encoder
# self-calibration, time offset, tilt, stddev, magnetometer), K forced to 3, and off.
# Usage: bench/fit_process.sh [BIN_DIR] [RUNS]
set -euo pipefail
bin=${1:-build/bin}
runs=${2:-5}
command -v hyperfine >/dev/null || { echo "fit_process.sh: needs hyperfine (apt-get install hyperfine)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin/imucal-synth" -o "$tmp/run.csv" --duration-s 600 --seed 7 --encoder-error-deg 2 2>/dev/null
echo "log: $(wc -l <"$tmp/run.csv") lines, $(($(stat -c %s "$tmp/run.csv") / 1000000)) MB"
one_core=()
command -v taskset >/dev/null && one_core=(taskset -c 0)
hyperfine --runs "$runs" --warmup 1 --style basic --export-json "$tmp/h.json" \
  -n default "${one_core[*]} $bin/imucal-fit $tmp/run.csv -o $tmp/cal.json -q" \
  -n "K=3" "${one_core[*]} $bin/imucal-fit $tmp/run.csv --encoder-harmonics 3 -o $tmp/cal3.json -q" \
  -n "off" "${one_core[*]} $bin/imucal-fit $tmp/run.csv --encoder-harmonics 0 -o $tmp/cal0.json -q" >/dev/null
python3 - "$tmp/h.json" <<'EOF'
import json, sys
for r in json.load(open(sys.argv[1]))["results"]:
    print(f"{r['command']:<8} median {r['median']:.3f} s (min {r['min']:.3f}, max {r['max']:.3f}; user {r['user']:.3f} s)")
EOF
