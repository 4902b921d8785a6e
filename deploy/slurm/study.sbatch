#!/usr/bin/env bash
# One shard of `atrs simulate` or `atrs montecarlo`, as a Slurm job array task:
#   sbatch --array=0-$((N-1)) deploy/slurm/study.sbatch RESULTS_DIR simulate --trials 25000 ...
# Task I of N prints its JSON document (`--shard I/N --json`) to RESULTS_DIR/shard-I-of-N.json,
# through a temporary file, so a task cut short leaves no half document for the merge.
#SBATCH --job-name=atrs-study
#SBATCH --cpus-per-task=1
#SBATCH --output=atrs-study-%A_%a.log
set -euo pipefail
results=${1:?usage: study.sbatch RESULTS_DIR simulate|montecarlo ARGS...}
shift
atrs=${ATRS:-atrs}
: "${SLURM_ARRAY_TASK_ID:?run me as a job array (sbatch --array=0-N)}"
shards=${SLURM_ARRAY_TASK_COUNT:?run me as a job array (sbatch --array=0-N)}
mkdir -p "$results"
out="$results/shard-$SLURM_ARRAY_TASK_ID-of-$shards.json"
"$atrs" "$@" --shard "$SLURM_ARRAY_TASK_ID/$shards" --json \
    --threads "${SLURM_CPUS_PER_TASK:-1}" > "$out.partial"
mv "$out.partial" "$out"
