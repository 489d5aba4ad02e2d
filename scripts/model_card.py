#!/usr/bin/env python3
"""Writes the model card of a shipped model set (scripts/ship-models.sh calls it):
DEST/card.json, which tests/it/shipped_models.rs reads, and DEST/README.md for people.

    python3 scripts/model_card.py RUN_DIR RUN_JSON RUN_TIME SETUP DEST

RUN_DIR is a finished `tandem run --out RUN_DIR`, RUN_JSON its `--json` summary,
RUN_TIME GNU time's "%e %M" line (wall seconds, peak KiB; may be empty), SETUP the
setup file, DEST the folder the models were copied to. Standard library only.
"""

import hashlib
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tandemcli import load, tandem, tandem_json  # noqa: E402


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def dataset_rows(path):
    info = tandem_json("dataset", "info", path, "--json")
    counts = info["counts"]
    return {"rows": info.get("rows"), "counts": counts}


# A random set no stage of the run drew (the held-out set is the run's seed 13 stream).
UNSEEN = {"count": 200_000, "seed": 424242}


def unseen_random(setup, arm, model):
    """Reachable points of configurations the GMM never met (drawn at random, another seed
    than the held-out evaluation's) above its threshold, with no gate."""
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "random")
        tandem("-q", "sample", "workspace", setup, "--arm", arm, "--random", str(UNSEEN["count"]),
               "--seed", str(UNSEEN["seed"]), "-o", data)
        e = tandem_json("-q", "eval", model, data, "--json", "--min-reachable-above", "0")
    return {**UNSEEN, "reachable_above": e["reachable_above"]}


def rates(section):
    return {
        "rows": section["rows"],
        "fpr": section["fpr"],
        "tpr": section["tpr"],
        "confusion": section["confusion"],
    }


def main():
    run_dir, run_json, run_time, setup, dest = sys.argv[1:6]
    run = load(run_json)
    report = os.path.join(run_dir, "report")
    wall, peak = None, None
    if os.path.exists(run_time):
        parts = open(run_time).read().split()
        if len(parts) >= 2:
            wall, peak = float(parts[0]), int(parts[1]) // 1024
    setup_hash = sha256(setup)
    name = os.path.splitext(os.path.basename(setup))[0]

    boundary_info = tandem_json("model", "info", os.path.join(dest, "boundary.tndm"), "--json")
    params = dict(boundary_info["meta"]["params"])
    if params.get("setup_sha256") != setup_hash:
        sys.exit(f"model_card: boundary.tndm was trained on setup {params.get('setup_sha256')}, {setup} is {setup_hash}")
    pair = run["outputs"]["pairs"][0]
    verify = load(os.path.join(report, "verify.json"))["summary"]
    workspaces = {}
    for f in sorted(os.listdir(dest)):
        if f.startswith("workspace-") and f.endswith(".tndm"):
            arm = f[len("workspace-") : -len(".tndm")]
            section = load(os.path.join(report, f"workspace-{arm}.json"))
            heldout = load(os.path.join(run_dir, "datasets", f"workspace-{arm}-heldout", "meta.json"))
            training = load(os.path.join(run_dir, "datasets", f"workspace-{arm}", "meta.json"))
            workspaces[arm] = {
                "file": f,
                "values_per_joint": [len(v) for v in training["grid"]],
                "heldout": heldout["params"]["random"],
                "evaluation": section,
                "unseen": unseen_random(setup, arm, os.path.join(dest, f)),
            }
    ds_section = os.path.join(report, "ds.json")
    card = {
        "setup": name,
        "setup_file": setup,
        "setup_sha256": setup_hash,
        "tool_version": boundary_info["meta"]["tool_version"],
        "commands": [
            f"scripts/ship-models.sh {name}",
            f"SOURCE_DATE_EPOCH=0 tandem run --setup {setup} --seed 0",
        ],
        # Stage seconds are each stage's own time, also for stages a resumed run skipped.
        "run": {"passed": run["passed"], "failed_gates": run["failed_gates"],
                "stage_seconds": round(sum(s["seconds"] for s in run["stages"]), 1),
                "stages_skipped": sum(1 for s in run["stages"] if s["skipped"]),
                "wall_seconds": wall, "peak_mib": peak, "plan": run["plan"]},
        "datasets": {
            "grid": dataset_rows(pair["sca_dataset"]),
            "train": [dict(dataset_rows(p), path=os.path.basename(p)) for p in pair["train"]],
            "grid_test": dataset_rows(pair["test"]),
            "offgrid_test": dataset_rows(pair["offgrid_test"]) if pair.get("offgrid_test") else None,
        },
        "boundary": {
            "file": "boundary.tndm",
            "svmgrad": os.path.basename(pair["svmgrad"]),
            "basis_vectors": boundary_info["count"],
            "params": {k: params[k] for k in ("c", "sigma", "kmax", "gamma_offset", "n_points", "seed") if k in params},
            "grid_test": rates(load(os.path.join(report, "boundary.json"))),
            "offgrid_test": rates(load(os.path.join(report, "boundary-offgrid.json"))),
        },
        "verify": {k: verify[k] for k in ("scenarios", "failures", "reached_total", "reachable", "reached", "min_distance",
                                          "mean_cycle_seconds", "excluded")},
        "workspace": workspaces,
        "ds": {"file": "ds.tndm", "evaluation": load(ds_section)} if os.path.exists(ds_section) else None,
    }
    files = {}
    for root, _, fs in os.walk(dest):
        for f in sorted(fs):
            p = os.path.join(root, f)
            if os.path.relpath(p, dest) not in ("card.json", "README.md"):
                files[os.path.relpath(p, dest)] = sha256(p)
    card["files"] = dict(sorted(files.items()))
    with open(os.path.join(dest, "card.json"), "w") as f:
        json.dump(card, f, indent=2, sort_keys=True)
        f.write("\n")

    b = card["boundary"]
    g, o = b["grid_test"], b["offgrid_test"]
    lines = [
        f"# Shipped models: `{name}`",
        "",
        f"Trained by `scripts/ship-models.sh {name}` (`SOURCE_DATE_EPOCH=0 tandem run --setup {setup} --seed 0`,"
        f" {card['tool_version']}) on setup sha256 `{setup_hash[:16]}...`; `card.json` has every figure below"
        " and each file's sha256. `tests/it/shipped_models.rs` checks the setup hash and re-evaluates"
        " the boundary and workspace models on freshly sampled data against this card.",
        "",
        "| model | file | figures |",
        "|---|---|---|",
        f"| boundary Gamma | `boundary.tndm`, `{b['svmgrad']}` | {b['basis_vectors']} basis vectors, C {b['params'].get('c')},"
        f" sigma {b['params'].get('sigma')}, offset {b['params'].get('gamma_offset')}, {int(b['params'].get('n_points', 0)):,} training pairs;"
        f" grid test FPR {100 * g['fpr']:.2f} % / TPR {100 * g['tpr']:.2f} % ({g['rows']:,} pairs),"
        f" off-grid FPR {100 * o['fpr']:.2f} % / TPR {100 * o['tpr']:.2f} % ({o['rows']:,} pairs) |",
        f"| closed loop | | `verify sca`: {card['verify']['failures']} of {card['verify']['scenarios']} scenarios with overlapping"
        f" spheres, targets reached in {card['verify']['reached_total']}, closest {1000 * card['verify']['min_distance']:.1f} mm |",
    ]
    for arm, w in workspaces.items():
        e = w["evaluation"]
        figures = (
            f"grid {'x'.join(map(str, w['values_per_joint']))} values per joint, K = {e['n_components']},"
            f" held-out reachable points ({w['heldout']['count']:,} random configurations) above the threshold"
            f" {100 * e['reachable_above']['fraction']:.2f} % ({e['reachable_above']['count']:,}),"
            f" unreachable probes below it {100 * e['unreachable_below']['fraction']:.2f} %;"
            f" on {w['unseen']['count']:,} other random configurations (seed {w['unseen']['seed']})"
            f" {100 * w['unseen']['reachable_above']['fraction']:.2f} % above"
        )
        lines.append(f"| workspace GMM `{arm}` | `{w['file']}`, `workspace-{arm}/` | {figures} |")
    if card["ds"]:
        e = card["ds"]["evaluation"]
        figures = (
            f"order {e['order']}, K = {e['n_components']}, {e['converged']} of {e['n_demonstrations']}"
            f" reproductions converged, RMSE {e['rmse']:.4g}, e_dot {e['e_dot']:.3f}, DTW {e['dtw_mean']:.4g}"
        )
        lines.append(f"| demonstration DS | `ds.tndm`, `ds/`, `ds.yml` | {figures} |")
    r = card["run"]
    run_line = f"Run: {'passed every gate' if run['passed'] else 'FAILED ' + ', '.join(run['failed_gates'])}"
    run_line += f", {r['stage_seconds']:.0f} s in its {len(run['stages'])} stages"
    if wall and r["stages_skipped"] == 0:
        run_line += f" ({wall:.0f} s wall, {peak} MiB peak)"
    lines += ["", run_line + "."]
    with open(os.path.join(dest, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
