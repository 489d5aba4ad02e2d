#!/usr/bin/env bash
# The CI recipe (docs/RECIPES.md): validate a setup, run the pipeline on it with its
# gates, and put the run's markdown report into the job summary. The GitHub Actions and
# GitLab CI jobs of docs/recipes/ call this script, and .ci/run calls it with the same
# flags on docs/examples/my-cell.toml (tests/it/doc_commands.rs checks they agree).
#   scripts/tandem-ci.sh SETUP [TANDEM RUN FLAGS...]
# Runs in the current directory: the run goes to tandem-run/ (resumed when current).
# TANDEM names the binary (default: `tandem` on PATH). Exit status: tandem run's
# (1 when a gate fails, 2 for an input error); the summary is written either way.
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: scripts/tandem-ci.sh SETUP [TANDEM RUN FLAGS...]" >&2
    exit 2
fi
setup=$1
shift
tandem=${TANDEM:-tandem}
"$tandem" setup check "$setup"
status=0
"$tandem" run --setup "$setup" "$@" || status=$?
if [ -n "${GITHUB_STEP_SUMMARY:-}" ] && [ -f tandem-run/report.md ]; then
    cat tandem-run/report.md >> "$GITHUB_STEP_SUMMARY"
fi
exit "$status"
