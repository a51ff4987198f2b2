#!/usr/bin/env bash
# imucal-fit's engine options, validate and apply as a user meets them: a fit with
# tau and the seed models, validation on a second run of the same IMU, calibrated
# signals written next to the references. Usage: imucal_validate.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/a.csv" --truth-out "$tmp/truth.json" --duration-s 40 --seed 3 --time-offset-ms 3 --no-mag 2>/dev/null
check "synth run A" 0 $?
"$bin/imucal-synth" -o "$tmp/b.csv" --duration-s 30 --seed 9 --truth-seed 3 --time-offset-ms 3 --no-mag 2>/dev/null
check "synth run B of the same IMU" 0 $?

"$bin/imucal-fit" "$tmp/a.csv" -o "$tmp/cal.json" --loss huber >"$tmp/fit.txt" 2>"$tmp/fit.err"
check "fit with tau and Huber loss" 0 $?
expect_text "table shows tau with its sigma" "$tmp/fit.txt" "^time offset \(log 1\) \+(2\.[789]|3\.[012])[0-9]*±"
expect_text "table shows scale sigma in ppm" "$tmp/fit.txt" "±\[ppm\]"
grep -q '"stddev"' "$tmp/cal.json"
check "JSON carries stddev" 0 $?
tau=$(grep -m1 '"time_offset_s"' "$tmp/cal.json" | sed -E 's/.*: ([-0-9.e]+).*/\1/')
awk -v t="$tau" 'BEGIN{exit !(t > 0.0027 && t < 0.0033)}'
check "time_offset_s $tau within 0.3 ms of 3 ms" 0 $?

"$bin/imucal-fit" "$tmp/a.csv" --model seed2 -q >"$tmp/seed.txt"
check "seed2 model" 0 $?
expect_text "seed2 named in the table" "$tmp/seed.txt" "seed2"
"$bin/imucal-fit" "$tmp/a.csv" "$tmp/b.csv" --model best -q >"$tmp/best.txt"
check "two logs, best model" 0 $?
expect_text "comparison table marks a choice" "$tmp/best.txt" "<- chosen"
expect_text "one time offset per log" "$tmp/best.txt" "time offset \(log 2\)"

"$bin/imucal-fit" validate "$tmp/cal.json" "$tmp/b.csv" --fit-run "$tmp/a.csv" >"$tmp/val.txt" 2>"$tmp/val.err"
check "validate on run B" 0 $?
expect_text "validation table" "$tmp/val.txt" "^validation run .*b.csv"
expect_text "fit-run table" "$tmp/val.txt" "^fit run .*a.csv"
# Gyro errors on an independent run are at the noise level (< 0.03 rad/s mean abs).
worst=$(awk '/^validation run/{on=1} /^fit run/{on=0} on && /rad\/s/ {v=$(NF-3); if (v>m) m=v} END{print m+0}' "$tmp/val.txt")
awk -v w="$worst" 'BEGIN{exit !(w > 0 && w < 0.03)}'
check "worst gyro mean abs error $worst rad/s < 0.03" 0 $?
"$bin/imucal-fit" validate "$tmp/cal.json" "$tmp/b.csv" --format json >"$tmp/val.json"
expect_text "json validation" "$tmp/val.json" '"schema_version": 1, "validation": \{"acc1"'

"$bin/imucal-fit" apply "$tmp/cal.json" "$tmp/b.csv" -o "$tmp/out.csv" -q
check "apply" 0 $?
expect_text "calibrated and reference columns" "$tmp/out.csv" "gyr1_x_rad_s,gyr1_ref_x_rad_s"
rows=$(grep -vc '^#' "$tmp/out.csv")
[[ $rows -gt 7000 ]]
check "apply writes every row ($rows)" 0 $?

"$bin/imucal-fit" validate "$tmp/cal.json" >/dev/null 2>&1
check "validate without a run is a usage error" 2 $?
"$bin/imucal-fit" "$tmp/a.csv" --model cubic >/dev/null 2>&1
check "unknown model is a usage error" 2 $?
"$bin/imucal-fit" validate "$tmp/a.csv" "$tmp/b.csv" >/dev/null 2>"$tmp/bad.err"
check "a CSV as calibration is a data error" 1 $?

[[ $fails -eq 0 ]] && echo "imucal_validate.sh: all checks passed" || echo "imucal_validate.sh: $fails checks failed"
exit $(( fails > 0 ))
