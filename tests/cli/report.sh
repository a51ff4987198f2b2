#!/usr/bin/env bash
# imucal-fit --report and export as a user meets them: the report folder of a fit and of
# a validation (figures as PNG and SVG with their data and scripts, index.html with the
# images embedded), loaded in headless Chromium with no console errors, every image
# decoded and a non-blank screenshot; a clear error without gnuplot; the exports.
# Usage: report.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/a.csv" --truth-out "$tmp/truth.json" --duration-s 25 --seed 5 --no-mag 2>/dev/null
check "synth run A" 0 $?
"$bin/imucal-synth" -o "$tmp/b.csv" --duration-s 15 --seed 6 --truth-seed 5 --no-mag 2>/dev/null
check "synth run B of the same IMU" 0 $?

if ! command -v gnuplot >/dev/null; then
  echo "skip: gnuplot is not installed (Debian: gnuplot-nox); only the missing-gnuplot error is checked"
else
  "$bin/imucal-fit" "$tmp/a.csv" -o "$tmp/cal.json" --report "$tmp/fit" >"$tmp/fit.txt" 2>"$tmp/fit.err"
  check "fit --report" 0 $?
  expect_text "report line on stderr" "$tmp/fit.err" "report .*index.html \([0-9]+ figures"
  for s in acc1 acc2 gyr1 gyr2; do
    for f in reference_raw calibrated residual_time residual_rate; do
      for ext in png svg gp; do
        [[ -s "$tmp/fit/${s}_$f.$ext" ]] || { echo "FAIL missing ${s}_$f.$ext"; fails=$((fails + 1)); }
      done
    done
  done
  n_png=$(ls "$tmp/fit"/*.png | wc -l)
  n_img=$(grep -o 'src="data:image/png;base64,' "$tmp/fit/index.html" | wc -l)
  check "every PNG ($n_png) embedded in index.html ($n_img)" "$n_png" "$n_img"
  expect_text "command line in the report" "$tmp/fit/index.html" "imucal-fit .*a\.csv .*--report"
  sha=$(sha256sum "$tmp/a.csv" | cut -d' ' -f1)
  expect_text "input SHA-256 (coreutils agrees)" "$tmp/fit/index.html" "$sha"
  expect_text "software version" "$tmp/fit/index.html" "gimbal-imucal [0-9]+\.[0-9]+"
  expect_text "parameter table with sigmas" "$tmp/fit/index.html" "±"
  # 25 s at 250 Hz is 6250 rows; the plotted signal file keeps the envelope only.
  rows=$(grep -vc '^#' "$tmp/fit/gyr1_signals.dat")
  awk -v r="$rows" 'BEGIN{exit !(r > 500 && r <= 1200)}'
  check "signals decimated to $rows rows" 0 $?
  html_kb=$(( $(stat -c %s "$tmp/fit/index.html") / 1024 ))
  awk -v k="$html_kb" 'BEGIN{exit !(k < 1500)}'
  check "index.html ${html_kb} kB < 1500 kB" 0 $?
  # A figure re-renders from the folder alone (the user restyles a script).
  rm "$tmp/fit/gyr1_calibrated.svg"
  (cd "$tmp/fit" && gnuplot -e "fmt='svg'" gyr1_calibrated.gp)
  check "a script re-renders its SVG" 0 $?
  [[ -s "$tmp/fit/gyr1_calibrated.svg" ]]
  check "the SVG is back" 0 $?

  "$bin/imucal-fit" validate "$tmp/cal.json" "$tmp/b.csv" --fit-run "$tmp/a.csv" --report "$tmp/val" -q >/dev/null
  check "validate --report" 0 $?
  for s in acc1 acc2 gyr1 gyr2; do
    [[ -s "$tmp/val/errors_$s.png" && -s "$tmp/val/errors_$s.svg" ]] || { echo "FAIL no errors_$s figure"; fails=$((fails + 1)); }
  done
  expect_text "bar chart has both runs" "$tmp/val/errors_gyr1.dat" '^axis "validation run .*b.csv" "fit run .*a.csv"$'

  # An encoder table (the layout imucal-encoder writes): its curve before and after.
  awk 'BEGIN{print "# format: encoder-lut/1"; print "# counts_per_rev: 4096"; print "count,correction_counts,correction_deg";
       for (c = 0; c < 4096; c++) { e = 10.3 * sin(2 * 3.14159265358979 * c / 4096); printf "%d,%.17g,%.17g\n", c, e, e * 360 / 4096 }}' >"$tmp/lut-x.csv"
  "$bin/imucal-fit" "$tmp/b.csv" --encoder-lut-x "$tmp/lut-x.csv" --report "$tmp/enc" -q >/dev/null
  check "fit --encoder-lut-x --report" 0 $?
  [[ -s "$tmp/enc/encoder_x.png" && -s "$tmp/enc/encoder_x.svg" && ! -e "$tmp/enc/encoder_y.png" ]]
  check "encoder_x figure (and no encoder_y)" 0 $?
  # Before: the table's 10.3-count sine, ±0.905°; after: within half a count (0.044°).
  awk '!/^#/ { if ($2 > b) b = $2; a = ($3 < 0 ? -$3 : $3); if (a > m) m = a } END { exit !(b > 0.90 && b < 0.91 && m <= 0.04395) }' "$tmp/enc/encoder_x.dat"
  check "encoder curve: before ±0.905°, after ≤ half a count" 0 $?
  expect_text "the table's checksum in the report" "$tmp/enc/index.html" "$(sha256sum "$tmp/lut-x.csv" | cut -d' ' -f1)"

  # Headless Chromium: a copy of index.html with a probe script that records every
  # error (script or resource) and, on load, writes how many images decoded.
  if ! command -v chromium >/dev/null; then
    echo "skip: chromium is not installed (Debian: chromium); the browser checks are not run"
  else
    for rep in fit val; do
      probe="$tmp/$rep/probe.html"
      sed 's|<head>|<head><script>var errs=[];window.addEventListener("error",function(e){errs.push(String(e.message\|\|e.target.src\|\|"error").slice(0,60))},true);var ce=console.error;console.error=function(){errs.push("console.error");ce.apply(console,arguments)};window.addEventListener("load",function(){var im=document.images,ok=0;for(var i=0;i<im.length;i++)if(im[i].complete\&\&im[i].naturalWidth>100)ok++;var p=document.createElement("pre");p.id="probe";p.textContent="images="+im.length+" decoded="+ok+" errors="+errs.length;document.body.appendChild(p)});</script>|' \
        "$tmp/$rep/index.html" >"$probe"
      timeout 60 chromium --headless --no-sandbox --disable-gpu --user-data-dir="$tmp/chrome-$rep" --enable-logging=stderr --v=0 \
        --virtual-time-budget=5000 --dump-dom "file://$probe" >"$tmp/$rep.dom" 2>"$tmp/$rep.chrome.err"
      check "chromium loads the $rep report" 0 $?
      n=$(ls "$tmp/$rep"/*.png | wc -l)
      expect_text "$rep: all $n images decoded, no errors" "$tmp/$rep.dom" "images=$n decoded=$n errors=0"
      if grep -q "CONSOLE" "$tmp/$rep.chrome.err"; then
        echo "FAIL $rep: console messages:"; grep "CONSOLE" "$tmp/$rep.chrome.err"; fails=$((fails + 1))
      else
        echo "ok   $rep: no console messages"
      fi
      # One screenshot (each browser start costs ~5 s): the fit report's.
      [[ $rep == fit ]] || continue
      timeout 60 chromium --headless --no-sandbox --disable-gpu --user-data-dir="$tmp/chrome-$rep" \
        --window-size=900,1100 --screenshot="$tmp/$rep.png" "file://$tmp/$rep/index.html" >/dev/null 2>&1
      check "chromium screenshot of the $rep report" 0 $?
      # Non-blank: many distinct colours and a good share of non-white pixels.
      python3 - "$tmp/$rep.png" <<'EOF'
import struct, sys, zlib
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
pos, idat = 8, b""
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b"IHDR":
        w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
    elif kind == b"IDAT":
        idat += body
    pos += 12 + n
assert depth == 8 and ctype in (2, 6) and interlace == 0, (depth, ctype, interlace)
bpp = 3 if ctype == 2 else 4
raw, stride = zlib.decompress(idat), w * bpp
prev, pixels, i = bytearray(stride), set(), 0
nonwhite = 0
for y in range(h):
    f, line = raw[i], bytearray(raw[i + 1:i + 1 + stride]); i += 1 + stride
    for x in range(stride):
        a = line[x - bpp] if x >= bpp else 0
        b, c = prev[x], prev[x - bpp] if x >= bpp else 0
        if f == 1: line[x] = (line[x] + a) & 255
        elif f == 2: line[x] = (line[x] + b) & 255
        elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    for x in range(0, stride, bpp * 3):
        px = bytes(line[x:x + 3]); pixels.add(px)
        nonwhite += px != b"\xff\xff\xff"
    prev = line
share = nonwhite / (h * ((w + 2) // 3))
print(f"screenshot {w}x{h}: {len(pixels)} colours, {share:.1%} non-white")
sys.exit(0 if len(pixels) >= 20 and share > 0.03 else 1)
EOF
      check "$rep screenshot is not blank" 0 $?
    done
  fi
fi

# Without gnuplot: a clear message and exit 1, the calibration still written.
PATH=/nonexistent "$bin/imucal-fit" "$tmp/a.csv" -o "$tmp/cal2.json" --report "$tmp/nognuplot" -q >/dev/null 2>"$tmp/nog.err"
check "no gnuplot: exit 1" 1 $?
expect_text "no gnuplot: says so" "$tmp/nog.err" "gnuplot is not installed"
[[ -s "$tmp/cal2.json" && -s "$tmp/nognuplot/render.gp" ]]
check "no gnuplot: calibration, data and scripts still written" 0 $?

# Exports: csv holds everything (strict passes), px4 names what it cannot hold.
"$bin/imucal-fit" export "$tmp/truth.json" --to csv --strict -o "$tmp/cal.csv" -q
check "export csv --strict" 0 $?
expect_text "csv format line" "$tmp/cal.csv" "^# format: imucal-calibration-csv/1$"
"$bin/imucal-fit" export "$tmp/truth.json" --to px4 -o "$tmp/imu.params" 2>"$tmp/px4.err"
check "export px4" 0 $?
expect_text "px4 accel offset" "$tmp/imu.params" $'^1\t1\tCAL_ACC0_XOFF\t'
expect_text "px4 names the lever arm it drops" "$tmp/px4.err" "px4 cannot hold: acc1: lever arm"
"$bin/imucal-fit" export "$tmp/truth.json" --to px4 --strict -o "$tmp/strict.params" 2>/dev/null
check "export px4 --strict refuses" 5 $?
[[ ! -e "$tmp/strict.params" ]]
check "--strict wrote nothing" 0 $?
"$bin/imucal-fit" export "$tmp/truth.json" --to openvins -o - 2>/dev/null | head -1 | grep -qx '%YAML:1.0'
check "openvins file starts with %YAML:1.0" 0 $?
"$bin/imucal-fit" export "$tmp/truth.json" --to kalibr --input-scale gyr2=-1 >/dev/null 2>&1
check "bad --input-scale is a usage error" 2 $?

[[ $fails -eq 0 ]]
