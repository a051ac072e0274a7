#!/usr/bin/env bash
# Merge the shard results of eval-array.sbatch into $RA_MPCC_RESULTS/merged (the same
# report.md, metrics.json, run files and figures as one unsharded evaluation). Submit with
# --dependency=afterok:<array job id>, with the same RA_MPCC_RESULTS (default results-eval) and RA_MPCC_SHARDS (the
# array's size); runs under plain bash too.
#
#SBATCH --job-name=ra-mpcc-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:30:00
#SBATCH --output=ra-mpcc-merge-%j.out
set -euo pipefail

bin=${RA_MPCC_BIN:-ra-mpcc}
results=${RA_MPCC_RESULTS:-results-eval}
shards=${RA_MPCC_SHARDS:?"set RA_MPCC_SHARDS to the number of shards"}
# Every shard 1..N by name: a missing one is an error of merge, not a silent gap.
dirs=()
for ((i = 1; i <= shards; i++)); do
  dirs+=("$results/shard-$i-of-$shards")
done
exec "$bin" merge --force --out "$results/merged" "${dirs[@]}"
