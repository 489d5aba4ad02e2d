#!/usr/bin/env bash
# Boundary training side by side (issue 25, BENCHMARKS.md): two tandem binaries on the
# default plan's training sets, alternating, with /usr/bin/time (wall, user CPU, peak
# RSS), the iteration counts they print and `tandem eval` on the grid and off-grid test
# halves. Medians are the reader's: each (set, threads, binary) runs REPS times.
#
#   scripts/bench-train.sh OUT OLD_BIN NEW_BIN [OTHER_BIN...]
#
# OUT holds the data (made on the first call with NEW_BIN, reused afterwards) and the
# results (OUT/results.tsv, one line per run; OUT/logs/). Env: SETS (default
# "20k 190k 540k"), THREADS (default "1 2"), REPS (default 3 for 20k, 1 otherwise),
# SETS_540K_THREADS (default "2": the 1-thread 540k runs take long).
# The sets: 190k = the 30 deg grid's training half (40,207 rows) + 150,000 off-grid pairs
# (`tandem run`'s own stages with seeds 1, 2, 9, 10, 11); 20k = a 20,000-row subsample of
# the 150,000; 540k = the grid half + 500,000 of a separate 190 M-pair off-grid sample
# (seeds 19, 23). Test sets: the grid's test half (40,208 rows) and the off-grid test
# half (163,672 pairs).
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,17p "$0"; exit 2; }
out=$1; shift
bins=("$@")
new=${bins[1]}
setup=kinematics/dual-iiwa.toml
cd "$(dirname "$0")/.."
mkdir -p "$out/logs"
d=$out/data
if [ ! -d "$d/random-train-150000" ]; then
    mkdir -p "$d"
    "$new" -q sample sca $setup --step 30 --seed 1 -o "$d/grid" --force
    "$new" -q dataset split "$d/grid" --test-fraction 0.5 --seed 2 -o "$d/grid" --force
    "$new" -q sample sca $setup --random 120000000 --seed 9 -o "$d/random" --force
    "$new" -q dataset split "$d/random" --test-fraction 0.5 --seed 10 -o "$d/random" --force
    "$new" -q dataset subsample "$d/random-train" -n 150000 --seed 11 -o "$d/random-train-150000" --force
    "$new" -q dataset subsample "$d/random-train-150000" -n 20000 --seed 3 -o "$d/random-20k" --force
fi
sets=${SETS:-20k 190k 540k}
if [[ " $sets " == *" 540k "* && ! -d "$d/random540-500000" ]]; then
    "$new" -q sample sca $setup --random 190000000 --seed 19 -o "$d/random540" --force
    "$new" -q dataset subsample "$d/random540" -n 500000 --seed 23 -o "$d/random540-500000" --force
fi
results=$out/results.tsv
[ -f "$results" ] || printf 'set\tbinary\tthreads\trep\twall_s\tuser_s\tpeak_kb\titerations\twithin_eps_from\tgrid_fp\tgrid_tpr\toffgrid_fp\toffgrid_tpr\n' > "$results"
for set in $sets; do
    case $set in
        20k) data=("$d/random-20k"); kmax=1000; reps=${REPS:-3} ;;
        190k) data=("$d/grid-train" "$d/random-train-150000"); kmax=3000; reps=${REPS:-1} ;;
        540k) data=("$d/grid-train" "$d/random540-500000"); kmax=3000; reps=${REPS:-1} ;;
        *) echo "bench-train: unknown set $set" >&2; exit 2 ;;
    esac
    threads=${THREADS:-1 2}
    [ "$set" = 540k ] && threads=${SETS_540K_THREADS:-2}
    for t in $threads; do
        for rep in $(seq 1 "$reps"); do
            for b in "${bins[@]}"; do
                name=$(basename "$(dirname "$(dirname "$(dirname "$b")")")")-$(basename "$b")
                tag=$set-$name-t$t-r$rep
                model=$out/logs/$tag.tndm
                log=$out/logs/$tag.log
                SOURCE_DATE_EPOCH=0 /usr/bin/time -f "TIME %e %U %M" "$b" --threads "$t" train svm "${data[@]}" \
                    --kmax $kmax --gamma-offset 1 --seed 5 -o "$model" --force > "$log" 2>&1
                grid=$("$b" eval "$model" "$d/grid-test" 2>&1 | grep -o 'TPR [0-9.]*%\|FP [0-9]*' | tr '\n' ' ')
                off=$("$b" eval "$model" "$d/random-test" 2>&1 | grep -o 'TPR [0-9.]*%\|FP [0-9]*' | tr '\n' ' ')
                read -r _ wall user peak < <(grep '^TIME' "$log")
                iters=$(grep -o '[0-9]* iterations' "$log" | head -1 | cut -d' ' -f1)
                within=$(grep -o 'within epsilon from iteration [0-9]*' "$log" | grep -o '[0-9]*$' || true)
                printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$set" "$name" "$t" "$rep" \
                    "$wall" "$user" "$peak" "$iters" "${within:--}" \
                    "$(echo "$grid" | awk '{print $4}')" "$(echo "$grid" | awk '{print $2}')" \
                    "$(echo "$off" | awk '{print $4}')" "$(echo "$off" | awk '{print $2}')" | tee -a "$results"
            done
        done
    done
done
