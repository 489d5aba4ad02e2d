#!/usr/bin/env python3
"""Assembles the output of scripts/paper-side-by-side.sh: OUT/side-by-side.md (one row
per boundary: tandem's, then the authors' published ones) and OUT/fig9.svg (the paper's
Fig. 9 redone: FPR, TPR and basis size against training size).

    python3 scripts/side_by_side.py OUT PUBLISHED_DIR

Reads OUT/eval/NAME-SPLIT.json (`tandem eval --json`), OUT/verify/NAME.json (`tandem
verify sca --json`), OUT/published/NAME-check.json (`tandem check svmgrad-data --json`),
and tandem's training size from its model's metadata (`tandem model info`). Every model is also
evaluated here, in float64, on the authors' own test points with the authors' labels
(the union of the published test-data files, distinct rows), from its SVMGrad text.
"""

import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pyensure import ensure  # noqa: E402
from svgplot import panels  # noqa: E402
from tandemcli import load, tandem_json  # noqa: E402

np = ensure("numpy", "numpy")


def read_numbers(path):
    with open(path) as f:
        return f.read().split()


def read_svmgrad_model(path):
    """(weights y*alpha, support vectors nSV x D, b, sigma) of an SVMGrad model file."""
    v = read_numbers(path)
    d, n = int(float(v[0])), int(float(v[1]))
    b, sigma = float(v[2]), float(v[3])
    w = np.array(v[4 : 4 + n], dtype=float)
    sv = np.array(v[4 + n : 4 + n + d * n], dtype=float).reshape(d, n).T
    return w, sv, b, sigma


def read_svmgrad_data(path):
    """(x M x D, y M) of an SVMGrad test-data file."""
    v = read_numbers(path)
    d, m = int(float(v[0])), int(float(v[1]))
    x = np.array(v[2 : 2 + d * m], dtype=float).reshape(d, m).T
    y = np.array(v[2 + d * m : 2 + d * m + m], dtype=float)
    return x, y


def gamma(model, x):
    w, sv, b, sigma = model
    out = np.empty(len(x))
    for i in range(0, len(x), 256):
        xb = x[i : i + 256]
        d2 = (xb**2).sum(1)[:, None] - 2 * xb @ sv.T + (sv**2).sum(1)[None, :]
        out[i : i + 256] = np.exp(-np.maximum(d2, 0) / (2 * sigma**2)) @ w + b
    return out


def rates(pred_free, y):
    """FPR (collided pairs called free) and TPR (free pairs called free), in %."""
    collided, free = y < 0, y > 0
    return 100 * pred_free[collided].mean(), 100 * pred_free[free].mean()


def training_rows(model):
    """Rows the model was trained on, from its metadata (`tandem model info --json`)."""
    try:
        info = tandem_json("model", "info", model, "--json")
    except (OSError, subprocess.CalledProcessError, json.JSONDecodeError):
        return None
    params = dict(info.get("meta", {}).get("params", []))
    return int(params["n_points"]) if "n_points" in params else None


def published_size(name):
    """Training pairs of a published model, from its name (`540k-CPSP` -> 540,000)."""
    return int(name.split("k")[0]) * 1000


def svg_fig9(rows, path):
    """Two panels, FPR and TPR (off-grid test half, tandem's labels) against training
    size on a log axis; the basis size is written next to each point."""
    kinds = [
        ("tandem", "tandem (default plan)", "#d62728", "triangle"),
        ("CPSP", "published CPSP", "#1f77b4", "circle"),
        ("Optimal", "published exact", "#2ca02c", "square"),
    ]
    series = []
    for kind, label, colour, marker in kinds:
        pts = [
            (r["train"], r["random"], r["n_sv"])
            for r in rows
            if r["train"] and ("tandem" if r["name"] == "tandem" else r["name"].split("-")[-1]) == kind
        ]
        if pts:
            series.append({"label": f"{label} (label: basis size)", "colour": colour, "marker": marker,
                           "line": False, "points": pts})
    panels(path, [("fpr", "FPR (%)"), ("tpr", "TPR (%)")], series, "training pairs (log)",
           title_suffix=", off-grid test half")


def main():
    out, pub = sys.argv[1], sys.argv[2]
    names = sorted(
        f[: -len("-check.json")] for f in os.listdir(f"{out}/published") if f.endswith("-check.json")
    )
    # Exact models first by size, then CPSP by size, as in the paper's Fig. 9.
    names.sort(key=lambda n: (n.endswith("CPSP"), published_size(n)))
    grid_split = next(
        f[len("tandem-") : -len(".json")]
        for f in sorted(os.listdir(f"{out}/eval"))
        if f.startswith("tandem-sca-") and "deg-test" in f
    )

    # The authors' test points, distinct rows, their labels.
    xs, ys = [], []
    for f in sorted(os.listdir(pub)):
        if f.endswith("-Data-Fender.txt"):
            x, y = read_svmgrad_data(os.path.join(pub, f))
            xs.append(x)
            ys.append(y)
    x_pub, idx = np.unique(np.round(np.vstack(xs), 6), axis=0, return_index=True)
    y_pub = np.concatenate(ys)[idx]

    rows = []
    for name in ["tandem"] + names:
        text = f"{out}/run/export/boundary-svmgrad.txt" if name == "tandem" else f"{pub}/36D-{name}-Model-Fender.txt"
        g = gamma(read_svmgrad_model(text), x_pub)
        own_fpr, own_tpr = rates(g > 0, y_pub)
        grid = load(f"{out}/eval/{name}-{grid_split}.json")
        random = load(f"{out}/eval/{name}-sca-random-test.json")
        vpath = f"{out}/verify/{name}.json"
        verify = load(vpath)["summary"] if os.path.exists(vpath) else None
        model = f"{out}/run/models/boundary.tndm" if name == "tandem" else f"{out}/published/{name}.tndm"
        train = training_rows(model) if name == "tandem" else published_size(name)
        check = None if name == "tandem" else load(f"{out}/published/{name}-check.json")
        rows.append(
            {
                "name": name,
                "train": train,
                "n_sv": grid["n_sv"],
                "grid": grid,
                "random": {"fpr": 100 * random["fpr"], "tpr": 100 * random["tpr"]},
                "own": (own_fpr, own_tpr),
                "verify": verify,
                "check": check,
            }
        )

    with open(f"{out}/run.json") as f:
        text = f.read()
    run = json.loads(text) if text.strip() else {}
    lines = [
        "| boundary | training pairs | basis | grid test FPR / TPR (%) | off-grid test FPR / TPR (%) "
        "| authors' test points, their labels: FPR / TPR (%) | closed loop: failed / scenarios, reached, closest (mm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        v = r["verify"]
        loop = (
            f"{v['failures']} / {v['scenarios']}, {v['reached_total']}, {1000 * v['min_distance']:.1f}"
            if v
            else "not run"
        )
        label = "**tandem** (default plan)" if r["name"] == "tandem" else f"published {r['name']}"
        train = f"{r['train']:,}" if r["train"] else "?"
        lines.append(
            f"| {label} | {train} | {r['n_sv']:,} "
            f"| {100 * r['grid']['fpr']:.2f} / {100 * r['grid']['tpr']:.2f} "
            f"| {r['random']['fpr']:.2f} / {r['random']['tpr']:.2f} "
            f"| {r['own'][0]:.2f} / {r['own'][1]:.2f} "
            f"| {loop} |"
        )
    grid_rows = rows[0]["grid"]["rows"]
    random_rows = load(f"{out}/eval/tandem-sca-random-test.json")["rows"]
    notes = [
        "",
        f"Test sets: tandem's grid test half `{grid_split}` ({grid_rows:,} rows) and off-grid test half "
        f"({random_rows:,} rows), labelled by tandem's six spheres of 0.10 m (paper eq. 27); none of "
        "their rows is in tandem's training set. The authors' labels follow other geometry "
        f"(the next column: {len(y_pub):,} distinct published test points, {int((y_pub < 0).sum()):,} collided).",
        "Closed loop: `tandem verify sca kinematics/fender.toml MODEL` on the same Fig. 14 case and "
        "random colliding scenarios (same seed) for every model; a scenario fails when two "
        "spheres overlap; closest = smallest surface distance of any scenario.",
    ]
    if run:
        verdict = "every gate passed" if run["passed"] else "failed " + ", ".join(run["failed_gates"])
        notes.append(f"`tandem run --setup kinematics/fender.toml`: {verdict}.")
    checks = [r["check"]["max_gamma_diff"] for r in rows if r["check"]]
    notes.append(
        f"Each published model, imported, reproduces the authors' own Gamma on their test data to "
        f"{max(checks):.1e} at most (`tandem check svmgrad-data`)."
    )
    tmp = f"{out}/side-by-side.md.tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines + notes) + "\n")
    os.replace(tmp, f"{out}/side-by-side.md")
    svg_fig9(rows, f"{out}/fig9.svg")
    print("\n".join(lines + notes))


if __name__ == "__main__":
    main()
