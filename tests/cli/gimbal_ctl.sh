#!/usr/bin/env bash
# gimbal-ctl as a user meets it: help and exit codes, profile validation before
# anything moves, and — on the in-process virtual gimbal — status, zero, a run
# stopped by SIGINT/SIGTERM (safe stop, exit 130/143, log readable), and the live
# view driven through tmux. Usage: gimbal_ctl.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
source "$(dirname "$0")/lib/common.bash"
export XDG_CONFIG_HOME=$tmp/config  # never the user's settings or zero
unset GIMBAL_DEVICE
cleanup() {
  tmux kill-session -t "gctl_$$" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
ctl=$bin/gimbal-ctl
# The 100 ms link watchdog is tested exactly in the unit tests (fake clock); a
# shared CI machine can stall a process longer than that, so motion here gets 1 s.
export GIMBAL_CTL_TEST_LINK="--link-lost-ms 1000"

"$ctl" --help >"$tmp/help.txt" 2>&1
check "--help exits 0" 0 $?
expect_text "--help documents the link-lost code" "$tmp/help.txt" "4  the link was lost"
expect_text "--help documents signal codes" "$tmp/help.txt" "128\+N"
for sub in list status send zero manual run chirp monitor; do
  "$ctl" $sub --help >"$tmp/h_$sub.txt" 2>&1
  check "$sub --help exits 0" 0 $?
  expect_text "$sub --help has examples" "$tmp/h_$sub.txt" "Examples:"
done
# manual --help shows the defaults of --servo and --mode, as the other options do.
expect_text "manual --help shows --servo's default" "$tmp/h_manual.txt" "--servo TEXT:\{x,y,both\}=both$"
expect_text "manual --help shows --mode's default" "$tmp/h_manual.txt" "--mode TEXT:\{angle,rate\}=rate$"

# --sim-truth-out writes the in-process gimbal's truth through gimbal-sim
# --truth-out's code path: the same bytes for the same (default) gimbal, a file
# imucal-fit reads as a calibration.
"$ctl" -d sim --sim-truth-out "$tmp/ctl_truth.json" status >/dev/null 2>"$tmp/st_truth.err"
check "status with --sim-truth-out exits 0" 0 $?
"$bin/gimbal-sim" --truth-out "$tmp/sim_truth.json" --duration-s 0.01 -q >/dev/null 2>&1
check "gimbal-sim --truth-out exits 0" 0 $?
cmp -s "$tmp/ctl_truth.json" "$tmp/sim_truth.json"
check "--sim-truth-out writes what gimbal-sim --truth-out writes" 0 $?
# The ThreadSanitizer build makes only gimbal-ctl and gimbal-sim (scripts/test.sh).
if [[ -x "$bin/imucal-fit" ]]; then
  "$bin/imucal-fit" export "$tmp/ctl_truth.json" --to csv -o - -q >/dev/null 2>"$tmp/export_truth.err"
  check "imucal-fit reads the --sim-truth-out file" 0 $?
else
  echo "skip: imucal-fit is not built here; the --sim-truth-out file is not read back"
fi
"$ctl" -d /dev/ttyUSB-none --sim-truth-out "$tmp/x.json" status >/dev/null 2>"$tmp/truth_nosim.err"
check "--sim-truth-out without -d sim is refused" 1 $?
expect_text "--sim-truth-out without -d sim says what it needs" "$tmp/truth_nosim.err" \
  "^gimbal-ctl: --sim-truth-out needs --device sim \(gimbal-sim --truth-out writes the truth of a PTY gimbal\)$"

"$ctl" --bogus >/dev/null 2>&1
check "unknown flag is a usage error" 2 $?
"$ctl" status >/dev/null 2>"$tmp/nodev.err"
check "no device is a usage error" 2 $?
expect_text "no device says how to give one" "$tmp/nodev.err" "GIMBAL_DEVICE"
"$ctl" -d socketcan:can0 status >/dev/null 2>"$tmp/can.err"
check "socketcan is refused" 1 $?
expect_text "socketcan says the CAN data path is missing" "$tmp/can.err" "CAN data path is not implemented"

"$ctl" run --check "$src/examples/profiles/calibration.txt" >"$tmp/check.txt" 2>&1
check "the calibration profile validates" 0 $?
expect_text "its length is at most 3 minutes" "$tmp/check.txt" "PERIODIC with 12 rows, 168.00 s"
printf 'PERIODIC\n1 rate 80 rate 100 10\n2 rate 400 rate 0 10\n' >"$tmp/bad.txt"
(cd "$tmp" && "$ctl" -d sim run bad.txt --log "$tmp/bad.csv") >/dev/null 2>"$tmp/bad.err"
check "a profile over the limit is refused" 1 $?
expect_text "refusal names file:line and the reason" "$tmp/bad.err" "bad.txt:3: x_value: rate 400 deg/s exceeds the limit of 360 deg/s"
[[ ! -e $tmp/bad.csv ]]
check "nothing was recorded for the refused profile" 0 $?
printf 'SEQ_ANGLE\n1 0 0\n' >"$tmp/wrong.txt"
sed -i '1s/.*/SEQ_ANGL/' "$tmp/wrong.txt"
"$ctl" run --check "$tmp/wrong.txt" >/dev/null 2>"$tmp/wrong.err"
check "a file of the wrong kind is refused" 1 $?
expect_text "wrong kind names line 1" "$tmp/wrong.err" "wrong.txt:1: wrong kind of file"

"$ctl" zero --inner-deg 12.5 >"$tmp/zero.txt" 2>&1
check "zero stores an explicit angle" 0 $?
"$ctl" zero --show >"$tmp/zero_show.txt" 2>&1
expect_text "zero --show reads it back" "$tmp/zero_show.txt" "y 12.5000 deg"
[[ -f $XDG_CONFIG_HOME/gimbal-imucal/zero.json ]]
check "zero is kept under XDG_CONFIG_HOME" 0 $?
"$ctl" zero --clear >/dev/null 2>&1

if "$ctl" -d sim status >"$tmp/status.txt" 2>"$tmp/status.err"; then
  echo "ok   status on the virtual gimbal"
  expect_text "status reports the link up" "$tmp/status.txt" "^link +up"
  expect_text "status reports the frame rate" "$tmp/status.txt" "frames +[0-9]+/s"
  "$ctl" -d sim status --format json >"$tmp/status.json" 2>/dev/null
  expect_text "status json has the schema version" "$tmp/status.json" '"schema_version": 1'
  expect_text "status json says link_up" "$tmp/status.json" '"link_up": true'

  # SIGINT during a manual run: safe stop, exit 130, the log readable, the rows said.
  "$ctl" -d sim $GIMBAL_CTL_TEST_LINK manual --servo both --mode rate --value 60 --log "$tmp/manual.csv" --matlab \
    >"$tmp/manual.out" 2>"$tmp/manual.err" &
  pid=$!
  sleep 2
  kill -INT $pid
  wait $pid
  check "SIGINT exits 130" 130 $?
  expect_text "stderr says what was recorded" "$tmp/manual.err" "recorded [0-9]+ rows"
  expect_text "stderr says the servos were stopped" "$tmp/manual.err" "servos stopped"
  expect_text "stdout names the log" "$tmp/manual.out" "manual.csv"
  rows=$(grep -vc '^#' "$tmp/manual.csv")
  [[ $rows -gt 200 ]]
  check "the log holds rows ($rows lines)" 0 $?
  expect_text "the log starts with its format" <(head -1 "$tmp/manual.csv") "^# format: gimbal-log/1$"
  expect_text "the log names the device" "$tmp/manual.csv" "^# device: sim"
  expect_text "the log marks the stop" "$tmp/manual.csv" "^# stop: cancelled"
  [[ -s $tmp/manual.m ]]
  check "the Matlab export was written" 0 $?
  if command -v octave >/dev/null; then
    (cd "$tmp" && octave --no-gui --quiet --eval "run('manual.m'); assert(size(IMU_Acc1, 2) == 3); assert(numel(t) > 200); printf('octave ok %d\n', numel(t));") \
      >"$tmp/octave.txt" 2>&1
    check "Octave loads the export" 0 $?
  fi
  "$bin/imucal-fit" --help >/dev/null 2>&1  # the reader is libimucal's; the row check above is the format check

  "$ctl" -d sim $GIMBAL_CTL_TEST_LINK manual --servo y --mode angle --value 30 --no-log >/dev/null 2>"$tmp/term.err" &
  pid=$!
  sleep 1.5
  kill -TERM $pid
  wait $pid
  check "SIGTERM exits 143" 143 $?

  "$ctl" -d sim -q $GIMBAL_CTL_TEST_LINK manual --servo x --mode rate --value 30 --time 1 --log "$tmp/timed.csv" >/dev/null 2>"$tmp/timed.err"
  check "manual --time ends by itself" 0 $?
  rows=$(grep -vc '^#' "$tmp/timed.csv")
  # 1 s of motion, then the safe stop (0.3 s at rate 0, 0.1 s hold): 1.4 s at 250 Hz.
  # Under ThreadSanitizer (GIMBALCAL_TEST_SLOW=1, 5-15x slower) late ticks add rows.
  max_rows=380; [[ ${GIMBALCAL_TEST_SLOW:-0} == 1 ]] && max_rows=480
  [[ $rows -ge 330 && $rows -le $max_rows ]]
  check "1 s at 250 Hz plus the stop is about 350 rows ($rows lines)" 0 $?

  (cd "$tmp" && "$ctl" -d sim -q $GIMBAL_CTL_TEST_LINK chirp --servo y --mode angle --min 35 --max 45 --period-start-s 0.5 \
    --period-end-s 0.2 --duration-s 1 >"$tmp/chirp.out" 2>"$tmp/chirp.err")
  check "chirp runs" 0 $?
  ls "$tmp"/logs/*.csv >/dev/null 2>&1
  check "without --log the run goes to logs/DATE_TIME.csv" 0 $?

  "$ctl" -d sim -q $GIMBAL_CTL_TEST_LINK send --x 10 --y -20 >"$tmp/send.txt" 2>"$tmp/send.err"
  check "send reaches the angles" 0 $?
  expect_text "send prints where the servos are" "$tmp/send.txt" "^x +(9\.|10\.).* y +-(19\.|20\.)"

  if command -v tmux >/dev/null; then
    tmux new-session -d -s "gctl_$$" -x 110 -y 40 "'$ctl' -d sim $GIMBAL_CTL_TEST_LINK monitor; echo EXITED \$?; sleep 5"
    sleep 2.5
    tmux capture-pane -t "gctl_$$" -p >"$tmp/screen.txt"
    expect_text "monitor shows the link" "$tmp/screen.txt" "link up +[0-9]+ frames/s"
    expect_text "monitor shows the IMU numbers" "$tmp/screen.txt" "acc1 MPU-6050"
    expect_text "monitor shows the strip chart" "$tmp/screen.txt" "angles \[deg\]"
    tmux send-keys -t "gctl_$$" q
    sleep 1
    tmux capture-pane -t "gctl_$$" -p >"$tmp/after.txt"
    expect_text "q quits the monitor with exit 0" "$tmp/after.txt" "EXITED 0"
  else
    echo "skip monitor: tmux is not installed"
  fi
else
  if grep -q "no virtual gimbal" "$tmp/status.err"; then
    echo "skip the virtual-gimbal checks: this build has no virtual gimbal"
  else
    echo "FAIL status on the virtual gimbal:"; cat "$tmp/status.err"; fails=$((fails + 1))
  fi
fi

[[ $fails -eq 0 ]] && echo "gimbal_ctl.sh: all checks passed" || echo "gimbal_ctl.sh: $fails checks failed"
exit $(( fails > 0 ))
