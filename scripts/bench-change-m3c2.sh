#!/usr/bin/env bash
# Issue 17, by hand: the change's M3C2 against py4dgeo on the change's own
# core points and parameters, in one run (speed, peak memory, distances).
# Makes the epoch twin (the small preset, seed 1, and its second epoch,
# seed 2; profile-only runs; `change`) once in OUTDIR, installs py4dgeo,
# laspy and scipy into target/pyenv.
# Usage: scripts/bench-change-m3c2.sh [OUTDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(realpath -m "${1:-target/bench-change-m3c2}")
py=target/pyenv/bin/python
[ -x "$py" ] || python3 -m venv target/pyenv
"$py" -m pip install --quiet --disable-pip-version-check "laspy[lazrs]==2.*" numpy py4dgeo scipy
cargo build --release --quiet -p tunnelrecon
t=target/release/tunnelrecon
mkdir -p "$out"
if [ ! -f "$out/change/change.json" ]; then
  $t -q simulate --preset small --seed 1 --out "$out/sim-a"
  $t -q simulate --epoch-of "$out/sim-a" --seed 2 --out "$out/sim-b"
  $t -q profile "$out/sim-a/survey.toml" --out "$out/run-a"
  $t -q profile "$out/sim-b/survey.toml" --out "$out/run-b"
  $t -q change "$out/run-a" "$out/run-b" --out "$out/change"
fi
"$py" scripts/bench_change_m3c2.py "$out/sim-a" "$out/sim-b" "$out/run-a" "$out/change" "$t" "$out/bench"
