#!/usr/bin/env bash
# imucal-fit with encoder self-calibration and the magnetometer in one fit: the
# tables it writes read back as inputs, and one JSON carries every sensor.
# Usage: imucal_fit_selfcal.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/run.csv" --truth-out "$tmp/truth.json" --duration-s 40 --seed 7 \
  --encoder-error-deg 2 2>/dev/null
check "synth writes a run with a 2 deg encoder error" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" --encoder-harmonics 2 --encoder-lut-out-x "$tmp/lut-x.csv" \
  --encoder-lut-out-y "$tmp/lut_y.h" --field-ut 48.33 -o "$tmp/cal.json" >"$tmp/out.txt" 2>"$tmp/err.txt"
check "fit with self-calibration and the magnetometer" 0 $?
expect_text "harmonics table printed" "$tmp/out.txt" "^servo x +1 +2\.0"
expect_text "magnetometer report printed" "$tmp/out.txt" "^magnetometer: converged"
expect_text "CSV table written" "$tmp/lut-x.csv" "^# format: encoder-lut/1"
expect_text "firmware header written" "$tmp/lut_y.h" "static const int16_t encoder_lut_y\[ENCODER_LUT_Y_SIZE\]"
expect_text "one JSON: gyros" "$tmp/cal.json" '"gyr1"'
expect_text "one JSON: comp in uT" "$tmp/cal.json" '"unit": "uT"'
expect_text "harmonics in the JSON" "$tmp/cal.json" '"encoder_harmonics"'

# The fit's tables as inputs: what is left is a small residual error.
"$bin/imucal-fit" "$tmp/run.csv" --encoder-lut-x "$tmp/lut-x.csv" --encoder-lut-y "$tmp/lut_y.h" \
  --encoder-harmonics 2 -q >"$tmp/out2.txt" 2>&1
check "fit with its own tables" 0 $?
expect_text "residual first harmonic below 0.05 deg" "$tmp/out2.txt" "^servo x +1 +0\.0[0-4]"

"$bin/imucal-fit" "$tmp/run.csv" --encoder-harmonics 0 --encoder-lut-out-x "$tmp/no.csv" >/dev/null 2>&1
check "a table output with the self-calibration off is a usage error" 2 $?

"$bin/imucal-fit" "$tmp/run.csv" --encoder-harmonics three >/dev/null 2>&1
check "--encoder-harmonics takes auto or a number" 2 $?

# Default options: the self-calibration is on, K chosen from the data and printed.
"$bin/imucal-fit" "$tmp/run.csv" -o "$tmp/auto.json" >"$tmp/auto.txt" 2>"$tmp/auto_err.txt"
check "default fit of a run with a 2 deg encoder error" 0 $?
expect_text "the chosen K is printed" "$tmp/auto.txt" "^encoder self-calibration: K = [1-8] chosen automatically for servo x and y"
expect_text "each harmonic with its sigma" "$tmp/auto.txt" "^servo y +1 +[0-9.]+ +0\.0"
expect_text "the choice in the JSON" "$tmp/auto.json" '"encoder_harmonics_selection"'

# validate and apply use the stored correction: on a second run of the same IMU the
# self-calibrated calibration scores better with it than without it.
"$bin/imucal-synth" -o "$tmp/run2.csv" --duration-s 40 --seed 8 --truth-seed 7 --encoder-error-deg 2 2>/dev/null
gyro_rms() { sed -n 's/.*"gyr1": {[^}]*"rms": \[\([^],]*\).*/\1/p' "$1"; }
"$bin/imucal-fit" validate "$tmp/auto.json" "$tmp/run2.csv" --format json >"$tmp/v_with.json" 2>/dev/null
check "validate with the encoder correction" 0 $?
"$bin/imucal-fit" validate "$tmp/auto.json" "$tmp/run2.csv" --format json --no-encoder-correction \
  >"$tmp/v_without.json" 2>/dev/null
check "validate without it" 0 $?
awk -v a="$(gyro_rms "$tmp/v_with.json")" -v b="$(gyro_rms "$tmp/v_without.json")" 'BEGIN { exit !(a > 0 && a < 0.8 * b) }'
check "the encoder correction lowers gyr1's validation error ($(gyro_rms "$tmp/v_with.json") < 0.8 x $(gyro_rms "$tmp/v_without.json") rad/s)" 0 $?
"$bin/imucal-fit" apply "$tmp/auto.json" "$tmp/run2.csv" -o "$tmp/applied.csv" -q
check "apply with the encoder correction" 0 $?

if [[ $fails -ne 0 ]]; then echo "$fails check(s) failed"; exit 1; fi
echo "all checks passed"
