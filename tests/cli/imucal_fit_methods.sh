#!/usr/bin/env bash
# imucal-fit mag / static / noise as a user meets them: outputs, JSON fields, exit codes.
# Usage: imucal_fit_methods.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/run.csv" --truth-out "$tmp/truth.json" --duration-s 60 --seed 4 2>/dev/null
check "synth writes a run" 0 $?

"$bin/imucal-fit" mag "$tmp/run.csv" --field-ut 48.36 -o "$tmp/mag.json" >"$tmp/out.txt" 2>"$tmp/err.txt"
check "mag succeeds" 0 $?
# The synthetic field is (20, 0, -44) uT: every component within 0.1 uT.
expect_text "mag reports the field" "$tmp/err.txt" "field in W \((19\.9|20\.0)[0-9]*, -?0\.0[0-9]*, -44\.0"
expect_text "comp written in uT" "$tmp/mag.json" '"unit": "uT"'
expect_text "field vector in the JSON" "$tmp/mag.json" '"field_base"'

"$bin/imucal-fit" mag "$tmp/run.csv" --format json -q >"$tmp/norm.json" 2>/dev/null
check "mag without a field strength" 0 $?
expect_text "normalised unit" "$tmp/norm.json" '"unit": "normalised"'

"$bin/imucal-fit" fit "$tmp/run.csv" -q -o "$tmp/cal.json" >/dev/null 2>&1
"$bin/imucal-fit" mag "$tmp/run.csv" --merge "$tmp/cal.json" -q -o "$tmp/all.json" >/dev/null 2>&1
check "mag merges into a calibration" 0 $?
expect_text "merged file keeps the gyros" "$tmp/all.json" '"gyr1"'
expect_text "merged file has comp" "$tmp/all.json" '"comp"'

"$bin/imucal-fit" mag "$tmp/run.csv" --sensor gyr1 >/dev/null 2>"$tmp/err.txt"
check "mag refuses a gyro" 2 $?

"$bin/imucal-fit" noise "$tmp/run.csv" --sensors gyr1 --calibration "$tmp/cal.json" -o "$tmp/noise.json" \
  >"$tmp/out.txt" 2>/dev/null
check "noise succeeds" 0 $?
expect_text "noise block written" "$tmp/noise.json" '"noise_density"'
expect_text "ADEV table printed" "$tmp/out.txt" "tau_s"

# Static: too few poses in a gimbal run → the fit is not usable (3), nothing written.
"$bin/imucal-fit" static "$tmp/run.csv" --init-rest-s 5 -o "$tmp/static.json" >/dev/null 2>"$tmp/err.txt"
check "static on a turning run is not usable" 3 $?
[[ ! -e "$tmp/static.json" ]]
check "nothing written when not usable" 0 $?

"$bin/imucal-fit" static "$tmp/run.csv" "$tmp/run.csv" "$tmp/run.csv" >/dev/null 2>&1
check "static refuses three inputs" 2 $?

if [[ $fails -ne 0 ]]; then echo "$fails check(s) failed"; exit 1; fi
echo "all checks passed"
