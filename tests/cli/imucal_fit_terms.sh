#!/usr/bin/env bash
# imucal-fit's optional model terms: --gyro-gsens and --size-effect reach the table
# and the JSON, and validate reads them back; --temperature on logs at one
# temperature is refused with a reason; a joint fit over logs at three temperatures
# compensates the offset drift at an unseen one. Usage: imucal_fit_terms.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/run.csv" --duration-s 20 --seed 5 2>"$tmp/synth.err"
check "synth writes a run" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" --gyro-gsens --size-effect -o "$tmp/cal.json" -q >"$tmp/out.txt"
check "fit with the terms succeeds" 0 $?
expect_text "g-sensitivity printed in deg/s/g" "$tmp/out.txt" "^gyr1 g-sensitivity S \[deg/s/g\] .*datasheet sign"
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

# Temperature, end to end: three runs of one IMU (datasheet-class coefficients) at
# 15, 25 and 35 degC, each warming by 2 degC; a fourth at 30 degC held out.
for T in 15 25 35 30; do
  "$bin/imucal-synth" -o "$tmp/t$T.csv" --duration-s 30 --seed $((40 + T)) --truth-seed 7 --no-mag \
    --temp-coefficients --temperature-c $T --self-heating-c 2 --self-heating-s 20 --truth-out "$tmp/truth.json" 2>/dev/null
done
"$bin/imucal-fit" "$tmp/t15.csv" "$tmp/t25.csv" "$tmp/t35.csv" --temperature -o "$tmp/temp.json" -q >"$tmp/temp.txt"
check "joint temperature fit over three logs succeeds" 0 $?
expect_text "temperature table printed" "$tmp/temp.txt" "^acc1 temperature \(temp_mpu6050, T_ref"
"$bin/imucal-fit" "$tmp/t15.csv" "$tmp/t25.csv" "$tmp/t35.csv" -o "$tmp/plain.json" -q >/dev/null
check "the same fit without the model succeeds" 0 $?
# The offset's drift from T_ref to 31 degC (unseen): what the model leaves of it must be
# <= 10 % of the drift itself (what a calibration without the model leaves).
python3 - "$tmp/truth.json" "$tmp/temp.json" >"$tmp/drift.txt" <<'PY'
import json, math, sys
truth, cal = (json.load(open(f))["sensors"] for f in sys.argv[1:3])
def drift(s, t0, t1):  # b(t1) - b(t0) of a calibration's temperature block
    tm = s["temperature"]
    return [sum(c[i] * ((t1 - tm["reference_c"]) ** (d + 1) - (t0 - tm["reference_c"]) ** (d + 1))
                for d, c in enumerate(tm["offset"])) for i in range(3)]
worst = 0
for n in ("acc1", "acc2", "gyr1", "gyr2"):
    t_ref = cal[n]["temperature"]["reference_c"]
    true_drift = drift(truth[n], t_ref, 31.0)
    left = math.dist(drift(cal[n], t_ref, 31.0), true_drift) / math.hypot(*true_drift)
    worst = max(worst, left)
    print(f"{n}: offset drift {t_ref:.1f} -> 31 degC {math.hypot(*true_drift):.3e}, left {100 * left:.1f} %")
print(f"worst {100 * worst:.1f} %")
sys.exit(0 if worst <= 0.10 else 1)
PY
check "offset drift at an unseen 31 degC compensated to <= 10 %" 0 $?
cat "$tmp/drift.txt"
# On the held-out run the model's accelerometer errors are smaller than without it.
"$bin/imucal-fit" validate "$tmp/temp.json" "$tmp/t30.csv" --format json -q >"$tmp/vt.json" 2>"$tmp/vt.err"
check "validate applies the temperature model on the held-out run" 0 $?
"$bin/imucal-fit" validate "$tmp/plain.json" "$tmp/t30.csv" --format json -q >"$tmp/vp.json"
python3 - "$tmp/vt.json" "$tmp/vp.json" <<'PY'
import json, sys
t, p = (json.load(open(f))["validation"] for f in sys.argv[1:3])
ok = True
for n in ("acc1", "acc2"):
    ratio = sum(t[n]["mean_abs"]) / sum(p[n]["mean_abs"])
    print(f"{n}: held-out mean |error| with the model / without: {ratio:.3f}")
    ok &= ratio < 0.97
sys.exit(0 if ok else 1)
PY
check "held-out accelerometer errors smaller with the model" 0 $?
# Outside the fitted range (45 degC) apply and validate still work, and say so.
"$bin/imucal-synth" -o "$tmp/hot.csv" --duration-s 12 --seed 60 --truth-seed 7 --no-mag --temp-coefficients \
  --temperature-c 45 2>/dev/null
"$bin/imucal-fit" apply "$tmp/temp.json" "$tmp/hot.csv" -o "$tmp/hot_cal.csv" 2>"$tmp/hot.err"
check "apply at 45 degC succeeds" 0 $?
expect_text "apply warns of extrapolation" "$tmp/hot.err" "gyr1: [0-9]+ samples at 4[5-7].[0-9] to .* outside the temperature model's fitted range"
"$bin/imucal-fit" validate "$tmp/temp.json" "$tmp/hot.csv" >/dev/null 2>"$tmp/hotv.err"
check "validate at 45 degC succeeds" 0 $?
expect_text "validate warns of extrapolation" "$tmp/hotv.err" "acc1: .* outside the temperature model's fitted range"

[[ $fails -eq 0 ]] && echo "imucal_fit_terms.sh: all checks passed" || echo "imucal_fit_terms.sh: $fails checks failed"
exit $(( fails > 0 ))
