#!/usr/bin/env bash
# Makes the shipped default models of one setup: `tandem run --setup kinematics/NAME.toml`
# (the production plan, seed 0, SOURCE_DATE_EPOCH=0 so model files record no clock and
# the same binary remakes the same bytes), then copies its models and runtime exports into
# models/NAME/ with a model card (card.json for tests and tools, README.md for people).
#
#   scripts/ship-models.sh NAME [RUN_DIR]      (RUN_DIR default: target/ship-NAME)
#
# Environment: TANDEM (binary; default target/release/tandem, built if missing),
# THREADS (worker threads; results do not depend on it). A finished run in RUN_DIR is
# reused stage by stage (tandem run's stamps).
set -euo pipefail
cd "$(dirname "$0")/.."
name=${1:?usage: scripts/ship-models.sh NAME [RUN_DIR]}
setup=kinematics/$name.toml
[ -f "$setup" ] || { echo "ship-models: no setup $setup" >&2; exit 2; }
run=${2:-target/ship-$name}
tandem=${TANDEM:-target/release/tandem}
[ -x "$tandem" ] || cargo build --release --quiet
threads=()
[ -n "${THREADS:-}" ] && threads=(--threads "$THREADS")

export SOURCE_DATE_EPOCH=0
status=0
# GNU time records wall seconds and peak memory for the card, when it is installed.
timer=()
[ -x /usr/bin/time ] && timer=(/usr/bin/time -f '%e %M' -o "$run.time")
rm -f "$run.time"
"${timer[@]}" "$tandem" "${threads[@]}" run --setup "$setup" \
    --out "$run" --seed 0 --quiet --json > "$run.json" || status=$?
if [ "$status" -ne 0 ]; then
    echo "ship-models: tandem run exited $status; $run/report.md says why" >&2
    exit "$status"
fi

dest=models/$name
tmp=$(mktemp -d "models/.$name.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
cp "$run"/models/*.tndm "$tmp/"
cp -r "$run"/export/. "$tmp/"
python3 scripts/model_card.py "$run" "$run.json" "$run.time" "$setup" "$tmp"
chmod 755 "$tmp"
rm -rf "$dest"
mv "$tmp" "$dest"
trap - EXIT
echo "models/$name: $(du -sh "$dest" | cut -f1)"
