#!/usr/bin/env bash
# Samples an SCA dataset as a Slurm job array: task I of N writes shard I/N (of the first
# arm's grid configurations, or of the --random draws), and a dependent job merges the
# shards into the dataset the unsharded run writes, byte for byte.
#
#   # submit the array and the merge after it (prints both job ids):
#   scripts/slurm-sample.sh submit 16 kinematics/dual-iiwa.toml datasets/sca20 --step 20
#   scripts/slurm-sample.sh submit 8 kinematics/dual-iiwa.toml datasets/offgrid --random 20000000 --seed 1
#   # or by hand: the array, then the merge when all tasks are done
#   sbatch --array=1-16 scripts/slurm-sample.sh kinematics/dual-iiwa.toml datasets/sca20 [ARGS...]
#   tandem dataset merge datasets/sca20.shard-*-of-16 -o datasets/sca20
#
# ARGS are passed to `tandem sample sca` (e.g. --step 20 --max-per-label 2700000 --seed 1,
# or --random N --seed S); every shard gets the same ARGS. Shard I writes OUT.shard-I-of-N.
# Environment: TANDEM (the binary, default `tandem` on PATH); TANDEM_SBATCH (extra sbatch
# options for every job `submit` makes, e.g. "--cpus-per-task=4 --mem=2G");
# TANDEM_SBATCH_MERGE (extra options for the merge job only). The #SBATCH lines below
# are defaults; options on the sbatch command line override them.
# A setup with several arm pairs writes a sub-directory per pair: merge each pair's.
#SBATCH --job-name=tandem-sca
#SBATCH --cpus-per-task=8
#SBATCH --mem=8G
#SBATCH --time=02:00:00
set -euo pipefail
tandem=${TANDEM:-tandem}

if [ "${1:-}" = submit ]; then
    [ $# -ge 4 ] || { echo "usage: $0 submit N SETUP OUT [ARGS...]" >&2; exit 2; }
    n=$2 setup=$3 out=$4
    shift 4
    read -r -a extra <<<"${TANDEM_SBATCH:-}"
    read -r -a merge_extra <<<"${TANDEM_SBATCH_MERGE:-}"
    array=$(sbatch --parsable "${extra[@]}" --array="1-$n" "$0" "$setup" "$out" "$@")
    merge=$(sbatch --parsable "${extra[@]}" "${merge_extra[@]}" --job-name=tandem-sca-merge \
        --dependency="afterok:$array" --wrap \
        "set -e; $(printf '%q ' "$tandem") -q dataset merge $(printf '%q' "$out").shard-*-of-$n -o $(printf '%q' "$out")")
    echo "array $array merge $merge"
    exit 0
fi

setup=$1
out=$2
shift 2
: "${SLURM_ARRAY_TASK_ID:?run as a job array (sbatch --array=1-N)}"
: "${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=1-N)}"
i=$SLURM_ARRAY_TASK_ID
n=$SLURM_ARRAY_TASK_COUNT
"$tandem" --threads "${SLURM_CPUS_PER_TASK:-1}" sample sca "$setup" \
    --shard "$i/$n" -o "$out.shard-$i-of-$n" "$@"
