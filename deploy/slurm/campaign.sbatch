#!/usr/bin/env bash
# One shard of an ATRS Dock campaign: a Slurm job array runs one task a shard.
#   sbatch --array=0-$((N-1)) deploy/slurm/campaign.sbatch CAMPAIGN.json RESULTS_DIR [CALIB_DIR]
# (deploy/slurm/submit.sh does this and queues the report after it.) Task I of N runs
# `atrs campaign run --shard I/N`, which writes RESULTS_DIR/<name>-shard-I-of-N.json; a task
# that fails or is cut short leaves no document, and the report names the missing shard.
#SBATCH --job-name=atrs-campaign
#SBATCH --cpus-per-task=1
#SBATCH --output=atrs-campaign-%A_%a.log
set -euo pipefail
campaign=${1:?usage: campaign.sbatch CAMPAIGN.json RESULTS_DIR [CALIB_DIR]}
results=${2:?usage: campaign.sbatch CAMPAIGN.json RESULTS_DIR [CALIB_DIR]}
calib=${3:-calib}
atrs=${ATRS:-atrs}
: "${SLURM_ARRAY_TASK_ID:?run me as a job array (sbatch --array=0-N)}"
shards=${SLURM_ARRAY_TASK_COUNT:?run me as a job array (sbatch --array=0-N)}
exec "$atrs" campaign run "$campaign" --calib "$calib" \
    --shard "$SLURM_ARRAY_TASK_ID/$shards" --out "$results" \
    --threads "${SLURM_CPUS_PER_TASK:-1}"
