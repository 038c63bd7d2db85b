#!/usr/bin/env bash
# Run every fuzz target (cargo fuzz, nightly toolchain) for SECONDS each, two
# at a time (FUZZ_RSS_MB: the resident-memory limit, default 3072; a single
# allocation may reserve up to 8 GB, as `laz` reserves a chunk's announced
# point count without touching it); new inputs go to target/fuzz-corpus/<target> (the repository's
# seeds in fuzz/corpus/<target> are read, never written), crashes to
# fuzz/artifacts/<target>. Usage: scripts/fuzz-all.sh [SECONDS] [TARGET...]
set -uo pipefail
cd "$(dirname "$0")/.."
secs=${1:-300}
shift || true
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(cloud_las cloud_laz cloud_ply cloud_xyz cloud_e57 cloud_e57_pages targets_csv pixels_csv survey_toml tiff)
(cd fuzz && cargo +nightly fuzz build -O)
mkdir -p target/fuzz-logs
run() {
  local t=$1
  mkdir -p "target/fuzz-corpus/$t"
  (cd fuzz && cargo +nightly fuzz run -O "$t" "../target/fuzz-corpus/$t" "corpus/$t" -- \
    -max_total_time="$secs" -rss_limit_mb="${FUZZ_RSS_MB:-3072}" -malloc_limit_mb=8192 -timeout=10 -print_final_stats=1) > "target/fuzz-logs/$t.log" 2>&1
  echo "$t: exit $? $(grep -E '^stat::number_of_executed_units|^stat::new_units_added' "target/fuzz-logs/$t.log" | tr '\n' ' ') $(grep -E '^#[0-9]+.*cov:' "target/fuzz-logs/$t.log" | tail -1 | awk '{print $1, $3, $4, $5, $6}')"
}
for ((i = 0; i < ${#targets[@]}; i += 2)); do
  run "${targets[i]}" &
  [ $((i + 1)) -lt ${#targets[@]} ] && run "${targets[i + 1]}" &
  wait
done
