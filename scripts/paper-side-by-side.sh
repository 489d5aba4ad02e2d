#!/usr/bin/env bash
# The authors' published Fender boundaries next to tandem's own, on the same geometry
# (kinematics/fender.toml), the same test sets and the same closed-loop scenarios.
#
#   scripts/paper-side-by-side.sh [OUT]        (default OUT: side-by-side)
#
# Environment: TANDEM (binary; default target/release/tandem, built if missing),
# TANDEM_PUBLISHED_FENDER (the folder of the published SVMGrad models and test data,
# `36D-*-Model-Fender.txt` / `36D-*-Data-Fender.txt`; default ../shared/published/
# svmgrad-fender), SEED (0), SCENARIOS (200), THREADS (all cores), RUN_ARGS (extra
# `tandem run` options, e.g. --quick), VERIFY (the models run in closed loop, by name,
# e.g. "tandem 054k-Optimal 540k-CPSP"; default all: about 6 minutes each on 2 loaded
# cores; REUSE_VERIFY=1 keeps the closed-loop results already in OUT/verify).
#
# Steps: `tandem run --setup kinematics/fender.toml` (tandem's boundary and the test
# halves it was not trained on); each published model imported (`import svmgrad`) and
# checked against the authors' own test data (`check svmgrad-data`); every model
# evaluated on the grid and off-grid test halves (`eval --json`) and in closed loop
# (`verify sca`, Fig. 14 + SCENARIOS random colliding scenarios, seed SEED); then
# scripts/side_by_side.py writes OUT/side-by-side.md and OUT/fig9.svg, adding each
# model's FPR/TPR on the authors' 500 test points with the authors' labels.
# Labels of the test halves are tandem's (six spheres of 0.10 m, paper eq. 27); the
# authors' labels follow other geometry, so the table shows both.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-side-by-side}
pub=${TANDEM_PUBLISHED_FENDER:-../shared/published/svmgrad-fender}
seed=${SEED:-0}
scenarios=${SCENARIOS:-200}
threads=()
[ -n "${THREADS:-}" ] && threads=(--threads "$THREADS")
if [ ! -f "$pub/36D-540k-CPSP-Model-Fender.txt" ]; then
    echo "paper-side-by-side: no published Fender models in $pub (set TANDEM_PUBLISHED_FENDER)" >&2
    exit 2
fi
tandem=${TANDEM:-target/release/tandem}
if [ ! -x "$tandem" ]; then
    cargo build --release --quiet
fi
mkdir -p "$out/published" "$out/eval" "$out/verify"

# shellcheck disable=SC2086 # RUN_ARGS is a list of options
"$tandem" "${threads[@]}" run --setup kinematics/fender.toml --out "$out/run" --seed "$seed" \
    ${RUN_ARGS:-} --quiet --json > "$out/run.json" || echo "tandem run: exit $? (a gate failed; see $out/run/report.md)"

models=(tandem="$out/run/models/boundary.tndm")
for f in "$pub"/36D-*-Model-Fender.txt; do
    name=$(basename "$f" -Model-Fender.txt)
    name=${name#36D-}
    "$tandem" -q import svmgrad "$f" -o "$out/published/$name.tndm" --force
    data="$pub/36D-$name-Data-Fender.txt"
    [ -f "$data" ] || data="$pub/36D-${name%-Optimal}-Data-Fender.txt"
    "$tandem" check svmgrad-data "$out/published/$name.tndm" "$data" --json > "$out/published/$name-check.json"
    models+=("$name=$out/published/$name.tndm")
done

for entry in "${models[@]}"; do
    name=${entry%%=*}
    model=${entry#*=}
    for split in sca-30deg-test sca-random-test; do
        "$tandem" "${threads[@]}" -q eval "$model" "$out/run/datasets/$split" --json \
            > "$out/eval/$name-$split.json"
    done
    case " ${VERIFY:-$name} " in
        *" $name "*) ;;
        *) continue ;;
    esac
    [ -f "$out/verify/$name.json" ] && [ -n "${REUSE_VERIFY:-}" ] && continue
    "$tandem" "${threads[@]}" -q verify sca kinematics/fender.toml "$model" --scenarios "$scenarios" \
        --seed "$seed" --max-failures 100000 --json "$out/verify/$name.json" --force
done

python3 scripts/side_by_side.py "$out" "$pub"
echo "wrote $out/side-by-side.md and $out/fig9.svg"
