#!/usr/bin/env bash
# The behaviour-preserving check of a refactor: two builds of tunnelrecon run the
# demo (small preset: seed 1 with the ellipse lining, seed 2 with the horseshoe
# lining, a holdout the code was not tuned on) and every output is compared
# (scripts/same_results.py: clouds, orthos, figures byte for byte; JSON and CSV
# value for value, new keys allowed; the demo table without its timings).
#
#   scripts/same-results.sh BASE_BIN NEW_BIN [WORK_DIR]
#
# BASE_BIN is e.g. a release binary built from the commit before the refactor
# (git worktree add /tmp/base <commit> && cargo build --release in it).
# A cached baseline tree can be reused: BASE_BIN=cached:DIR (DIR holds
# demo-s1/, demo-s1.txt, demo-s2h/, demo-s2h.txt from an earlier run).
set -euo pipefail
[ $# -ge 2 ] || { sed -n 2,13p "$0"; exit 2; }
base=$1; new=$(realpath "$2"); work=${3:-$(mktemp -d)}
here=$(cd "$(dirname "$0")" && pwd)
run_demos() { # BIN DIR
    mkdir -p "$2"
    (cd "$2" && rm -rf demo-s1 demo-s2h &&
        "$1" demo --out demo-s1 -q > demo-s1.txt 2>&1 &&
        "$1" demo --out demo-s2h --seed 2 --lining horseshoe -q > demo-s2h.txt 2>&1)
}
case "$base" in
    cached:*) bdir=${base#cached:} ;;
    *) bdir=$work/base; run_demos "$(realpath "$base")" "$bdir" ;;
esac
ndir=$work/new
run_demos "$new" "$ndir"
status=0
for d in demo-s1 demo-s2h; do
    echo "== $d"
    python3 "$here/same_results.py" "$bdir/$d" "$ndir/$d" --table "$bdir/$d.txt" "$ndir/$d.txt" || status=1
done
exit $status
