#!/usr/bin/env python3
"""The paper's Fig. 8 from tandem's criterion benchmark: Gamma plus its joint-space
gradient for one arm pair against the basis size, f64 and f32, with the paper's 2 ms
control-cycle budget in the title (every point is far below it).

    cargo bench --bench model -- fig8
    python3 scripts/fig8_svg.py [CRITERION_DIR] [OUT.svg]

CRITERION_DIR defaults to target/criterion, OUT to fig8.svg. Reads the median of each
`fig8/pair_gamma_grad_{f64,f32}/N/new/estimates.json`.
"""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from svgplot import panels  # noqa: E402


def medians(root, group):
    d = os.path.join(root, "fig8", group)
    out = []
    for n in sorted(os.listdir(d), key=lambda s: int(s) if s.isdigit() else -1):
        f = os.path.join(d, n, "new", "estimates.json")
        if n.isdigit() and os.path.exists(f):
            with open(f) as fh:
                out.append((int(n), json.load(fh)["median"]["point_estimate"] / 1000.0))
    return out


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "target/criterion"
    path = sys.argv[2] if len(sys.argv) > 2 else "fig8.svg"
    series = []
    for group, label, colour, marker in (
        ("pair_gamma_grad_f64", "f64 (SVMGrad's arithmetic)", "#1f77b4", "circle"),
        ("pair_gamma_grad_f32", "f32 (AVX2 kernels)", "#d62728", "triangle"),
    ):
        pts = medians(root, group)
        if pts:
            series.append(
                {
                    "label": label,
                    "colour": colour,
                    "marker": marker,
                    "line": True,
                    "points": [(n, {"us": us}, f"{us:.0f}") for n, us in pts],
                }
            )
    if not series:
        sys.exit(f"fig8_svg: no fig8 medians under {root} (run `cargo bench --bench model -- fig8`)")
    panels(
        path,
        [("us", "Gamma + gradient, one pair (us, median)")],
        series,
        "basis size N_sv",
        log_x=False,
        title_suffix="; budget 2000 us",
    )
    for s in series:
        print(s["label"], ", ".join(f"{x}: {p['us']:.1f}" for x, p, _ in s["points"]))


if __name__ == "__main__":
    main()
