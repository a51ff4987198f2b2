#!/usr/bin/env bash
# gimbal-ctl identify on the in-process virtual gimbal: the identified rate-loop
# bandwidth and delay within 5 % of the sim's truth (the same model fitted to the
# linearised servo's exact response, gimbal::sim_rate_loop_response), the
# acceleration limit from the saturating level, the Bode report; then run --check
# with the result: the recommended profile passes, a profile with too steep ramps is
# flagged with FILE:LINE. Usage: gimbal_identify.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
src=$here/../..
source "$here/lib/common.bash"
ctl=$bin/gimbal-ctl
export XDG_CONFIG_HOME=$tmp/config GIMBAL_LOCK_DIR=$tmp

"$ctl" -d sim identify --servo y -o "$tmp/ident.json" --report "$tmp/report" 2>"$tmp/ident.err"
check "identify on the sim succeeds" 0 $?
expect_text "identify says the bandwidth" "$tmp/ident.err" "servo y: bandwidth [0-9.]+ \+- [0-9.]+ Hz"
/usr/bin/python3 - "$tmp/ident.json" >"$tmp/cmp.txt" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
a = j["axes"]["y"]; t = a["sim_truth"]
rows = [("bandwidth_hz", a["bandwidth_hz"], t["bandwidth_hz"], 0.05),
        ("bandwidth_hz vs the exact -3 dB", a["bandwidth_hz"], t["bandwidth_exact_hz"], 0.05),
        ("delay_s", a["delay_s"], t["delay_s"], 0.05),
        ("accel_limit_rad_s2", a["accel_limit_rad_s2"] or 0.0, t["accel_limit_rad_s2"], 0.10)]
ok = True
for name, got, want, tol in rows:
    err = abs(got - want) / abs(want)
    good = err <= tol
    ok &= good
    print(f"{'ok  ' if good else 'FAIL'} {name}: {got:.6g} vs truth {want:.6g} ({100*err:.2f} %, tolerance {100*tol:.0f} %)")
keys = ["bandwidth_sigma_hz", "delay_sigma_s", "gain_sigma"] + (["damping_sigma"] if a["order"] == 2 else [])
for k in keys:
    if not (a[k] or 0) > 0: ok = False; print(f"FAIL {k} is not positive")
sat = [l["saturated"] for l in a["levels"]]
if sat != [False, False, True]: ok = False; print(f"FAIL saturation per level {sat}, expected only the last")
sys.exit(0 if ok else 1)
PY
check "identified values within tolerance of the sim truth" 0 $?
cat "$tmp/cmp.txt"
[[ -s $tmp/report/index.html && -s $tmp/report/bode_y.gp && -s $tmp/report/bode_y_level1.dat ]]
check "the report folder has index.html, the script and the data" 0 $?
if command -v gnuplot >/dev/null; then
  [[ -s $tmp/report/bode_y.svg && -s $tmp/report/bode_y.png ]]
  check "gnuplot rendered the Bode figure" 0 $?
fi

"$ctl" run --check "$src/examples/profiles/calibration.txt" --ident "$tmp/ident.json" >"$tmp/rec.txt" 2>"$tmp/rec.err"
check "the recommended profile passes the check with the identified servo" 0 $?
expect_text "and says so" "$tmp/rec.txt" "the servos can follow every row"
expect_text "servo x falls back to the datasheet" "$tmp/rec.err" "no servo x identified"
printf 'PERIODIC\n# a fast reversal\n1 rate 0 rate 0 1\n2 rate 0 rate 150 0.05\n3 rate 0 rate -150 2\n' >"$tmp/steep.txt"
"$ctl" run --check "$tmp/steep.txt" --ident "$tmp/ident.json" >"$tmp/steep.out" 2>"$tmp/steep.err"
check "a profile with ramps over the acceleration limit is flagged" 1 $?
expect_text "the flagged row is named with its line" "$tmp/steep.out" "steep.txt:4: servo y, row 2: ramp 3000 deg/s\^2 \(150.0 deg/s in 0.05 s\) exceeds the acceleration limit of [0-9]+ deg/s\^2"
check "only row 2 is flagged (row 3 reverses at 150 deg/s^2)" 1 "$(grep -c 'servo' "$tmp/steep.out")"
"$ctl" run --check "$tmp/steep.txt" >"$tmp/sheet.out" 2>"$tmp/sheet.err"
check "without --ident the datasheet flags it too" 1 $?
expect_text "and says which values it assumed" "$tmp/sheet.err" "no --ident: the servo datasheet is assumed"
exit $((fails > 0))
