"""Gamma of a boundary at the rows of an SCA dataset and at joint values, with the
Python package (python/README.md: `pip install ./python`).
    python3 package.py MODEL DATASET SETUP
"""
import sys

import numpy as np
import tandem

b = tandem.load_model(sys.argv[1], setup=sys.argv[3])  # bound to the setup's arm pair 0
ds = tandem.load_dataset(sys.argv[2])                  # features (n, 36), labels, meta
for label, g in zip(ds.labels, b.gamma(ds.features)):
    print(f"{label:+d} {g:.12e} {'free' if g > 0 else 'collided'}")
q1, q2 = np.zeros(b.dof[0]), np.zeros(b.dof[1])        # both arms at their zero pose
gamma, dq1, dq2 = b.gamma_gradient_q(q1, q2)            # Gamma, dGamma/dq of each arm
print(f"{b.arms} at q = 0: Gamma {gamma:.6f}, |dGamma/dq| {np.linalg.norm(dq1):.6f} {np.linalg.norm(dq2):.6f}")
