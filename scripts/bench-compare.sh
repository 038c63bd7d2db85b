#!/usr/bin/env bash
# Issue 6 benchmarks, by hand, in one run: C2C of 2 M against 2 M points
# (tunnelrecon vs CloudCompare 2.11 -C2C_DIST) and M3C2 with 140 k core
# points (tunnelrecon vs py4dgeo, both computing their normals). Installs
# what it needs (py4dgeo and laspy from PyPI into target/pyenv, Debian's
# cloudcompare) and makes the 2 M-point simulated block once.
# Usage: scripts/bench-compare.sh [OUTDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench-compare}
py=target/pyenv/bin/python
[ -x "$py" ] || python3 -m venv target/pyenv
"$py" -m pip install --quiet --disable-pip-version-check "laspy[lazrs]==2.*" numpy py4dgeo
if ! command -v CloudCompare >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends cloudcompare >/dev/null
fi
cargo build --release --quiet -p tunnelrecon
# the profile benchmark writes the simulated block on its first run
[ -f target/bench-data/block-2M.laz ] || cargo bench --quiet -p tunnelrecon-profile --bench profile_block
"$py" scripts/bench_compare.py target/bench-data/block-2M.laz "$out" target/release/tunnelrecon
