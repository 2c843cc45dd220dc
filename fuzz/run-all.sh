#!/usr/bin/env bash
# Runs every fuzz target (or those named) for RUNS executions each, at most MAX_S seconds each,
# and prints one summary line per target: executions, seconds, corpus (files / bytes), crashes.
# The figures in docs/reliability.md come from this script. Needs cargo-fuzz
# (`cargo install cargo-fuzz`); no nightly: RUSTC_BOOTSTRAP=1 with -s none.
#   RUNS=1000000 MAX_S=600 fuzz/run-all.sh [target...]
# FUZZ_DIR=fuzz/core runs the map-file targets from the light workspace (vantage-core only),
# FUZZ_DIR=fuzz/wire the wire targets (vantage-msgs and vantage-ros2 too), FUZZ_DIR=fuzz/learn the
# learned models' files (vantage-learn, tract). TARGET_DIR=<dir> builds there (as .ci/run's
# target/fuzz-light, which the light workspaces share) instead of <FUZZ_DIR>/target.
set -uo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-1000000}
MAX_S=${MAX_S:-600}
FUZZ_DIR=${FUZZ_DIR:-fuzz}
target_dir=()
if [ -n "${TARGET_DIR:-}" ]; then
    target_dir=(--target-dir "$TARGET_DIR")
fi
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(sed -n 's/^name = "\(.*\)"$/\1/p' "$FUZZ_DIR/Cargo.toml" | grep -v '^vantage-fuzz')
fi
mkdir -p fuzz/work fuzz/logs
for t in "${targets[@]}"; do
    mkdir -p "fuzz/work/$t"
    log="fuzz/logs/$(basename "$FUZZ_DIR")-$t.log"
    RUSTC_BOOTSTRAP=1 cargo fuzz run --fuzz-dir "$FUZZ_DIR" ${target_dir[@]+"${target_dir[@]}"} "$t" -s none "fuzz/work/$t" "fuzz/corpus/$t" -- \
        -runs="$RUNS" -max_total_time="$MAX_S" -rss_limit_mb=2048 -timeout=10 \
        -print_final_stats=1 >"$log" 2>&1
    rc=$?
    done_line=$(grep -E '^Done [0-9]+ runs' "$log" | tail -n 1)
    execs=$(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}')
    secs=$(echo "$done_line" | sed -n 's/.* in \([0-9]*\) second.*/\1/p')
    files=$(find "fuzz/work/$t" -type f | wc -l)
    bytes=$(du -sb "fuzz/work/$t" | cut -f1)
    crashes=$(find "$FUZZ_DIR"/artifacts/"$t" -type f 2>/dev/null | wc -l)
    echo "$t execs=${execs:-?} secs=${secs:-?} corpus_files=$files corpus_bytes=$bytes crashes=$crashes rc=$rc"
done
