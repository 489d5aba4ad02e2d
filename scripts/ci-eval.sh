#!/usr/bin/env bash
# The CI use case end to end on small inputs: sample an SCA dataset, split it, train a
# CPSP boundary, evaluate it with FPR/TPR gates and verify it in closed loop (tandem
# verify sca); sample a workspace on two grids, train a GMM on one and evaluate it on the
# other with unreachable probes; fit the shipped demonstrations and evaluate the DS (exit
# 1 if a gate fails). Writes the markdown summaries, JSON and SVG plots into OUT
# (default: target/ci-eval).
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
    --markdown "$out/boundary.md" --plots "$out/plots" --json "$out/metrics.json"
# Closed loop: the Fig. 14 case and 20 random scenarios whose unconstrained motion
# collides, under the Gamma-constrained QP at 500 Hz (a few seconds). This small model is
# not safe in closed loop: spheres overlap in 4 of these 21 scenarios (19 of Fig. 14 +
# 200; a 3000-basis model on 20 k off-grid pairs has 0-3 of 201, BENCHMARKS.md). The gate
# here allows 6, to catch regressions of the controller; a model meant for a robot keeps
# the default --max-failures 0.
$t -q verify sca kinematics/dual-iiwa.toml "$out/boundary.tndm" --scenarios 20 --seed 0 \
    --max-failures 6 --markdown "$out/verify.md" --plots "$out/verify-plots" --json "$out/verify.json"
# Without the constraint every one of them must collide (the check is not vacuous).
$t -q verify sca kinematics/dual-iiwa.toml "$out/boundary.tndm" --scenarios 20 --seed 0 \
    --no-gamma --json "$out/verify-no-gamma.json" || true
python3 -c 'import json, sys
s = json.load(open(sys.argv[1]))["summary"]
if s["failures"] != s["scenarios"]:
    sys.exit("verify --no-gamma: %d of %d scenarios collided, expected all" % (s["failures"], s["scenarios"]))' \
    "$out/verify-no-gamma.json"
# Workspace: train on 6 values per joint, hold out 20,000 random configurations. A grid
# this coarse leaves wide gaps between nodes (95.3% of the held-out points above delta,
# K = 8, measured), so the reachable gate is lowered from the default 0.98; the probe
# gate keeps its 0.99.
$t -q sample workspace kinematics/dual-iiwa.toml --arm left --values-per-joint 6 -o "$out/ws6"
$t -q sample workspace kinematics/dual-iiwa.toml --arm left --random 20000 --seed 13 -o "$out/ws-random"
$t -q train gmm "$out/ws6" --k 1..8 --restarts 2 --seed 4 -o "$out/ws.tndm"
$t eval "$out/ws.tndm" "$out/ws-random" --min-reachable-above 0.94 --seed 5 \
    --markdown "$out/workspace.md" --plots "$out/plots" --json "$out/workspace.json"
$t -q fit lpvds datasets/demos/synthetic-2d -o "$out/ds.tndm"
$t eval "$out/ds.tndm" datasets/demos/synthetic-2d --max-rmse 0.5 --max-final-error 0.05 \
    --markdown "$out/lpvds.md" --plots "$out/plots" --json "$out/lpvds.json"
cat "$out/boundary.md" <(echo) "$out/verify.md" <(echo) "$out/workspace.md" <(echo) "$out/lpvds.md" > "$out/report.md"
if [ -n "${GITHUB_STEP_SUMMARY:-}" ]; then cat "$out/report.md" >> "$GITHUB_STEP_SUMMARY"; fi
cat "$out/report.md"
