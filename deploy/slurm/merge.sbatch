#!/usr/bin/env bash
# The merge after a job array (queued by submit.sh with --dependency=afterok): a campaign's
# shards into its report (RESULTS_DIR/report/), a study's into RESULTS_DIR/merged.json.
#   sbatch --dependency=afterok:ARRAY_JOB deploy/slurm/merge.sbatch RESULTS_DIR
#SBATCH --job-name=atrs-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=atrs-merge-%j.log
set -euo pipefail
results=${1:?usage: merge.sbatch RESULTS_DIR}
atrs=${ATRS:-atrs}
shopt -s nullglob
campaign_shards=("$results"/*-shard-*-of-*.json)
study_shards=("$results"/shard-*-of-*.json)
if ((${#campaign_shards[@]} > 0)); then
    "$atrs" campaign report "$results" > "$results/report.md"
else
    "$atrs" merge "${study_shards[@]}" > "$results/merged.json.partial"
    mv "$results/merged.json.partial" "$results/merged.json"
fi
