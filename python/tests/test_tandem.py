"""The Python package against the `tandem` CLI, on small models trained here: Gamma and
dGamma/dq equal `tandem query boundary`'s to the bit, the verdicts `tandem eval`'s
confusion counts, workspace log densities `tandem query workspace`'s, the metadata
`tandem model info`'s; DS velocities and Gamma gradients agree with numpy formulas on
the JSON exports; datasets load with their checksums checked; bad input is a one-line
ValueError / OSError. Also runs the recipe docs/RECIPES.md and python/README.md show.

    TANDEM=target/debug/tandem python3 -m unittest discover -s python/tests -v
"""

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import tandem

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TANDEM = os.path.abspath(os.environ.get("TANDEM", os.path.join(ROOT, "target", "debug", "tandem")))
SETUP = "kinematics/dual-iiwa.toml"
OTHER_SETUP = "docs/examples/my-cell.toml"
tmp = None


def cli(*args, json_out=False):
    """Runs the tandem binary in the repository root; its stdout (parsed with json_out)."""
    r = subprocess.run([TANDEM, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"tandem {' '.join(map(str, args))}: exit {r.returncode}: {r.stderr}")
    return json.loads(r.stdout) if json_out else r.stdout


def path(name):
    return os.path.join(tmp.name, name)


def setUpModule():
    global tmp
    tmp = tempfile.TemporaryDirectory(prefix="tandem-py-")
    # Small and fast: a 60 deg grid, at most 200 rows per label, a 40-vector boundary
    # with a safety offset (the file's bias carries it), a 3-component workspace GMM,
    # first- and second-order DS on the shipped 2-D demonstrations.
    cli("-q", "sample", "sca", SETUP, "--step", "60", "--max-per-label", "200", "--keep-joints", "-o", path("sca"))
    cli("-q", "train", "svm", path("sca"), "--kmax", "40", "--gamma-offset", "0.25", "-o", path("b.tndm"))
    cli("-q", "sample", "workspace", SETUP, "--arm", "left", "--values-per-joint", "4", "-o", path("wsd"))
    cli("-q", "train", "gmm", path("wsd"), "--k", "1..3", "-o", path("ws.tndm"))
    for order in ("1", "2"):
        cli("-q", "fit", "lpvds", "datasets/demos/synthetic-2d", "--k", "2", "--order", order, "-o", path(f"ds{order}.tndm"))
    for m in ("b", "ws", "ds1", "ds2"):
        cli("-q", "export", path(f"{m}.tndm"), "--format", "json", "-o", path(f"{m}.json"))


def tearDownModule():
    tmp.cleanup()


def exported(name):
    with open(path(f"{name}.json")) as f:
        return json.load(f)["model"]


def csv(values):
    return ",".join(repr(float(v)) for v in values)


class DatasetTest(unittest.TestCase):
    def test_sca_dataset_arrays_and_meta(self):
        ds = tandem.load_dataset(path("sca"))
        self.assertIsInstance(ds, tandem.ScaDataset)
        n = ds.meta["rows"]
        self.assertEqual(len(ds), n)
        self.assertEqual(ds.features.shape, (n, 36))
        self.assertEqual(ds.features.dtype, np.float32)
        self.assertEqual(ds.labels.dtype, np.int8)
        self.assertEqual(set(np.unique(ds.labels)), {-1, 1})
        self.assertEqual(ds.joints.shape, (n, 14))
        self.assertEqual(ds.arms, ("left", "right"))
        self.assertEqual(ds.feature_names[0], "left.P0.x")
        # The counts `tandem dataset info` gives.
        info = cli("dataset", "info", path("sca"), "--json", json_out=True)
        self.assertEqual(info["rows"], n)
        self.assertEqual(info["distinct_rows"], len(np.unique(ds.features, axis=0)))
        self.assertEqual(info["total_multiplicity"], int(ds.multiplicity.sum()))
        # A split's halves load too (their meta.json counts their own rows).
        cli("-q", "dataset", "split", path("sca"), "--test-fraction", "0.5", "--seed", "1", "-o", path("half"))
        halves = [tandem.load_dataset(path(f"half-{h}")) for h in ("train", "test")]
        self.assertEqual(sum(map(len, halves)), n)
        self.assertTrue(all(len(h) > 0 for h in halves))

    def test_workspace_dataset_points(self):
        ds = tandem.load_dataset(path("wsd"))
        self.assertIsInstance(ds, tandem.WorkspaceDataset)
        self.assertEqual(ds.points.shape, (ds.meta["rows"], 3))
        self.assertEqual(ds.points.dtype, np.float64)
        self.assertEqual(ds.arm, "left")
        self.assertIsNone(ds.joints)

    def test_a_modified_array_fails_its_checksum(self):
        bad = path("sca-bad")
        shutil.copytree(path("sca"), bad)
        with open(os.path.join(bad, "features.npy"), "r+b") as f:
            f.seek(-1, os.SEEK_END)
            last = f.read(1)
            f.seek(-1, os.SEEK_END)
            f.write(bytes([last[0] ^ 1]))
        with self.assertRaisesRegex(ValueError, r"features\.npy: data checksum mismatch \(crc32 recorded [0-9a-f]{8}"):
            tandem.load_dataset(bad)
        # Unchecked, it loads (and the flipped bit is there).
        self.assertEqual(len(tandem.load_dataset(bad, verify=False)), len(tandem.load_dataset(path("sca"))))
        wbad = path("wsd-bad")
        shutil.copytree(path("wsd"), wbad)
        pts = np.load(os.path.join(wbad, "points.npy"))
        pts[0, 0] += 1.0
        np.save(os.path.join(wbad, "points.npy"), pts)
        with self.assertRaisesRegex(ValueError, "points.npy: sha256 [0-9a-f]+ differs from meta.json's"):
            tandem.load_dataset(wbad)

    def test_bad_dataset_directories(self):
        with self.assertRaisesRegex(FileNotFoundError, r"nowhere/meta\.json: cannot read"):
            tandem.load_dataset(path("nowhere"))
        os.makedirs(path("notds"), exist_ok=True)
        with open(path("notds/meta.json"), "w") as f:
            json.dump({"format": "something-else"}, f)
        with self.assertRaisesRegex(ValueError, r"format 'something-else', expected 'tandem-sca-dataset'"):
            tandem.load_dataset(path("notds"))


class BoundaryTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.b = tandem.load_model(path("b.tndm"), setup=SETUP)
        cls.ds = tandem.load_dataset(path("sca"))

    def test_properties_and_meta_match_model_info(self):
        b = self.b
        self.assertIsInstance(b, tandem.Boundary)
        self.assertEqual((b.kind, b.dim, b.n_basis), ("boundary", 36, 40))
        self.assertEqual((b.arms, b.dof, b.pair_index, b.setup), (("left", "right"), (7, 7), 0, SETUP))
        info = cli("model", "info", path("b.tndm"), "--json", json_out=True)
        for k in ("tool_version", "created_unix_seconds", "dataset_hash"):
            self.assertEqual(b.meta[k], info["meta"][k])
        self.assertEqual(list(b.meta["params"].items()), [tuple(p) for p in info["meta"]["params"]])
        m = exported("b")
        self.assertEqual(b.sigma, m["sigma"])
        self.assertEqual(b.bias, m["bias"])  # the offset already in it
        np.testing.assert_array_equal(b.weights, m["weights"])
        np.testing.assert_array_equal(b.basis, np.array(m["basis"]))
        self.assertEqual(b.meta["params"]["gamma_offset"], "0.25")

    def test_gamma_and_gradient_at_q_equal_the_cli_to_the_bit(self):
        q = self.ds.joints[:12].astype(np.float64)
        q1, q2 = q[:, :7], q[:, 7:]
        gamma = self.b.gamma_at_q(q1, q2)
        g1, g2 = self.b.gradient_q(q1, q2)
        self.assertEqual(gamma.shape, (12,))
        self.assertEqual((g1.shape, g2.shape), ((12, 7), (12, 7)))
        for i in range(12):
            r = cli("query", "boundary", path("b.tndm"), "--setup", SETUP, "--q", csv(q1[i]), "--q", csv(q2[i]), "--json", json_out=True)
            self.assertEqual(gamma[i], r["gamma"], i)
            self.assertEqual(list(g1[i]), r["grad_q"][0], i)
            self.assertEqual(list(g2[i]), r["grad_q"][1], i)
            # One point at a time: the same bits.
            self.assertEqual(self.b.gamma_at_q(q1[i], q2[i]), r["gamma"])
            one = self.b.gamma_gradient_q(q1[i], q2[i])
            self.assertEqual((one[0], list(one[1]), list(one[2])), (r["gamma"], *r["grad_q"]))

    def test_gamma_at_the_features_of_q_is_gamma_at_q(self):
        q = self.ds.joints[:50].astype(np.float64)
        x = self.b.features(q[:, :7], q[:, 7:])
        np.testing.assert_array_equal(self.b.gamma(x), self.b.gamma_at_q(q[:, :7], q[:, 7:]))
        # The features are the dataset's (stored as f32).
        np.testing.assert_allclose(x, self.ds.features[:50], atol=1e-6)

    def test_verdicts_give_the_confusion_counts_of_tandem_eval(self):
        gamma = self.b.gamma(self.ds.features)
        free, y = gamma > 0, self.ds.labels
        counts = {"tp": int(np.sum(free & (y == 1))), "fn": int(np.sum(~free & (y == 1))),
                  "fp": int(np.sum(free & (y == -1))), "tn": int(np.sum(~free & (y == -1)))}
        self.assertEqual(counts, cli("eval", path("b.tndm"), path("sca"), "--json", json_out=True)["confusion"])

    def test_gamma_and_gradient_agree_with_numpy_on_the_json_export(self):
        m = exported("b")
        B, w, s = np.array(m["basis"]), np.array(m["weights"]), m["sigma"]
        x = self.ds.features[:30].astype(np.float64)
        diff = x[:, None, :] - B[None, :, :]
        k = np.exp(-(diff**2).sum(axis=2) / (2 * s * s)) * w
        gamma, grad = self.b.gamma_gradient(x)
        np.testing.assert_allclose(gamma, k.sum(axis=1) + m["bias"], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(grad, -(k[:, :, None] * diff).sum(axis=1) / (s * s), rtol=1e-8, atol=1e-9)
        np.testing.assert_array_equal(self.b.gradient(x), grad)
        # One point: a float and a (36,) array; a list works as well as an array.
        self.assertIsInstance(self.b.gamma(x[0]), float)
        self.assertEqual(self.b.gamma(list(x[0])), gamma[0])
        self.assertEqual(self.b.gradient(x[0]).shape, (36,))
        # Non-contiguous and f32 inputs are read by value.
        self.assertEqual(self.b.gamma(np.asfortranarray(x))[3], gamma[3])
        np.testing.assert_array_equal(self.b.gamma(self.ds.features[:30]), gamma)

    def test_gradient_q_agrees_with_finite_differences(self):
        q1, q2 = self.ds.joints[7, :7].astype(np.float64), self.ds.joints[7, 7:].astype(np.float64)
        g1, _ = self.b.gradient_q(q1, q2)
        h = 1e-6
        for j in range(7):
            e = np.zeros(7)
            e[j] = h
            fd = (self.b.gamma_at_q(q1 + e, q2) - self.b.gamma_at_q(q1 - e, q2)) / (2 * h)
            self.assertAlmostEqual(g1[j], fd, delta=1e-5 * max(1.0, abs(fd)))

    def test_bad_shapes_and_values(self):
        b = self.b
        with self.assertRaisesRegex(ValueError, r"^x: expected shape \(36,\) or \(n, 36\), got \(5, 3\)$"):
            b.gamma(np.zeros((5, 3)))
        with self.assertRaisesRegex(ValueError, r"^x: expected shape \(36,\) or \(n, 36\), got \(\)$"):
            b.gamma(1.0)
        x = np.zeros((3, 36))
        x[1, 4] = np.nan
        with self.assertRaisesRegex(ValueError, r"^row 1: x\[4\]: expected a finite number, got NaN$"):
            b.gamma(x)
        with self.assertRaisesRegex(ValueError, r"^x\[4\]: expected a finite number, got NaN$"):
            b.gamma(x[1])
        with self.assertRaisesRegex(ValueError, r"^x: expected an array of numbers"):
            b.gamma(["a"] * 36)
        with self.assertRaisesRegex(ValueError, r"^q1: expected shape \(7,\) or \(n, 7\), got \(6,\)$"):
            b.gamma_at_q(np.zeros(6), np.zeros(7))
        with self.assertRaisesRegex(ValueError, r"^q1 has 2 rows, q2 has one point"):
            b.gamma_at_q(np.zeros((2, 7)), np.zeros(7))
        bare = tandem.load_model(path("b.tndm"))
        self.assertIsNone(bare.arms)
        with self.assertRaisesRegex(ValueError, r"b\.tndm: loaded without a setup: joint values need the arm pair"):
            bare.gamma_at_q(np.zeros(7), np.zeros(7))
        self.assertEqual(bare.gamma(x[0]), b.gamma(x[0]))

    def test_setup_checks_of_query_boundary(self):
        with self.assertRaisesRegex(ValueError, r"b\.tndm: trained on a setup with sha256 7722c19088ee, but docs/examples/my-cell\.toml has sha256 [0-9a-f]{12}; pass allow_other_setup=True"):
            tandem.load_model(path("b.tndm"), setup=OTHER_SETUP)
        other = tandem.load_model(path("b.tndm"), setup=OTHER_SETUP, allow_other_setup=True)
        self.assertEqual(other.arms, ("left", "right"))
        with self.assertRaisesRegex(ValueError, r"^pair=1: kinematics/dual-iiwa\.toml has 1 arm pair\(s\) \(0-based\)$"):
            tandem.load_model(path("b.tndm"), setup=SETUP, pair=1)
        with self.assertRaisesRegex(FileNotFoundError, r"^nowhere\.toml: cannot read: "):
            tandem.load_model(path("b.tndm"), setup="nowhere.toml")
        with self.assertRaisesRegex(ValueError, r"ws\.tndm: setup= applies to boundary models only; this is a workspace GMM model"):
            tandem.load_model(path("ws.tndm"), setup=SETUP)


class VersionTest(unittest.TestCase):
    def test_the_package_has_the_toolchains_version(self):
        with open(os.path.join(ROOT, "Cargo.toml")) as f:
            root = re.search(r'\[workspace\.package\]\nversion = "([^"]+)"', f.read())
        self.assertEqual(tandem.__version__, root.group(1))
        self.assertEqual(tandem.load_model(path("ws.tndm")).meta["tool_version"], f"tandem {tandem.__version__}")


class ModelFileErrorsTest(unittest.TestCase):
    def test_missing_and_foreign_files(self):
        with self.assertRaisesRegex(FileNotFoundError, r"nope\.tndm: cannot read: No such file"):
            tandem.load_model(path("nope.tndm"))
        with self.assertRaisesRegex(ValueError, r"b\.json: not a tandem model file"):
            tandem.load_model(path("b.json"))
        with open(path("b.tndm"), "rb") as f:
            data = bytearray(f.read())
        data[40] ^= 0xFF
        with open(path("corrupt.tndm"), "wb") as f:
            f.write(data)
        with self.assertRaisesRegex(ValueError, r"corrupt\.tndm: checksum mismatch"):
            tandem.load_model(path("corrupt.tndm"))


class WorkspaceTest(unittest.TestCase):
    def test_log_density_and_feasibility_equal_query_workspace(self):
        ws = tandem.load_model(path("ws.tndm"))
        self.assertIsInstance(ws, tandem.Workspace)
        self.assertEqual((ws.kind, ws.dim, ws.n_components), ("workspace", 3, 3))
        pts = np.array([[0.3, 0.1, 0.5], [0.0, 0.0, 0.9], [1.5, 0.0, 0.2], [-0.2, 0.4, 0.35]])
        logd, feas = ws.log_density(pts), ws.feasible(pts)
        self.assertEqual(feas.dtype, np.bool_)
        for i, p in enumerate(pts):
            r = cli("query", "workspace", path("ws.tndm"), "--point", csv(p), "--json", json_out=True)["arms"][0]
            self.assertEqual(logd[i], r["log_pdf"])
            self.assertEqual(ws.density(p), r["pdf"])
            self.assertEqual(bool(feas[i]), r["feasible"])
            self.assertIs(ws.feasible(p), r["feasible"])
            self.assertEqual(ws.threshold, r["threshold"])
        self.assertTrue(feas.any() and not feas.all(), feas)
        np.testing.assert_array_equal(ws.margin(pts), ws.density(pts) - ws.threshold)
        m = exported("ws")
        np.testing.assert_array_equal(ws.means, np.array(m["gmm"]["means"]))
        np.testing.assert_array_equal(ws.covariances, np.array(m["gmm"]["covariances"]))
        with self.assertRaisesRegex(ValueError, r"^x: expected shape \(3,\) or \(n, 3\), got \(2,\)$"):
            ws.log_density([1.0, 2.0])


def posteriors(g, s):
    """The GMM's component weights theta_k(s), in the log domain."""
    logs = []
    for w, mu, cov in zip(g["weights"], g["means"], g["covariances"]):
        cov, d = np.array(cov), s - np.array(mu)
        logdet = np.linalg.slogdet(cov)[1]
        logs.append(np.log(w) - 0.5 * (d @ np.linalg.solve(cov, d) + logdet + len(s) * np.log(2 * np.pi)))
    return np.exp(np.array(logs) - np.logaddexp.reduce(logs))


def numpy_velocity(m, x):
    """x_dot of a first-order LPV-DS from its JSON export (docs/FORMATS.md, section 7)."""
    theta = posteriors(m["gmm"], x)
    return sum(t * np.array(a) @ (x - np.array(m["attractor"])) for t, a in zip(theta, m["a"]))


class LpvDsTest(unittest.TestCase):
    def test_velocity_agrees_with_numpy_and_vanishes_at_the_attractor(self):
        ds = tandem.load_model(path("ds1.tndm"))
        m = exported("ds1")
        self.assertIsInstance(ds, tandem.LpvDs)
        self.assertEqual((ds.kind, ds.order, ds.dim, ds.n_components), ("lpvds", 1, 2, 2))
        self.assertEqual(ds.certificate, m["certificate"])
        self.assertLess(ds.certificate, 0)
        np.testing.assert_array_equal(ds.attractor, m["attractor"])
        np.testing.assert_array_equal(ds.a, np.array(m["a"]))
        x = np.array(ds.means) + np.array([[0.1, -0.2], [-0.3, 0.05]])
        v = ds.velocity(x)
        self.assertEqual(v.shape, (2, 2))
        for i in range(2):
            np.testing.assert_allclose(v[i], numpy_velocity(m, x[i]), rtol=1e-9, atol=1e-12)
            np.testing.assert_array_equal(ds.velocity(x[i]), v[i])
        np.testing.assert_allclose(ds.velocity(ds.attractor), 0.0, atol=1e-12)
        with self.assertRaisesRegex(ValueError, "a first-order model has no acceleration field"):
            ds.acceleration(x[0], x[0])

    def test_second_order_acceleration(self):
        ds = tandem.load_model(path("ds2.tndm"))
        m = exported("ds2")
        self.assertEqual(ds.order, 2)
        x, xdot = np.array([0.5, 0.3]), np.array([0.1, -0.1])
        a = ds.acceleration(x, xdot)
        # The bottom rows of sum_k theta_k([x; xdot]) A_k [x - x*; xdot].
        theta = posteriors(m["gmm"], np.concatenate([x, xdot]))
        z = np.concatenate([x - np.array(m["attractor"]), xdot])
        expected = sum(t * (np.array(ak) @ z) for t, ak in zip(theta, m["a"]))[2:]
        np.testing.assert_allclose(a, expected, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(ds.acceleration(x[None, :], xdot[None, :])[0], a)
        with self.assertRaisesRegex(ValueError, "a second-order model has no velocity field"):
            ds.velocity(x)
        with self.assertRaisesRegex(ValueError, r"^x has 2 rows, xdot has one point"):
            ds.acceleration(np.zeros((2, 2)), xdot)


class DocsTest(unittest.TestCase):
    RECIPE = "docs/recipes/package.py"

    def test_recipe_is_shown_as_it_is_and_prints_what_the_docs_show(self):
        with open(os.path.join(ROOT, self.RECIPE)) as f:
            source = f.read()
        with open(os.path.join(ROOT, "docs/RECIPES.md")) as f:
            recipes = f.read()
        with open(os.path.join(ROOT, "python/README.md")) as f:
            readme = f.read()
        for name, text in (("docs/RECIPES.md", recipes), ("python/README.md", readme)):
            self.assertTrue(f"```python\n{source}```" in text, f"{name} does not show {self.RECIPE} as it is")
        # The command RECIPES.md shows, on the dataset its console block makes.
        shown = re.search(r"```sh\n(python3 docs/recipes/package\.py [^\n]*)\n```\n\n```\n(.*?)```", recipes, re.S)
        self.assertIsNotNone(shown, "RECIPES.md shows no run of the recipe with its output")
        cmd, output = shown.group(1).split(), shown.group(2)
        work = path("docs")
        os.makedirs(work, exist_ok=True)
        for d in ("kinematics", "docs", "datasets", "models"):
            if not os.path.exists(os.path.join(work, d)):
                os.symlink(os.path.join(ROOT, d), os.path.join(work, d))
        sample = re.search(r"^\$ tandem (-q sample sca .* -o rows)$", recipes, re.M)
        self.assertIsNotNone(sample, "RECIPES.md shows no `tandem -q sample sca ... -o rows`")
        subprocess.run([TANDEM, *sample.group(1).split(), "--force"], cwd=work, check=True)
        r = subprocess.run([sys.executable, *cmd[1:]], cwd=work, capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(r.stdout, output)


if __name__ == "__main__":
    unittest.main()
