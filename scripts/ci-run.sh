#!/usr/bin/env bash
# The main job as a new user runs it: `tandem run --quick` from outside the checkout
# (embedded setup and demonstrations), then the same command again, which must find
# every stage current. Leaves the run in OUT/tandem-run and its output in OUT/run.log
# (default OUT: target/ci-run), which .ci/run compares with the README's.
#   scripts/ci-run.sh [OUT]
# TANDEM names the binary to run (default: the release build, built first); .ci/run
# passes the one its test command built.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(realpath -m "${1:-target/ci-run}")
if [ -z "${TANDEM:-}" ]; then
    cargo build --release -q
    TANDEM=target/release/tandem
fi
t=$(realpath "$TANDEM")
rm -rf "$out"
mkdir -p "$out"
(cd "$out" && "$t" run --quick) | tee "$out/run.log"
(cd "$out" && "$t" run --quick --json) > "$out/rerun.json"
python3 - "$out/rerun.json" <<'PY'
import json, sys
v = json.load(open(sys.argv[1]))
ran = [s["name"] for s in v["stages"] if not s["skipped"]]
assert not ran, f"stages redone on an unchanged re-run: {ran}"
assert v["passed"], v["failed_gates"]
print(f"re-run: all {len(v['stages'])} stages current")
PY
if [ -n "${GITHUB_STEP_SUMMARY:-}" ]; then cat "$out/tandem-run/report.md" >> "$GITHUB_STEP_SUMMARY"; fi
