#!/usr/bin/env bash
# Submits a sharded run to Slurm: a job array of N shards and the merge that waits for it.
#   deploy/slurm/submit.sh N RESULTS_DIR campaign CAMPAIGN.json [CALIB_DIR]
#   deploy/slurm/submit.sh N RESULTS_DIR simulate --trials 25000 --lux 5,20,95
#   deploy/slurm/submit.sh N RESULTS_DIR montecarlo --controller hybrid --trials 25000
# Prints the array's job id and the merge's; the jobs' logs go to RESULTS_DIR/logs. ATRS names the binary (default: atrs on PATH);
# SBATCH_* variables and extra sbatch flags in SBATCH_FLAGS (e.g. "--partition=long") pass on.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
shards=${1:?usage: submit.sh N RESULTS_DIR campaign FILE [CALIB] | simulate ARGS | montecarlo ARGS}
results=${2:?usage: submit.sh N RESULTS_DIR ...}
kind=${3:?usage: submit.sh N RESULTS_DIR campaign|simulate|montecarlo ...}
shift 3
mkdir -p "$results/logs"
read -r -a flags <<< "${SBATCH_FLAGS:-}"
case "$kind" in
    campaign) script="$here/campaign.sbatch"; args=("$@") ;;
    simulate | montecarlo) script="$here/study.sbatch"; args=("$kind" "$@") ;;
    *) echo "submit.sh: unknown kind '$kind' (campaign, simulate or montecarlo)" >&2; exit 2 ;;
esac
if [ "$kind" = campaign ]; then
    task_args=("${args[0]}" "$results" "${args[@]:1}")
else
    task_args=("$results" "${args[@]}")
fi
array=$(sbatch --parsable "${flags[@]}" --array="0-$((shards - 1))" \
    --output="$results/logs/%x-%A_%a.log" "$script" "${task_args[@]}")
merge=$(sbatch --parsable "${flags[@]}" --dependency="afterok:$array" \
    --output="$results/logs/%x-%j.log" "$here/merge.sbatch" "$results")
echo "array job $array ($shards shards), merge job $merge; results in $results"
