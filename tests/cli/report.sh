#!/usr/bin/env bash
# imucal-fit --report and export as a user meets them: the report folder of a fit and of
# a validation (figures as PNG and SVG with their data and scripts, index.html with the
# images embedded), loaded in headless Chromium with no console errors, every image
# decoded and a non-blank screenshot; the verdict panel's values, the figure index, the
# truth comparison, the fitted encoder curve and the magnetometer figure; a clear error
# without gnuplot; the exports.
# Usage: report.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

"$bin/imucal-synth" -o "$tmp/a.csv" --truth-out "$tmp/truth.json" --duration-s 25 --seed 5 2>/dev/null
check "synth run A" 0 $?
"$bin/imucal-synth" -o "$tmp/b.csv" --duration-s 15 --seed 6 --truth-seed 5 --no-mag 2>/dev/null
check "synth run B of the same IMU" 0 $?

if ! command -v gnuplot >/dev/null; then
  echo "skip: gnuplot is not installed (Debian: gnuplot-nox); only the missing-gnuplot error is checked"
else
  "$bin/imucal-fit" "$tmp/a.csv" -o "$tmp/cal.json" --truth "$tmp/truth.json" --report "$tmp/fit" >"$tmp/fit.txt" 2>"$tmp/fit.err"
  check "fit --truth --report" 0 $?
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
  expect_text "truth file listed with its SHA-256" "$tmp/fit/index.html" "$(sha256sum "$tmp/truth.json" | cut -d' ' -f1)"
  # The truth comparison in the report is the table the tool printed.
  sed -n '/^errors against truth/,$p' "$tmp/fit.txt" >"$tmp/truth_stdout.txt"
  python3 - "$tmp/fit/index.html" "$tmp/truth_stdout.txt" <<'PY'
import html, re, sys
page = open(sys.argv[1], encoding="utf-8").read()
m = re.search(r'<section id="truth">.*?<pre>(.*?)</pre>', page, re.S)
sys.exit(0 if m and html.unescape(m.group(1)) == open(sys.argv[2]).read() else 1)
PY
  check "truth comparison in the report = the printed table" 0 $?
  # Residual against rate: per bin its sample count and share; the sparse bins (under 2 %
  # of the samples: the ramps) are drawn apart; the gyro's figure is in deg/s only.
  awk '!/^#/ { n += $5; s += $6 } END { exit !(n > 5000 && s > 0.99 && s <= 1.0001) }' "$tmp/fit/gyr1_rate_bins.dat"
  check "rate bins carry their sample counts and shares" 0 $?
  expect_text "sparse bins drawn apart" "$tmp/fit/gyr1_residual_rate.gp" 'using 1:\(\$6 < 0.02 \? \$2 : NaN\) with points pt 6'
  expect_text "gyro rate figure in deg/s" "$tmp/fit/gyr1_residual_rate.gp" 'ylabel "calibrated − reference \[°/s\]"'
  ! grep -q "rad/s" "$tmp/fit/gyr1_residual_rate.gp"
  check "no rad/s in the gyro rate figure" 0 $?
  # Time axes end at the run's last sample.
  t_end=$(awk -F, '!/^#/ && $1 ~ /^[0-9]/ { t = $1 } END { print t }' "$tmp/a.csv")
  expect_text "time axis ends at the run's end ($t_end s)" "$tmp/fit/gyr1_residual_time.gp" "^set xrange \[0:$t_end\]$"
  [[ -s "$tmp/fit/comp_field.png" && -s "$tmp/fit/comp_field.svg" ]]
  check "magnetometer figure" 0 $?
  # Encoder self-calibration ran (the synthetic encoders have a 0.15 deg error): the
  # fitted curve is the printed harmonics' sum, its band their sigmas, its peak the truth's.
  python3 - "$tmp/fit.txt" "$tmp/fit/encoder_selfcal_x.dat" <<'PY'
import math, sys
rows = [l.split() for l in open(sys.argv[1]) if l.startswith("servo x ")]
h = [(int(r[2]), float(r[6]), float(r[7]), float(r[8]), float(r[9])) for r in rows]
assert h, "no harmonics for servo x"
peak = 0
for l in open(sys.argv[2]):
    if l.startswith("#"):
        continue
    d, e, sd, lo, hi = map(float, l.split())
    p = math.radians(d)
    e_t = sum(c * math.cos(k * p) + s * math.sin(k * p) for k, c, cs, s, ss in h)
    sd_t = math.sqrt(sum((cs * math.cos(k * p)) ** 2 + (ss * math.sin(k * p)) ** 2 for k, c, cs, s, ss in h))
    # The table prints 4 decimals (5e-5 per coefficient).
    assert abs(e - e_t) <= 1e-4 * len(h) and abs(sd - sd_t) <= 1e-4 * len(h), (d, e, e_t, sd, sd_t)
    assert abs(lo - (e - sd)) < 1e-5 and abs(hi - (e + sd)) < 1e-5
    peak = max(peak, abs(e))
print(f"encoder x: fitted peak {peak:.4f} deg (truth 0.15)")
sys.exit(0 if abs(peak - 0.15) < 0.015 else 1)
PY
  check "encoder curve = the harmonics table, peak 0.15 deg" 0 $?
  # The verdict panel against the calibration file, the fit table and the datasheet noise
  # (sensor-defaults.md): the synthetic sensors have exactly that noise, and the
  # magnetometer's residual is its noise alone (RMS/sigma near 1).
  python3 - "$tmp/fit/index.html" "$tmp/cal.json" "$tmp/fit.txt" "$tmp/fit.err" <<'PY'
import json, math, re, sys
page = open(sys.argv[1], encoding="utf-8").read()
cal = json.load(open(sys.argv[2]))["sensors"]
err = open(sys.argv[4]).read()
rows = {m.group(1): dict(re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(0)))
        for m in re.finditer(r'<tr class="verdict" data-sensor="([^"]+)"[^>]*>', page)}
assert sorted(rows) == sorted(cal), (sorted(rows), sorted(cal))
g, d = 9.80665, math.pi / 180
noise = {"gyr1": 0.34 * d, "gyr2": 0.056 * d, "acc1": 4.5e-3 * g, "acc2": 2.4e-3 * g}
# The fit table: a sensor's x row "acc1 affine x scale ppm ...", then "  y scale ppm ...".
ppm, off, cur = {}, {}, None
for line in open(sys.argv[3]):
    f = line.split()
    if len(f) > 12 and f[0] in cal and f[2] == "x":
        cur, f = f[0], f[2:]
    elif not (cur and len(f) > 10 and f[0] in ("y", "z") and line.startswith(" ")):
        cur = None
        continue
    ppm.setdefault(cur, []).append(float(f[2]))
    off.setdefault(cur, []).append(float(f[8]))
def close(a, b, rel):
    return abs(a - b) <= rel * abs(b)
bad = []
for s, r in rows.items():
    rms = max(cal[s]["residual"]["rms"])
    if not close(float(r["rms-max"]), rms, 1e-5):
        bad.append(f"{s} rms {r['rms-max']} vs {rms}")
    if s in noise:
        if not close(float(r["noise"]), noise[s], 1e-5):
            bad.append(f"{s} noise {r['noise']} vs {noise[s]}")
        if not close(float(r["ratio"]), rms / noise[s], 1e-4):
            bad.append(f"{s} ratio {r['ratio']} vs {rms / noise[s]}")
        if len(ppm.get(s, [])) != 3 or abs(float(r["scale-ppm"]) - max(ppm[s])) > 0.51:
            bad.append(f"{s} scale sigma {r['scale-ppm']} vs {ppm.get(s)}")
        elif not close(float(r["offset"]), max(off[s]), 0.06):
            bad.append(f"{s} offset sigma {r['offset']} vs {max(off[s])}")
    n_warn = len(re.findall(rf"^imucal-fit: warning: {s}:", err, re.M))
    if int(r["warnings"]) != n_warn:
        bad.append(f"{s} warnings {r['warnings']} vs {n_warn}")
ratio = float(rows["comp"]["ratio"])
if not 0.8 < ratio < 1.25:
    bad.append(f"comp RMS/sigma {ratio}, expected about 1")
print("verdict RMS/sigma:", ", ".join(f"{s} {r['ratio']}" for s, r in sorted(rows.items())))
print("\n".join(bad))
sys.exit(1 if bad else 0)
PY
  check "verdict panel: RMS, noise, ratio, worst sigmas and warnings per sensor" 0 $?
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

  "$bin/imucal-fit" validate "$tmp/cal.json" "$tmp/b.csv" --fit-run "$tmp/a.csv" --report "$tmp/val" -q >"$tmp/val.txt"
  check "validate --report" 0 $?
  # Its verdict: the error RMS of the validation run (the printed table's) and the fit's
  # sigmas as the calibration file stores them (the fit report's).
  python3 - "$tmp/val/index.html" "$tmp/fit/index.html" "$tmp/val.txt" <<'PY'
import re, sys
def verdicts(path):
    page = open(path, encoding="utf-8").read()
    return {m.group(1): dict(re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(0)))
            for m in re.finditer(r'<tr class="verdict" data-sensor="([^"]+)"[^>]*>', page)}
val, fit = verdicts(sys.argv[1]), verdicts(sys.argv[2])
rms, cur = {}, None
for line in open(sys.argv[3]):
    if re.match(r"validation run .*b\.csv: ", line): cur = "run"
    elif not line.strip() or line.startswith("validation run") or line.startswith("fit run"): cur = None
    elif cur and not line.startswith("sensor"):
        f = line.split()
        if len(f) == 6: cur = f[0]; f = f[1:]
        rms[cur] = max(rms.get(cur, 0), float(f[2]))
bad = [s for s in val if abs(float(val[s]["rms-max"]) - rms[s]) > 1e-5 * rms[s]]
bad += [f"{s} {k}" for s in val for k in ("scale-ppm", "angle-deg", "offset", "lever-mm", "noise") if val[s][k] != fit[s][k]]
print("validation verdict RMS/sigma:", ", ".join(f"{s} {float(r['ratio']):.2f}" for s, r in sorted(val.items())), bad or "")
sys.exit(0 if sorted(val) == sorted(rms) == ["acc1", "acc2", "gyr1", "gyr2"] and not bad else 1)
PY
  check "validation verdict: the run's error RMS, the fit's stored sigmas" 0 $?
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
      # A second probe, on load: every link of the index resolves (figure links to a
      # figure whose image decoded), the encoder figure decoded, the verdict rows shown.
      cat >"$tmp/probe2.js" <<'JS'
window.addEventListener("load", function () {
  var out = [], links = document.querySelectorAll("#figure-index a"), ok = 0, figs = 0, figok = 0;
  for (var i = 0; i < links.length; i++) {
    var t = document.getElementById(decodeURIComponent(links[i].getAttribute("href").slice(1)));
    if (t) ok++;
    if (links[i].classList.contains("fig")) {
      figs++;
      var im = t && t.tagName == "FIGURE" ? t.querySelector("img") : null;
      if (im && im.complete && im.naturalWidth > 100) figok++;
    }
  }
  out.push("links=" + links.length + " resolved=" + ok + " figlinks=" + figs + " figresolved=" + figok +
           " figures=" + document.querySelectorAll("figure").length);
  var enc = document.getElementById("encoder_selfcal_x"), eim = enc ? enc.querySelector("img") : null;
  out.push("encoder_x=" + (eim && eim.complete && eim.naturalWidth > 100 ? eim.naturalWidth + "x" + eim.naturalHeight : "missing"));
  var rows = document.querySelectorAll("#verdict tr.verdict");
  for (var j = 0; j < rows.length; j++)
    out.push("verdict " + rows[j].dataset.sensor + " shown=" + rows[j].cells[3].textContent + " data=" +
             rows[j].dataset.ratio + " visible=" + (rows[j].offsetHeight > 0));
  var p = document.createElement("pre");
  p.id = "probe2";
  p.textContent = out.join("\n") + "\n";
  document.body.appendChild(p);
});
JS
      python3 - "$probe" "$tmp/probe2.js" <<'PY'
import sys
page = open(sys.argv[1], encoding="utf-8").read()
js = open(sys.argv[2]).read()
open(sys.argv[1], "w", encoding="utf-8").write(page.replace("</body>", "<script>" + js + "</script></body>"))
PY
      timeout 60 chromium --headless --no-sandbox --disable-gpu --user-data-dir="$tmp/chrome-$rep" --enable-logging=stderr --v=0 \
        --virtual-time-budget=5000 --dump-dom "file://$probe" >"$tmp/$rep.dom" 2>"$tmp/$rep.chrome.err"
      check "chromium loads the $rep report" 0 $?
      n=$(ls "$tmp/$rep"/*.png | wc -l)
      expect_text "$rep: all $n images decoded, no errors" "$tmp/$rep.dom" "images=$n decoded=$n errors=0"
      # Besides the figures: provenance, parameters and (fit, with --truth) the truth comparison.
      links=$((n + 2)); [[ $rep == fit ]] && links=$((n + 3))
      expect_text "$rep: every index link resolves, each figure link to a decoded figure ($n)" "$tmp/$rep.dom" \
        "links=$links resolved=$links figlinks=$n figresolved=$n figures=$n$"
      python3 - "$tmp/$rep.dom" "$tmp/$rep/index.html" <<'PY'
import re, sys
dom = open(sys.argv[1], encoding="utf-8").read()
sensors = re.findall(r'<tr class="verdict" data-sensor="([^"]+)"', open(sys.argv[2], encoding="utf-8").read())
rows = re.findall(r"^verdict (\S+) shown=(\S+) data=(\S+) visible=(\S+)$", dom, re.M)
bad = [r for r in rows if r[3] != "true" or (r[2] != "—" and r[1] != f"{float(r[2]):.2f}")]
print(f"verdict rows rendered: {len(rows)} of {len(sensors)}", bad or "")
sys.exit(0 if sensors and [r[0] for r in rows] == sensors and not bad else 1)
PY
      check "$rep: verdict rows rendered with their RMS/sigma" 0 $?
      if [[ $rep == fit ]]; then
        expect_text "fit: the encoder figure decoded in the browser" "$tmp/$rep.dom" "^encoder_x=1000x420$"
      fi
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
