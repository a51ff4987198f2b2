#!/usr/bin/env bash
# What stops the gimbal and what keeps a second program off it, over real PTYs,
# measured on the simulator's side (gimbal-sim --trace-out: the true shaft rates
# and the gateway's watchdog, not what any controller says):
#  1. kill -9 of `gimbal-ctl run` mid-run: the gimbal is at rest within 0.5 s;
#  2. `gimbal-ctl stop` after that dead controller: exit 0; a stopped (SIGSTOP)
#     controller: at rest within 0.5 s, and no restart on SIGCONT (exit 5);
#  3. the watchdog off: the gimbal spins on, `status` warns (exit 6), `stop` stops it;
#  4. `stop` that cannot stop in time (a servo that brakes slowly): exit 6;
#  5. a second gimbal-ctl (run, status, monitor, stop) on a device in use: refused
#     with the holder's PID, and the first run is unharmed;
#  6. stale, foreign and unreadable lock files, and no writable lock folder.
# Usage: gimbal_safety.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
source "$here/lib/common.bash"
doc=$here/../../docs/bad-input.md
export XDG_CONFIG_HOME=$tmp/config
unset GIMBAL_DEVICE GIMBAL_LOCK_DIR
ctl=$bin/gimbal-ctl
sim=$bin/gimbal-sim
# A shared CI machine can stall a process for 100 ms: motion here gets 1 s.
link_lost="--link-lost-ms 1000"
rest_deg_s=1.0  # at rest: |true rate| below this on both shafts (docs/gimbal-ctl.md)
sims=()
lockfiles=()
trap 'for p in "${sims[@]}"; do kill "$p" 2>/dev/null; done; rm -f "${lockfiles[@]}"; rm -rf "$tmp"' EXIT

# start_sim NAME [gimbal-sim flags…]: serves behind $tmp/NAME, traces to $tmp/NAME.trace.
start_sim() {
  for p in "${sims[@]}"; do kill "$p" 2>/dev/null; done
  local name=$1
  shift
  "$sim" -q --link "$tmp/$name" --trace-out "$tmp/$name.trace" "$@" >"$tmp/$name.paths" 2>"$tmp/$name.sim.err" &
  sims+=($!)
  for _ in $(seq 100); do [[ -L $tmp/$name ]] && return 0; sleep 0.05; done
  echo "FAIL gimbal-sim $name did not come up:"; cat "$tmp/$name.sim.err"; fails=$((fails + 1))
}

# A SEQ_RATE profile of N seconds at X, Y deg/s.
rate_profile() {  # rate_profile FILE SECONDS X Y
  printf 'SEQ_RATE\n' >"$1"
  for i in $(seq 1 $(($2 * 250))); do echo "$i $3 $4"; done >>"$1"
}

# Waits until a run log holds at least 2 data rows (the recording runs).
wait_for_rows() {
  for _ in $(seq 500); do
    [[ -f $1 ]] && [[ $(grep -vc '^#' "$1") -ge 3 ]] && return 0
    sleep 0.01
  done
  return 1
}

# Seconds from the last contact (the gateway's own record of the last Reference or
# keep-alive of the killed controller) until both true rates stay below $rest_deg_s;
# "never" when they do not. Also the largest |rate| at that contact.
rest_after_kill() {  # rest_after_kill TRACE
  awk -F, -v lim="$rest_deg_s" '
    /^#/ || /^t_s/ { next }
    { t[NR] = $1; x[NR] = $3; y[NR] = $5; last = $7; n = NR }
    END {
      if (last < 0) { print "never", 0; exit }
      rest = -1; moving = 0
      for (i = 1; i <= n; i++) {
        if (t[i] <= last) { m = (x[i] < 0 ? -x[i] : x[i]); if (m > moving) moving = m; mm = (y[i] < 0 ? -y[i] : y[i]); if (mm > moving) moving = mm; continue }
        still = (x[i] < lim && x[i] > -lim && y[i] < lim && y[i] > -lim)
        if (!still) rest = -1
        else if (rest < 0) rest = t[i] - last
      }
      if (rest < 0) print "never", moving; else printf "%.3f %.1f\n", rest, moving
    }' "$1"
}

last_trace() { grep -v '^#' "$1" | tail -1; }
abs_rates_below() {  # abs_rates_below TRACE_LINE LIMIT
  awk -F, -v lim="$2" '{ exit !($3 < lim && $3 > -lim && $5 < lim && $5 > -lim) }' <<<"$1"
}

# ---- 1. kill -9 mid-run: at rest within 0.5 s, from the sim's side ----
start_sim wd
rate_profile "$tmp/spin.txt" 12 40 -140
"$ctl" -d "$tmp/wd" $link_lost -q run "$tmp/spin.txt" --log "$tmp/wd.csv" >/dev/null 2>"$tmp/wd.err" &
pid=$!
wait_for_rows "$tmp/wd.csv" || { echo "FAIL the run did not start recording:"; cat "$tmp/wd.err"; fails=$((fails + 1)); }
sleep 2
kill -9 $pid
wait $pid 2>/dev/null
check "kill -9 ends gimbal-ctl run" 137 $?
sleep 1.5
read -r rest moving < <(rest_after_kill "$tmp/wd.trace")
awk -v m="$moving" 'BEGIN { exit !(m > 100) }'
check "the gimbal turned at the kill (largest true rate $moving deg/s)" 0 $?
awk -v r="$rest" 'BEGIN { exit !(r != "never" && r + 0 < 0.5) }'
check "at rest (|true rate| < $rest_deg_s deg/s) $rest s after the killed controller's last reference (limit 0.5 s)" 0 $?
line=$(last_trace "$tmp/wd.trace")
expect_text "the gateway reports the watchdog tripped once" <(echo "$line") ",tripped,1$"
echo "     rest after kill: $rest s (trace: $line)"

# ---- 2. stop after the dead controller ----
"$ctl" -d "$tmp/wd" stop >"$tmp/stop1.out" 2>"$tmp/stop1.err"
check "stop after a killed controller exits 0" 0 $?
expect_text "stop says where it holds" "$tmp/stop1.err" "^stopped: servo X at .* deg, servo Y at .* deg, holding"
sleep 0.1
abs_rates_below "$(last_trace "$tmp/wd.trace")" "$rest_deg_s"
check "the gimbal is at rest after stop (sim's truth)" 0 $?
"$ctl" -d "$tmp/wd" status >"$tmp/status_rest.out" 2>"$tmp/status_rest.err"
check "status of a gimbal at rest exits 0" 0 $?
expect_text "status shows the watchdog" "$tmp/status_rest.out" "^watchdog    (armed|tripped), 250 ms, [0-9]+ trips, last reference"

# ---- 2b. the host stalls (SIGSTOP, as a suspend): the gateway stops the gimbal;
#      on SIGCONT the controller does not start it again: DEVICE FAULT, exit 5 ----
start_sim stall
"$ctl" -d "$tmp/stall" $link_lost -q run "$tmp/spin.txt" --log "$tmp/stall.csv" >/dev/null 2>"$tmp/stall.err" &
pid=$!
wait_for_rows "$tmp/stall.csv"
sleep 1.5
kill -STOP $pid
sleep 0.8
read -r rest moving < <(rest_after_kill "$tmp/stall.trace")
awk -v r="$rest" 'BEGIN { exit !(r != "never" && r + 0 < 0.5) }'
check "a stopped controller: at rest $rest s after its last reference (limit 0.5 s)" 0 $?
kill -CONT $pid
wait $pid
check "on SIGCONT the run ends with a device fault (exit 5)" 5 $?
expect_text "saying the program stalled" "$tmp/stall.err" "DEVICE FAULT: this program stalled for [0-9]+ ms, longer than the gateway's 250 ms watchdog"
sleep 0.3
line=$(last_trace "$tmp/stall.trace")
abs_rates_below "$line" "$rest_deg_s"
check "and the gimbal stays at rest ($line)" 0 $?

# ---- 3. the watchdog off: it spins on, status warns, stop stops it ----
start_sim off --reference-timeout-ms 0
"$ctl" -d "$tmp/off" $link_lost --reference-timeout-ms 0 -q run "$tmp/spin.txt" --no-log >/dev/null 2>"$tmp/off.err" &
pid=$!
sleep 2.5
kill -9 $pid
wait $pid 2>/dev/null
sleep 1
line=$(last_trace "$tmp/off.trace")
awk -F, '{ exit !($3 > 35 && $5 < -130) }' <<<"$line"
check "without the watchdog the gimbal spins on after the kill ($line)" 0 $?
"$ctl" -d "$tmp/off" status >"$tmp/off_status.out" 2>"$tmp/off_status.err"
check "status warns about unattended motion (exit 6)" 6 $?
expect_text "with a WARNING line naming the rates" "$tmp/off_status.err" \
  "^gimbal-ctl: WARNING: the servos move \(x \+(39|4[0-9])\.[0-9] deg/s, y -1[34][0-9]\.[0-9] deg/s\) and no controller sends references \(the gateway's watchdog is off\); \`gimbal-ctl stop\` stops them$"
"$ctl" -d "$tmp/off" status --format json >"$tmp/off_status.json" 2>/dev/null
expect_text "the JSON says so too" "$tmp/off_status.json" '"unattended_motion": true'
"$ctl" -d "$tmp/off" --reference-timeout-ms 0 stop >"$tmp/stop2.out" 2>"$tmp/stop2.err"
check "stop stops a gimbal that no watchdog stopped (exit 0)" 0 $?
sleep 0.1
line=$(last_trace "$tmp/off.trace")
abs_rates_below "$line" "$rest_deg_s"
check "at rest after stop (sim's truth: $line)" 0 $?
"$ctl" -d "$tmp/off" status >/dev/null 2>"$tmp/off_status2.err"
check "status after the stop exits 0" 0 $?

# ---- 4. a stop that cannot stop the gimbal in time: exit 6 with the rates ----
cat >"$tmp/slow.json" <<'EOF'
{"servo_x": {"max_accel_deg_s2": 15.0, "coulomb_friction_deg_s2": 0.5, "viscous_friction_per_s": 0.0}}
EOF
start_sim slow --config "$tmp/slow.json"
"$ctl" -d "$tmp/slow" $link_lost -q manual --servo x --mode rate --value 30 --time 3 --no-log >/dev/null 2>"$tmp/slow.err" &
pid=$!
sleep 2.8
kill -9 $pid
wait $pid 2>/dev/null
"$ctl" -d "$tmp/slow" stop >/dev/null 2>"$tmp/stop3.err"
check "stop exits 6 when a servo still moves afterwards" 6 $?
expect_text "and says how fast" "$tmp/stop3.err" "^gimbal-ctl: the servos still move after the stop: x [-+][0-9.]+ deg/s, y [-+]0\.[0-9] deg/s \(mean over 0\.25 s; at rest is below 1\.0 deg/s\)$"

# ---- 5. a second instance on a device in use: refused, the first run unharmed ----
start_sim lock
dev=$(readlink "$tmp/lock")
lck=/run/lock/LCK..${dev#/dev/}
lck=${lck//pts\//pts_}
lockfiles+=("$lck")
rate_profile "$tmp/six.txt" 6 30 -30
"$ctl" -d "$tmp/lock@1000000" $link_lost run "$tmp/six.txt" --log "$tmp/lock.csv" >/dev/null 2>"$tmp/lock.err" &
first=$!
wait_for_rows "$tmp/lock.csv"
holder=$(tr -d ' \n' <"$lck" 2>/dev/null)
[[ $holder == "$first" ]]
check "the run holds $lck with its PID ($holder)" 0 $?
for cmd in "run $tmp/six.txt --no-log" "status" "monitor --duration-s 1" "stop" "manual --servo x --mode rate --value 10 --time 1 --no-log"; do
  read -ra argv <<<"$cmd"
  "$ctl" -d "$tmp/lock" $link_lost "${argv[@]}" </dev/null >/dev/null 2>"$tmp/second.err"
  check "a second gimbal-ctl ${argv[0]} is refused (exit 1)" 1 $?
  expect_text "naming the holder's PID and command" "$tmp/second.err" \
    "^gimbal-ctl: $tmp/lock: in use by PID $first \([^)]*gimbal-ctl [^)]*run [^)]*\) \(lock file $lck\): one program at a time drives the gimbal$"
done
# The same device under another name (the PTY itself, not the symlink).
"$ctl" -d "$dev@1000000" $link_lost status >/dev/null 2>"$tmp/second.err"
check "the device by its own path is refused too" 1 $?
expect_text "naming the same holder" "$tmp/second.err" "^gimbal-ctl: $dev: in use by PID $first "
wait $first
check "the first run finishes (exit 0)" 0 $?
expect_text "with 0 corrupt and 0 dropped frames" "$tmp/lock.err" "^link: [0-9]+ frames, 0 corrupt, 0 dropped"
rows=$(grep -vc '^#' "$tmp/lock.csv")
rows=$((rows - 1))  # the header
t_last=$(grep -v '^#' "$tmp/lock.csv" | tail -1 | cut -d, -f1)
# 6 s at 250 Hz plus the 0.4 s safe stop; every row there (t steps of 4 ms, none missing).
awk -v n="$rows" -v t="$t_last" 'BEGIN { exit !(t >= 6.0 && n == int(t * 250 + 0.5) + 1) }'
check "the log is intact: $rows rows over $t_last s at 250 Hz" 0 $?
GIMBAL_DURABILITY_LOG=$tmp/lock.csv GIMBAL_DURABILITY_MIN_T=6.0 \
  "$bin/gimbal_tests" --gtest_filter='Durability.ReadsBackAKilledRecording' >"$tmp/lock.read" 2>&1
check "the library's reader reads it back whole" 0 $?
[[ ! -e $lck ]]
check "the lock file is gone after the run" 0 $?

# ---- 6. lock files left behind, foreign ones, unreadable ones ----
dead=$(bash -c 'echo $$')  # a PID that ran and is gone (a background job here would run the EXIT trap)
printf '%10d\n' "$dead" >"$lck"
"$ctl" -d "$tmp/lock" status >/dev/null 2>"$tmp/stale.err"
check "a stale lock file of a dead PID does not block (exit 0)" 0 $?
expect_text "it says it removed it" "$tmp/stale.err" \
  "^gimbal-ctl: note: removed the stale lock file $lck of PID $dead \(no such process\)$"
[[ ! -e $lck ]]
check "and it is gone" 0 $?

printf '%10d\n' 1 >"$lck"  # minicom's convention, PID 1 always runs
"$ctl" -d "$tmp/lock" status >/dev/null 2>"$tmp/foreign.err"
check "a live foreign lock file refuses (exit 1)" 1 $?
expect_text "naming its PID" "$tmp/foreign.err" "^gimbal-ctl: $tmp/lock: in use by PID 1 \(.*\) \(lock file $lck\): one program at a time drives the gimbal$"

printf 'garbage\n' >"$lck"
"$ctl" -d "$tmp/lock" status >/dev/null 2>"$tmp/garbage.err"
check "a lock file without a PID refuses (exit 1)" 1 $?
expect_text "saying what it expected" "$tmp/garbage.err" \
  "^gimbal-ctl: $tmp/lock: lock file $lck holds no PID \(expected 10 ASCII characters and a newline, as minicom and screen write\); remove it if no program uses the device$"
rm -f "$lck"

GIMBAL_LOCK_DIR=$tmp/no/such/dir "$ctl" -d "$tmp/lock" status >/dev/null 2>"$tmp/nodir.err"
check "no writable lock folder: the flock alone (exit 0)" 0 $?
expect_text "said once" "$tmp/nodir.err" "^gimbal-ctl: note: $tmp/no/such/dir: not writable \(open: No such file or directory\); the flock alone keeps other programs out$"
[[ $(grep -c "not writable" "$tmp/nodir.err") -eq 1 ]]
check "exactly once" 0 $?

# Every refusal above has its row in docs/bad-input.md (the fixed part of the line).
for text in "in use by PID" "one program at a time drives the gimbal" "holds no PID (expected 10 ASCII characters and a newline, as minicom and screen write); remove it if no program uses the device" \
  "removed the stale lock file" "the flock alone keeps other programs out" "and no controller sends references" "the servos still move after the stop"; do
  grep -qF -- "$text" "$doc"
  check "docs/bad-input.md shows \"$text\"" 0 $?
done

[[ $fails -eq 0 ]] && echo "gimbal_safety.sh: all checks passed" || echo "gimbal_safety.sh: $fails checks failed"
exit $((fails > 0))
