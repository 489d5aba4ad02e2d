#!/usr/bin/env bash
# The LASA benchmark under the ds-opt protocol (issue 20): fetches and converts LASA
# (scripts/fetch-lasa.sh) unless LASA_DIR holds it, then runs examples/lasa_bench.rs
# for tandem's first-order defaults (P-QLF with the searched P), `--constraint o1` (the
# default before issue 20) and P-QLF with the estimated P unsearched (the old
# `--constraint pqlf`): train on demonstrations
# 1-4, test on 5-7, all 26 shapes, seeds 0-2, one thread. Writes OUT/<variant>/
# summary.md (the table), results.tsv (every shape and seed) and plots/<shape>.svg
# (streamlines with the test demonstrations and reproductions).
# Usage: scripts/bench-lasa.sh [OUT] (default target/bench-lasa); extra arguments after
# OUT go to every lasa_bench run (e.g. --seeds 0 --shapes Snake,WShape).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-target/bench-lasa}"
shift || true
lasa="${LASA_DIR:-target/lasa}"
if [ ! -d "$lasa/Angle/train" ]; then
    bash scripts/fetch-lasa.sh "$lasa"
fi
cargo build --release -j 1 --example lasa_bench
bin="${CARGO_TARGET_DIR:-target}/release/examples/lasa_bench"
export RAYON_NUM_THREADS=1
"$bin" "$lasa" "$out/defaults" --label "tandem defaults" "$@"
"$bin" "$lasa" "$out/o1" --constraint o1 --label "tandem --constraint o1" "$@"
"$bin" "$lasa" "$out/pqlf-estimated" --p-search 0 --label "P-QLF, P estimated only" "$@"
echo "bench-lasa: tables in $out/*/summary.md, plots in $out/*/plots/"
