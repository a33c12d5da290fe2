#!/usr/bin/env bash
# The merge of a farm bake, run after every array task succeeded (--dependency=afterok):
#   sbatch --dependency=afterok:<array job id> tools/slurm/merge.sbatch SHARD_DIR N OUT
# Writes OUT (.usda, .usdc/.usd, .json) exactly as a single-process `prtbake bake` would.
#SBATCH --job-name=prtbake-merge
#SBATCH --cpus-per-task=1
set -euo pipefail
shard_dir=$1 n=$2 out=$3
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
shards=()
for ((i = 0; i < n; i++)); do shards+=("$shard_dir/shard_$i.prtshard"); done
exec "${PRTBAKE:-prtbake}" merge "${shards[@]}" -o "$out" --report "$shard_dir/report.json"
