#!/usr/bin/env bash
# imucal-fit's optional model terms: --gyro-gsens and --size-effect reach the table
# and the JSON, and validate reads them back; --temperature on logs at one
# temperature is refused with a reason. Usage: imucal_fit_terms.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/run.csv" --duration-s 20 --seed 5 2>"$tmp/synth.err"
check "synth writes a run" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" --gyro-gsens --size-effect -o "$tmp/cal.json" -q >"$tmp/out.txt"
check "fit with the terms succeeds" 0 $?
expect_text "g-sensitivity printed in deg/s/g" "$tmp/out.txt" "^gyr1 g-sensitivity G \[deg/s/g\]"
expect_text "size effect printed in mm" "$tmp/out.txt" "^acc2 size effect"
grep -q '"g_sensitivity": ' "$tmp/cal.json" && grep -q '"size_effect_m": ' "$tmp/cal.json"
check "JSON has g_sensitivity and size_effect_m" 0 $?

"$bin/imucal-fit" validate "$tmp/cal.json" "$tmp/run.csv" >"$tmp/val.txt" 2>"$tmp/val.err"
check "validate reads the terms" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" --temperature -q >/dev/null 2>"$tmp/temp.err"
check "--temperature on one temperature is a data error" 1 $?
expect_text "the refusal says why" "$tmp/temp.err" "several temperatures"

"$bin/imucal-fit" "$tmp/run.csv" --temperature --temp-degree 4 >/dev/null 2>&1
check "--temp-degree beyond 3 is a usage error" 2 $?

[[ $fails -eq 0 ]] && echo "imucal_fit_terms.sh: all checks passed" || echo "imucal_fit_terms.sh: $fails checks failed"
exit $(( fails > 0 ))
