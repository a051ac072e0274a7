#!/usr/bin/env bash
# Sharded evaluation as a Slurm job array: array task i of 1..N runs
# `ra-mpcc evaluate --shard i/N` and writes its shard result to $RA_MPCC_RESULTS/shard-i-of-N
# on a shared file system. Submit from the repository root (the scenario suites are read from
# the working directory), options after the script go to every `evaluate`:
#
#   sbatch --array=1-8 deploy/slurm/eval-array.sbatch --runs 10
#   sbatch --dependency=afterok:<job id> deploy/slurm/merge.sbatch
#
# Array indices are the shard numbers, 1-based (--array=1-N). N is RA_MPCC_SHARDS if set,
# else the array's size; set RA_MPCC_SHARDS when re-running single tasks (--array=3
# --export=ALL,RA_MPCC_SHARDS=8). Runs under plain bash too: set SLURM_ARRAY_TASK_ID (and
# RA_MPCC_SHARDS or SLURM_ARRAY_TASK_COUNT) by hand. See deploy/README.md.
#
#SBATCH --job-name=ra-mpcc-eval
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=ra-mpcc-eval-%A_%a.out
set -euo pipefail

bin=${RA_MPCC_BIN:-ra-mpcc}
results=${RA_MPCC_RESULTS:-results-eval}
task=${SLURM_ARRAY_TASK_ID:?"not an array task: submit with sbatch --array=1-N, or set SLURM_ARRAY_TASK_ID"}
if [[ -n ${RA_MPCC_SHARDS:-} ]]; then
  shards=$RA_MPCC_SHARDS
elif [[ ${SLURM_ARRAY_TASK_MIN:-1} == 1 && -n ${SLURM_ARRAY_TASK_COUNT:-} ]]; then
  shards=$SLURM_ARRAY_TASK_COUNT
else
  echo "error: cannot tell the number of shards: submit with --array=1-N or set RA_MPCC_SHARDS" >&2
  exit 2
fi
if ! [[ $task =~ ^[0-9]+$ && $shards =~ ^[0-9]+$ ]] || (( task < 1 || task > shards )); then
  echo "error: array task $task is not a shard of 1..$shards (array indices are the 1-based shard numbers)" >&2
  exit 2
fi
threads=${SLURM_CPUS_PER_TASK:-}
mkdir -p "$results"
# --force: a re-run task replaces its own earlier shard result (shard results appear atomically).
exec "$bin" evaluate --shard "$task/$shards" --force --out "$results/shard-$task-of-$shards" ${threads:+--threads "$threads"} "$@"
