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

# Both axes turned in that recording: no gyro reference, and the tool says why.
expect_text "both axes turning: no gyro reference, with the reason" "$tmp/enc-x.txt" \
  "warning: no rate reference \(gyr1 \(.*\): the other axis moves"

# A once-per-revolution speed ripple of the true angle (0.23 deg) on one turning axis:
# the gyro as rate reference keeps it out of the table's first harmonic (2.00 deg
# for a 2 deg error indexed by the reading); without it the table takes it (2.19 deg:
# the ripple's 0.23 deg at 0.6 rad from the error's phase).
"$bin/imucal-synth" -o "$tmp/ripple.csv" --constant-rate-deg-s 90,0 --duration-s 60 --encoder-error-deg 2 \
  --speed-ripple-deg 0.23 --no-mag --seed 4 2>/dev/null
check "constant-rate recording with a speed ripple" 0 $?
first_harmonic() { awk '/^fourier fit/{on=1; next} on && $1 == 1 {print $2; exit}' "$1"; }
"$bin/imucal-encoder" "$tmp/ripple.csv" --axis x --from-s 1 --estimator fourier --full \
  --lut-out "$tmp/ripple-gyro.csv" >"$tmp/ripple-gyro.txt" 2>"$tmp/ripple-gyro.err"
check "imucal-encoder with the gyro" 0 $?
expect_text "it says it used gyr1" "$tmp/ripple-gyro.txt" "^rate reference: gyr1 \(gyro about the turning axis"
expect_text "the table says so" "$tmp/ripple-gyro.csv" "^# rate_reference: gyr1 \(gyro about the turning axis"
"$bin/imucal-encoder" "$tmp/ripple.csv" --axis x --from-s 1 --estimator fourier --full --gyro none \
  --lut-out "$tmp/ripple-none.csv" >"$tmp/ripple-none.txt" 2>"$tmp/ripple-none.err"
check "imucal-encoder --gyro none" 0 $?
expect_text "--gyro none warns" "$tmp/ripple-none.err" \
  "warning: no rate reference \(--gyro none\): the rate is assumed constant"
expect_text "the table says none" "$tmp/ripple-none.csv" "^# rate_reference: none \(constant rate assumed\)"
with=$(first_harmonic "$tmp/ripple-gyro.txt") without=$(first_harmonic "$tmp/ripple-none.txt")
echo "     first harmonic: ${with:-none} deg with the gyro, ${without:-none} deg without (true 2.00)"
awk -v w="${with:-0}" -v n="${without:-0}" 'BEGIN{exit !(w > 1.97 && w < 2.03 && n > 2.15)}'
check "the gyro keeps the first harmonic within 0.03 deg of 2.00, without it is > 2.15" 0 $?
"$bin/imucal-encoder" "$tmp/ripple.csv" --axis x --from-s 1 --gyro gyr2 --lut-out "$tmp/x.csv" >"$tmp/g2.txt" 2>&1
check "imucal-encoder --gyro gyr2" 0 $?
expect_text "it used gyr2" "$tmp/g2.txt" "^rate reference: gyr2 "
"$bin/imucal-encoder" "$tmp/enc.csv" --axis x --from-s 2 --gyro gyr1 --lut-out "$tmp/x.csv" >/dev/null 2>"$tmp/g1.err"
check "--gyro gyr1 while the other axis turns is a data error" 1 $?
expect_text "it says why" "$tmp/g1.err" "the other axis moves [0-9.]+ deg during the run"

"$bin/imucal-fit" "$tmp/run.csv" --encoder-lut-x "$tmp/enc.csv" -q >/dev/null 2>"$tmp/bad.err"
check "a run log given as a table is a data error" 1 $?

[[ $fails -eq 0 ]] && echo "imucal_encoder.sh: all checks passed" || echo "imucal_encoder.sh: $fails checks failed"
exit $(( fails > 0 ))
