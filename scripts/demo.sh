#!/usr/bin/env bash
# The main job, end to end, on a fresh machine: install what is missing, build,
# then the first complete calibration on the virtual gimbal: gimbal-sim serves it
# on a pseudo-terminal, gimbal-ctl runs the recommended calibration profile over
# that PTY recording a log (and its Matlab export, gimbal_demo.m: a name that
# shadows no Octave function), imucal-fit fits the log and
# prints the parameter table and the errors against the simulator's truth.
# About 3 minutes of motion in real time.
# Usage: scripts/demo.sh [OUT_DIR] [PROFILE]   (default: out/demo, examples/profiles/calibration.txt)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh build >/dev/null
out=${1:-out/demo}
profile=${2:-examples/profiles/calibration.txt}
mkdir -p "$out"
bin=build/bin

"$bin/gimbal-sim" --truth-out "$out/truth.json" --duration-s 600 >"$out/sim-device.txt" 2>"$out/sim.log" &
sim=$!
trap 'kill -TERM "$sim" 2>/dev/null; wait "$sim" 2>/dev/null || true' EXIT
for _ in $(seq 50); do [[ -s $out/sim-device.txt ]] && break; sleep 0.1; done
device="serial:$(head -1 "$out/sim-device.txt")@1000000"
echo "virtual gimbal on $device" >&2

# The simulator is a process on this machine: give its link 500 ms before calling it
# lost (the real gateway gets the default 100 ms), so a busy machine does not end the demo.
# --force: out/demo is the demo's own; a second demo replaces the first one's run.
"$bin/gimbal-ctl" --device "$device" --zero-file none --link-lost-ms 500 run "$profile" \
  --log "$out/gimbal_demo.csv" --matlab "$out/gimbal_demo.m" --force >/dev/null
# --field-ut: the virtual gimbal's Earth field, |(20, 0, -44)| uT (docs/virtual-gimbal.md),
# so the magnetometer comes out in uT and compares with the truth.
"$bin/imucal-fit" "$out/gimbal_demo.csv" -o "$out/calibration.json" --truth "$out/truth.json" --field-ut 48.33
