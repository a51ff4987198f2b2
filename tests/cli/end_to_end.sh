#!/usr/bin/env bash
# The first complete calibration, over a real PTY: gimbal-sim serves the virtual
# gimbal, gimbal-ctl runs examples/profiles/calibration_short.txt recording a log,
# imucal-fit fits it against the simulator's truth; every error must be within the
# foundation issue's limits. Usage: end_to_end.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
source "$(dirname "$0")/lib/common.bash"
export XDG_CONFIG_HOME=$tmp/config
unset GIMBAL_DEVICE
simpid=
cleanup() {
  [[ -n $simpid ]] && kill "$simpid" 2>/dev/null && wait "$simpid" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
if [[ ! -x $bin/gimbal-sim ]]; then echo "skip: no gimbal-sim in $bin"; exit 0; fi

"$bin/gimbal-sim" --truth-out "$tmp/truth.json" --duration-s 240 >"$tmp/slave.txt" 2>"$tmp/sim.err" &
simpid=$!
for _ in $(seq 50); do [[ -s $tmp/slave.txt ]] && break; sleep 0.1; done
slave=$(head -1 "$tmp/slave.txt")
[[ -n $slave ]]
check "gimbal-sim prints its PTY ($slave)" 0 $?

# The 100 ms watchdog is tested exactly in the unit tests; here a shared CI machine
# may stall a process for longer than that, so the run gets 1 s.
"$bin/gimbal-ctl" -d "serial:$slave@1000000" --link-lost-ms 1000 \
  run "$src/examples/profiles/calibration_short.txt" --log "$tmp/run.csv" >"$tmp/ctl.out" 2>"$tmp/ctl.err"
check "gimbal-ctl run over the PTY" 0 $?
cat "$tmp/ctl.err"
kill -TERM "$simpid"; wait "$simpid"; simpid=
rows=$(grep -vc '^#' "$tmp/run.csv")
[[ $rows -ge 14900 ]]
check "60 s at 250 Hz recorded ($rows lines)" 0 $?

"$bin/imucal-fit" "$tmp/run.csv" -o "$tmp/cal.json" --truth "$tmp/truth.json" >"$tmp/fit.txt" 2>"$tmp/fit.err"
check "imucal-fit fits the recording" 0 $?
cat "$tmp/fit.txt"

# Foundation limits: scale 1000 ppm, misalignment 1 mrad, gyro offset 1e-3 rad/s,
# accel offset 0.01 m/s^2, lever arm 1 mm. (The lever arm met them only once the
# fit compared like with like: docs/calibration-model.md, "Matched filter".)
mis_limit_mrad=1.0
lever_limit_mm=1.0
awk -v lever_limit="$lever_limit_mm" -v mis_limit="$mis_limit_mrad" '
  /errors against truth/ {on = 1; next}
  on && NF >= 5 && $1 ~ /^(acc|gyr)/ {
    n++
    scale = $2; mis = $3; off = $4; unit = $5; lever = $6
    off_limit = (unit == "rad/s") ? 1e-3 : 0.01
    bad = ""
    if (scale >= 1000) bad = bad " scale " scale " ppm"
    if (mis >= mis_limit) bad = bad " misalignment " mis " mrad"
    if (off >= off_limit) bad = bad " offset " off " " unit
    if (lever != "-" && lever >= lever_limit) bad = bad " lever " lever " mm"
    if (bad != "") { print "FAIL " $1 ":" bad; fail = 1 } else print "ok   " $1 " within the limits"
  }
  END { if (n < 4) { print "FAIL only " n " sensors in the truth table"; fail = 1 } exit fail }' "$tmp/fit.txt"
check "every error within the limits" 0 $?

[[ $fails -eq 0 ]] && echo "end_to_end.sh: all checks passed" || echo "end_to_end.sh: $fails checks failed"
exit $(( fails > 0 ))
