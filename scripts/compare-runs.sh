#!/usr/bin/env bash
# Runs `tandem run` with two binaries into the same directory (one after the other, the
# first run moved aside) and lists every output file whose bytes differ. With
# SOURCE_DATE_EPOCH set, models record no clock; report sections and stamps still hold
# measured timings (seconds, throughput, controller cycle times), so they are listed
# apart. Exit 1 when a dataset, model or export differs.
#   scripts/compare-runs.sh OLD_TANDEM NEW_TANDEM [run options, default --quick]
set -euo pipefail
old=$(realpath "$1")
new=$(realpath "$2")
shift 2
[ $# -gt 0 ] || set -- --quick
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$(dirname "$0")/.."
export SOURCE_DATE_EPOCH=${SOURCE_DATE_EPOCH:-1700000000}
"$old" run "$@" --out "$work/run" --quiet || echo "old binary: exit $?"
mv "$work/run" "$work/old"
"$new" run "$@" --out "$work/run" --quiet || echo "new binary: exit $?"
mv "$work/run" "$work/new"
(cd "$work/old" && find . -type f | sort) > "$work/old.files"
(cd "$work/new" && find . -type f | sort) > "$work/new.files"
if ! diff -q "$work/old.files" "$work/new.files" >/dev/null; then
    echo "file lists differ:"
    diff "$work/old.files" "$work/new.files" || true
fi
data=0
timed=0
same=0
while read -r f; do
    [ -f "$work/new/$f" ] || continue
    if cmp -s "$work/old/$f" "$work/new/$f"; then
        same=$((same + 1))
        continue
    fi
    case "$f" in
        ./.stamps/* | ./report.md | ./report/*.json | ./report/*.md)
            timed=$((timed + 1))
            echo "differs (stamp or report with timings): $f" ;;
        *)
            data=$((data + 1))
            echo "DIFFERS: $f" ;;
    esac
done < "$work/old.files"
echo "$same files identical, $data datasets/models/exports differ, $timed stamps/report files differ"
[ "$data" -eq 0 ]
