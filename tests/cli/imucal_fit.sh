#!/usr/bin/env bash
# imucal-fit as a user meets it: the main job on a synthetic run, exit codes,
# and the messages for bad input. Usage: imucal_fit.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/run.csv" --truth-out "$tmp/truth.json" --duration-s 60 --seed 4 2>"$tmp/synth.err"
check "synth writes a run" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" -o "$tmp/cal.json" --truth "$tmp/truth.json" >"$tmp/out.txt" 2>"$tmp/err.txt"
check "fit succeeds" 0 $?
expect_text "table has every fitted sensor" "$tmp/out.txt" "^gyr2 "
expect_text "table header names units" "$tmp/out.txt" "lever\[mm\].*mean_abs"
expect_text "truth comparison printed" "$tmp/out.txt" "errors against truth"
# One angle unit per table, named in its first line: the fit table deg, the truth table
# mrad, the magnetometer deg; the truth table labels the tilt as fitted, its error apart.
expect_text "fit table says its angle unit" "$tmp/out.txt" "^angles in deg; gravity .* base tilt x [-+][0-9.]+±[0-9.]+ deg"
expect_text "truth table says its angle unit" "$tmp/out.txt" "^errors against truth \(angles in mrad\)$"
expect_text "magnetometer says its angle unit" "$tmp/out.txt" "^comp \(normalised\): .*angles in deg$"
awk '/^angles in deg/ {t = 1} /^magnetometer:/ {t = 0} t && /mrad/ {bad = bad " fit:" NR}
     /^errors against truth/ {u = 1} u && /deg/ {bad = bad " truth:" NR}
     END {if (bad != "") {print "mixed units at lines" bad; exit 1}}' "$tmp/out.txt"
check "no other angle unit inside a table" 0 $?
# The synthetic tilt is (1.5, -0.8) mrad; the fitted one is the fit table's, in mrad.
awk '/^angles in deg; gravity/ {x = $10; y = $13; sub(/±.*/, "", x); sub(/±.*/, "", y); fx = x * 3.14159265358979 / 0.18; fy = y * 3.14159265358979 / 0.18}
     /^base tilt \[mrad\]: fitted/ {gsub(/[,;]/, ""); ok = ($6 - fx)^2 < 0.003^2 && ($8 - fy)^2 < 0.003^2 && $11 == "+1.500" && $13 == "-0.800" && ($16 - ($6 - $11))^2 < 1.5e-6}
     END {exit !ok}' "$tmp/out.txt"
check "truth table: fitted tilt = the fit table's, truth (1.5, -0.8) mrad, error their difference" 0 $?
expect_text "magnetometer fitted in the same run" "$tmp/out.txt" "^magnetometer: converged"
grep -q '"format": "imucal-calibration/1"' "$tmp/cal.json"
check "calibration JSON written with its format tag" 0 $?

# The magnetometer was fitted normalised (no --field-ut) and the truth is in uT: it is
# not compared (said once), rather than a ~1e6 ppm "scale error" that is the field.
[[ $(awk '/errors against truth/{on=1; next} on && $1 == "comp" && NF >= 5' "$tmp/out.txt" | wc -l) -eq 0 ]]
check "normalised magnetometer: no comparison row" 0 $?
[[ $(grep -cxF "comp: not compared: the estimate is in normalised, the truth in uT (fit with --field-ut, the truth's field strength)" "$tmp/out.txt") -eq 1 ]]
check "normalised magnetometer: said once, with what to give" 0 $?
# With the synthetic field's strength, |(20, 0, -44)| uT = 48.332 uT, comp is compared:
# its scale error under the same 1000 ppm bound as the other sensors.
"$bin/imucal-fit" "$tmp/run.csv" --truth "$tmp/truth.json" --field-ut 48.332 -q >"$tmp/out_ut.txt" 2>/dev/null
check "fit with --field-ut succeeds" 0 $?
comp=$(awk '/errors against truth/{on=1; next} on && $1 == "comp" {print $2}' "$tmp/out_ut.txt")
awk -v w="${comp:-nan}" 'BEGIN{exit !(w > 0 && w < 1000)}'
check "comp scale error with --field-ut ${comp:-missing} ppm < 1000 ppm" 0 $?
"$bin/imucal-fit" fit --help >"$tmp/fit_help.txt" 2>&1
expect_text "--sensors help names the magnetometer default" "$tmp/fit_help.txt" "the magnetometer comp, normalised"

# Accuracy through the tool, not only the library: every scale error under 1000 ppm.
worst=$(awk '/errors against truth/{on=1; next} on && NF>=5 && $1 ~ /^(acc|gyr)/ {if ($2>m) m=$2} END{print m+0}' "$tmp/out.txt")
awk -v w="$worst" 'BEGIN{exit !(w > 0 && w < 1000)}'
check "worst scale error ${worst} ppm < 1000 ppm" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" -o - --format json -q >"$tmp/stdout.json" 2>"$tmp/quiet.err"
check "-o - writes JSON to stdout" 0 $?
[[ $(grep -c '"format"' "$tmp/stdout.json") -eq 1 && ! -s "$tmp/quiet.err" ]]
check "-q keeps stderr empty, JSON printed once" 0 $?

# Options before the log start the default fit too.
"$bin/imucal-fit" -o "$tmp/cal_first.json" -q "$tmp/run.csv" >/dev/null 2>"$tmp/first.err"
check "options before the log: the fit runs" 0 $?
cmp -s "$tmp/cal.json" "$tmp/cal_first.json"
check "options before the log: the same calibration as after it" 0 $?

# A folder that does not exist is found before the fit: one line, no fit ran.
"$bin/imucal-fit" "$tmp/run.csv" -o "$tmp/no/such/cal.json" >/dev/null 2>"$tmp/nofolder.err"
check "-o into a missing folder fails" 1 $?
[[ $(cat "$tmp/nofolder.err") == "imucal-fit: $tmp/no/such/cal.json: the folder $tmp/no/such does not exist" ]]
check "-o into a missing folder: the only line names the folder, before the fit" 0 $?

"$bin/imucal-fit" --bogus-flag "$tmp/run.csv" >/dev/null 2>&1
check "unknown flag is a usage error" 2 $?
"$bin/imucal-fit" "$tmp/missing.csv" >/dev/null 2>&1
check "missing file is a usage error" 2 $?
"$bin/imucal-fit" --help >"$tmp/help.txt" 2>&1
check "--help exits 0" 0 $?
"$bin/imucal-fit" fit --help >"$tmp/help.txt" 2>&1
expect_text "--help shows examples" "$tmp/help.txt" "Examples:"
expect_text "--help documents exit codes" "$tmp/help.txt" "3  the fit ran but its result is not usable"

printf '# format: gimbal-log/1\nt,x_angle_meas,y_angle_meas,gyr1_x,gyr1_y,gyr1_z\n0,1,2,3,4,5\n0.004,1,abc,3,4,5\n0.008,1,2,3,4,5\n' >"$tmp/bad.csv"
"$bin/imucal-fit" "$tmp/bad.csv" >/dev/null 2>"$tmp/bad.err"
check "bad number is a data error" 1 $?
expect_text "bad number names file:line and column" "$tmp/bad.err" "bad.csv:4.*y_angle_meas"

head -c 2000 "$tmp/run.csv" | grep -v '^t,' >"$tmp/noheader.csv"
"$bin/imucal-fit" "$tmp/noheader.csv" >/dev/null 2>"$tmp/nh.err"
check "a log without the needed columns is a data error" 1 $?

[[ $fails -eq 0 ]] && echo "imucal_fit.sh: all checks passed" || echo "imucal_fit.sh: $fails checks failed"
exit $(( fails > 0 ))
