#!/usr/bin/env bash
# The main job, end to end, on a fresh machine: install what is missing, build,
# record a calibration run, fit it, print the parameters and their errors
# against the truth. Until the virtual gimbal drives it, the run comes from the
# synthetic generator (same physics, same sensor models).
# Usage: scripts/demo.sh [OUT_DIR]   (default: out/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh build >/dev/null
out=${1:-out/demo}
mkdir -p "$out"
bin=build/bin
"$bin/imucal-synth" -o "$out/run.csv" --truth-out "$out/truth.json" --duration-s 90 --seed 1
"$bin/imucal-fit" "$out/run.csv" -o "$out/calibration.json" --truth "$out/truth.json"
