#!/usr/bin/env python3
"""Assembles the output of scripts/paper-figures.sh: OUT/figures.md (the Fig. 9 and
Fig. 21 tables), OUT/fig9-curves.svg and OUT/fig21.svg.

    python3 scripts/paper_figures.py OUT

Reads OUT/fig9/NAME-SPLIT.json and OUT/fig21/NAME-SPLIT.json (`tandem eval --json`),
NAME.seconds (training wall time), each model's metadata (`tandem model info --json`:
training rows, basis size, iterations, the data it was trained on), the published
models' evaluations in OUT/eval (scripts/paper-side-by-side.sh) and the run's own
boundary. Before reporting a test figure it checks that no test row's features occur
in the model's training data; a test set that shares rows is reported as "not held out".
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pyensure import ensure  # noqa: E402
from svgplot import panels  # noqa: E402
from tandemcli import load, tandem_json  # noqa: E402

np = ensure("numpy", "numpy")

# The paper's Fig. 21 dataset sizes (paper 001, appendix G), by grid step in degrees.
PAPER_FIG21_ROWS = {20: "5.4 M", 22: "2.3 M", 25: "870 k", 30: "240 k", 45: "8.9 k"}


def model_info(model):
    info = tandem_json("model", "info", model, "--json")
    return info["count"], dict(info["meta"]["params"])


_rows = {}


def feature_rows(dataset):
    """The set of feature rows of a dataset, each as its bytes."""
    if dataset not in _rows:
        x = np.ascontiguousarray(np.load(os.path.join(dataset, "features.npy")))
        _rows[dataset] = {r.tobytes() for r in x}
    return _rows[dataset]


def shared_rows(train_dirs, test_dir):
    test = feature_rows(test_dir)
    return sum(len(test & feature_rows(d)) for d in train_dirs)


def evaluated(folder, name, splits):
    """One model of OUT/fig9 or OUT/fig21: sizes, times and held-out test rates (%)."""
    model = f"{folder}/{name}.tndm"
    n_sv, params = model_info(model)
    data = [d.strip() for d in params["data"].split(",")]
    row = {
        "name": name,
        "train": int(params["n_points"]),
        "n_sv": n_sv,
        "iterations": params.get("iterations"),
        "seconds": float(open(f"{folder}/{name}.seconds").read()) if os.path.exists(f"{folder}/{name}.seconds") else None,
    }
    for key, split in splits.items():
        shared = shared_rows(data, split)
        e = load(f"{folder}/{name}-{os.path.basename(split)}.json")
        row[key] = None if shared else (100 * e["fpr"], 100 * e["tpr"])
        row[key + "_shared"] = shared
    return row


def rates(r):
    return "not held out" if r is None else f"{r[0]:.2f} / {r[1]:.2f}"


def main():
    out = sys.argv[1]
    ds = f"{out}/run/datasets"
    grid_test = next(f"{ds}/{d}" for d in sorted(os.listdir(ds)) if d.startswith("sca-") and d.endswith("deg-test"))
    splits = {"grid": grid_test, "random": f"{ds}/sca-random-test"}

    def names(folder, prefix):
        found = [f[:-5] for f in os.listdir(folder) if f.startswith(prefix) and f.endswith(".tndm")]
        return sorted(found, key=lambda n: int(n.rsplit("-", 1)[1]))

    cpsp = [evaluated(f"{out}/fig9", n, splits) for n in names(f"{out}/fig9", "cpsp-")]
    exact = [evaluated(f"{out}/fig9", n, splits) for n in names(f"{out}/fig9", "exact-")]
    plan_step = load(f"{out}/run.json")["plan"]["step"]
    run_model = f"{out}/run/models/boundary.tndm"
    n_sv, params = model_info(run_model)
    default = {
        "name": "default plan",
        "train": int(params["n_points"]),
        "n_sv": n_sv,
        "iterations": params.get("iterations"),
        "seconds": None,
    }
    for key, split in splits.items():
        e = load(f"{out}/eval/tandem-{os.path.basename(split)}.json")
        default[key] = (100 * e["fpr"], 100 * e["tpr"])
    published = []
    for f in sorted(os.listdir(f"{out}/eval")):
        if f.endswith("-sca-random-test.json") and not f.startswith("tandem-"):
            name = f[: -len("-sca-random-test.json")]
            e = load(f"{out}/eval/{f}")
            g = load(f"{out}/eval/{name}-{os.path.basename(grid_test)}.json")
            published.append(
                {
                    "name": name,
                    "train": int(name.split("k")[0]) * 1000,
                    "n_sv": e["n_sv"],
                    "random": (100 * e["fpr"], 100 * e["tpr"]),
                    "grid": (100 * g["fpr"], 100 * g["tpr"]),
                }
            )
    published.sort(key=lambda r: (r["name"].endswith("CPSP"), r["train"]))

    steps = sorted(
        (int(f[len("grid-") : -5]) for f in os.listdir(f"{out}/fig21") if f.startswith("grid-") and f.endswith(".tndm")),
        reverse=True,
    )
    fig21 = []
    for step in steps:
        r = evaluated(f"{out}/fig21", f"grid-{step}", splits)
        r["step"] = step
        r["grid_rows"] = tandem_json("dataset", "info", f"{out}/fig21/grid-{step}", "--json")["rows"]
        fig21.append(r)

    lines = [
        "### Fig. 9: training size (Fender geometry; test halves never trained on)",
        "",
        "| model | training pairs | basis | iterations | training wall (s) | grid test FPR / TPR (%) | off-grid test FPR / TPR (%) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, group in (("tandem CPSP", cpsp), ("tandem exact", exact)):
        for r in group:
            secs = f"{r['seconds']:.0f}" if r["seconds"] is not None else "-"
            lines.append(
                f"| {label} | {r['train']:,} | {r['n_sv']:,} | {r['iterations'] or '-'} | {secs} "
                f"| {rates(r['grid'])} | {rates(r['random'])} |"
            )
    lines.append(
        f"| **tandem default plan** (CPSP) | {default['train']:,} | {default['n_sv']:,} | {default['iterations']} | - "
        f"| {rates(default['grid'])} | {rates(default['random'])} |"
    )
    for r in published:
        lines.append(
            f"| published {r['name']} | {r['train']:,} | {r['n_sv']:,} | - | - | {rates(r['grid'])} | {rates(r['random'])} |"
        )
    lines += [
        "",
        "tandem's rows train on the grid training half plus a stratified subsample of the off-grid "
        "random training half (the default plan uses all of it); the published models were trained "
        "by the authors on their own labels, so their training pairs are theirs, not these.",
        "",
        "### Fig. 21: grid step (CPSP, k_max 3000, grid pairs only; off-grid test half)",
        "",
        "| grid step (deg) | labelled grid pairs | trained on | basis | iterations | training wall (s) | off-grid test FPR / TPR (%) | paper's dataset |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in fig21:
        secs = f"{r['seconds']:.0f}" if r["seconds"] is not None else "-"
        lines.append(
            f"| {r['step']} | {r['grid_rows']:,} | {r['train']:,} | {r['n_sv']:,} | {r['iterations'] or '-'} | {secs} "
            f"| {rates(r['random'])} | {PAPER_FIG21_ROWS.get(r['step'], '-')} |"
        )
    shared = [f"{r['step']} deg: {r['grid_shared']:,}" for r in fig21 if r["grid_shared"]]
    lines += [
        "",
        "Grids above the cap are a stratified subsample of it. Off-grid test rows found in any "
        f"training set: {sum(r['random_shared'] for r in cpsp + exact + fig21)} (checked row by row, "
        "features as bytes). The grid test half is no test for Fig. 21: finer grids contain "
        + ("its configurations (" + "; ".join(shared) + " shared rows)." if shared else "other grid points.")
        + " The paper's sizes are the authors' datasets (their grid, their labels); tandem keeps "
        "one row per distinct feature vector.",
    ]

    tmp = f"{out}/figures.md.tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, f"{out}/figures.md")

    def points(rows):
        return [
            (r["train"], {"fpr": r["random"][0], "tpr": r["random"][1], "n_sv": r["n_sv"]}, None)
            for r in rows
            if r["random"] is not None
        ]

    series = [
        {"label": "tandem CPSP (k_max 3000)", "colour": "#d62728", "marker": "triangle", "line": True,
         "points": points(cpsp + [default])},
        {"label": "tandem exact", "colour": "#ff7f0e", "marker": "square", "line": True, "points": points(exact)},
        {"label": "published CPSP", "colour": "#1f77b4", "marker": "circle", "line": True,
         "points": points([r for r in published if r["name"].endswith("CPSP")])},
        {"label": "published exact", "colour": "#2ca02c", "marker": "square", "line": True,
         "points": points([r for r in published if not r["name"].endswith("CPSP")])},
    ]
    panels(
        f"{out}/fig9-curves.svg",
        [("fpr", "FPR (%)"), ("tpr", "TPR (%)"), ("n_sv", "basis size")],
        [s for s in series if s["points"]],
        "training pairs (log)",
        title_suffix=", off-grid test",
    )
    if fig21:
        panels(
            f"{out}/fig21.svg",
            [("fpr", "FPR (%)"), ("tpr", "TPR (%)")],
            [
                {"label": "tandem CPSP on the grid alone", "colour": "#d62728", "marker": "triangle", "line": True,
                 "points": [(r["step"], {"fpr": r["random"][0], "tpr": r["random"][1]}, f"{r['grid_rows'] / 1000:.0f}k")
                            for r in fig21 if r["random"] is not None]},
                {"label": f"default plan ({plan_step:g} deg grid + random pairs)", "colour": "#1f77b4",
                 "marker": "circle", "line": False, "points": [(plan_step, {"fpr": default["random"][0], "tpr": default["random"][1]}, None)]},
            ],
            "grid step (deg); label: labelled grid pairs",
            log_x=False,
            title_suffix=", off-grid test",
        )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
