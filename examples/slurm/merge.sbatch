#!/usr/bin/env bash
# Merges the shard files of a stopgo sweep into one file, the one a single-shard run writes,
# and checks that no run of the spec is missing. Submit it after the array:
#
#   sbatch --dependency=afterok:ARRAY_JOB_ID --kill-on-invalid-dep=yes \
#     --export=ALL,SPEC,OUTDIR,OUT,SHARDS merge.sbatch
#
# Environment: SPEC (the sweep spec), OUTDIR (the folder of shard-*.csv), OUT (the merged
# file), STOPGO (the stopgo binary, default `stopgo` on PATH), SHARDS (if set, merge exactly
# shard-1.csv .. shard-SHARDS.csv, so a stale shard-9.csv of an earlier, larger array in
# OUTDIR is left out; if unset, every shard-*.csv).
#SBATCH --job-name=stopgo-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
#SBATCH --nodes=1
set -euo pipefail

: "${SPEC:?set SPEC to the sweep spec}"
: "${OUTDIR:?set OUTDIR to the folder of shard-*.csv}"
: "${OUT:?set OUT to the merged file}"
STOPGO=${STOPGO:-stopgo}

if [ -n "${SHARDS:-}" ]; then
  shards=()
  for ((i = 1; i <= SHARDS; i++)); do
    if [ ! -f "$OUTDIR/shard-$i.csv" ]; then
      echo "stopgo merge: $OUTDIR/shard-$i.csv is missing (shard $i/$SHARDS did not finish)" >&2
      exit 1
    fi
    shards+=("$OUTDIR/shard-$i.csv")
  done
else
  shopt -s nullglob
  shards=("$OUTDIR"/shard-*.csv)
  if [ ${#shards[@]} -eq 0 ]; then
    echo "stopgo merge: no shard-*.csv in $OUTDIR" >&2
    exit 1
  fi
fi
mkdir -p "$(dirname "$OUT")"
echo "stopgo sweep merge: ${#shards[@]} shards from $OUTDIR into $OUT"
"$STOPGO" sweep merge "${shards[@]}" --spec "$SPEC" --out "$OUT"
