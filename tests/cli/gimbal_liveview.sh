#!/usr/bin/env bash
# Recordings and the live view, as a user meets them:
#  1. recordings are never clobbered: default name logs/gimbal_YYYYmmdd_HHMMSS.csv, an
#     existing log refused without --force, missing folders refused, the final stop line;
#  2. imucal-fit warns on a recording of ours without its stop line (interrupted), not on
#     other writers' logs; a log that says `imu_index_step: 2` has no "lost" IMU samples;
#  3. a bare tty path goes by the baud the gateway reports (reduced at 115200, full at 1M);
#  4. two `monitor --attach` readers on a 60 s run over a PTY: 0 frames lost, every
#     sample delivered, and the tick p99 the same as that of a run without readers
#     going on at the same time (same machine load), within the spread of its windows.
# Usage: gimbal_liveview.sh BIN_DIR
set -uo pipefail
bin=$(cd "$1" && pwd)
source "$(dirname "$0")/lib/common.bash"
export XDG_CONFIG_HOME=$tmp/config
unset GIMBAL_DEVICE
ctl=$bin/gimbal-ctl
sim=$bin/gimbal-sim
fit=$bin/imucal-fit
link_lost="--link-lost-ms 1000"  # a shared machine can stall a process for 100 ms
pids=()
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; rm -rf "$tmp"' EXIT

# --- 1. recordings ----------------------------------------------------------------
mkdir -p "$tmp/w"
(cd "$tmp/w" && "$ctl" -d sim -q --zero-file none $link_lost manual --servo x --mode rate --value 30 --time 0.5 \
  >"$tmp/default.out" 2>"$tmp/default.err")
check "manual records without --log" 0 $?
expect_text "the default name is logs/gimbal_YYYYmmdd_HHMMSS.csv" "$tmp/default.out" '^logs/gimbal_[0-9]{8}_[0-9]{6}\.csv$'
log=$tmp/w/$(head -1 "$tmp/default.out")
expect_text "the log names its writer" "$log" '^# writer: libgimbal '
expect_text "the log ends with its stop line" <(tail -1 "$log") '^# stop: '
sum_before=$(md5sum <"$log")
"$ctl" -d sim -q --zero-file none manual --servo x --mode rate --value 30 --time 0.2 --log "$log" >/dev/null 2>"$tmp/again.err"
check "an existing log is refused" 1 $?
expect_text "the refusal names the file and --force" "$tmp/again.err" "$log: exists; a recording never replaces a file unless asked to \(--force\)"
[[ $(md5sum <"$log") == "$sum_before" ]]
check "the existing log is untouched" 0 $?
"$ctl" -d sim -q --zero-file none manual --servo x --mode rate --value 30 --time 0.2 --log "$log" --force >/dev/null 2>&1
check "--force replaces it" 0 $?
printf 'log_dir = %s\n' "$tmp/nope/deeper" >"$tmp/ctl.conf"
"$ctl" -d sim -q --config "$tmp/ctl.conf" --zero-file none manual --servo x --mode rate --value 30 --time 0.2 \
  >/dev/null 2>"$tmp/nodir.err"
check "a configured log folder that is missing is refused" 1 $?
expect_text "the refusal names the missing folder" "$tmp/nodir.err" "the folder $tmp/nope/deeper does not exist"
[[ ! -e $tmp/nope ]]
check "no folder was created" 0 $?

# --- 2. imucal-fit and the stop line ------------------------------------------------
"$bin/imucal-synth" -o "$tmp/synth.csv" --duration-s 60 --seed 3 2>/dev/null
check "synth writes a run" 0 $?
"$fit" "$tmp/synth.csv" -o "$tmp/cal.json" >/dev/null 2>"$tmp/fit_other.err"
check "fit of another writer's log" 0 $?
! grep -q "interrupted" "$tmp/fit_other.err"
check "another writer's log without a stop line gives no warning" 0 $?
# Ours, cut short: our writer's metadata, no final stop line.
awk 'NR == 1 { print; print "# writer: libgimbal 0.1.0"; next } { print }' "$tmp/synth.csv" >"$tmp/ours_cut.csv"
{ cat "$tmp/ours_cut.csv"; echo "# stop: finished"; } >"$tmp/ours.csv"
"$fit" "$tmp/ours_cut.csv" -o "$tmp/cal2.json" >/dev/null 2>"$tmp/fit_cut.err"
check "fit of an interrupted recording still fits" 0 $?
expect_text "fit warns that the recording was interrupted" "$tmp/fit_cut.err" \
  "warning: $tmp/ours_cut.csv: no final \`# stop:\` line: the recording was interrupted"
"$fit" "$tmp/ours.csv" -o "$tmp/cal3.json" >/dev/null 2>"$tmp/fit_ours.err"
! grep -q "interrupted" "$tmp/fit_ours.err"
check "a complete recording of ours gives no warning" 0 $?
"$fit" validate "$tmp/cal.json" "$tmp/ours_cut.csv" >/dev/null 2>"$tmp/validate_cut.err"
expect_text "validate warns too" "$tmp/validate_cut.err" "the recording was interrupted"
"$fit" apply "$tmp/cal.json" "$tmp/ours_cut.csv" -o "$tmp/applied.csv" >/dev/null 2>"$tmp/apply_cut.err"
expect_text "apply warns too" "$tmp/apply_cut.err" "the recording was interrupted"
# Every second row (reduced telemetry's 125 Hz): the index steps by 2.
awk '/^#/ || !hdr { if (!/^#/) hdr = 1; print; next } { if (n++ % 2 == 0) print }' "$tmp/synth.csv" |
  sed 's/^# rate_hz: .*/# rate_hz: 125/' >"$tmp/half.csv"
awk 'NR == 1 { print; print "# imu_index_step: 2"; next } { print }' "$tmp/half.csv" >"$tmp/half_step.csv"
"$fit" "$tmp/half.csv" -o "$tmp/cal4.json" >/dev/null 2>"$tmp/fit_half.err"
expect_text "every second row without imu_index_step: IMU samples reported lost" "$tmp/fit_half.err" "IMU samples were lost"
"$fit" "$tmp/half_step.csv" -o "$tmp/cal5.json" >/dev/null 2>"$tmp/fit_step.err"
check "fit of the imu_index_step log" 0 $?
! grep -q "IMU samples were lost" "$tmp/fit_step.err"
check "with imu_index_step: 2 the skipped samples are no loss" 0 $?

# --- 3. bare tty paths go by the gateway's baud --------------------------------------
# start_sim NAME [gimbal-sim flags…]: serves behind $tmp/NAME (a symlink to the PTY).
start_sim() {
  local name=$1
  shift
  "$sim" -q --link "$tmp/$name" "$@" >"$tmp/$name.paths" 2>"$tmp/$name.sim.err" &
  pids+=($!)
  for _ in $(seq 100); do [[ -L $tmp/$name ]] && return 0; sleep 0.05; done
  echo "FAIL gimbal-sim $name did not come up:"; cat "$tmp/$name.sim.err"; fails=$((fails + 1))
}
start_sim slow --baud 115200
"$ctl" -d "$tmp/slow" -q --zero-file none $link_lost manual --servo both --mode rate --value 40 --time 2 \
  --log "$tmp/slow.csv" >/dev/null 2>"$tmp/slow.err"
check "a run on a bare path to a 115200-baud gateway" 0 $?
expect_text "its log says the row rate of reduced telemetry" "$tmp/slow.csv" '^# rate_hz: 125$'
expect_text "and the IMU index step" "$tmp/slow.csv" '^# imu_index_step: 2$'
expect_text "the device names the gateway's baud" "$tmp/slow.csv" '^# device: serial:.*@115200$'
# t steps by 8 ms (125 Hz): the median step of the rows.
step=$(awk -F, '/^#/ { next } !h { h = 1; next } { if (NR > 3) print $1 - p; p = $1 }' "$tmp/slow.csv" | sort -g |
  awk '{ a[NR] = $1 } END { printf "%.4f", a[int((NR + 1) / 2)] }')
[[ $step == 0.0080 ]]
check "reduced rows come every 8 ms (median step $step s)" 0 $?
kill "${pids[-1]}" 2>/dev/null
start_sim fast
"$ctl" -d "$tmp/fast" -q --zero-file none $link_lost manual --servo both --mode rate --value 40 --time 1 \
  --log "$tmp/fast.csv" >/dev/null 2>"$tmp/fast.err"
check "a run on a bare path to a 1 Mbaud gateway" 0 $?
expect_text "its log is at 250 Hz (full telemetry, not switched to reduced)" "$tmp/fast.csv" '^# rate_hz: 250$'
! grep -q '^# imu_index_step' "$tmp/fast.csv"
check "full telemetry has no index step" 0 $?
kill "${pids[-1]}" 2>/dev/null

# --- 4. two attached readers on a 60 s run --------------------------------------------
# A is watched; B is the same job without readers, at the same time (both record).
# Two sims and two 250 Hz runs at once on a loaded machine: 3 s before a link is lost.
duration=60
link_lost="--link-lost-ms 3000"
for n in A B1; do start_sim "$n"; done
"$ctl" -d "$tmp/A" --zero-file none $link_lost manual --servo both --mode rate --value 60 --time $duration \
  --log "$tmp/A.csv" >/dev/null 2>"$tmp/A.err" &
run_a=$!
"$ctl" -d "$tmp/B1" --zero-file none $link_lost manual --servo both --mode rate --value 60 --time $duration \
  --log "$tmp/B1.csv" >/dev/null 2>"$tmp/B1.err" &
run_b1=$!
pids+=($run_a $run_b1)
for _ in $(seq 200); do [[ -s $tmp/A.csv ]] && grep -qv '^#' "$tmp/A.csv" && break; sleep 0.05; done
# Reader 1 also shows the IMU calibrated (the synthetic run's fit: another IMU of the
# same chips, so |acc1| is g within the few % the two differ).
cal_flag=(--calibration "$tmp/cal.json")
for r in 1 2; do
  [[ $r == 2 ]] && cal_flag=()
  COLUMNS=120 timeout $((duration + 40)) "$ctl" monitor --attach "$tmp/A" "${cal_flag[@]}" </dev/null \
    >"$tmp/mon$r.out" 2>"$tmp/mon$r.err" &
  mon[$r]=$!
  pids+=(${mon[$r]})
done
wait $run_a
check "the watched run ends well" 0 $?
wait $run_b1
check "the run without readers ends well" 0 $?
rows=$(grep -v '^#' "$tmp/A.csv" | tail -n +2 | wc -l)
for r in 1 2; do
  wait ${mon[$r]}
  check "reader $r ends when the job ends" 0 $?
  sed 's/^/     /' "$tmp/mon$r.err"
  expect_text "reader $r lost nothing" "$tmp/mon$r.err" "; 0 missed \(feed sequence gaps 0, not delivered 0\)"
  last=$(sed -nE 's/.*feed seq [0-9]+\.\.([0-9]+).*/\1/p' "$tmp/mon$r.err")
  [[ -n $last && $((last + 1)) -eq $rows ]]
  check "reader $r got every sample up to the last of the $rows rows (last seq ${last:-none})" 0 $?
  expect_text "reader $r drew the IMU" "$tmp/mon$r.out" "acc1 MPU-6050"
done
acc_norm=$(grep -ao 'acc1 MPU-6050 [^[:cntrl:]]*m/s^2' "$tmp/mon1.out" | tail -1 | awk '{ print $(NF - 1) }')
awk -v n="${acc_norm:-0}" 'BEGIN { exit !(n > 9.0 && n < 10.6) }'
check "reader 1 shows acc1 calibrated in SI, |acc1| = ${acc_norm:-none} m/s^2 (g within 8 %)" 0 $?
expect_text "reader 2 shows the raw counts only" <(grep -ac 'm/s^2' "$tmp/mon2.out") '^0$'
expect_text "the chart fills the 120 columns" "$tmp/mon2.out" "^        \+-{110}[^-]"
expect_text "the watched run lost no frames" "$tmp/A.err" "^link: [0-9]+ frames, 0 corrupt, 0 dropped"
for n in A B1; do grep -E "^ticks:" "$tmp/$n.err" | sed "s/^/     $n /"; done

# The p99 of each 5 s window (the progress lines), the first (start-up) left out.
windows() { sed -nE 's/.*tick p99 ([0-9.]+) ms.*/\1/p' "$1" | tail -n +2; }
windows "$tmp/A.err" >"$tmp/wA"
windows "$tmp/B1.err" >"$tmp/wB"
verdict=$(awk -v fa="$tmp/wA" -v fb="$tmp/wB" '
  function median(v, n,   i, j, t) {
    for (i = 2; i <= n; i++) { t = v[i]; for (j = i - 1; j >= 1 && v[j] > t; j--) v[j + 1] = v[j]; v[j + 1] = t }
    return n % 2 ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
  }
  BEGIN {
    while ((getline x < fa) > 0) a[++na] = x
    while ((getline x < fb) > 0) b[++nb] = x
    if (na < 8 || nb < 8) { print "too few windows", na, nb; exit }
    ma = median(a, na); mb = median(b, nb)
    for (i = 1; i <= nb; i++) d[i] = (b[i] > mb ? b[i] - mb : mb - b[i])
    sigma = 1.4826 * median(d, nb)  # the spread of a window p99 without readers
    # Unchanged within noise: the typical window p99 with readers is within 3 sigma of
    # the runs without (0.001 ms: the printed resolution).
    tol = 3 * sigma + 0.001
    printf "%s median window p99 with readers %.3f ms, without %.3f ms, window sigma %.3f ms, tolerance %.3f ms (%d, %d windows)\n",
      (ma - mb <= tol ? "ok" : "FAIL"), ma, mb, sigma, tol, na, nb
  }')
echo "     $verdict"
[[ $verdict == ok* ]]
check "tick p99 with two readers is unchanged within the spread of the runs without" 0 $?

[[ $fails -eq 0 ]] && echo "gimbal_liveview.sh: all checks passed" || echo "gimbal_liveview.sh: $fails checks failed"
exit $(( fails > 0 ))
