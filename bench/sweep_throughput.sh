#!/usr/bin/env bash
# Sweep throughput: runs per second of Experiment A (bench/sweep-experiment-a.toml,
# 200 seeds) on 1 and 2 worker threads, REPEATS times each (default 3), with the
# minimum and median wall time, and the 2-thread speed-up. Checks that both
# thread counts write the same bytes.
#   bench/sweep_throughput.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
repeats="${1:-3}"
cargo build --release --quiet
bin=target/release/stopgo
spec=bench/sweep-experiment-a.toml
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
runs="$("$bin" sweep show "$spec" | awk '/^points:/ {print $(NF-1)}')"
declare -A med
for threads in 1 2; do
  times=()
  for ((k = 0; k < repeats; k++)); do
    rm -f "$tmp/t$threads.csv"
    start=$(date +%s.%N)
    "$bin" sweep "$spec" --out "$tmp/t$threads.csv" --threads "$threads" 2>/dev/null
    end=$(date +%s.%N)
    times+=("$(awk -v a="$start" -v b="$end" 'BEGIN {print b - a}')")
  done
  sorted=($(printf '%s\n' "${times[@]}" | sort -g))
  min=${sorted[0]}
  median=${sorted[$((repeats / 2))]}
  med[$threads]=$median
  printf 'threads %d: %d runs, min %.2f s, median %.2f s, %.1f runs/s (median)\n' \
    "$threads" "$runs" "$min" "$median" "$(awk -v r="$runs" -v m="$median" 'BEGIN {print r / m}')"
done
cmp -s "$tmp/t1.csv" "$tmp/t2.csv" || { echo "1 and 2 threads wrote different files" >&2; exit 1; }
printf 'speed-up on 2 threads: %.2f (linear: 2)\n' "$(awk -v a="${med[1]}" -v b="${med[2]}" 'BEGIN {print a / b}')"
