#!/usr/bin/env bash
# gimbal-sim as a user meets it: the device path on stdout, bytes with the frame
# sync on that tty, --link, --truth-out, --print-config, SIGTERM and exit codes.
# Usage: gimbal_sim.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"
sim_pid=
cleanup() {
  [[ -n $sim_pid ]] && kill "$sim_pid" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT

"$bin/gimbal-sim" --print-config >"$tmp/config.json"
check "--print-config exits 0" 0 $?
expect_text "config names its format" "$tmp/config.json" '"format": "virtual-gimbal/1"'
expect_text "config shows the servo knobs" "$tmp/config.json" '"max_accel_deg_s2"'

# Serve with a config, a link and the truth; read the device path from stdout.
mkfifo "$tmp/out"
"$bin/gimbal-sim" --config "$tmp/config.json" --seed 5 --truth-out "$tmp/truth.json" --link "$tmp/gimbal0" \
  >"$tmp/out" 2>"$tmp/err.txt" &
sim_pid=$!
read -r -t 10 dev <"$tmp/out"
[[ -n ${dev:-} && -c $dev ]]
check "device path printed ($dev) is a tty" 0 $?
[[ $(readlink "$tmp/gimbal0") == "$dev" ]]
check "--link points at the device" 0 $?
expect_text "truth written in the calibration format" "$tmp/truth.json" '"format": "imucal-calibration/1"'
expect_text "truth carries time_offset_s" "$tmp/truth.json" '"time_offset_s"'

# Raw mode at 1 Mbaud, then half a second of bytes: the frame sync A5 5A 01 must be there.
stty -F "$dev" raw -echo 1000000 2>/dev/null
timeout 2 head -c 20000 "$dev" >"$tmp/bytes.bin"
size=$(stat -c %s "$tmp/bytes.bin")
[[ $size -ge 20000 ]]
check "20000 bytes arrive within 2 s (got $size)" 0 $?
od -An -tx1 -v "$tmp/bytes.bin" | tr -d '\n' | grep -q 'a5 5a 01 90'
check "servo X telemetry frames (a5 5a 01 90) in the stream" 0 $?

kill -TERM "$sim_pid"
wait "$sim_pid"
rc=$?
sim_pid=
check "SIGTERM ends it with 128+15" 143 $rc
expect_text "statistics on stderr" "$tmp/err.txt" 'ticks'
[[ ! -e "$tmp/gimbal0" ]]
check "--link removed at exit" 0 $?

"$bin/gimbal-sim" --duration-s 0.2 -q >"$tmp/dur.txt" 2>"$tmp/dur.err"
check "--duration-s ends with 0" 0 $?
[[ $(wc -l <"$tmp/dur.txt") -eq 1 && ! -s "$tmp/dur.err" ]]
check "stdout is the device path only, -q keeps stderr empty" 0 $?

"$bin/gimbal-sim" --telemetry fast >/dev/null 2>&1
check "bad --telemetry is a usage error" 2 $?
echo '{"servo_x": {"max_rate_dps": 1}}' >"$tmp/typo.json"
"$bin/gimbal-sim" --config "$tmp/typo.json" >/dev/null 2>"$tmp/typo.err"
check "a config with an unknown key fails" 1 $?
expect_text "the message names the key" "$tmp/typo.err" 'servo_x.max_rate_dps'

[[ $fails -eq 0 ]] && echo "all passed" || echo "$fails failed"
exit $((fails > 0))
