#!/bin/sh
# Builds the 30-deg SCA datasets under $DATA (default /work/data) and runs CPSP / the exact
# baseline on growing training subsets of the train half, scoring on 100k of the test half and
# on the random off-grid set. Usage: scripts/svm_real_data.sh [SIZES...]  (default: 20k 67k);
# CPSP_ARGS passes extra options to examples/cpsp_sca (e.g. --no-line-search for SVM-perf's plain
# iteration, --cache-gib 8).
set -eu
ARGS=${CPSP_ARGS:-}
DATA=${DATA:-/work/data}
T=${CARGO_TARGET_DIR:-target}/release
cargo build --release --bin tandem --example cpsp_sca
mkdir -p "$DATA"
[ -d "$DATA/sca30" ] || "$T/tandem" sample sca kinematics/dual-iiwa.toml --step 30 -o "$DATA/sca30"
[ -d "$DATA/sca30-train" ] || "$T/tandem" dataset split "$DATA/sca30" --test-fraction 0.5 --seed 1 -o "$DATA/sca30"
[ -d "$DATA/te100k" ] || "$T/tandem" dataset subsample "$DATA/sca30-test" -n 100000 --seed 3 -o "$DATA/te100k"
[ -d "$DATA/random" ] || "$T/tandem" sample sca kinematics/dual-iiwa.toml --random 2000000 --seed 5 -o "$DATA/random"
for k in ${@:-20 67}; do
    [ -d "$DATA/tr${k}k" ] || "$T/tandem" dataset subsample "$DATA/sca30-train" -n "${k}000" --seed 2 -o "$DATA/tr${k}k"
done
"$T/examples/cpsp_sca" "$DATA/tr20k" "$DATA/te100k" "$DATA/random" --kmax 1000 $ARGS
for k in ${@:-20 67}; do
    "$T/examples/cpsp_sca" "$DATA/tr${k}k" "$DATA/te100k" "$DATA/random" --kmax 3000 $ARGS
done
"$T/examples/cpsp_sca" "$DATA/tr20k" "$DATA/te100k" "$DATA/random" --exact
