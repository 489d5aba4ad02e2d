#!/usr/bin/env bash
# Samples an SCA dataset as a Slurm job array: task I of N writes shard I/N, and the
# last step merges the shards into the dataset the unsharded run writes, byte for byte.
#
#   sbatch --array=1-16 scripts/slurm-sample.sh kinematics/dual-iiwa.toml datasets/sca20 [ARGS...]
#   # when all tasks are done:
#   tandem dataset merge datasets/sca20.shard-*-of-16 -o datasets/sca20
#
# ARGS are passed to `tandem sample sca` (e.g. --step 20 --max-per-label 2700000 --seed 1);
# every shard must get the same ARGS.
#SBATCH --job-name=tandem-sca
#SBATCH --cpus-per-task=8
#SBATCH --mem=8G
#SBATCH --time=02:00:00
set -euo pipefail
setup=$1
out=$2
shift 2
: "${SLURM_ARRAY_TASK_ID:?run as a job array (sbatch --array=1-N)}"
: "${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=1-N)}"
i=$SLURM_ARRAY_TASK_ID
n=$SLURM_ARRAY_TASK_COUNT
tandem --threads "${SLURM_CPUS_PER_TASK:-1}" sample sca "$setup" \
    --shard "$i/$n" -o "$out.shard-$i-of-$n" "$@"
