#!/usr/bin/env bash
# What the browser checks share: Debian's chromium (installed if missing),
# the release binary, and the small preset simulated into OUT/sim and run
# into OUT/run (OUT removed first).
# Usage: scripts/small-run.sh OUT    (prints nothing; the binary is target/release/tunnelrecon)
set -euo pipefail
cd "$(dirname "$0")/.."
out=$1
if ! command -v chromium >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null
fi
cargo build --release --quiet -p tunnelrecon
bin=target/release/tunnelrecon
rm -rf "$out"
"$bin" -q simulate --preset small --out "$out/sim"
"$bin" -q run "$out/sim/survey.toml" --out "$out/run"
