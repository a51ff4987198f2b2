#!/usr/bin/env bash
# gimbal-ctl against gimbal-sim over a real PTY when things go wrong: kill -9 of
# gimbal-ctl mid-run (the log reads back with at most the last second missing),
# the cable pulled for good (exit 4, log valid up to the fault), pulled and
# plugged back with --reconnect (one log, a marked gap), a gateway reset (exit 5),
# a silent servo (exit 5), and line noise (counted, the run goes on).
# Usage: gimbal_faults.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
source "$(dirname "$0")/lib/common.bash"
export XDG_CONFIG_HOME=$tmp/config
unset GIMBAL_DEVICE
ctl=$bin/gimbal-ctl
sim=$bin/gimbal-sim
# A shared CI machine can stall a process for 100 ms: motion here gets 1 s.
link_lost="--link-lost-ms 1000"
sims=()
trap 'for p in "${sims[@]}"; do kill "$p" 2>/dev/null; done; rm -rf "$tmp"' EXIT

# start_sim NAME [gimbal-sim flags…]: serves behind $tmp/NAME (a symlink to the PTY).
start_sim() {
  for p in "${sims[@]}"; do kill "$p" 2>/dev/null; done  # one at a time: the earlier ones are done
  local name=$1
  shift
  "$sim" -q --link "$tmp/$name" "$@" >"$tmp/$name.paths" 2>"$tmp/$name.sim.err" &
  sims+=($!)
  for _ in $(seq 100); do [[ -L $tmp/$name ]] && return 0; sleep 0.05; done
  echo "FAIL gimbal-sim $name did not come up:"; cat "$tmp/$name.sim.err"; fails=$((fails + 1))
}

# The last t of a log's complete data lines (a quick look; the reader check below
# is the library's own, imucal::read_run_log, through the gimbal_tests binary).
last_t() { grep -v '^#' "$1" | tail -n +2 | awk -F, 'NF > 30 { t = $1 } END { print t }'; }

# 1. Durability: kill -9 during a run; at most the last second is missing.
start_sim dur
profile=$tmp/rate.txt
printf 'SEQ_RATE\n' >"$profile"
for i in $(seq 1 3000); do echo "$i 20 -20"; done >>"$profile"  # 12 s at 250 Hz
"$ctl" -d "$tmp/dur" $link_lost -q run "$profile" --log "$tmp/dur.csv" >/dev/null 2>"$tmp/dur.err" &
pid=$!
# The recorder flushes its first row at once: that is when t = 0 was on disk.
for _ in $(seq 400); do
  [[ -f $tmp/dur.csv ]] && grep -qv '^#' "$tmp/dur.csv" && [[ $(grep -vc '^#' "$tmp/dur.csv") -ge 2 ]] && break
  sleep 0.01
done
t_first=$(date +%s.%N)
sleep 4.3
t_kill=$(date +%s.%N)
kill -9 $pid
wait $pid 2>/dev/null
check "kill -9 ends gimbal-ctl" 137 $?
elapsed=$(awk -v a="$t_first" -v b="$t_kill" 'BEGIN { printf "%.3f", b - a }')
# At most the last second (the flush interval) missing; 50 ms for the first row's own flush and the kill.
GIMBAL_DURABILITY_LOG=$tmp/dur.csv GIMBAL_DURABILITY_MIN_T=$(awk -v e="$elapsed" 'BEGIN { print e - 1.05 }') \
  "$bin/gimbal_tests" --gtest_filter='Durability.ReadsBackAKilledRecording' >"$tmp/dur.read" 2>&1
check "the killed log reads back with at most the last second missing (ran $elapsed s)" 0 $?
grep -E "^(read back|reader:)" "$tmp/dur.read" | sed 's/^/     /'
expect_text "the reader reports the rows and the last t" "$tmp/dur.read" "read back [0-9]+ rows, last t [0-9.]+ s"

# 2. The cable pulled for good: exit 4, the log valid up to it.
start_sim pull --faults "unplug@2.5"
"$ctl" -d "$tmp/pull" $link_lost manual --servo both --mode rate --value 30 --time 6 --log "$tmp/pull.csv" \
  >/dev/null 2>"$tmp/pull.err"
check "a pulled cable exits 4" 4 $?
expect_text "it says the link was lost" "$tmp/pull.err" "LINK LOST: .*hangup"
expect_text "it counts the hangup" "$tmp/pull.err" "faults: .* 1 hangups"
expect_text "the log marks the fault" "$tmp/pull.csv" "^# fault: link_lost"
expect_text "the log marks the stop" "$tmp/pull.csv" "^# stop: link_lost"
t=$(last_t "$tmp/pull.csv")
awk -v t="$t" 'BEGIN { exit !(t > 1.0 && t < 2.6) }'
check "rows up to the pull (last t $t s)" 0 $?

# 3. Pulled and plugged back 1 s later, --reconnect: one log with a marked gap.
start_sim replug --faults "unplug@2.5:1"
"$ctl" -d "$tmp/replug" $link_lost --reconnect manual --servo both --mode rate --value 30 --time 5 \
  --log "$tmp/replug.csv" >/dev/null 2>"$tmp/replug.err"
check "a re-plugged cable with --reconnect finishes (exit 0)" 0 $?
expect_text "it says it reconnected" "$tmp/replug.err" "reconnected; the job goes on"
expect_text "it counts the reconnect" "$tmp/replug.err" "1 hangups.* 1 reconnects"
expect_text "gimbal-sim came back on a new PTY" <(sed -n 2p "$tmp/replug.paths") "^/dev/pts/"
expect_text "the log marks the gap" "$tmp/replug.csv" "^# gap: t=[0-9.]+\.\.[0-9.]+ s \([0-9.]+ s without data\): reconnected after link_lost"
expect_text "the log says it finished" "$tmp/replug.csv" "^# stop: finished"
GIMBAL_DURABILITY_LOG=$tmp/replug.csv GIMBAL_DURABILITY_MIN_T=4.5 GIMBAL_DURABILITY_GAPS=1 \
  "$bin/gimbal_tests" --gtest_filter='Durability.ReadsBackAKilledRecording' >"$tmp/replug.read" 2>&1
check "the reconnected log reads back, t monotonic, one gap" 0 $?

# 4. A gateway reset: exit 5; with --reconnect the run goes on.
start_sim reset --faults "reset@2.5"
"$ctl" -d "$tmp/reset" $link_lost manual --servo y --mode rate --value 30 --time 5 --log "$tmp/reset.csv" \
  >/dev/null 2>"$tmp/reset.err"
check "a gateway reset exits 5" 5 $?
expect_text "it says the gateway reset" "$tmp/reset.err" "DEVICE FAULT: the gateway reset"
expect_text "it counts it" "$tmp/reset.err" "1 gateway resets"
expect_text "the log marks it" "$tmp/reset.csv" "^# fault: device_fault: the gateway reset"

# 5. A silent servo: exit 5; status reports it too.
start_sim silent --faults "silent@2.5:x"
"$ctl" -d "$tmp/silent" $link_lost manual --servo both --mode rate --value 30 --time 5 --no-log \
  >/dev/null 2>"$tmp/silent.err"
check "a silent servo exits 5" 5 $?
expect_text "it names the servo" "$tmp/silent.err" "servo x stopped answering"
"$ctl" -d "$tmp/silent" $link_lost status --duration-s 1.5 >"$tmp/silent_status.txt" 2>&1
check "status on the silent servo exits 5" 5 $?
expect_text "status shows the fault counts" "$tmp/silent_status.txt" "^faults .* 1 servo silences"

# 6. Line noise: counted, shown, the run goes on.
start_sim noise --faults "garbage@2:200,flip@3:3,drop@4:20"
"$ctl" -d "$tmp/noise" $link_lost manual --servo x --mode rate --value 30 --time 5 --log "$tmp/noise.csv" \
  >/dev/null 2>"$tmp/noise.err"
rc=$?
check "line noise does not stop the run" 0 $rc
[[ $rc -eq 0 ]] || cat "$tmp/noise.err"
expect_text "the damage is counted" "$tmp/noise.err" "faults: [0-9]+ corrupt frames, [0-9]+ frames dropped, [1-9][0-9]+ bytes discarded"

[[ $fails -eq 0 ]] && echo "gimbal_faults.sh: all checks passed" || echo "gimbal_faults.sh: $fails checks failed"
exit $((fails > 0))
