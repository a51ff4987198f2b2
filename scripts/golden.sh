#!/usr/bin/env bash
# The tools' observable behaviour on a fixed corpus of commands, recorded so that a
# refactoring can show it changed nothing: run it before and after, then compare.
#
#   scripts/golden.sh [BIN_DIR] OUT_DIR       record (BIN_DIR default build/bin; OUT_DIR new or empty)
#   scripts/golden.sh --compare DIR_A DIR_B   diff two recordings; exit 1 on any difference
#
#   scripts/golden.sh build/bin ../golden-before && git checkout … && (build) &&
#   scripts/golden.sh build/bin ../golden-after && scripts/golden.sh --compare ../golden-before ../golden-after
#
# Every command is a case: OUT_DIR/NAME/ holds `cmd` (the command line), `stdout`, `stderr`,
# `exit` (its exit code) and `files/`, the folder the command ran in, with every file it
# wrote. Inputs are made here deterministically (imucal-synth with fixed seeds, an awk
# generator of static poses) or come from tests/data/; a case reads another's files by
# relative path (`from NAME F`: ../../NAME/files/F), so the paths a tool prints are the
# same in every recording. gimbal-ctl runs only
# commands that need no real time (help, profile checks, upload --dry-run, zero); no
# PTY, no motion. About 1 min on one core.
#
# Normalisation (sed, applied to every recorded text file after the run; nothing is left out):
#   N1  the absolute OUT_DIR, source and BIN_DIR paths      -> <OUT>, <SRC>, <BIN>
#   N2  time stamps of the day(s) the recording ran (UTC): 2026-12-22T11:24:30Z,
#       "2026-12-22 11:24:30 UTC", gimbal_20261222_112430   -> <DATE>
#       (a date of another day, e.g. an input's `created`, is kept: it is data)
#   N3  a version with a git hash (0.1.0-3-gabc1234, +gabc1234)          -> <VERSION>
# and the SHA-256 of an input in a report is kept (the input is deterministic). PNG
# figures are compared byte for byte (gnuplot writes no time stamp into them).
set -uo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)

if [[ ${1:-} == --compare ]]; then
  [[ $# -eq 3 && -d $2 && -d $3 ]] || { echo "usage: golden.sh --compare DIR_A DIR_B" >&2; exit 2; }
  a=$(cd "$2" && pwd) b=$(cd "$3" && pwd) differ=0
  only=$(diff -rq "$a" "$b" | grep '^Only in ' || true)
  if [[ -n $only ]]; then
    echo "$only"
    differ=1
  fi
  while IFS= read -r f; do
    differ=1
    echo "=== ${f#./}"
    if ! grep -qI '' "$a/$f"; then
      echo "    binary files differ ($(stat -c %s "$a/$f") and $(stat -c %s "$b/$f") bytes)"
    else
      diff -u "$a/$f" "$b/$f" | head -40
      [[ $(diff -u "$a/$f" "$b/$f" | wc -l) -gt 40 ]] && echo "    … (diff truncated at 40 lines)"
    fi
  done < <(cd "$a" && find . -type f | sort | while IFS= read -r f; do
    [[ -f $b/$f ]] && ! cmp -s "$f" "$b/$f" && echo "$f"
  done)
  cases=$(find "$a" -mindepth 1 -maxdepth 1 -type d | wc -l)
  if [[ $differ -eq 0 ]]; then
    echo "golden.sh: $cases cases, no difference"
  else
    echo "golden.sh: the recordings differ"
  fi
  exit $differ
fi

bin=$src/build/bin
if [[ $# -eq 2 ]]; then bin=$1; shift; fi
[[ $# -eq 1 ]] || { echo "usage: golden.sh [BIN_DIR] OUT_DIR | golden.sh --compare DIR_A DIR_B" >&2; exit 2; }
bin=$(cd "$bin" && pwd) || exit 2
for t in imucal-fit imucal-synth imucal-encoder imucal-perturb gimbal-ctl gimbal-sim; do
  [[ -x $bin/$t ]] || { echo "golden.sh: $bin/$t is not built" >&2; exit 2; }
done
out=$1
mkdir -p "$out" || exit 2
out=$(cd "$out" && pwd)
[[ -z $(ls -A "$out") ]] || { echo "golden.sh: $out is not empty" >&2; exit 2; }

export PATH=$bin:$PATH LC_ALL=C TZ=UTC
export XDG_CONFIG_HOME=$out/.config  # gimbal-ctl's zero and settings: never the user's
unset GIMBAL_DEVICE
data=$src/tests/data

# The N1-N3 rules of the header, on one file in place ($days: the run's dates).
day_start=$(date -u +%F)
normalise() {
  local d8=${days//-/}
  sed -i -E \
    -e "s#${out}#<OUT>#g; s#${bin}#<BIN>#g; s#${src}#<SRC>#g" \
    -e "s#(${days})[T ][0-9]{2}:[0-9]{2}:[0-9]{2}(\.[0-9]+)?( ?UTC|Z)?#<DATE>#g" \
    -e "s#gimbal_(${d8})_[0-9]{6}#gimbal_<DATE>#g" \
    -e 's#\b[0-9]+\.[0-9]+\.[0-9]+(-[0-9]+)?-g[0-9a-f]{7,}(-dirty)?\b#<VERSION>#g; s#\+g[0-9a-f]{7,}\b#<VERSION>#g' \
    "$1"
}

# run NAME CMD…: runs CMD in OUT_DIR/NAME/files with stdin from /dev/null.
run() {
  local name=$1; shift
  local d=$out/$name
  mkdir -p "$d/files"
  printf '%q ' "$@" | sed 's/ $//' >"$d/cmd"
  echo >>"$d/cmd"
  (cd "$d/files" && timeout 120 "$@" </dev/null >"$d/stdout" 2>"$d/stderr")
  echo $? >"$d/exit"
}
# from NAME FILE: the path of another case's file, as a command in a case sees it.
from() { echo "../../$1/files/$2"; }

# --- inputs, made deterministically ----------------------------------------------------
run synth_run imucal-synth -o run.csv --truth-out truth.json --matlab run.m --duration-s 30 --seed 4
run synth_run_b imucal-synth -o run_b.csv --duration-s 20 --seed 9 --truth-seed 4
run synth_enc imucal-synth -o enc.csv --constant-rate-deg-s 90,0 --duration-s 30 --encoder-error-deg 2 --no-mag --seed 3
run synth_static imucal-synth -o static.csv --constant-rate-deg-s 0,0 --duration-s 30 --no-mag --seed 6
run synth_waved imucal-synth --hand-waved -o waved.csv --truth-out truth.json --mount-deg 4
run synth_temp imucal-synth -o t35.csv --duration-s 20 --seed 75 --truth-seed 7 --no-mag --temp-coefficients \
  --temperature-c 35
# Static poses placed by hand, as imucal-fit static wants them (imucal-synth makes none):
# 30 s at rest, then 18 poses of 3 s with 1.5 s turns between them; the accelerometer
# and gyro of known scale and bias, Park-Miller noise (exact in awk's doubles).
static_poses_awk='function rnd() { s = (s * 16807) % 2147483647; return s / 2147483647 }
     function gauss() { return rnd() + rnd() + rnd() + rnd() - 2 }  # var 1/3
     function emit(gx, gy, gz, wx, wy, wz) {
       printf "%.3f %d %d %d %d %d %d\n", t, (gx * 9.80665) / 0.0012 + 41 + 6 * gauss(), (gy * 9.80665) / 0.00118 - 23 + 6 * gauss(),
         (gz * 9.80665) / 0.00121 + 12 + 6 * gauss(), wx / 1.5e-4 + 15 + 3 * gauss(), wy / 1.52e-4 - 9 + 3 * gauss(),
         wz / 1.49e-4 + 4 + 3 * gauss()
       t += 0.01
     }
     BEGIN {
       s = 7; t = 0; r = sqrt(0.5)
       n = split("0 0 1;1 0 0;0 1 0;-1 0 0;0 -1 0;0 0 -1;" r " " r " 0;0 " r " " r ";" r " 0 " r ";-" r " " r " 0;0 -" r " " r ";-" r " 0 " r ";" r " -" r " 0;0 " r " -" r ";" r " 0 -" r ";-" r " -" r " 0;0 -" r " -" r ";-" r " 0 -" r, d, ";")
       print "# t ax ay az gx gy gz: generated static poses (rest 30 s, then 18 poses of 3 s)"
       split(d[1], p, " ")
       for (i = 0; i < 3000; i++) emit(p[1], p[2], p[3], 0, 0, 0)
       for (k = 2; k <= n; k++) {
         split(d[k], q, " ")
         cx = p[2] * q[3] - p[3] * q[2]; cy = p[3] * q[1] - p[1] * q[3]; cz = p[1] * q[2] - p[2] * q[1]
         c = sqrt(cx * cx + cy * cy + cz * cz); dot = p[1] * q[1] + p[2] * q[2] + p[3] * q[3]
         th = atan2(c, dot); cx /= c; cy /= c; cz /= c
         ux = cy * p[3] - cz * p[2]; uy = cz * p[1] - cx * p[3]; uz = cx * p[2] - cy * p[1]  # n x p
         for (i = 0; i < 150; i++) {
           f = th * (i + 0.5) / 150; w = th / 1.5
           emit(p[1] * cos(f) + ux * sin(f), p[2] * cos(f) + uy * sin(f), p[3] * cos(f) + uz * sin(f), -w * cx, -w * cy, -w * cz)
         }
         for (i = 0; i < 300; i++) emit(q[1], q[2], q[3], 0, 0, 0)
         p[1] = q[1]; p[2] = q[2]; p[3] = q[3]
       }
     }'
run static_poses awk "$static_poses_awk"
run perturb imucal-perturb "$(from synth_run run.csv)" -o perturbed.csv --jitter-ms 0.2 --poll-hz 20 \
  --drop-percent 1 --duplicate-percent 1 --seed 2

# --- imucal-fit --------------------------------------------------------------------------
run fit_default imucal-fit "$(from synth_run run.csv)" -o cal.json --truth "$(from synth_run truth.json)"
run fit_report imucal-fit "$(from synth_run run.csv)" -o cal.json --report report -q
run fit_json_stdout imucal-fit fit "$(from synth_run run.csv)" -o - --format json -q
run fit_terms imucal-fit "$(from synth_run run.csv)" --gyro-gsens --size-effect -o cal.json
run fit_seed2 imucal-fit "$(from synth_run run.csv)" --model seed2 --loss huber --encoder-harmonics 0 -q
run fit_two_logs_best imucal-fit "$(from synth_run run.csv)" "$(from synth_run_b run_b.csv)" --model best -q
run fit_matlab imucal-fit "$(from synth_run run.m)" -o cal.json -q
run fit_perturbed imucal-fit "$(from perturb perturbed.csv)" -o cal.json -q
run fit_temperature_one_log imucal-fit "$(from synth_temp t35.csv)" --temperature -q
run encoder_x imucal-encoder "$(from synth_enc enc.csv)" --axis x --from-s 2 --lut-out lut.csv --header-out lut_x.h \
  --stats-out stats.csv --full
run encoder_x_fourier imucal-encoder "$(from synth_enc enc.csv)" --axis x --from-s 2 --estimator fourier --harmonics 8 \
  --check-lut "$(from encoder_x lut.csv)"
run encoder_y_bad imucal-encoder "$(from synth_enc enc.csv)" --axis y --from-s 2 --lut-out lut.csv
run fit_encoder_lut imucal-fit "$(from synth_run run.csv)" --encoder-harmonics 0 \
  --encoder-lut-x "$(from encoder_x lut.csv)" -q -o cal.json

cal=$(from fit_default cal.json)
run validate imucal-fit validate "$cal" "$(from synth_run_b run_b.csv)" --fit-run "$(from synth_run run.csv)"
run validate_json imucal-fit validate "$cal" "$(from synth_run_b run_b.csv)" --format json -q
run validate_report imucal-fit validate "$cal" "$(from synth_run_b run_b.csv)" --report report -q
run apply imucal-fit apply "$cal" "$(from synth_run_b run_b.csv)" -o applied.csv
run static_gimbal_run imucal-fit static "$(from synth_run run.csv)" --init-rest-s 5 -o static.json
run static_poses_fit imucal-fit static ../../static_poses/stdout -o static.json
run static_poses_json imucal-fit static ../../static_poses/stdout --no-gyro --min-poses 12 --format json -q
run static_ferraris imucal-fit static "$data/imucal-ferraris/example_ferraris_session.csv" --columns 0,4,5,6,1,2,3 \
  --time-scale-s 0.009765625 -o static.json
run noise imucal-fit noise "$(from synth_static static.csv)" --calibration "$cal" -o noise.json
run noise_json imucal-fit noise "$(from synth_static static.csv)" --sensors gyr1,acc1 --format json -q
run mag imucal-fit mag "$(from synth_run run.csv)" --field-ut 48.36 -o mag.json
run mag_normalised_json imucal-fit mag "$(from synth_run run.csv)" --format json -q
run mag_merge imucal-fit mag "$(from synth_run run.csv)" --merge "$cal" -q -o all.json
run mag_free imucal-fit mag --free "$(from synth_waved waved.csv)" --field-ut 50 -o cal.json
run mag_free_no_accel imucal-fit mag --free "$(from synth_waved waved.csv)" --no-accel --format json -q
ferraris=$data/imucal-ferraris
run ferraris imucal-fit ferraris "$ferraris/example_ferraris_session.csv" \
  --sections "$ferraris/example_ferraris_session_list.json" --rate-hz 102.4 -o cal.json --imucal-output imucal.json
run ferraris_found imucal-fit ferraris "$ferraris/example_ferraris_session.csv" --rate-hz 102.4 --format json -q
run ferraris_apply imucal-fit apply "$(from ferraris cal.json)" "$ferraris/example_ferraris_session.csv" --rate-hz 102.4 \
  -o applied.csv
for to in kalibr openvins px4 ardupilot csv; do
  run "export_$to" imucal-fit export "$cal" --to "$to" -o "cal.$to"
done
run export_csv_strict imucal-fit export "$(from synth_run truth.json)" --to csv --strict -o - -q
run export_px4_strict imucal-fit export "$(from synth_run truth.json)" --to px4 --strict -o strict.params
run export_imucal imucal-fit export "$(from ferraris cal.json)" --to imucal -o imucal.json
run export_mag_free_ardupilot imucal-fit export "$(from mag_free cal.json)" --to ardupilot -o cal.param
run convert_to_m imucal-fit convert "$(from synth_run run.csv)" -o run.m
run convert_from_m imucal-fit convert "$(from synth_run run.m)" -o back.csv
run convert_sample_stdout imucal-fit convert "$data/sample_run.csv" -o -
run convert_map_existing_column imucal-fit convert "$data/sample_run.csv" --map acc1_x=acc1_y -o mapped.csv
# Another logger's quoted names (gyr1_x -> gx, …): --map makes our columns again.
run foreign_names sh -c "sed -E '/^[^#]/{s/(^|,)gyr1_/\\1g/g; s/(^|,)acc1_/\\1a/g; q}' $(from synth_run run.csv) >head.csv &&
  grep -v '^#' $(from synth_run run.csv) | tail -n +2 | cat head.csv - >other.csv && rm head.csv"
run convert_map imucal-fit convert "$(from foreign_names other.csv)" --map gyr1_x=-gx,gyr1_y=gy,gyr1_z=gz,acc1_x=ax \
  -o mapped.csv

# --- every tool's --help and --version, every subcommand's --help ------------------------
for t in imucal-fit imucal-synth imucal-encoder imucal-perturb gimbal-ctl gimbal-sim; do
  run "help_$t" "$t" --help
  run "version_$t" "$t" --version
done
for sub in fit validate apply static mag noise export convert ferraris; do
  run "help_imucal-fit_$sub" imucal-fit "$sub" --help
done
for sub in list status send zero manual run chirp monitor stop upload; do
  run "help_gimbal-ctl_$sub" gimbal-ctl "$sub" --help
done

# --- gimbal-ctl and gimbal-sim without real time -----------------------------------------
for p in "$src"/examples/profiles/*.txt; do
  run "ctl_check_$(basename "$p" .txt)" gimbal-ctl run --check "$p"
done
run ctl_upload_dry_run gimbal-ctl upload --dry-run "$cal"
run ctl_upload_dry_run_truth gimbal-ctl upload --dry-run "$(from synth_run truth.json)"
# The stored zero lives under XDG_CONFIG_HOME: the set case's files/config holds it.
zero_home=$out/ctl_zero_set/files/config
run ctl_zero_set env XDG_CONFIG_HOME="$zero_home" gimbal-ctl zero --inner-deg 12.5 --outer-deg -3
run ctl_zero_show env XDG_CONFIG_HOME="$zero_home" gimbal-ctl zero --show
mkdir -p "$out/ctl_zero_clear/files" && cp -r "$zero_home" "$out/ctl_zero_clear/files/config"
run ctl_zero_clear env XDG_CONFIG_HOME="$out/ctl_zero_clear/files/config" gimbal-ctl zero --clear
run ctl_no_device gimbal-ctl status
run ctl_socketcan gimbal-ctl -d socketcan:can0 status
run sim_print_config gimbal-sim --print-config

# --- every bad-input class of docs/bad-input.md, run as tests/cli/bad_input.sh runs it ---
trim() { local s=$1; s=${s#"${s%%[![:space:]]*}"}; printf '%s' "${s%"${s##*[![:space:]]}"}"; }
while IFS='|' read -r id _ cmd _; do
  id=$(trim "$id")
  [[ -z $id || $id == \#* ]] && continue
  # Dropped: monitor --attach lists the live feeds of every gimbal-ctl job running on the
  # machine (shared memory names), so its message depends on what else runs now.
  [[ $cmd == *"monitor --attach"* ]] && continue
  mkdir -p "$out/bad_$id/files"
  cmd=$(trim "${cmd//\{tmp\}/$out/bad_$id/files}")
  read -ra argv <<<"$cmd"
  # From the folder of the bad files, so that the messages name them as the table does.
  (cd "$data/bad" && printf '%q ' "${argv[@]}" >"$out/bad_$id/cmd" && echo >>"$out/bad_$id/cmd" &&
    timeout 20 "${argv[@]}" </dev/null >"$out/bad_$id/stdout" 2>"$out/bad_$id/stderr")
  echo $? >"$out/bad_$id/exit"
done <"$data/bad/cases.txt"

rmdir "$out/.config" 2>/dev/null  # kept (and recorded) if a command wrote settings there
days=$day_start
[[ $(date -u +%F) == "$day_start" ]] || days="$day_start|$(date -u +%F)"  # past midnight
while IFS= read -r -d '' f; do
  grep -qI '' "$f" && normalise "$f"  # text files only (grep -I: not binary)
done < <(find "$out" -type f -print0)
n=$(find "$out" -mindepth 1 -maxdepth 1 -type d ! -name .config | wc -l)
nonzero=$(cat "$out"/*/exit | grep -cv '^0$')
echo "golden.sh: $n cases recorded in $out ($nonzero with a non-zero exit code, as the corpus intends)"
