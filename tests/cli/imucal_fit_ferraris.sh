#!/usr/bin/env bash
# imucal-fit ferraris on imucal's own example session (tests/data/imucal-ferraris):
# the calibration applied by `imucal-fit apply` reproduces imucal's calibrated rows
# (ferraris_example.csv, deg/s → our rad/s) to 1e-9 relative; export --to imucal and
# imucal's JSON as apply's input; labels and automatic sections.
# Usage: imucal_fit_ferraris.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"
data=$(cd "$(dirname "$0")/../data/imucal-ferraris" && pwd)
session=$data/example_ferraris_session.csv

# Our calibrated rows against imucal's: every value of the first 50 rows within 1e-9 relative.
# compare OURS.csv: ours has n, acc x y z (m/s^2), gyr x y z (rad/s); imucal's n, gyr (deg/s), acc.
compare() {
  awk -F, -v pi=3.14159265358979323846 '
    NR == FNR { if (FNR > 1) for (i = 2; i <= 7; i++) e[FNR, i] = $i; next }
    FNR > 1 && FNR <= 51 {
      for (i = 0; i < 3; i++) {
        d[1] = $(2 + i) - e[FNR, 5 + i]; w[1] = e[FNR, 5 + i]
        d[2] = $(5 + i) * 180 / pi - e[FNR, 2 + i]; w[2] = e[FNR, 2 + i]
        for (k = 1; k <= 2; k++) {
          r = (d[k] < 0 ? -d[k] : d[k]) / (w[k] < 0 ? -w[k] : w[k])
          if (r > worst) worst = r
        }
      }
      rows++
    }
    END { printf "rows %d worst relative difference %.3g\n", rows, worst; exit !(rows == 50 && worst <= 1e-9) }
  ' "$data/ferraris_example.csv" "$1"
}

"$bin/imucal-fit" ferraris "$session" --sections "$data/example_ferraris_session_list.json" --rate-hz 102.4 \
  -o "$tmp/cal.json" --imucal-output "$tmp/imucal.json" >"$tmp/out.txt" 2>"$tmp/err.txt"
check "ferraris with imucal's section list" 0 $?
expect_text "the report lists the turns" "$tmp/out.txt" "x_rot  \[6770, 7093\)  angle -370\.05"
expect_text "the gyro in rad/s" "$tmp/cal.json" '"unit": "rad/s"'
expect_text "the raw unit stated" "$tmp/cal.json" '"raw_unit": "deg/s"'
expect_text "imucal's form next to ours" "$tmp/cal.json" '"imucal_form"'
expect_text "the g-sensitivity term" "$tmp/cal.json" '"g_sensitivity"'

"$bin/imucal-fit" apply "$tmp/cal.json" "$session" --rate-hz 102.4 -o "$tmp/applied.csv" 2>"$tmp/err.txt"
check "apply to the session" 0 $?
expect_text "apply's columns" "$tmp/applied.csv" "^n_samples,acc1_x_m_s2,acc1_y_m_s2,acc1_z_m_s2,gyr1_x_rad_s,gyr1_y_rad_s,gyr1_z_rad_s$"
compare "$tmp/applied.csv" >"$tmp/cmp.txt"
check "apply reproduces imucal's output to 1e-9" 0 $?
cat "$tmp/cmp.txt"

# imucal's JSON (ours written by --imucal-output, and export --to imucal) as apply's input.
"$bin/imucal-fit" export "$tmp/cal.json" --to imucal -o "$tmp/exported.json" 2>/dev/null
check "export --to imucal" 0 $?
cmp -s "$tmp/exported.json" "$tmp/imucal.json"
check "export writes what --imucal-output wrote" 0 $?
expect_text "imucal's cal_type" "$tmp/exported.json" '"cal_type": "Ferraris"'
expect_text "imucal's format version" "$tmp/exported.json" '"_format_version": "2.0.0"'
"$bin/imucal-fit" apply "$tmp/exported.json" "$session" --rate-hz 102.4 -o "$tmp/applied2.csv" 2>"$tmp/err.txt"
check "apply reads imucal's JSON" 0 $?
expect_text "with a note on the conversion" "$tmp/err.txt" "note: imucal Ferraris calibration converted"
compare "$tmp/applied2.csv" >/dev/null
check "imucal's JSON applied reproduces imucal's output to 1e-9" 0 $?

# Only a Ferraris calibration has an imucal form.
"$bin/imucal-fit" export "$(dirname "$0")/../data/sample_calibration.json" --to imucal >/dev/null 2>"$tmp/err.txt"
check "export --to imucal refuses another calibration" 1 $?
expect_text "saying why" "$tmp/err.txt" "export to imucal: the calibration has no imucal form"

# validate reads imucal's JSON too (a gimbal run of another IMU: only that it is read and applied).
"$bin/imucal-synth" -o "$tmp/run.csv" --duration-s 10 --seed 5 2>/dev/null
"$bin/imucal-fit" validate "$tmp/exported.json" "$tmp/run.csv" >"$tmp/out.txt" 2>"$tmp/err.txt"
check "validate reads imucal's JSON" 0 $?
expect_text "validate notes the conversion" "$tmp/err.txt" "note: imucal Ferraris calibration converted"
expect_text "validate compares the gyro in rad/s" "$tmp/out.txt" "^gyr1 +x .* rad/s"

# A label column (imucal's `part`) gives the same calibration as the section list.
awk -F, -v OFS=, 'NR == 1 { print $0, "part"; next }
  { n = $1; p = "" }
  n >= 540 && n < 1271 { p = "x_p" } n >= 1620 && n < 2361 { p = "x_a" } n >= 2814 && n < 3298 { p = "y_p" }
  n >= 3740 && n < 4152 { p = "y_a" } n >= 4522 && n < 4975 { p = "z_p" } n >= 5376 && n < 5983 { p = "z_a" }
  n >= 6770 && n < 7093 { p = "x_rot" } n >= 8081 && n < 8405 { p = "y_rot" } n >= 9205 && n < 9512 { p = "z_rot" }
  { print $0, p }' "$session" >"$tmp/labelled.csv"
"$bin/imucal-fit" ferraris "$tmp/labelled.csv" --rate-hz 102.4 --format json -q >"$tmp/cal_labels.json"
check "ferraris with a label column" 0 $?
cmp -s <(grep -v '"label\|sections' "$tmp/cal_labels.json") <(grep -v '"label\|sections' "$tmp/cal.json")
check "labels give the section list's calibration" 0 $?

# Found automatically: what was found is printed, and the calibration is usable.
"$bin/imucal-fit" ferraris "$session" --rate-hz 102.4 -o "$tmp/cal_auto.json" >/dev/null 2>"$tmp/err.txt"
check "ferraris finds the sections" 0 $?
expect_text "it says what it found" "$tmp/err.txt" "z_rot  samples \[[0-9]+, [0-9]+\) \([0-9.]+ s\), angle 359\.[0-9] deg about z"
expect_text "and that it found them" "$tmp/err.txt" "sections: found automatically"

# A table without a header: --columns t,ax,ay,az,gx,gy,gz (here imucal's order).
tail -n +2 "$session" >"$tmp/headerless.csv"
"$bin/imucal-fit" ferraris "$tmp/headerless.csv" --columns 0,4,5,6,1,2,3 --rate-hz 102.4 \
  --sections "$data/example_ferraris_session_list.json" -q -o "$tmp/cal_hl.json" >/dev/null
check "ferraris on a headerless table with --columns" 0 $?
"$bin/imucal-fit" apply "$tmp/cal_hl.json" "$tmp/headerless.csv" --columns 0,4,5,6,1,2,3 --rate-hz 102.4 -q \
  -o "$tmp/applied_hl.csv"
check "apply on it" 0 $?
cmp -s <(tail -n +2 "$tmp/applied_hl.csv") <(tail -n +2 "$tmp/applied.csv")
check "the same numbers as with the header" 0 $?

# Other separators and column orders: ';' with decimal commas (a spreadsheet's), tabs, and
# the columns reordered give the section list's calibration, and say how the file was read.
sed -e 's/,/;/g' -e 's/\([0-9]\)\.\([0-9]\)/\1,\2/g' "$session" >"$tmp/semi.csv"
tr ',' '\t' <"$session" >"$tmp/tab.tsv"
awk -F, -v OFS=, '{ print $5, $1, $3, $2, $7, $4, $6 }' "$session" >"$tmp/reordered.csv"
awk -F, -v OFS=, '{ print $5, $3, $2, $7, $4, $6 }' "$session" >"$tmp/no_index.csv"  # the row number is the index
for f in semi.csv tab.tsv reordered.csv no_index.csv; do
  "$bin/imucal-fit" ferraris "$tmp/$f" --sections "$data/example_ferraris_session_list.json" --rate-hz 102.4 \
    --format json >"$tmp/cal_$f.json" 2>"$tmp/err_$f.txt"
  check "ferraris reads $f" 0 $?
  cmp -s <(grep -v '"label\|sections' "$tmp/cal_$f.json") <(grep -v '"label\|sections' "$tmp/cal.json")
  check "$f gives the same calibration" 0 $?
done
expect_text "the separator is named" "$tmp/err_semi.csv.txt" "note: fields separated by ';' \(a ',' inside a number is its decimal point\)"
expect_text "tabs too" "$tmp/err_tab.tsv.txt" "note: fields separated by tabs"
"$bin/imucal-fit" apply "$tmp/cal.json" "$tmp/semi.csv" --rate-hz 102.4 -q -o "$tmp/applied_semi.csv"
check "apply on the ';' table" 0 $?
cmp -s "$tmp/applied_semi.csv" "$tmp/applied.csv"
check "the same rows as from the ',' table" 0 $?

# Without a t column and without --rate-hz: refused, naming the option.
"$bin/imucal-fit" ferraris "$session" --sections "$data/example_ferraris_session_list.json" -o "$tmp/x.json" 2>"$tmp/err.txt"
check "no t column and no rate" 1 $?
expect_text "names --rate-hz" "$tmp/err.txt" "no t column: give the sampling rate \(--rate-hz\) for the sample index 'n_samples'"

if [[ $fails -ne 0 ]]; then echo "$fails check(s) failed"; exit 1; fi
echo "all checks passed"
