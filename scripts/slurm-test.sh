#!/usr/bin/env bash
# End-to-end test of the Slurm job arrays on a real (local, single-node) Slurm: starts it
# (scripts/slurm-local.sh), submits the 40 deg grid sampling of the default setup as 4
# shards, 200,000 off-grid --random draws as 3 shards, and a 12-task CV grid with its
# final training, each with its dependent job, waits, and compares byte for byte with
# the one-machine runs: the merged datasets with `sample sca` unsharded, the model
# (whose metadata holds the CV table) with `train svm --cv` in one process.
#
#   scripts/slurm-test.sh            # builds the release binary if needed; exit 0 = pass
#
# Environment: TANDEM (the binary to test; default: the release build, built first),
# CARGO_TARGET_DIR (where that is built, default target/), KEEP=1 keeps the work
# directory. Needs root to install slurm-wlm and munge when missing.
# Timing on the 2-core machine: BENCHMARKS.md ("Slurm job arrays").
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

if [ "${1:-}" != --inside ]; then
    start=$(date +%s)
    if [ -z "${TANDEM:-}" ]; then
        cargo build --release -q --bin tandem
        TANDEM="${CARGO_TARGET_DIR:-$root/target}/release/tandem"
    fi
    TANDEM=$(realpath "$TANDEM")
    export TANDEM
    work=$(mktemp -d /tmp/tandem-slurm-test.XXXXXX)
    export TANDEM_SLURM_DIR=$work/slurm
    status=0
    scripts/slurm-local.sh run "$0" --inside "$work" || status=$?
    if [ "$status" != 0 ]; then
        echo "slurm-test: FAILED (exit $status); logs in $work" >&2
        tail -n 20 "$work"/slurm/log/*.log "$work"/out/*.out >&2 2>/dev/null || true
        exit "$status"
    fi
    [ "${KEEP:-0}" = 1 ] || rm -rf "$work"
    echo "slurm-test: passed in $(($(date +%s) - start)) s"
    exit 0
fi

work=$2
out=$work/out
mkdir -p "$out"
setup=kinematics/dual-iiwa.toml
# Reproducible model files (creation time fixed, training time 0); jobs inherit it.
export SOURCE_DATE_EPOCH=1700000000
export TANDEM_SBATCH="--cpus-per-task=1 --mem=1G --output=$out/%x-%A_%a.out"
t=$TANDEM
cv_args=(--kmax 30 --cv 3 --c-grid 10,1000 --sigma-grid 0.4,1.2 --seed 2)
sinfo

echo "== one machine"
"$t" -q --threads 1 sample sca "$setup" --step 40 -o "$work/grid-one"
"$t" -q --threads 1 sample sca "$setup" --random 200000 --seed 5 -o "$work/random-one"
"$t" -q --threads 1 sample sca "$setup" --step 60 --max-per-label 300 -o "$work/small"
"$t" -q --threads 1 train svm "$work/small" "${cv_args[@]}" -o "$work/cv-one.tndm"

echo "== submitted"
read -r _ grid_array _ grid_merge < <(scripts/slurm-sample.sh submit 4 "$setup" "$work/grid" --step 40)
read -r _ rand_array _ rand_merge < <(scripts/slurm-sample.sh submit 3 "$setup" "$work/random" --random 200000 --seed 5)
read -r _ cv_array _ cv_final < <(scripts/slurm-cv.sh submit 12 "$work/rows" "$work/cv.tndm" "$work/small" "${cv_args[@]}")
jobs=("$grid_array" "$grid_merge" "$rand_array" "$rand_merge" "$cv_array" "$cv_final")
echo "jobs: ${jobs[*]}"
squeue

deadline=$(($(date +%s) + 900))
while [ -n "$(squeue -h -j "$(IFS=,; echo "${jobs[*]}")" 2>/dev/null)" ]; do
    [ "$(date +%s)" -lt "$deadline" ] || { echo "slurm-test: jobs still queued after 900 s" >&2; squeue >&2; exit 1; }
    sleep 2
done

echo "== job states"
failed=0
for j in "${jobs[@]}"; do
    # One line per job (per array task), kept by MinJobAge after they end.
    while read -r line; do
        id=$(grep -o 'JobId=[0-9]*' <<<"$line" | head -n1)
        task=$(grep -o 'ArrayTaskId=[0-9]*' <<<"$line" || true)
        state=$(grep -o 'JobState=[A-Z_]*' <<<"$line")
        exitc=$(grep -o ' ExitCode=[0-9:]*' <<<"$line")
        echo "$id $task $state$exitc"
        [ "$state" = JobState=COMPLETED ] || failed=1
    done < <(scontrol -o show job "$j")
done
[ "$failed" = 0 ] || { echo "slurm-test: a job did not complete" >&2; exit 1; }

echo "== compare"
diff -r "$work/grid-one" "$work/grid"
diff -r "$work/random-one" "$work/random"
cmp "$work/cv-one.tndm" "$work/cv.tndm"
ls "$work/rows" | wc -l | xargs echo "CV row files:"
for d in grid random; do
    echo "$d: $(ls "$work/$d" | wc -l) files, $("$t" dataset info "$work/$d" --json | grep -m1 '"rows"') identical to the one-machine run"
done
echo "cv: model identical; its CV table:"
cat "$out"/tandem-cv-final-*.out
echo "slurm-test: 3 passed, 0 failed"
