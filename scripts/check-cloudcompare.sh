#!/usr/bin/env bash
# Opens tunnelrecon's PLY in CloudCompare (Debian's package, command-line
# mode, offscreen) and checks the point count it exports. Debian's
# CloudCompare 2.11 is built without a LAS/LAZ plugin (only its core I/O:
# PLY, ASC, BIN, ...), so LAS files are checked with laspy instead
# (scripts/check-formats.sh). Usage: scripts/check-cloudcompare.sh
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v CloudCompare >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends cloudcompare >/dev/null
fi
out=target/format-check
[ -f "$out/sample.ply" ] || cargo run --release --quiet -p tunnelrecon-cloud --example write_samples -- "$out"
rm -f "$out/cc.asc"
QT_QPA_PLATFORM=offscreen CloudCompare -SILENT -AUTO_SAVE OFF -O "$out/sample.ply" -C_EXPORT_FMT ASC -PREC 4 -ADD_HEADER -SAVE_CLOUDS FILE "$out/cc.asc" >/dev/null
n=$(($(wc -l < "$out/cc.asc") - 1))
first=$(sed -n 2p "$out/cc.asc")
if [ "$n" = 100000 ] && [ "$first" = "350000.0000 4800000.0000 512.0000 0.0000" ]; then
  echo "ok   CloudCompare opens tunnelrecon's PLY: $n points, first point $first"
else
  echo "FAIL CloudCompare read $n points, first: $first"
  exit 1
fi

# the measure polylines (vertices + edges, ASCII PLY): CloudCompare opens them
pl="$out/run/measure/rw/polylines.ply"
if [ -f "$pl" ]; then
  want=$(sed -n 's/^element vertex //p' "$pl")
  rm -f "$out/cc-poly.asc"
  QT_QPA_PLATFORM=offscreen CloudCompare -SILENT -AUTO_SAVE OFF -O -GLOBAL_SHIFT AUTO "$pl" -C_EXPORT_FMT ASC -PREC 4 -SAVE_CLOUDS FILE "$out/cc-poly.asc" >/dev/null
  got=$(wc -l < "$out/cc-poly.asc")
  if [ "$got" = "$want" ]; then
    echo "ok   CloudCompare opens the measure polylines PLY: $got vertices"
  else
    echo "FAIL CloudCompare read $got of $want polyline vertices"
    exit 1
  fi
fi
