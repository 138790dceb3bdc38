#!/usr/bin/env bash
# One shard of a stopgo sweep per array task: task I of an array of N runs shard I/N.
#
#   SPEC=sweep.toml OUTDIR=runs sbatch --array=1-8 --export=ALL,SPEC,OUTDIR sweep.sbatch
#
# Environment (pass it with sbatch --export):
#   SPEC    the sweep spec (TOML), readable from the compute nodes
#   OUTDIR  where shard-I.csv goes (a shared filesystem); created if missing
#   STOPGO  the stopgo binary (default: `stopgo` on PATH)
#   SHARDS  the number of shards (default: the array's size, SLURM_ARRAY_TASK_COUNT). Set it
#           when resubmitting some tasks only, e.g. --array=3 with SHARDS=8 reruns shard 3/8.
# Each task uses --cpus-per-task threads. A task killed (time limit, preemption, node failure)
# and resubmitted with the same index resumes its shard file where it stopped.
#SBATCH --job-name=stopgo-sweep
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
#SBATCH --nodes=1
set -euo pipefail

: "${SPEC:?set SPEC to the sweep spec (sbatch --export=ALL,SPEC=...)}"
: "${OUTDIR:?set OUTDIR to the output folder (sbatch --export=ALL,OUTDIR=...)}"
: "${SLURM_ARRAY_TASK_ID:?submit as an array job: sbatch --array=1-N}"
STOPGO=${STOPGO:-stopgo}
SHARDS=${SHARDS:-${SLURM_ARRAY_TASK_COUNT}}

mkdir -p "$OUTDIR"
echo "stopgo sweep: shard ${SLURM_ARRAY_TASK_ID}/${SHARDS} of $SPEC on $(hostname -s)," \
  "${SLURM_CPUS_PER_TASK:-1} threads, job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
"$STOPGO" sweep "$SPEC" --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS}" \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$OUTDIR/shard-${SLURM_ARRAY_TASK_ID}.csv"
