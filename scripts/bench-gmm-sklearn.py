#!/usr/bin/env python3
"""Compare tandem's workspace-GMM fits with scikit-learn's GaussianMixture.

Loads POINTS (a workspace dataset directory from `tandem sample workspace`, or an
n x d .npy file), fits sklearn GaussianMixture(covariance_type='full', tol, reg_covar,
n_init=restarts, max_iter, init_params='kmeans') for every K in the range, runs
`tandem train gmm ... --json` with the same settings, and prints per K the wall time
and final mean log-likelihood of both (and BIC), plus the K each one selects.

With --same-init both start every K from the same point: scikit-learn's KMeans
(n_init=1, random_state=seed) gives the centres, their hard assignment gives the
initial weights, means and covariances (+ reg), which sklearn receives as
weights_init / means_init / precisions_init and tandem as `--init-centres` (it takes
the same hard assignment). EM is then the only difference, so the final mean
log-likelihoods must agree and the times compare EM alone. K may be a list (2,5,10).

Installs numpy and scikit-learn with pip (--user) if they are missing.

    scripts/bench-gmm-sklearn.py DATA [--k 1..20] [--restarts 5] [--reg 1e-3]
        [--tol 1e-3] [--max-iter 100] [--seed 0] [--tandem target/release/tandem]
        [--threads N] [--subsample N] [--same-init] [--json OUT]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


from pyensure import ensure


def parse_k(text):
    if "," in text:
        ks = [int(v) for v in text.split(",")]
        return min(ks), max(ks)
    if ".." in text:
        lo, hi = text.split("..", 1)
        return int(lo), int(hi.lstrip("="))
    return int(text), int(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data")
    ap.add_argument("--k", default="1..20")
    ap.add_argument("--restarts", type=int, default=5)
    ap.add_argument("--reg", type=float, default=1e-3)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--max-iter", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tandem", default=os.environ.get("TANDEM", "target/release/tandem"))
    ap.add_argument("--threads", type=int, default=None, help="threads for tandem and sklearn (OMP)")
    ap.add_argument("--subsample", type=int, default=None,
                    help="use the first N points of a seeded permutation (both tools)")
    ap.add_argument("--same-init", action="store_true",
                    help="start both from the same k-means partition (EM alone compared)")
    ap.add_argument("--skip-tandem", action="store_true")
    ap.add_argument("--skip-sklearn", action="store_true")
    ap.add_argument("--json", dest="json_out", default=None, help="write the table as JSON")
    a = ap.parse_args()

    if a.threads:
        for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[v] = str(a.threads)
    np = ensure("numpy", "numpy")
    ensure("sklearn", "scikit-learn")
    from sklearn.mixture import GaussianMixture
    import sklearn

    path = os.path.join(a.data, "points.npy") if os.path.isdir(a.data) else a.data
    x = np.load(path).astype(np.float64)
    data_for_tandem = a.data
    tmp = tempfile.mkdtemp(prefix="bench-gmm-")
    if a.subsample and a.subsample < len(x):
        rng = np.random.default_rng(a.seed)
        x = x[rng.permutation(len(x))[: a.subsample]]
        data_for_tandem = os.path.join(tmp, "points.npy")
        np.save(data_for_tandem, x)
    lo, hi = parse_k(a.k)
    if a.same_init:
        ks = [int(v) for v in a.k.split(",")] if "," in a.k else list(range(lo, hi + 1))
        same_init(a, np, x, data_for_tandem, tmp, ks)
        return
    print(f"{len(x)} points x {x.shape[1]}, K = {lo}..{hi}, restarts {a.restarts}, "
          f"reg {a.reg}, tol {a.tol}, max_iter {a.max_iter}; sklearn {sklearn.__version__}",
          flush=True)

    tandem = {}
    tandem_total = None
    if not a.skip_tandem:
        cmd = [a.tandem]
        if a.threads:
            cmd += ["--threads", str(a.threads)]
        cmd += ["train", "gmm", data_for_tandem, "-o", os.path.join(tmp, "m.tndm"),
                "--k", f"{lo}..{hi}", "--restarts", str(a.restarts), "--reg", str(a.reg),
                "--tol", str(a.tol), "--max-iter", str(a.max_iter), "--seed", str(a.seed),
                "--json", "--force"]
        t0 = time.perf_counter()
        out = subprocess.run(cmd, check=True, capture_output=True, text=True)
        tandem_total = time.perf_counter() - t0
        rep = json.loads(out.stdout)
        for r in rep["rows"]:
            tandem[r["n_components"]] = r
        tandem_best = rep["selected_k"]
        print(f"tandem: {tandem_total:.2f} s total, selects K = {tandem_best}, "
              f"threshold {rep['threshold']['pdf']:.6g}", flush=True)

    rows = []
    sk_best, sk_best_bic = None, float("inf")
    hdr = (f"{'K':>3} {'tandem s':>9} {'tandem mean ll':>15} {'tandem it':>9} "
           f"{'sklearn s':>9} {'sklearn mean ll':>16} {'sk it':>6} {'d ll':>10} "
           f"{'tandem BIC':>14} {'sklearn BIC':>14}")
    print(hdr)
    for k in range(lo, hi + 1):
        row = {"k": k}
        if not a.skip_sklearn:
            gm = GaussianMixture(n_components=k, covariance_type="full", tol=a.tol,
                                 reg_covar=a.reg, n_init=a.restarts, max_iter=a.max_iter,
                                 init_params="kmeans", random_state=a.seed)
            t0 = time.perf_counter()
            gm.fit(x)
            row["sklearn_seconds"] = time.perf_counter() - t0
            row["sklearn_mean_ll"] = float(gm.score(x))
            row["sklearn_iter"] = int(gm.n_iter_)
            row["sklearn_bic"] = float(gm.bic(x))
            if row["sklearn_bic"] < sk_best_bic:
                sk_best, sk_best_bic = k, row["sklearn_bic"]
        t = tandem.get(k)
        if t:
            row["tandem_seconds"] = t.get("seconds")
            row["tandem_mean_ll"] = t["mean_log_likelihood"]
            row["tandem_iter"] = t["iterations"]
            row["tandem_bic"] = t["bic"]
        rows.append(row)

        def f(key, fmt, w):
            v = row.get(key)
            return f"{v:{w}{fmt}}" if v is not None else " " * (w - 1) + "-"
        d = (row["tandem_mean_ll"] - row["sklearn_mean_ll"]
             if "tandem_mean_ll" in row and "sklearn_mean_ll" in row else None)
        print(f"{k:>3} {f('tandem_seconds', '.2f', 9)} {f('tandem_mean_ll', '.6f', 15)} "
              f"{f('tandem_iter', 'd', 9)} {f('sklearn_seconds', '.2f', 9)} "
              f"{f('sklearn_mean_ll', '.6f', 16)} {f('sklearn_iter', 'd', 6)} "
              + (f"{d:>10.5f}" if d is not None else f"{'-':>10}")
              + f" {f('tandem_bic', '.1f', 14)} {f('sklearn_bic', '.1f', 14)}", flush=True)
    if sk_best is not None:
        print(f"sklearn selects K = {sk_best} by BIC; "
              f"{sum(r.get('sklearn_seconds', 0) for r in rows):.2f} s total")
    if a.json_out:
        with open(a.json_out, "w") as fh:
            json.dump({"n_points": len(x), "rows": rows, "tandem_seconds": tandem_total}, fh,
                      indent=2)


def same_init(a, np, x, data_for_tandem, tmp, ks):
    from sklearn.cluster import KMeans
    from sklearn.mixture import GaussianMixture
    import sklearn

    print(f"{len(x)} points x {x.shape[1]}, K = {ks}, same k-means start, reg {a.reg}, "
          f"tol {a.tol}, max_iter {a.max_iter}; sklearn {sklearn.__version__}", flush=True)
    print(f"{'K':>3} {'kmeans s':>9} {'tandem s':>9} {'tandem mean ll':>15} {'it':>4} "
          f"{'sklearn s':>9} {'sklearn mean ll':>16} {'it':>4} {'d ll':>10} {'ratio':>6}")
    rows = []
    d = x.shape[1]
    for k in ks:
        t0 = time.perf_counter()
        km = KMeans(n_clusters=k, n_init=1, random_state=a.seed).fit(x)
        t_km = time.perf_counter() - t0
        centres = km.cluster_centers_.astype(np.float64)
        # The hard assignment tandem makes from the centres (nearest centre).
        d2 = (x * x).sum(1)[:, None] - 2 * x @ centres.T + (centres * centres).sum(1)[None, :]
        labels = d2.argmin(1)
        nk = np.bincount(labels, minlength=k).astype(np.float64)
        means = np.stack([x[labels == j].mean(0) if nk[j] > 0 else centres[j]
                          for j in range(k)])
        covs = np.stack([np.cov(x[labels == j].T, bias=True).reshape(d, d)
                         if nk[j] > 1 else np.cov(x.T, bias=True) for j in range(k)])
        covs += a.reg * np.eye(d)[None]
        path = os.path.join(tmp, f"centres-{k}.npy")
        np.save(path, centres)
        cmd = [a.tandem] + (["--threads", str(a.threads)] if a.threads else [])
        cmd += ["train", "gmm", data_for_tandem, "-o", os.path.join(tmp, "m.tndm"),
                "--k", str(k), "--restarts", "1", "--reg", str(a.reg), "--tol", str(a.tol),
                "--max-iter", str(a.max_iter), "--init-centres", path, "--json", "--force"]
        t0 = time.perf_counter()
        out = subprocess.run(cmd, check=True, capture_output=True, text=True)
        t_tandem = time.perf_counter() - t0
        t_row = json.loads(out.stdout)["rows"][0]
        gm = GaussianMixture(n_components=k, covariance_type="full", tol=a.tol,
                             reg_covar=a.reg, n_init=1, max_iter=a.max_iter,
                             weights_init=nk / nk.sum(), means_init=means,
                             precisions_init=np.linalg.inv(covs), random_state=a.seed)
        t0 = time.perf_counter()
        gm.fit(x)
        t_sk = time.perf_counter() - t0
        row = {"k": k, "kmeans_seconds": t_km, "tandem_seconds": t_tandem,
               "tandem_mean_ll": t_row["mean_log_likelihood"],
               "tandem_iter": t_row["iterations"], "sklearn_seconds": t_sk,
               "sklearn_mean_ll": float(gm.score(x)), "sklearn_iter": int(gm.n_iter_)}
        rows.append(row)
        dl = row["tandem_mean_ll"] - row["sklearn_mean_ll"]
        print(f"{k:>3} {t_km:>9.2f} {t_tandem:>9.2f} {row['tandem_mean_ll']:>15.6f} "
              f"{row['tandem_iter']:>4} {t_sk:>9.2f} {row['sklearn_mean_ll']:>16.6f} "
              f"{row['sklearn_iter']:>4} {dl:>10.2e} {t_sk / t_tandem:>6.1f}", flush=True)
    tt = sum(r["tandem_seconds"] for r in rows)
    ts = sum(r["sklearn_seconds"] for r in rows)
    print(f"total: tandem {tt:.2f} s, sklearn {ts:.2f} s, ratio {ts / tt:.1f}x; "
          f"largest |d ll| {max(abs(r['tandem_mean_ll'] - r['sklearn_mean_ll']) for r in rows):.2e}")
    if a.json_out:
        with open(a.json_out, "w") as fh:
            json.dump({"n_points": len(x), "same_init": True, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
