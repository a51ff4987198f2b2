#!/usr/bin/env bash
# Logs this project did not write, as a user meets them: the seed's Matlab `.m`
# logs (our export read back fits to the same numbers), `imucal-fit convert`, and
# CSV from spreadsheets and other loggers (';' with decimal commas, a text column,
# empty trailing columns, renamed and negated columns through --map).
# Usage: imucal_fit_foreign.sh BIN_DIR
set -uo pipefail
bin=$1
here=$(cd "$(dirname "$0")" && pwd)
source "$here/lib/common.bash"

# The numbers of a calibration JSON, in order (keys and strings removed).
numbers() { sed -E 's/"([^"\\]|\\.)*"//g' "$1" | grep -oE -- '-?[0-9][0-9.eE+-]*'; }
same_numbers() {  # same_numbers NAME A.json B.json
  if [[ -s $2 ]] && diff <(numbers "$2") <(numbers "$3") >"$tmp/numdiff" 2>&1; then
    echo "ok   $1 ($(numbers "$2" | wc -l) numbers)"
  else
    echo "FAIL $1:"; head -20 "$tmp/numdiff"; fails=$((fails + 1))
  fi
}

"$bin/imucal-synth" -o "$tmp/run.csv" --truth-out "$tmp/truth.json" --duration-s 60 --seed 5 2>/dev/null
check "synth writes a run" 0 $?
"$bin/imucal-fit" "$tmp/run.csv" -q -o "$tmp/csv.json" >/dev/null 2>&1
check "fit of the CSV" 0 $?

# Seed .m round trip: export, read back by fit directly, and by convert.
"$bin/imucal-fit" convert "$tmp/run.csv" -o "$tmp/run.m" 2>"$tmp/err.txt"
check "convert writes the .m export" 0 $?
expect_text "convert says what it wrote" "$tmp/err.txt" "^imucal-fit convert: wrote .*run\.m \([0-9]+ rows; columns t "
"$bin/imucal-fit" "$tmp/run.m" -q -o "$tmp/m.json" >/dev/null 2>&1
check "fit reads the .m log directly" 0 $?
same_numbers "the .m log fits to the same numbers" "$tmp/csv.json" "$tmp/m.json"
"$bin/imucal-fit" convert "$tmp/run.m" -o "$tmp/back.csv" -q
check "convert .m -> CSV" 0 $?
"$bin/imucal-fit" "$tmp/back.csv" -q -o "$tmp/back.json" >/dev/null 2>&1
same_numbers "and its CSV again" "$tmp/csv.json" "$tmp/back.json"
"$bin/imucal-fit" validate "$tmp/csv.json" "$tmp/run.m" >"$tmp/val.txt" 2>&1
check "validate reads the .m log" 0 $?
"$bin/imucal-fit" apply "$tmp/csv.json" "$tmp/run.m" -o "$tmp/applied.csv" -q
check "apply reads the .m log" 0 $?
"$bin/imucal-fit" mag "$tmp/run.m" -q --format json >/dev/null 2>&1
check "mag reads the .m log" 0 $?

# A European spreadsheet: ';' between fields, ',' as the decimal point, a text
# column and two empty columns at the end. Same values, so the same calibration.
awk 'BEGIN { FS = ","; OFS = ";" }
     /^#/ { print; next }
     !h { h = 1; $1 = $1; print $0 ";status;;"; next }
     { $1 = $1; gsub(/\./, ","); print $0 ";ok;;" }' "$tmp/run.csv" >"$tmp/eu.csv"
"$bin/imucal-fit" "$tmp/eu.csv" -o "$tmp/eu.json" >/dev/null 2>"$tmp/err.txt"
check "fit of the ';' spreadsheet" 0 $?
expect_text "one note names the separator" "$tmp/err.txt" \
  "^imucal-fit: note: .*eu\.csv:[0-9]+: fields separated by ';' \(a ',' inside a number is its decimal point\)$"
expect_text "one warning names the dropped columns" "$tmp/err.txt" \
  "^imucal-fit: warning: .*eu\.csv:[0-9]+: 3 columns ignored \(no name, or text where numbers belong\): column [0-9]+ \(status: \"ok\" on line [0-9]+\), column [0-9]+ \(no name\), column [0-9]+ \(no name\)$"
[[ $(grep -c "columns ignored" "$tmp/err.txt") -eq 1 ]]
check "only one warning for the columns" 0 $?
same_numbers "the spreadsheet fits to the same numbers" "$tmp/csv.json" "$tmp/eu.json"

# Another logger's names (quoted), its gyro x negated: --map makes our columns.
awk 'BEGIN { FS = OFS = "," }
     /^#/ { print; next }
     !h { h = 1; for (i = 1; i <= NF; ++i) { if ($i == "gyr1_x") gx = i; sub(/^gyr1_/, "g", $i); sub(/^acc1_/, "a", $i); $i = "\"" $i "\"" }
          print; next }
     { if ($gx != "") $gx = ($gx ~ /^-/) ? substr($gx, 2) : "-" $gx; print }' "$tmp/run.csv" >"$tmp/other.csv"
"$bin/imucal-fit" "$tmp/other.csv" -q -o "$tmp/other.json" \
  --map gyr1_x=-gx,gyr1_y=gy,gyr1_z=gz,acc1_x=ax,acc1_y=ay,acc1_z=az >/dev/null 2>"$tmp/err.txt"
check "fit with --map" 0 $?
same_numbers "--map gives the same calibration" "$tmp/csv.json" "$tmp/other.json"
"$bin/imucal-fit" convert "$tmp/other.csv" --map t=t*1000,acc1_x=ax -o - 2>/dev/null | grep -v '^#' | head -2 >"$tmp/conv.txt"
expect_text "convert --map scales t (s per ms here)" "$tmp/conv.txt" '^t,'
"$bin/imucal-fit" "$tmp/other.csv" --map gyr1_x -o "$tmp/x.json" >/dev/null 2>"$tmp/err.txt"
check "a --map without '=' is a usage error" 2 $?

# imucal's Ferraris session (another project's CSV, 102.4 Hz, m/s^2 and deg/s).
ferraris=$here/../../../shared/data/imucal-ferraris/example_ferraris_session.csv
if [[ -f $ferraris ]]; then
  "$bin/imucal-fit" convert "$ferraris" -o "$tmp/ferraris.csv" \
    --map t=n_samples/102.4,acc1_x=acc_x,acc1_y=acc_y,acc1_z=acc_z,gyr1_x=gyr_x,gyr1_y=gyr_y,gyr1_z=gyr_z 2>"$tmp/err.txt"
  check "convert the Ferraris session with --map" 0 $?
  expect_text "all its rows" "$tmp/err.txt" "\(10376 rows; columns n_samples .* t acc1_x acc1_y acc1_z gyr1_x gyr1_y gyr1_z\)"
else
  echo "skip the Ferraris session: $ferraris not found"
fi

[[ $fails -eq 0 ]] && echo "imucal_fit_foreign.sh: all checks passed" || echo "imucal_fit_foreign.sh: $fails checks failed"
exit $(( fails > 0 ))
