#!/usr/bin/env bash
# Instructions per call of the runtime boundary benchmarks (benches/model.rs) under
# callgrind: unlike times, instruction counts do not depend on the machine's load.
#
# Usage: scripts/callgrind-boundary.sh [BENCH_BINARY] [BENCHMARK...]
#   BENCH_BINARY  a built `model` bench (default: built now with `cargo bench --no-run`),
#                 e.g. a copy kept from before a change, for a same-session baseline;
#   BENCHMARK     names in benches/model.rs (default: the two pair benchmarks).
# Prints, per benchmark: calls counted, instructions per call of
# PairBoundaryEvaluator::gamma_gradient (FK + Gamma + gradient + pull-back) and of the
# kernel function alone (the AVX2 kernel where the CPU, as valgrind reports it, has one).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "valgrind is not installed (apt-get install valgrind)" >&2; exit 2; }

bin="${1:-}"
[ $# -gt 0 ] && shift
if [ -z "$bin" ]; then
  bin=$(cargo bench --bench model --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "model" and m.get("executable"):
        print(m["executable"])')
fi
[ -x "$bin" ] || { echo "$bin: not an executable bench binary" >&2; exit 2; }
benches=("$@")
[ ${#benches[@]} -gt 0 ] || benches=(pair_gamma_grad_3000_f64 pair_gamma_grad_3000_f32)

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for b in "${benches[@]}"; do
  valgrind --tool=callgrind --callgrind-out-file="$out/$b.cg" \
    "$bin" --bench --profile-time 1 "^model/$b\$" >"$out/$b.log" 2>&1
  callgrind_annotate --inclusive=yes --tree=caller "$out/$b.cg" >"$out/$b.txt" 2>/dev/null
  python3 -c '
import re, sys
name = sys.argv[1]
lines = sys.stdin.read().splitlines()
def per_call(pattern):
    # A "*" line holds a function'"'"'s inclusive cost, the "<" lines above it its calls per
    # caller; inlined parts get their own (file, function) entries: take the largest.
    best = (None, 0)
    for i, l in enumerate(lines):
        if re.search(r"\*\s+\S*:" + pattern + r"(\s|$)", l):
            total = int(l.split()[0].replace(",", ""))
            calls, j = 0, i - 1
            while j >= 0 and re.search(r"\)\s+<\s", lines[j]):
                m = re.search(r"\((\d+)x\)", lines[j])
                calls += int(m.group(1)) if m else 0
                j -= 1
            if calls and (best[0] is None or total > best[0]):
                best = (total, calls)
    return best
ev, calls = per_call(r"tandem::model::boundary::PairBoundaryEvaluator::gamma_gradient")
kern = [k for k in ("kernel_avx2_f64", "kernel_avx2_f32") if per_call(r"tandem::model::boundary::" + k)[0]]
kv, kc = per_call(r"tandem::model::boundary::" + kern[0]) if kern else (None, 0)
parts = [f"{name}:"]
if ev is not None:
    parts.append(f"{calls} calls, {ev // calls} Ir/call (evaluator),")
parts.append(f"{kc} calls, {kv // kc} Ir/call ({kern[0]})" if kern else "no AVX2 kernel symbol")
print(" ".join(parts))
' "$b" <"$out/$b.txt"
done
