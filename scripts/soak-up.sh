#!/usr/bin/env bash
# Soak of the runtime: N consecutive `vantage up` runs of one deploy file (default 10 runs of
# deploy/single-host.toml), each must end complete (exit 0) and explore afresh; the peak RSS of
# every service is sampled once a second and printed per run, so growth across runs shows.
#
#   scripts/soak-up.sh [N] [DEPLOY] [OUT]       (build first: cargo build --release --workspace)
#
# Exit 0 when every run completed and no service's peak RSS in the last run exceeds its first-run
# peak by more than 20 %; exit 1 otherwise. A table (run, exit, explored, distance, peak RSS MB per
# service) goes to stdout and OUT/soak.csv.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-10}
DEPLOY=${2:-deploy/single-host.toml}
OUT=${3:-out/soak-up}
BIN=target/release/vantage
SERVICES=(sim-bridge mapper cropper sampler gain frontier tracker)
[ -x "$BIN" ] || { echo "error: $BIN not found: cargo build --release --workspace" >&2; exit 1; }
mkdir -p "$OUT"
CSV="$OUT/soak.csv"
echo "run,exit,explored,distance_m,wall_s,$(IFS=,; echo "${SERVICES[*]/%/_peak_rss_mb}")" > "$CSV"
declare -A FIRST
fail=0
for run in $(seq 1 "$N"); do
    declare -A PEAK=()
    "$BIN" up "$DEPLOY" --out "$OUT/run" > "$OUT/run-$run.log" 2>&1 &
    up=$!
    while kill -0 "$up" 2>/dev/null; do
        for s in "${SERVICES[@]}"; do
            for pid in $(pgrep -P "$up" -f "vantage-$s" 2>/dev/null || true); do
                rss=$(awk '/VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
                [ "${rss:-0}" -gt "${PEAK[$s]:-0}" ] && PEAK[$s]=$rss
            done
        done
        sleep 1
    done
    code=0; wait "$up" || code=$?
    read -r explored distance wall < <(python3 -c "import json,sys; m=json.load(open('$OUT/run/metrics.json'))['summary']; print(m['explored_fraction'], m['distance_m'], m['wall_s'])" 2>/dev/null || echo "0 0 0")
    row="$run,$code,$explored,$distance,$wall"
    for s in "${SERVICES[@]}"; do
        mb=$(( ${PEAK[$s]:-0} / 1024 ))
        row="$row,$mb"
        [ "$run" -eq 1 ] && FIRST[$s]=$mb
        if [ "$run" -eq "$N" ] && [ "$mb" -gt $(( ${FIRST[$s]} * 12 / 10 + 1 )) ]; then
            echo "RSS of $s grew from ${FIRST[$s]} MB (run 1) to $mb MB (run $N)"; fail=1
        fi
    done
    echo "$row" | tee -a "$CSV"
    [ "$code" -eq 0 ] || { echo "run $run ended with exit $code (log: $OUT/run-$run.log)"; fail=1; }
    unset PEAK
done
exit $fail
