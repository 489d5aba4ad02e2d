#!/usr/bin/env bash
# The CI use case end to end on a small grid: sample an SCA dataset, split it, train a
# CPSP boundary, and evaluate it with FPR/TPR gates (exit 1 if a gate fails). Writes a
# markdown summary and SVG plots into OUT (default: target/ci-eval).
#   scripts/ci-eval.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/ci-eval}
cargo build --release -q
t=target/release/tandem
rm -rf "$out"
mkdir -p "$out"
$t -q sample sca kinematics/dual-iiwa.toml --step 40 --max-per-label 6000 --seed 1 -o "$out/sca40"
$t -q dataset split "$out/sca40" --test-fraction 0.5 --seed 2 -o "$out/sca40"
$t -q train svm "$out/sca40-train" --kmax 300 --seed 3 -o "$out/boundary.tndm"
# Gates for this small model (3,000 points per class, 300 basis vectors); production
# gates are tighter (the paper's k_max = 3000 model on 5.4 M points).
$t eval "$out/boundary.tndm" "$out/sca40-test" --max-fpr 0.06 --min-tpr 0.90 \
    --markdown "$out/report.md" --plots "$out/plots" --json "$out/metrics.json"
if [ -n "${GITHUB_STEP_SUMMARY:-}" ]; then cat "$out/report.md" >> "$GITHUB_STEP_SUMMARY"; fi
cat "$out/report.md"
