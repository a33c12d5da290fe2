#!/usr/bin/env bash
# One array task of a farm bake: shard $SLURM_ARRAY_TASK_ID of N.
#   sbatch --array=0-(N-1) tools/slurm/bake_shard.sbatch SHARD_DIR N ASSET PROBE [bake flags]
# Writes SHARD_DIR/shard_<I>.prtshard (atomically: a failed task leaves no file, so the
# dependent merge job never sees a partial shard). Submitted by tools/slurm/bake_on_slurm.
#SBATCH --job-name=prtbake-shard
#SBATCH --cpus-per-task=1
set -euo pipefail
shard_dir=$1 n=$2 asset=$3 probe=$4
shift 4
i=${SLURM_ARRAY_TASK_ID:?"run as an array job: sbatch --array=0-$((n - 1)) ..."}
# rayon would otherwise start one thread per CPU of the node, not of the allocation.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec "${PRTBAKE:-prtbake}" bake "$asset" --probe "$probe" "$@" --quiet \
    --shard "$i/$n" -o "$shard_dir/shard_$i.prtshard"
