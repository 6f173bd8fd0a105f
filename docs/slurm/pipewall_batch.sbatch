#!/bin/bash
# A pipewall batch as a Slurm job array: one shard of the manifest per task, all writing into one
# output folder on a filesystem every node sees. Submit with the array size you want, e.g.
#
#   sbatch --array=0-15 docs/slurm/pipewall_batch.sbatch campaign.csv /shared/campaign_out
#   ... when every task has ended (or: sbatch --dependency=afterok:<jobid> ... collect):
#   pipewall collect /shared/campaign_out
#
# Requeue-safe: a task that is preempted or requeued reruns its shard, which skips every scan it
# committed before (same input hash, config hash and pipewall version) and redoes the rest.
#SBATCH --job-name=pipewall
#SBATCH --requeue
#SBATCH --cpus-per-task=2
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --output=pipewall-%A_%a.log
set -euo pipefail
manifest=${1:?manifest}
out=${2:?output folder}
shift 2
# pipewall reads SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT itself; --jobs follows the CPUs
# Slurm gave the task, --memory-gib its memory (in MiB in SLURM_MEM_PER_NODE).
jobs=$(( ${SLURM_CPUS_PER_TASK:-2} / 2 )); (( jobs >= 1 )) || jobs=1
memory=$(awk -v m="${SLURM_MEM_PER_NODE:-8192}" 'BEGIN { printf "%.2f", 0.9 * m / 1024 }')
exec "${PIPEWALL:-pipewall}" batch "$manifest" -o "$out" --jobs "$jobs" --memory-gib "$memory" "$@"
