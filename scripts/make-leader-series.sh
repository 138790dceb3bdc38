#!/usr/bin/env bash
# Writes a leader speed series (t_s, v_mps) from a stopgo ring run: vehicle ID of SCENARIO
# (seed SEED) at HZ, to OUT. The built-in series `ring-wave`
# (crates/stopgo-core/scenarios/series/ring-wave.csv) is
#   scripts/make-leader-series.sh ring-human-22 1 1 10 crates/stopgo-core/scenarios/series/ring-wave.csv
set -euo pipefail
cd "$(dirname "$0")/.."
SCENARIO="${1:-ring-human-22}"
SEED="${2:-1}"
ID="${3:-1}"
HZ="${4:-10}"
OUT="${5:-leader.csv}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
cargo run --release -q -- run "$SCENARIO" --seed "$SEED" --output-hz "$HZ" --out "$tmp/t.csv" >/dev/null
python3 - "$tmp/t.csv" "$ID" "$OUT" <<'PY'
import csv, sys
src, vid, out = sys.argv[1], sys.argv[2], sys.argv[3]
with open(src) as f, open(out, "w") as g:
    g.write("t_s,v_mps\n")
    for r in csv.DictReader(f):
        if r["veh_id"] == vid:
            g.write(f"{float(r['timestamp']):.6g},{float(r['cam_velocity']):.6f}\n")
PY
echo "$OUT: $(($(wc -l < "$OUT") - 1)) samples"
