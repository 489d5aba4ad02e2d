#!/usr/bin/env python3
"""Row selections of a tandem SCA dataset for measurements (BENCHMARKS.md, issue 22),
written as a new dataset directory (arrays via numpy, meta.json with rows and counts).

  scripts/dataset-rows.py disjoint SRC OUT TRAIN...
      the rows of SRC whose features occur in none of the TRAIN datasets: a grid test
      set held out from every model trained on one of them;
  scripts/dataset-rows.py weighted SRC OUT SEED
      as many rows as SRC has, per label, drawn with replacement with probability
      proportional to multiplicity.npy: the multiplicity-weighted training set a
      learner without per-row weights sees.
"""
import json
import os
import sys

import numpy as np

ROW_ARRAYS = ("features", "labels", "pairs", "multiplicity", "joints")


def features(d):
    # + 0.0 makes -0.0 and +0.0 one value, as tandem compares them.
    return np.load(os.path.join(d, "features.npy")) + np.float32(0.0)


def write(src, out, idx, operation, seed, parameter):
    os.makedirs(out)
    for name in ROW_ARRAYS:
        p = os.path.join(src, name + ".npy")
        if os.path.exists(p):
            np.save(os.path.join(out, name + ".npy"), np.ascontiguousarray(np.load(p)[idx]))
    meta = json.load(open(os.path.join(src, "meta.json")))
    labels = np.load(os.path.join(src, "labels.npy"))[idx]
    counts = lambda v: {"collided": int(v[labels == -1].sum()), "boundary": int(v[labels == 1].sum())}
    meta["rows"] = int(len(idx))
    meta["counts"]["kept"] = counts(np.ones(len(idx), dtype=np.int64))
    if "kept_multiplicity" in meta["counts"]:
        meta["counts"]["kept_multiplicity"] = counts(np.load(os.path.join(src, "multiplicity.npy"))[idx])
    source_rows = int(json.load(open(os.path.join(src, "meta.json")))["rows"])
    meta["derived_from"].append({"operation": operation, "source_rows": source_rows, "seed": seed, "parameter": float(parameter)})
    json.dump(meta, open(os.path.join(out, "meta.json"), "w"), indent=2)
    print(f"{out}: {len(idx)} rows ({(labels == -1).sum()} collided), {len(np.unique(idx))} distinct source rows")


def main():
    cmd, src, out, *rest = sys.argv[1:]
    if cmd == "disjoint":
        seen = {r.tobytes() for t in rest for r in features(t)}
        idx = np.array([i for i, r in enumerate(features(src)) if r.tobytes() not in seen], dtype=np.int64)
        write(src, out, idx, "disjoint-from-training", 0, len(rest))
    elif cmd == "weighted":
        seed = int(rest[0])
        m = np.load(os.path.join(src, "multiplicity.npy")).astype(np.float64)
        labels = np.load(os.path.join(src, "labels.npy"))
        rng = np.random.default_rng(seed)
        parts = []
        for label in (-1, 1):
            rows = np.flatnonzero(labels == label)
            parts.append(rng.choice(rows, size=len(rows), replace=True, p=m[rows] / m[rows].sum()))
        write(src, out, np.sort(np.concatenate(parts)), "multiplicity-weighted-resample", seed, len(labels))
    else:
        sys.exit(f"unknown command {cmd}: expected disjoint or weighted")


if __name__ == "__main__":
    main()
