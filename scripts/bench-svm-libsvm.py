#!/usr/bin/env python3
"""The exact SVM baseline of issue 4: libsvm (through scikit-learn's SVC) on an SCA dataset.

Trains SVC(kernel='rbf', C, gamma = 1 / (2 sigma^2)) on TRAIN (a `tandem sample sca` /
`dataset subsample` directory), prints the wall time and the support-vector count, and
writes the model as an SVMGrad text file (docs/FORMATS.md section 3: D, nSV, b, sigma, the
nSV values y*alpha, then the D x nSV support vectors), which `tandem import svmgrad`
turns into a native boundary so that `tandem eval` scores it exactly like a CPSP model.

Installs numpy and scikit-learn with pip (--user) if they are missing.

    scripts/bench-svm-libsvm.py TRAIN -o MODEL.txt [--c 223] [--sigma 0.733]
        [--cache-mb 4000] [--json OUT]
"""

import argparse
import json
import os
import sys
import time


from pyensure import ensure


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("train")
    ap.add_argument("-o", "--output", required=True, help="SVMGrad text file to write")
    ap.add_argument("--c", type=float, default=223.0)
    ap.add_argument("--sigma", type=float, default=0.733)
    ap.add_argument("--cache-mb", type=float, default=4000.0)
    ap.add_argument("--json", dest="json_out", default=None)
    a = ap.parse_args()
    np = ensure("numpy", "numpy")
    ensure("sklearn", "scikit-learn")
    import sklearn
    from sklearn.svm import SVC

    x = np.load(os.path.join(a.train, "features.npy")).astype(np.float64)
    y = np.load(os.path.join(a.train, "labels.npy")).astype(np.int8)
    if x.ndim != 2 or len(x) != len(y):
        sys.exit(f"{a.train}: features.npy and labels.npy do not match")
    gamma = 1.0 / (2.0 * a.sigma * a.sigma)
    svc = SVC(C=a.c, kernel="rbf", gamma=gamma, cache_size=a.cache_mb, tol=1e-3)
    t0 = time.perf_counter()
    svc.fit(x, y)
    seconds = time.perf_counter() - t0
    # decision_function > 0 means the class svc.classes_[1]; tandem's Gamma > 0 means +1.
    sign = 1.0 if svc.classes_[1] == 1 else -1.0
    coef = sign * svc.dual_coef_[0]
    b = sign * float(svc.intercept_[0])
    sv = svc.support_vectors_
    tmp = a.output + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(f"{x.shape[1]}\n{len(coef)}\n{b!r}\n{a.sigma!r}\n\n")
        fh.write(" ".join(repr(float(v)) for v in coef) + "\n\n")
        for j in range(x.shape[1]):
            fh.write(" ".join(repr(float(v)) for v in sv[:, j]) + "\n")
    os.replace(tmp, a.output)
    summary = {"train": a.train, "n_points": len(x), "c": a.c, "sigma": a.sigma,
               "n_sv": len(coef), "bias": b, "seconds": seconds,
               "sklearn": sklearn.__version__}
    print(f"{a.train}: libsvm (sklearn {sklearn.__version__}) {len(x)} points, "
          f"{len(coef)} SVs, b {b:.4f}, {seconds:.1f} s -> {a.output}", flush=True)
    if a.json_out:
        with open(a.json_out, "w") as fh:
            json.dump(summary, fh, indent=2)


if __name__ == "__main__":
    main()
