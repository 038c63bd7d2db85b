#!/usr/bin/env bash
# A benchmark, not a test: the cold top tile of block 0 of `tunnelrecon view`
# (RUN/view-cache removed, the server started, one request timed: it builds
# the whole pyramid below it). Pass two binaries to alternate them.
# Usage: scripts/bench-view-toptile.sh RUN TOP_LEVEL BIN [BIN2] [ROUNDS]
set -euo pipefail
run=$1; top=$2; a=$3; b=${4:-}; rounds=${5:-2}
one() {
  local bin=$1 port=$2
  rm -rf "$run/view-cache"
  "$bin" -q view "$run" --port "$port" >/dev/null 2>&1 &
  local pid=$!
  for _ in $(seq 100); do curl -s -o /dev/null "http://127.0.0.1:$port/api/run" && break; sleep 0.1; done
  local t
  t=$(curl -s -o /dev/null -w '%{time_total}' "http://127.0.0.1:$port/api/blocks/0/tiles/$top/0/0.png")
  echo "$bin: cold top tile ${t} s"
  kill "$pid"; wait "$pid" 2>/dev/null || true
}
for _ in $(seq "$rounds"); do
  one "$a" 8811
  [ -z "$b" ] || one "$b" 8812
done
