#!/usr/bin/env bash
# imucal-fit mag --free: a magnetometer turned by hand, no gimbal. The issue's
# acceptance case through the tools (imucal-synth --hand-waved, truth known), foreign
# layouts (no header, no time, no accelerometer, NaN rows, repeats), the exports, and
# the bad-input rows of docs/bad-input.md "Magnetometer without a gimbal".
# Usage: imucal_fit_mag_free.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
source "$here/lib/common.bash"
doc=$here/../../docs/bad-input.md
cd "$tmp" || exit 1

"$bin/imucal-synth" --hand-waved -o waved.csv --truth-out truth.json --mount-deg 4 2>synth.err
check "imucal-synth --hand-waved writes a recording" 0 $?
expect_text "2000 samples over 60 %" synth.err "2000 hand-waved samples over 60 % of the sphere"

"$bin/imucal-fit" mag --free waved.csv --field-ut 50 -o cal.json >out.txt 2>err.txt
check "mag --free succeeds" 0 $?
expect_text "accelerometer columns found by name" err.txt "note: 2000 samples with accelerometer"
expect_text "dip reported" out.txt "dip 60\.0[0-9] \+- 0\.0[0-9] deg"
expect_text "rotation to the accelerometer 4 deg" out.txt "magnetometer → accelerometer: 4\.0[0-9]{2} deg"
! grep -q "warning" err.txt
check "60 % coverage: no warning" 0 $?
expect_text "unit uT" cal.json '"unit": "uT"'
expect_text "model ellipsoid" cal.json '"model": "ellipsoid"'
expect_text "coverage in the JSON" cal.json '"coverage": \{"fraction": 0\.[67][0-9]*, "cells": 100'

# Against the truth: the calibrated field of every 50th raw sample (matrix and offset
# of both files), and the hard iron: 0.3 uT is the issue's bound.
/usr/bin/python3 - cal.json truth.json waved.csv <<'PY'
import json, sys, math
cal, truth = (json.load(open(f))["sensors"]["comp"] for f in sys.argv[1:3])
rows = [list(map(float, l.split(",")[1:4])) for l in open(sys.argv[3]).read().splitlines()[1:]]
def apply(c, y): return [sum(c["matrix"][i][j] * y[j] for j in range(3)) + c["offset"][i] for i in range(3)]
worst = max(math.dist(apply(cal, y), apply(truth, y)) for y in rows[::50])
# hard iron in uT: o = -M^-1 b in counts, 10.9 counts/uT
import itertools
def centre(c):
    M, b = c["matrix"], c["offset"]
    det = (M[0][0]*(M[1][1]*M[2][2]-M[1][2]*M[2][1]) - M[0][1]*(M[1][0]*M[2][2]-M[1][2]*M[2][0]) + M[0][2]*(M[1][0]*M[2][1]-M[1][1]*M[2][0]))
    inv = [[(M[(j+1)%3][(i+1)%3]*M[(j+2)%3][(i+2)%3] - M[(j+1)%3][(i+2)%3]*M[(j+2)%3][(i+1)%3]) / det for j in range(3)] for i in range(3)]
    return [-sum(inv[i][j] * b[j] for j in range(3)) / 10.9 for i in range(3)]
hi = max(abs(a - t) for a, t in zip(centre(cal), centre(truth)))
print(f"calibrated field error {worst:.4f} uT (max), hard iron error {hi:.4f} uT (max axis)")
sys.exit(0 if worst < 0.25 and hi < 0.3 else 1)
PY
check "calibrated field within 0.25 uT of the truth's, hard iron within 0.3 uT" 0 $?

# A foreign file: magnetometer only, no header, no time, a NaN row and a repeat.
awk -F, 'NR > 1 {print $2 " " $3 " " $4; if (NR == 10) print $2 " " $3 " " $4; if (NR == 20) print "NaN 1 2"}' waved.csv >plain.txt
"$bin/imucal-fit" mag --free plain.txt -o plain.json >/dev/null 2>plain.err
check "headerless blank-separated magnetometer-only file" 0 $?
expect_text "read by column count" plain.err "note: no header: 3 columns read as mag x,y,z"
expect_text "NaN row dropped" plain.err "note: 1 rows with a missing or non-finite value dropped"
expect_text "repeat dropped" plain.err "note: 1 rows repeating the previous sample dropped"
expect_text "rotation unobservable said" plain.err "without accelerometer columns the magnetometer's rotation against the vehicle is not observable"
expect_text "normalised without --field-ut" plain.json '"unit": "normalised"'

# Exports of the free result: PX4 and ArduPilot offsets are the hard iron, in gauss
# subtracted and in milligauss added.
"$bin/imucal-fit" export cal.json --to px4 -o cal.params 2>px4.err
check "export px4" 0 $?
"$bin/imucal-fit" export cal.json --to ardupilot -o cal.param 2>ap.err
check "export ardupilot" 0 $?
px=$(awk -F'\t' '$3 == "CAL_MAG0_XOFF" {print $4}' cal.params)
ap=$(awk -F, '$1 == "COMPASS_OFS_X" {print $2}' cal.param)
awk -v p="${px:-nan}" -v a="${ap:-nan}" 'BEGIN {d = a + 1000 * p; exit !(p != 0 && d * d < 1e-12)}'
check "COMPASS_OFS_X = -1000 * CAL_MAG0_XOFF (${ap:-missing}, ${px:-missing})" 0 $?
expect_text "mounting named" px4.err "comp: mounting rotation 4\.0[0-9]+ deg"

# docs/bad-input.md "Magnetometer without a gimbal": exit code and the exact line.
printf 'ax,ay,az\n1,2,3\n' >no_mag.csv
printf '1,2,3,4,5\n' >five.csv
printf 'mx,my,mz\n1,2,3\n1,x,3\n' >text.csv
for i in $(seq 10); do echo "$i,$((i * 2)),$((i * 3))"; done >few.csv
for i in $(seq 200); do echo "$((300 + i)),$((100 + 2 * i)),20"; done >line.csv
"$bin/imucal-synth" --hand-waved -o low.csv --coverage 0.2 2>/dev/null
bad() {  # bad ID EXIT LINE COMMAND...
  local id=$1 rc=$2 msg=$3
  shift 3
  "$bin/$@" </dev/null >out 2>err
  check "$id: exit $rc" "$rc" $?
  if grep -qxF -- "$msg" err; then echo "ok   $id: says the documented line"; else
    echo "FAIL $id: expected the line: $msg"; sed 's/^/       /' err; fails=$((fails + 1)); fi
  if grep -qF -- "$msg" "$doc"; then echo "ok   $id: documented"; else
    echo "FAIL $id: docs/bad-input.md does not show: $msg"; fails=$((fails + 1)); fi
}
bad mag-free-no-columns 1 "imucal-fit mag: no_mag.csv: no magnetometer columns in the header (expected e.g. comp_x,comp_y,comp_z or mx,my,mz; or give --columns)" \
  imucal-fit mag --free no_mag.csv -o c.json
bad mag-free-column-count 1 "imucal-fit mag: five.csv: line 1: 5 columns and no header: give --columns T,MX,MY,MZ[,AX,AY,AZ]" \
  imucal-fit mag --free five.csv -o c.json
bad mag-free-not-a-number 1 "imucal-fit mag: text.csv: line 3: a field is not a number" \
  imucal-fit mag --free text.csv -o c.json
bad mag-free-too-few 1 "imucal-fit mag: few.csv: too few magnetometer samples (10, need 50)" \
  imucal-fit mag --free few.csv -o c.json
bad mag-free-one-axis 1 "imucal-fit mag: line.csv: the samples lie in a plane or on a line (spread 0 of the widest direction): the sensor was turned about one axis only; turn it about the other axes too" \
  imucal-fit mag --free line.csv -o c.json
bad mag-free-gimbal-option 2 "imucal-fit mag: --trim-start-s needs a gimbal run; it does not apply with --free" \
  imucal-fit mag --free waved.csv --trim-start-s 5 -o c.json
bad mag-free-columns 2 "imucal-fit mag: --columns: give the columns as T,MX,MY,MZ or T,MX,MY,MZ,AX,AY,AZ (0-based; T = -1: no time)" \
  imucal-fit mag --free waved.csv --columns 1,2 -o c.json
bad mag-free-low-coverage 0 "imucal-fit mag: warning: the samples cover 28 % of the sphere (28 of 100 cells), below 50 %: hard and soft iron are poorly determined; missing field directions in the sensor's axes: +x, -x, +y, -y, -z (turn the sensor so that these axes point along the field: north and, in the northern hemisphere, down)" \
  imucal-fit mag --free low.csv -o c.json
[[ -s c.json ]]
check "low coverage: written anyway, with the warning" 0 $?

[[ $fails -eq 0 ]] && echo "imucal_fit_mag_free.sh: all passed" || echo "imucal_fit_mag_free.sh: $fails checks failed"
exit $((fails > 0))
