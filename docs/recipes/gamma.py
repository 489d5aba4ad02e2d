"""Gamma of a boundary at the rows of an SCA dataset, with numpy: the model from
`tandem export MODEL --format json -o boundary.json`, the rows from the dataset's
features.npy (docs/FORMATS.md, section 7; docs/GUIDE.md for the dataset layout).
Prints each row's label, Gamma and the verdict; `--features` prints the rows instead,
D numbers a line (the C++ recipe's input).
    python3 gamma.py boundary.json DATASET [N] [--features]
"""
import json
import sys

import numpy as np

args = [a for a in sys.argv[1:] if a != "--features"]
model = json.load(open(args[0]))["model"]
x = np.load(f"{args[1]}/features.npy").astype(np.float64)[: int(args[2]) if len(args) > 2 else None]
y = np.load(f"{args[1]}/labels.npy")[: len(x)]
if "--features" in sys.argv:
    np.savetxt(sys.stdout, x, fmt="%.9g")
    sys.exit()
basis, weights = np.array(model["basis"]), np.array(model["weights"])
d2 = ((x[:, None, :] - basis[None, :, :]) ** 2).sum(axis=2)
gamma = np.exp(-d2 / (2 * model["sigma"] ** 2)) @ weights + model["bias"]
for label, g in zip(y, gamma):
    print(f"{label:+d} {g:.12e} {'free' if g > 0 else 'collided'}")
