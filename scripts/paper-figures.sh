#!/usr/bin/env bash
# The paper's training-size and grid-resolution figures redone with tandem's boundary on
# the Fender geometry, next to the authors' published models:
#
#   scripts/paper-figures.sh OUT      (OUT: a scripts/paper-side-by-side.sh output folder)
#
# Fig. 9 (paper 001): FPR / TPR / basis size against training size. tandem's CPSP (k_max
# 3000) and exact SVM on the grid training half plus SIZES off-grid random training pairs
# (a stratified subsample of the run's random training half), the run's own boundary as
# the largest point, and the published models as evaluated by paper-side-by-side.sh.
# Fig. 21: FPR / TPR against the grid step (STEPS degrees): CPSP trained on the full grid
# of each step (at most CAP rows, a stratified subsample above that), no random pairs.
# Every model is tested on the run's off-grid test half (never trained on: the script
# counts the test rows whose features occur in each training set and prints the count)
# and on its grid test half; the training commands are the run's own boundary command
# (C, sigma, --gamma-offset 1, seed) with other data.
#
# Environment: TANDEM (binary, default target/release/tandem), THREADS, SIZES (default
# "5000 10000 20000 40000 80000"), EXACT_SIZES (default "5000": the exact solver took
# 18 min on its 9.8 k pairs on 2 loaded cores), STEPS ("45 30 25 22 20"), CAP (150000).
# Models and evaluations already in OUT/fig9, OUT/fig21 are kept, so an interrupted run
# resumes. Writes OUT/figures.md, OUT/fig9-curves.svg, OUT/fig21.svg.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/paper-figures.sh OUT (a paper-side-by-side.sh output folder)}
tandem=${TANDEM:-target/release/tandem}
[ -x "$tandem" ] || cargo build --release --quiet
threads=()
[ -n "${THREADS:-}" ] && threads=(--threads "$THREADS")
ds=$out/run/datasets
grid_train=$(ls -d "$ds"/sca-*deg-train 2>/dev/null | head -1)
grid_test=${grid_train%-train}-test
if [ -z "$grid_train" ] || [ ! -d "$ds/sca-random-train" ] || [ ! -d "$ds/sca-random-test" ]; then
    echo "paper-figures: $ds lacks the run's grid and random training/test halves (run scripts/paper-side-by-side.sh $out first)" >&2
    exit 2
fi
setup=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["setup_file"])' "$out/run.json")
# The run's own boundary options (C, sigma, k_max, gamma offset, seed), data aside.
read -r -a train_opts < <(python3 - "$out/run.json" <<'PY'
import json, shlex, sys
stage = next(s for s in json.load(open(sys.argv[1]))["stages"] if s["name"] == "boundary")
argv = shlex.split(stage["command"])[3:]
opts = argv[next(i for i, a in enumerate(argv) if a.startswith("-")):]
keep, i = [], 0
while i < len(opts):
    if opts[i] in ("-o", "--output"):
        i += 2
        continue
    if opts[i] != "--force":
        keep.append(opts[i])
    i += 1
print(" ".join(keep))
PY
)

# train NAME METHOD DATA... : one model, its wall seconds, its two evaluations.
train() {
    local dir=$1 name=$2 method=$3
    shift 3
    local model=$dir/$name.tndm
    if [ ! -f "$model" ]; then
        local t0 t1
        t0=$(date +%s.%N)
        "$tandem" "${threads[@]}" -q train svm "$@" "${train_opts[@]}" --method "$method" -o "$model" --force
        t1=$(date +%s.%N)
        echo "$t0 $t1" | awk '{printf "%.1f\n", $2 - $1}' > "$dir/$name.seconds"
    fi
    for split in "$grid_test" "$ds/sca-random-test"; do
        local json=$dir/$name-$(basename "$split").json
        if [ ! -f "$json" ]; then
            "$tandem" "${threads[@]}" -q eval "$model" "$split" --json > "$json.tmp"
            mv "$json.tmp" "$json"
        fi
    done
}

# subsample SRC N DST : a stratified subsample, kept if present.
subsample() {
    [ -d "$3" ] || "$tandem" -q dataset subsample "$1" -n "$2" --seed 11 -o "$3"
}

mkdir -p "$out/fig9" "$out/fig21"
for n in ${SIZES:-5000 10000 20000 40000 80000}; do
    subsample "$ds/sca-random-train" "$n" "$out/fig9/random-$n"
    train "$out/fig9" "cpsp-$n" cpsp "$grid_train" "$out/fig9/random-$n"
done
for n in ${EXACT_SIZES:-5000}; do
    subsample "$ds/sca-random-train" "$n" "$out/fig9/random-$n"
    train "$out/fig9" "exact-$n" exact "$grid_train" "$out/fig9/random-$n"
done

for step in ${STEPS:-45 30 25 22 20}; do
    grid=$out/fig21/grid-$step
    [ -d "$grid" ] || "$tandem" "${threads[@]}" -q sample sca "$setup" --step "$step" --seed 1 -o "$grid"
    rows=$("$tandem" dataset info "$grid" --json | python3 -c 'import json, sys; print(json.load(sys.stdin)["rows"])')
    data=$grid
    if [ "$rows" -gt "${CAP:-150000}" ]; then
        data=$grid-${CAP:-150000}
        subsample "$grid" "${CAP:-150000}" "$data"
    fi
    train "$out/fig21" "grid-$step" cpsp "$data"
done

python3 scripts/paper_figures.py "$out"
