#!/usr/bin/env bash
# gimbal-ctl upload over a PTY to gimbal-sim: the calibration stored, read back by a
# second process, the IMU's calibrated output recorded and compared with imucal-fit
# apply, a blob too large for the IMU's storage, bad calibration files.
# (The failure cases of the transfer itself are tests/gimbal/imu_upload_test.cpp.)
# Usage: gimbal_upload.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"
sim_pid=
stop_sim() {
  [[ -n $sim_pid ]] && kill "$sim_pid" 2>/dev/null && wait "$sim_pid" 2>/dev/null
  sim_pid=
}
cleanup() {
  stop_sim
  rm -rf "$tmp"
}
trap cleanup EXIT
export GIMBAL_LOCK_DIR=$tmp

start_sim() {  # start_sim CONFIG: serves on a PTY, sets $dev
  rm -f "$tmp/out"
  mkfifo "$tmp/out"
  "$bin/gimbal-sim" --config "$1" -q >"$tmp/out" 2>"$tmp/sim_err.txt" &
  sim_pid=$!
  dev=
  read -r -t 10 dev <"$tmp/out"
}

"$bin/gimbal-sim" --print-config >"$tmp/config.json"
"$bin/gimbal-sim" --truth-out "$tmp/cal.json" --duration-s 0.01 -q >/dev/null 2>&1
check "a calibration to upload (the sim's truth)" 0 $?

"$bin/gimbal-ctl" upload --dry-run "$tmp/cal.json" >"$tmp/dry.txt" 2>&1
check "--dry-run needs no device" 0 $?
expect_text "--dry-run names size and sensors" "$tmp/dry.txt" \
  '^would store 286 bytes, CRC 0x[0-9A-F]{4}: acc1 acc2 gyr1 gyr2 comp$'

start_sim "$tmp/config.json"
[[ -n $dev && -c $dev ]]
check "gimbal-sim serves on a PTY" 0 $?
# The IMU's calibrated output before any upload: refused before anything moves.
"$bin/gimbal-ctl" -d "$dev" manual --value 10 --time 0.2 --no-live-feed --calibrated --log "$tmp/none.csv" >"$tmp/nocal.txt" 2>&1
check "--calibrated without a stored calibration exits 1" 1 $?
expect_text "--calibrated: says the IMU holds none" "$tmp/nocal.txt" \
  '^gimbal-ctl: --calibrated: the IMU holds no calibration \(gimbal-ctl upload CAL.json\)$'
"$bin/gimbal-ctl" -d "$dev" upload "$tmp/cal.json" >"$tmp/up.txt" 2>"$tmp/up_err.txt"
check "upload exits 0" 0 $?
expect_text "upload reports the read-back" "$tmp/up.txt" \
  '^uploaded 286 bytes, CRC 0x[0-9A-F]{4}: acc1 acc2 gyr1 gyr2 comp \(5 chunks\); read back and identical\. It replaced: no calibration$'
# A second program reads what the IMU stores; the values are the file's in float32.
"$bin/gimbal-ctl" -d "$dev" upload --show >"$tmp/show.txt" 2>&1
check "--show exits 0" 0 $?
expect_text "--show: the store's header" "$tmp/show.txt" \
  '^IMU calibration store: 286 bytes, CRC 0x[0-9A-F]{4}: acc1 acc2 gyr1 gyr2 comp \(capacity 1024 bytes\)$'
m00=$(grep -A1 '"matrix"' "$tmp/cal.json" | sed -n 2p | tr -d '[ ' | cut -d, -f1)
python3 - "$tmp/show.txt" "$m00" <<'PY'
import sys, re
line = next(l for l in open(sys.argv[1]) if l.strip().startswith("acc1"))
stored = float(line.split()[3])
want = float(sys.argv[2])
sys.exit(0 if abs(stored - want) <= abs(want) * 2**-23 else 1)  # float32 rounding and 9 printed digits
PY
check "--show: acc1 M(0,0) is the file's value rounded to float32 ($m00)" 0 $?
# End to end: the IMU's own calibrated values, recorded beside the raw counts, equal
# imucal-fit apply of the same raw counts with the same file to float32 precision
# (--link-lost-ms 1000: a loaded machine must not stop the run).
"$bin/gimbal-ctl" -d "$dev" --link-lost-ms 1000 manual --servo both --mode rate --value 90 --time 2 --no-live-feed --calibrated \
  --log "$tmp/cal_run.csv" >"$tmp/cal_run.txt" 2>&1
check "manual --calibrated records" 0 $?
expect_text "the log has the calibrated columns" "$tmp/cal_run.csv" ',gyr1_cal_x,gyr1_cal_y,gyr1_cal_z,acc1_cal_x,acc1_cal_y,acc1_cal_z$'
# The sanitizer builds of the threaded parts have no imucal-fit: the comparison needs it.
if [[ -x "$bin/imucal-fit" ]]; then
  "$bin/imucal-fit" apply -q "$tmp/cal.json" "$tmp/cal_run.csv" -o "$tmp/applied.csv" 2>"$tmp/apply_err.txt"
  check "imucal-fit apply of the recorded raw columns" 0 $?
  python3 - "$tmp/cal.json" "$tmp/cal_run.csv" "$tmp/applied.csv" >"$tmp/compare.txt" 2>&1 <<'PY'
import csv, json, math, sys
cal = json.load(open(sys.argv[1]))["sensors"]
def rows(path):
    lines = [l for l in open(path) if not l.startswith("#")]
    return list(csv.DictReader(lines))
run, applied = rows(sys.argv[2]), {r["t"]: r for r in rows(sys.argv[3])}
u = 2.0 ** -24  # float32: M, b rounded, each product and each of three sums: 5u
n, worst = 0, 0.0
for r in run:
    a = applied.get(r["t"])
    if a is None or r["gyr1_cal_x"] == "" or a["gyr1_x_rad_s"] in ("", "nan"):
        continue
    for s, unit in (("gyr1", "rad_s"), ("acc1", "m_s2")):
        M, b = cal[s]["matrix"], cal[s]["offset"]
        raw = [float(r[f"{s}_{ax}"]) for ax in "xyz"]
        for i, ax in enumerate("xyz"):
            bound = 5 * u * (sum(abs(M[i][j]) * abs(raw[j]) for j in range(3)) + abs(b[i]))
            diff = abs(float(r[f"{s}_cal_{ax}"]) - float(a[f"{s}_{ax}_{unit}"]))
            worst = max(worst, diff / bound)
            if diff > bound:
                sys.exit(f"t={r['t']} {s}_{ax}: IMU {r[f'{s}_cal_{ax}']}, apply {a[f'{s}_{ax}_{unit}']}, bound {bound:.3g}")
    n += 1
print(f"{n} samples compared, largest difference {worst:.2f} of the float32 bound")
sys.exit(0 if n >= 400 and worst > 0 else 1)
PY
  check "the IMU's calibrated gyr1 and acc1 equal imucal-fit apply to float32 precision" 0 $?
  cat "$tmp/compare.txt"
else
  echo "skip: imucal-fit is not built here; the calibrated columns are not compared with apply"
fi
"$bin/gimbal-ctl" -d "$dev" --telemetry reduced manual --value 10 --time 0.2 --no-live-feed --calibrated --log "$tmp/red.csv" \
  >"$tmp/red.txt" 2>&1
check "--calibrated in reduced telemetry exits 1" 1 $?
expect_text "--calibrated: says it needs full telemetry" "$tmp/red.txt" 'calibrated values come in full telemetry only'
"$bin/gimbal-ctl" -d "$dev" upload "$tmp/cal.json" >"$tmp/up2.txt" 2>&1
check "a second upload exits 0" 0 $?
expect_text "a second upload names what it replaced" "$tmp/up2.txt" \
  'It replaced: 286 bytes, CRC 0x[0-9A-F]{4}: acc1 acc2 gyr1 gyr2 comp$'
stop_sim

# An IMU whose storage is too small: refused before anything is sent.
sed 's/"imu_calibration_capacity_bytes": [0-9]*/"imu_calibration_capacity_bytes": 200/' "$tmp/config.json" >"$tmp/small.json"
start_sim "$tmp/small.json"
"$bin/gimbal-ctl" -d "$dev" upload "$tmp/cal.json" >"$tmp/big.txt" 2>&1
check "a blob too large exits 1" 1 $?
expect_text "too large: says nothing was sent and what the IMU holds" "$tmp/big.txt" \
  '^gimbal-ctl: the calibration is 286 bytes, the IMU stores at most 200: nothing was sent; the IMU still holds no calibration$'
stop_sim

# Bad calibration files: exit 2 before any device is opened.
sed '0,/"unit": "rad\/s"/s//"unit": "deg\/s"/' "$tmp/cal.json" >"$tmp/deg.json"
"$bin/gimbal-ctl" -d /dev/null/none upload "$tmp/deg.json" >"$tmp/deg.txt" 2>&1
check "a calibration not in SI exits 2" 2 $?
expect_text "names the field and the unit" "$tmp/deg.txt" 'deg.json: sensors.gyr1.unit: expected "rad/s"'
"$bin/gimbal-ctl" upload "$tmp/missing.json" >"$tmp/miss.txt" 2>&1
check "a missing file exits 2" 2 $?
expect_text "names the missing file" "$tmp/miss.txt" 'missing.json: no such file$'
"$bin/gimbal-ctl" upload >"$tmp/none.txt" 2>&1
check "no file and no --show exits 2" 2 $?
expect_text "says what to give" "$tmp/none.txt" '^gimbal-ctl: upload: give the calibration \(CAL.json\), or --show$'

exit $fails
