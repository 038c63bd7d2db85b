#!/usr/bin/env bash
# The Python package (python/, maturin + PyO3): builds the wheel, installs
# it into target/pyenv with its test dependencies (PyPI), runs its pytest
# suite against the binary (the oracle: fit-ellipse, measure, run, the
# messages of bad input) and the twin (small preset; a 4-block twin on a
# LocalCluster of 2 worker processes, one of them killed mid-run).
# Lints the extension crate too (it is outside the workspace's default members).
# Usage: scripts/check-python.sh [pytest args]
set -euo pipefail
cd "$(dirname "$0")/.."
py=target/pyenv/bin/python
if [ ! -x "$py" ]; then
  python3 -m venv target/pyenv
fi
"$py" -m pip install --quiet --disable-pip-version-check "maturin>=1.7,<2" dask distributed pytest "laspy[lazrs]==2.*" numpy
export PYO3_PYTHON="$PWD/$py"
cargo clippy --release --quiet -p tunnelrecon-py -- -D warnings
cargo build --release --quiet -p tunnelrecon
rm -rf target/wheels
target/pyenv/bin/maturin build --release --quiet -m python/Cargo.toml -i "$py" -o target/wheels
"$py" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps target/wheels/tunnelrecon-*.whl
# from the repository's root, so that python/tunnelrecon (no extension
# module in it) does not shadow the installed package
# a test past 15 min dumps every thread's stack (a hang shows where it waits)
TUNNELRECON_BIN="$PWD/target/release/tunnelrecon" "$py" -m pytest -q -o faulthandler_timeout=900 python/tests "$@"
