#!/usr/bin/env bash
# A benchmark, not a test: tile requests of `tunnelrecon view` (p95 cold and
# warm, per level) and the first useful paint in headless Chromium, on a run
# folder. Without RUN it simulates and runs the small preset.
# A run older than the ortho stage's overviews (ortho/overview/block-KK.tif)
# gets them first (`tunnelrecon view RUN --make-overviews`: from the TIFFs,
# no new ortho); REMAKE_OVERVIEWS=1 makes them again anyway.
# Usage: scripts/bench-view.sh [RUN [ROUNDS]]   (ROUNDS of the with/without
# overview first-paint comparison, default 3)
set -euo pipefail
cd "$(dirname "$0")/.."
py=target/pyenv/bin/python
[ -x "$py" ] || python3 -m venv target/pyenv
"$py" -m pip install --quiet --disable-pip-version-check playwright
cargo build --release --quiet -p tunnelrecon
bin=target/release/tunnelrecon
run=${1:-}
if [ -z "$run" ]; then
  run=target/view-bench/run
  if [ ! -f "$run/ortho/block-00.json" ]; then
    rm -rf target/view-bench
    "$bin" -q simulate --preset small --out target/view-bench/sim
    "$bin" -q run target/view-bench/sim/survey.toml --out "$run"
  fi
fi
ov="$run/ortho/overview/block-00.tif"
if [ "${REMAKE_OVERVIEWS:-0}" = 1 ] || [ ! -f "$ov" ] || [ "$ov" -ot "$run/ortho/block-00.tif" ]; then
  "$bin" view "$run" --make-overviews
fi
"$py" scripts/bench_view.py "$bin" "$run" "${2:-3}"
