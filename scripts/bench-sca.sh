#!/usr/bin/env bash
# SCA sampling benchmark on the default setup (BENCHMARKS.md): wall time and peak memory
# of the pruned mode at 40, 30 and 20 deg (20 deg with a 5.4 M stratified subsample
# written), brute force side by side at 40 and 30 deg, and byte comparison of the two;
# then labelling alone at 30 deg (almost nothing written) and the disk's direct-write
# bandwidth (dd), which bounds the full 30 deg run (1.03 GB).
#   scripts/bench-sca.sh [OUTDIR]   (default /tmp/tandem-bench-sca; needs ~3 GB free)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/tandem-bench-sca}
mkdir -p "$out"
cargo build --release -q
t=target/release/tandem
setup=kinematics/dual-iiwa.toml
run() {
    local name=$1; shift
    # Removed first: --force's deletion of a 1 GB output is not part of sampling.
    rm -rf "${out:?}/$name"
    /usr/bin/time -f "$name: %e s wall, %M KB peak" "$t" sample sca "$setup" --force -o "$out/$name" "$@"
}
run pruned-40 --step 40
run brute-40 --step 40 --brute-force
cmp "$out/pruned-40/features.npy" "$out/brute-40/features.npy" && cmp "$out/pruned-40/labels.npy" "$out/brute-40/labels.npy" && echo "40 deg: pruned and brute force identical"
run pruned-30 --step 30
run brute-30 --step 30 --brute-force
cmp "$out/pruned-30/features.npy" "$out/brute-30/features.npy" && cmp "$out/pruned-30/labels.npy" "$out/brute-30/labels.npy" && echo "30 deg: pruned and brute force identical"
rm -rf "$out/brute-30" "$out/pruned-30" "$out/brute-40"
run labelling-30 --step 30 --keep-fraction 0.00001
dd if=/dev/zero of="$out/dd.bin" bs=4M count=256 oflag=direct 2>&1 | tail -1
rm -f "$out/dd.bin"
run pruned-20-sub --step 20 --max-per-label 2700000 --seed 1
"$t" dataset info "$out/pruned-20-sub"
