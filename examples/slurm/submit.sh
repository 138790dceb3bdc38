#!/usr/bin/env bash
# Submits a stopgo sweep to Slurm: an array of TASKS shards (sweep.sbatch), then the merge
# (merge.sbatch), which starts once every shard has succeeded.
#
#   submit.sh [--wait] [--only IDS] SPEC OUTDIR OUT [TASKS] [-- SBATCH_OPTION...]
#
#   SPEC     the sweep spec (TOML)
#   OUTDIR   the folder for shard-I.csv and the jobs' logs slurm-JOB_I.out (on a filesystem
#            the compute nodes share); created if missing
#   OUT      the merged file
#   TASKS    the number of array tasks, that is of shards (default 4)
#   --wait   wait for the merge; exit 0 only if every shard and the merge succeeded
#   --only IDS  submit only these array indices (Slurm's syntax: 3, 3,7 or 2-4), still as
#            shards of TASKS, then the merge: reruns failed shards, which resume their files
#   SBATCH_OPTION...  passed to both sbatch calls, e.g. -- --partition=short --time=2:00:00
#                     --cpus-per-task=8 (each shard runs that many threads)
#
# STOPGO names the stopgo binary (default `stopgo` on the compute nodes' PATH). The job ids
# are printed as `array_job=ID` and `merge_job=ID`.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)

usage() {
  sed -n '2,20s/^# \{0,1\}//p' "${BASH_SOURCE[0]}" >&2
  exit "${1:-2}"
}
die() {
  echo "submit.sh: $*" >&2
  exit 1
}

wait_for_merge=0
only=""
pos=()
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --wait) wait_for_merge=1 ;;
    --only)
      [ $# -ge 2 ] || usage
      only=$2
      shift
      ;;
    --only=*) only=${1#--only=} ;;
    -h | --help) usage 0 ;;
    --)
      shift
      extra=("$@")
      break
      ;;
    -*) usage ;;
    *) pos+=("$1") ;;
  esac
  shift
done
if [ ${#pos[@]} -lt 3 ] || [ ${#pos[@]} -gt 4 ]; then usage; fi
command -v sbatch >/dev/null 2>&1 || die "sbatch not found (is Slurm's client on PATH?)"

# Absolute paths, so the jobs find them from any working directory.
SPEC=$(realpath -m -- "${pos[0]}")
OUTDIR=$(realpath -m -- "${pos[1]}")
OUT=$(realpath -m -- "${pos[2]}")
TASKS=${pos[3]:-4}
[[ "$TASKS" =~ ^[1-9][0-9]*$ ]] || die "TASKS must be a positive whole number, not '$TASKS'"
[[ "$only" =~ ^[0-9,-]*$ ]] || die "--only takes array indices such as 3 or 3,7 or 2-4, not '$only'"
[ -f "$SPEC" ] || die "no spec file $SPEC"
STOPGO=${STOPGO:-stopgo}
if [[ "$STOPGO" == */* ]]; then
  STOPGO=$(realpath -m -- "$STOPGO")
fi
SHARDS=$TASKS
export SPEC OUTDIR OUT STOPGO SHARDS
mkdir -p "$OUTDIR" "$(dirname "$OUT")"

array=$(sbatch --parsable --array="${only:-1-$TASKS}" --output="$OUTDIR/slurm-%A_%a.out" \
  --export=ALL,SPEC,OUTDIR,STOPGO,SHARDS ${extra[@]+"${extra[@]}"} "$here/sweep.sbatch")
array=${array%%;*} # --parsable prints ID or ID;CLUSTER
echo "array_job=$array"

# shellcheck disable=SC2054 # the commas belong to --export
merge_args=(--parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes
  --output="$OUTDIR/slurm-%j-merge.out" --export=ALL,SPEC,OUTDIR,OUT,STOPGO,SHARDS ${extra[@]+"${extra[@]}"})

if [ "$wait_for_merge" -eq 0 ]; then
  merge=$(sbatch "${merge_args[@]}" "$here/merge.sbatch")
  echo "merge_job=${merge%%;*}"
  exit 0
fi

# sbatch --wait prints the id at submission and exits when the job ends. Its status is not
# enough: a merge cancelled because a shard failed exits 0, so the jobs' states are read too.
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
sbatch --wait "${merge_args[@]}" "$here/merge.sbatch" >"$tmp" &
pid=$!
while kill -0 "$pid" 2>/dev/null && [ ! -s "$tmp" ]; do sleep 0.2; done
merge=$(head -n 1 "$tmp")
merge=${merge%%;*}
echo "merge_job=$merge"
rc=0
wait "$pid" || rc=$?

# "TASK STATE" per record of job $1 (TASK is - for a job that is not an array), from
# scontrol while the controller still holds the job, else from sacct.
states() {
  local s
  s=$(scontrol -o show job "$1" 2>/dev/null \
    | sed -n 's/.*ArrayTaskId=\([^ ]*\).*JobState=\([A-Z_]*\).*/\1 \2/p; t; s/.*JobState=\([A-Z_]*\).*/- \1/p') || true
  if [ -z "$s" ] && command -v sacct >/dev/null 2>&1; then
    s=$(sacct -n -X -P -j "$1" -o JobID,State 2>/dev/null \
      | sed -n 's/^[0-9]*_\{0,1\}\([0-9]*\)|\([A-Z_]*\).*/\1 \2/p' | sed 's/^ /- /') || true
  fi
  printf '%s\n' "$s"
}

failed=0
rerun=()
while read -r task st; do
  [ -n "$st" ] || continue
  if [ "$st" != COMPLETED ]; then
    failed=1
    echo "shard $task/$TASKS: $st (log $OUTDIR/slurm-${array}_$task.out)" >&2
    rerun+=("$task")
  fi
done < <(states "$array")

if [ ${#rerun[@]} -gt 0 ]; then
  echo "to rerun the failed shards (each resumes its file) and merge again:" >&2
  echo "  STOPGO=$STOPGO $here/submit.sh --only $(IFS=,; echo "${rerun[*]}") $SPEC $OUTDIR $OUT $TASKS" >&2
fi

merge_state=$(states "$merge" | awk 'NF == 2 { print $2; exit }')
if [ -z "$merge_state" ]; then
  # Neither scontrol nor sacct know the job any more: go by sbatch's status and the file.
  if [ "$rc" -eq 0 ] && [ -s "$OUT" ]; then merge_state=COMPLETED; else merge_state=UNKNOWN; fi
fi
if [ "$rc" -ne 0 ] || [ "$merge_state" != COMPLETED ] || [ "$failed" -ne 0 ]; then
  echo "submit.sh: merge job $merge $merge_state (sbatch status $rc; log $OUTDIR/slurm-$merge-merge.out)" >&2
  exit 1
fi
echo "merged: $OUT"
