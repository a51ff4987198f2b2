#!/usr/bin/env bash
# The encoder table through the tools, as a lab would use it: record a
# constant-rate run, build each axis's table with imucal-encoder, and fit a
# calibration run recorded with the same (2°-error) encoders with and without
# `imucal-fit --encoder-lut-x/-y`. Usage: imucal_encoder.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"
worst_scale() {  # the largest scale error (ppm) in imucal-fit's truth table
  awk '/errors against truth/{on=1; next} on && NF>=5 && $1 ~ /^(acc|gyr)/ {if ($2>m) m=$2} END{print m+0}' "$1"
}

"$bin/imucal-synth" -o "$tmp/enc.csv" --constant-rate-deg-s 60,45 --duration-s 70 --encoder-error-deg 2 --no-mag --seed 3 2>/dev/null
check "constant-rate recording" 0 $?
for axis in x y; do
  "$bin/imucal-encoder" "$tmp/enc.csv" --axis $axis --from-s 2 --lut-out "$tmp/lut-$axis.csv" \
    --header-out "$tmp/lut_$axis.h" >"$tmp/enc-$axis.txt" 2>&1
  check "imucal-encoder --axis $axis" 0 $?
done
grep -q "int16_t" "$tmp/lut_x.h"
check "C header carries an int16_t table" 0 $?

"$bin/imucal-synth" -o "$tmp/run.csv" --truth-out "$tmp/truth.json" --encoder-error-deg 2 --no-mag --seed 3 2>/dev/null
# Self-calibration off in both: this compares the tables alone (the default fit
# would correct the encoder itself; imucal_fit_selfcal.sh checks that).
"$bin/imucal-fit" "$tmp/run.csv" --truth "$tmp/truth.json" -q --encoder-harmonics 0 >"$tmp/raw.txt" 2>&1
check "fit without tables" 0 $?
"$bin/imucal-fit" "$tmp/run.csv" --truth "$tmp/truth.json" -q --encoder-harmonics 0 \
  --encoder-lut-x "$tmp/lut-x.csv" --encoder-lut-y "$tmp/lut_y.h" >"$tmp/lut.txt" 2>&1
check "fit with tables (CSV for x, C header for y)" 0 $?
raw=$(worst_scale "$tmp/raw.txt") lut=$(worst_scale "$tmp/lut.txt")
echo "     worst scale error: ${raw} ppm without tables, ${lut} ppm with"
# A 2° once-per-rev error costs thousands of ppm; corrected, the foundation's 1000 ppm holds.
awk -v r="$raw" -v l="$lut" 'BEGIN{exit !(r > 3000 && l < 1000 && l > 0)}'
check "tables bring the worst scale error from > 3000 ppm to < 1000 ppm" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" --encoder-lut-x "$tmp/enc.csv" -q >/dev/null 2>"$tmp/bad.err"
check "a run log given as a table is a data error" 1 $?

[[ $fails -eq 0 ]] && echo "imucal_encoder.sh: all checks passed" || echo "imucal_encoder.sh: $fails checks failed"
exit $(( fails > 0 ))
