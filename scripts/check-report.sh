#!/usr/bin/env bash
# The inspection report in a real browser: simulate the small preset, `run`
# it, add measurements, then render DIR/report.html with headless Chromium
# (Debian package `chromium`) to PNG and check that the page is not blank,
# has every section, and loads nothing from the network.
# Usage: scripts/check-report.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/report-check
py=target/pyenv/bin/python
[ -x "$py" ] || python3 -m venv target/pyenv
"$py" -m pip install --quiet --disable-pip-version-check pillow
scripts/small-run.sh "$out"
bin=target/release/tunnelrecon
for id in lw-cam01-b00 rw-cam02-b00; do
  "$bin" -q measure --run "$out/run" --image "$id" --pixels "$out/sim/truth/pixels/$id.csv" --out "$out/run/measure/$id"
done
"$bin" -q report "$out/sim/survey.toml" --out "$out/run"
# --disable-background-networking and friends: the page must render offline
timeout 180 chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage \
  --disable-background-networking --disable-component-update --disable-sync --no-first-run \
  --hide-scrollbars --window-size=1200,6000 --screenshot="$(pwd)/$out/report.png" \
  "file://$(pwd)/$out/run/report.html" >/dev/null 2>&1
"$py" - "$out/run/report.html" "$out/report.png" <<'PY'
import re, sys
from PIL import Image
html = open(sys.argv[1], encoding="utf-8").read()
failures = 0
def check(name, ok, detail=""):
    global failures
    print(("ok   " if ok else "FAIL ") + name + (f" ({detail})" if detail else ""))
    failures += 0 if ok else 1
external = re.findall(r'(?:src|href)\s*=\s*"(?!data:|#)([^"]+)"', html)
check("report.html loads nothing from outside (inline SVG and data: images only)", not external, str(external[:3]))
for needle in ["1. Cross-sections", "2. Camera calibration", "3. Comparison", "4. Developed orthophotos", "5. Cracks found", "6. Measurements", "7. Where this came from",
               "<svg", "data:image/png;base64,", "L0-5", "C3-5", "gauge-1.6mm", "check_rmse_m"]:
    check(f"report.html has {needle!r}", needle in html)
im = Image.open(sys.argv[2]).convert("L")
w, h = im.size
px = list(im.get_flattened_data()) if hasattr(im, "get_flattened_data") else list(im.getdata())
dark = sum(1 for v in px if v < 200) / (w * h)
colours = len(set(px))
check("the rendered page is not blank", dark > 0.02 and colours > 50, f"{w}x{h} px, {dark * 100:.1f} % ink, {colours} grey levels")
sys.exit(1 if failures else 0)
PY
echo "report check passed: $out/report.png"
