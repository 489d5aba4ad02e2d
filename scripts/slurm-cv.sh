#!/usr/bin/env bash
# The CV grid of `tandem train svm --cv` as a Slurm job array: one task per (setting,
# fold) writes its row file (`--cv-task K`), and a dependent job (afterok) assembles the
# CV table from the rows (`--cv-rows`) and trains the chosen model: the table and the
# model the one-machine `tandem train svm --cv ...` computes.
#
#   scripts/slurm-cv.sh submit TASKS ROWS MODEL DATA... --cv 5 --c-grid 1:10000:5 --sigma-grid 0.2:2:5 [ARGS...]
#
# TASKS = (C values) x (sigma values) x folds (125 above); a wrong count is caught: task
# K > TASKS fails, and missing tasks are named by the final job. ROWS is a directory (made
# if missing) for task-K.json; MODEL the .tndm written by the final job. DATA and ARGS
# go to `tandem train svm` unchanged, in every job. The two job kinds, as `submit` runs them:
#   sbatch --array=1-TASKS scripts/slurm-cv.sh task ROWS DATA... ARGS...
#   sbatch --dependency=afterok:ARRAY scripts/slurm-cv.sh final ROWS MODEL DATA... ARGS...
# Environment: TANDEM (the binary, default `tandem` on PATH); TANDEM_SBATCH (extra sbatch
# options for both jobs); TANDEM_SBATCH_FINAL (extra options for the final job only,
# e.g. "--mem=16G --cpus-per-task=8"). The #SBATCH lines below are defaults.
#SBATCH --job-name=tandem-cv
#SBATCH --cpus-per-task=1
#SBATCH --mem=4G
#SBATCH --time=04:00:00
set -euo pipefail
tandem=${TANDEM:-tandem}
usage() { sed -n '7p' "$0" >&2; exit 2; }

mode=${1:-}
shift || true
case "$mode" in
submit)
    [ $# -ge 4 ] || usage
    tasks=$1 rows=$2 model=$3
    shift 3
    mkdir -p "$rows"
    read -r -a extra <<<"${TANDEM_SBATCH:-}"
    read -r -a final <<<"${TANDEM_SBATCH_FINAL:-}"
    array=$(sbatch --parsable "${extra[@]}" --array="1-$tasks" "$0" task "$rows" "$@")
    last=$(sbatch --parsable "${extra[@]}" "${final[@]}" --job-name=tandem-cv-final \
        --dependency="afterok:$array" "$0" final "$rows" "$model" "$@")
    echo "array $array final $last"
    ;;
task)
    [ $# -ge 2 ] || usage
    rows=$1
    shift
    : "${SLURM_ARRAY_TASK_ID:?run as a job array (sbatch --array=1-TASKS)}"
    k=$SLURM_ARRAY_TASK_ID
    "$tandem" --threads "${SLURM_CPUS_PER_TASK:-1}" train svm "$@" \
        --cv-task "$k" -o "$rows/task-$k.json"
    ;;
final)
    [ $# -ge 3 ] || usage
    rows=$1 model=$2
    shift 2
    "$tandem" --threads "${SLURM_CPUS_PER_TASK:-1}" train svm "$@" \
        --cv-rows "$rows" -o "$model"
    ;;
*) usage ;;
esac
