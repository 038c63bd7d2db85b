#!/usr/bin/env bash
# Checks tunnelrecon's LAS/LAZ/PLY with independent readers (laspy with the
# lazrs backend, plyfile), installed from PyPI into target/pyenv.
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
