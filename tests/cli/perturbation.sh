#!/usr/bin/env bash
# The perturbation suite (docs/calibration-model.md, "Perturbation suite"): one
# synthetic run rewritten as other recording set-ups write it (imucal-perturb), each
# fitted with default options. Every case must exit 0 and give, per sensor and
# parameter group, an error against the truth within 1.2x of the clean log's, or
# within 1.2x of the group's noise floor where the clean error is below it.
# Usage: perturbation.sh BIN_DIR [--print]   (--print: also print the table rows)
set -uo pipefail
bin=$(cd "$1" && pwd)
print=0
[[ ${2:-} == --print ]] && print=1
source "$(dirname "$0")/lib/common.bash"
if [[ ! -x $bin/imucal-perturb ]]; then echo "skip: no imucal-perturb in $bin"; exit 0; fi

# Noise floors per group: about twice the clean fit's largest 1σ of that group on
# this run (imucal-fit prints them), so a parameter whose clean error is a lucky
# draw near zero is held to what the noise allows. Scale ppm, misalignment mrad,
# gyro offset rad/s, accelerometer offset m/s^2, lever arm mm.
floor_scale=60 floor_mis=0.06 floor_gyr_off=2e-5 floor_acc_off=2e-3 floor_lever=0.10

duration=90
"$bin/imucal-synth" -o "$tmp/clean.csv" --truth-out "$tmp/truth.json" --duration-s $duration --seed 11 \
  --encoder-error-deg 0 2>/dev/null
check "imucal-synth writes the clean run" 0 $?
# Clock drift: the same IMU and seed sampled 200 ppm faster than the rate_hz (250)
# the log states, then stamped on receipt.
"$bin/imucal-synth" -o "$tmp/fast.csv" --duration-s $duration --seed 11 --encoder-error-deg 0 \
  --rate-hz 250.05 2>/dev/null
check "imucal-synth writes the 200 ppm run" 0 $?

perturb() {  # perturb NAME INPUT ARGS...
  local name=$1 input=$2
  shift 2
  "$bin/imucal-perturb" "$input" -o "$tmp/$name.csv" --seed 5 "$@" 2>/dev/null
  check "imucal-perturb $name" 0 $?
}
perturb jitter_0.2ms "$tmp/clean.csv" --jitter-ms 0.2
perturb jitter_1ms "$tmp/clean.csv" --jitter-ms 1
perturb jitter_4ms "$tmp/clean.csv" --jitter-ms 4
perturb ftdi_20hz "$tmp/clean.csv" --poll-hz 20 --usb-latency-ms 16
perturb dropped_2pc "$tmp/clean.csv" --drop-percent 2 --jitter-ms 0.2
perturb duplicated_1pc "$tmp/clean.csv" --duplicate-percent 1 --jitter-ms 0.2
perturb drift_200ppm "$tmp/fast.csv" --jitter-ms 0.2
perturb gap_2s "$tmp/clean.csv" --gap-at-s 40 --gap-s 2 --jitter-ms 0.2
# A logger without an IMU index: lumps, and the grid from the row order alone.
perturb ftdi_20hz_no_index "$tmp/clean.csv" --poll-hz 20 --usb-latency-ms 16 --no-index
# The seed's set-up: a 20 Hz timer reading an FTDI with 16 ms latency, a loaded PC
# (5 ms timer jitter), a few lost and repeated rows; its logs have IMU_data_index.
perturb seed_style "$tmp/clean.csv" --poll-hz 20 --usb-latency-ms 16 --poll-jitter-ms 5 --jitter-ms 1 \
  --drop-percent 0.5 --duplicate-percent 0.5

# errors NAME: "sensor scale mis offset lever" lines from a default fit of NAME.csv.
errors() {
  "$bin/imucal-fit" "$tmp/$1.csv" -o "$tmp/$1.json" --truth "$tmp/truth.json" >"$tmp/$1.txt" 2>"$tmp/$1.err"
  local rc=$?
  check "$1: imucal-fit with default options" 0 $rc
  [[ $rc -eq 0 ]] || { cat "$tmp/$1.err"; return; }
  awk '/errors against truth/ {on = 1; next} on && NF >= 5 && $1 ~ /^(acc|gyr)/ {print $1, $2, $3, $4, $6}' \
    "$tmp/$1.txt" >"$tmp/$1.err_table"
}
errors clean
[[ $print -eq 1 ]] && { echo "clean:"; cat "$tmp/clean.err_table"; }
for name in jitter_0.2ms jitter_1ms jitter_4ms ftdi_20hz ftdi_20hz_no_index dropped_2pc duplicated_1pc drift_200ppm \
  gap_2s seed_style; do
  errors $name
  [[ -s $tmp/$name.err_table ]] || continue
  line=$(grep -m1 '^imucal-fit: time base:' "$tmp/$name.err" | sed 's/^imucal-fit: //')
  echo "     $name: $line"
  [[ $print -eq 1 ]] && cat "$tmp/$name.err_table"
  awk -v name=$name -v fs=$floor_scale -v fm=$floor_mis -v fgo=$floor_gyr_off -v fao=$floor_acc_off \
    -v fl=$floor_lever '
    function lim(clean, floor) { return 1.2 * (clean > floor ? clean : floor) }
    NR == FNR { s[$1] = $2; m[$1] = $3; o[$1] = $4; l[$1] = $5; next }
    {
      n++
      fo = ($1 ~ /^gyr/) ? fgo : fao
      bad = ""
      if ($2 > lim(s[$1], fs)) bad = bad sprintf(" scale %s ppm (clean %s)", $2, s[$1])
      if ($3 > lim(m[$1], fm)) bad = bad sprintf(" misalignment %s mrad (clean %s)", $3, m[$1])
      if ($4 > lim(o[$1], fo)) bad = bad sprintf(" offset %s (clean %s)", $4, o[$1])
      if ($5 != "-" && $5 > lim(l[$1], fl)) bad = bad sprintf(" lever %s mm (clean %s)", $5, l[$1])
      if (bad != "") { print "FAIL " name " " $1 ":" bad; fail = 1 } else print "ok   " name " " $1 " within 1.2x of the clean errors"
    }
    END { if (n < 4) { print "FAIL " name ": only " n " sensors"; fail = 1 } exit fail }' \
    "$tmp/clean.err_table" "$tmp/$name.err_table"
  [[ $? -eq 0 ]] || fails=$((fails + 1))
done

[[ $fails -eq 0 ]] && echo "all passed" || echo "$fails failed"
exit $((fails > 0))
