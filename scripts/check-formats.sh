#!/usr/bin/env bash
# Checks tunnelrecon's LAS/LAZ/PLY with independent readers (laspy with the
# lazrs backend, plyfile; installed from PyPI into target/pyenv), and reads
# LAZ that laspy wrote.
# Usage: scripts/check-formats.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/format-check
py=target/pyenv/bin/python
if [ ! -x "$py" ]; then
  python3 -m venv target/pyenv
fi
"$py" -m pip install --quiet --disable-pip-version-check "laspy[lazrs]==2.*" plyfile numpy
cargo run --release --quiet -p tunnelrecon-cloud --example write_samples -- "$out"
"$py" scripts/check_formats.py "$out"
cargo build --release --quiet -p tunnelrecon
# the other way: LAZ written by laspy/lazrs in five point formats, read by us
"$py" scripts/check_laz_in.py target/format-check/laz-in target/release/tunnelrecon

# a simulated survey through the stages, then the real readers on the outputs
sim=target/format-check/sim
run=target/format-check/run
rm -rf "$sim" "$run"
bin=target/release/tunnelrecon
"$bin" -q simulate --preset small --out "$sim"
"$bin" -q profile "$sim/survey.toml" --out "$run"
"$bin" -q calibrate "$sim/survey.toml" --out "$run"
"$bin" -q reconstruct "$sim/survey.toml" --out "$run" --image rw-cam02-b00
"$bin" -q ortho "$sim/survey.toml" --out "$run"
"$bin" -q measure --run "$run" --image rw-cam02-b00 --pixels "$sim/truth/pixels/rw-cam02-b00.csv" --out "$run/measure/rw"
"$py" -m pip install --quiet --disable-pip-version-check tifffile
"$py" scripts/check_outputs.py "$sim" "$run"

# C2C against CloudCompare, M3C2 against py4dgeo, on the reconstructed image
"$py" -m pip install --quiet --disable-pip-version-check py4dgeo
if ! command -v CloudCompare >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends cloudcompare >/dev/null
fi
"$py" scripts/check_compare.py "$sim/cloud/block-00.laz" "$run/clouds/rw-cam02-b00.laz" target/format-check/compare "$bin"
