//! `tandem sample workspace`, `train gmm`, `query workspace` and `workspace export` end
//! to end: a small grid, K = 1..4, reload, thread-count independence, readMatrix
//! export, and bad input refused with one line and exit code 2.

use crate::common;
use crate::common::s;

use std::path::{Path, PathBuf};
use std::process::Output;

use tandem::dataset::load_points;
use tandem::model::{read_matrix, Model, ModelFile, ModelKind, WORKSPACE_FILES};

/// Every model file of this test is written at a fixed creation time.
fn tandem(args: &[&str]) -> Output {
    common::tandem_with_env(args, &[("SOURCE_DATE_EPOCH", "1700000000")])
}

fn ok(args: &[&str]) -> Output {
    let out = tandem(args);
    assert!(
        out.status.success(),
        "tandem {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&ok(args).stdout).expect("JSON output")
}

fn fails_with_one_line(args: &[&str], needle: &str) {
    let out = tandem(args);
    assert_eq!(out.status.code(), Some(2), "tandem {args:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(needle), "`{needle}` in {err}");
}

const SETUP: &str = "kinematics/dual-iiwa.toml";

fn sample(dir: &Path, threads: &str) -> PathBuf {
    let out = dir.join(format!("ws-{threads}"));
    ok(&[
        "--threads",
        threads,
        "-q",
        "sample",
        "workspace",
        SETUP,
        "--arm",
        "right",
        "--values-per-joint",
        "5",
        "-o",
        s(&out),
    ]);
    out
}

fn train(data: &Path, model: &Path, threads: &str) -> serde_json::Value {
    json(&[
        "--threads",
        threads,
        "train",
        "gmm",
        s(data),
        "-o",
        s(model),
        "--k",
        "1..4",
        "--restarts",
        "2",
        "--seed",
        "7",
        "--json",
    ])
}

#[test]
fn sample_train_query_export() {
    let tmp = tempfile::tempdir().unwrap();
    let data = sample(tmp.path(), "1");

    // Dataset: 5^6 configurations, points in the base frame above z = 0.17.
    let loaded = load_points(&data).unwrap();
    let meta = loaded.meta.as_ref().unwrap();
    assert_eq!(meta.configurations, 5u64.pow(6));
    assert_eq!(meta.rows as usize, loaded.points.nrows());
    assert_eq!(meta.rows + meta.rejected, meta.configurations);
    assert!(meta.rows > 100 && meta.rejected > 0);
    assert_eq!(meta.frame, "base");
    assert_eq!(meta.grid.len(), 7);
    assert_eq!(meta.grid[6], vec![0.0]);
    assert!(loaded.points.column(2).iter().all(|z| *z > 0.17));
    // The right arm's base is at z = 0.144 in the world: base-frame points reach below
    // world-frame z = 0.17 + 0.144 (i.e. the base offset was not applied).
    assert!(loaded.points.column(2).iter().any(|z| *z < 0.17 + 0.144));
    // `dataset info` reads SCA datasets; a workspace set is named as such (it used to be
    // refused as an unknown field `robot`).
    fails_with_one_line(
        &["dataset", "info", s(&data)],
        "a tandem-workspace-dataset dataset: expected a tandem-sca-dataset one",
    );
    // The same grid on two threads: byte-identical files.
    let data2 = sample(tmp.path(), "2");
    for f in ["points.npy", "meta.json"] {
        assert_eq!(
            std::fs::read(data.join(f)).unwrap(),
            std::fs::read(data2.join(f)).unwrap(),
            "{f}"
        );
    }
    // Existing output refused without --force.
    fails_with_one_line(
        &[
            "sample",
            "workspace",
            SETUP,
            "--arm",
            "1",
            "--values-per-joint",
            "3",
            "-o",
            s(&data),
        ],
        "exists",
    );

    // Train K = 1..4, twice on different thread counts: identical bytes.
    let model = tmp.path().join("right.tndm");
    let report = train(&data, &model, "1");
    let model2 = tmp.path().join("right-2.tndm");
    let report2 = train(&data, &model2, "2");
    assert_eq!(
        std::fs::read(&model).unwrap(),
        std::fs::read(&model2).unwrap()
    );
    assert_eq!(report["rows"].as_array().unwrap().len(), 4);
    assert_eq!(report["selected_k"], report2["selected_k"]);
    let k = report["selected_k"].as_u64().unwrap() as usize;
    assert!((1..=4).contains(&k));

    // Reload: the table is in the metadata, the threshold agrees with the report.
    let file = ModelFile::load_kind(&model, ModelKind::WorkspaceGmm).unwrap();
    let Model::WorkspaceGmm(ws) = &file.model else {
        panic!("not a workspace GMM")
    };
    assert_eq!(ws.gmm().n_components(), k);
    assert_eq!(ws.threshold(), report["threshold"]["pdf"].as_f64().unwrap());
    let table: serde_json::Value =
        serde_json::from_str(file.meta.param("selection").unwrap()).unwrap();
    assert_eq!(table.as_array().unwrap().len(), 4);
    assert_eq!(file.meta.param("arm"), Some("right"));
    assert_eq!(file.meta.dataset_hash, format!("sha256:{}", loaded.sha256));
    // 99% of the training points at or above the threshold.
    let above = loaded
        .points
        .rows()
        .into_iter()
        .filter(|p| ws.is_feasible(p.as_slice().unwrap()).unwrap())
        .count();
    assert!(above as f64 >= 0.99 * loaded.points.nrows() as f64);

    // Query: far away is infeasible; a training point's pdf is reported.
    let far = json(&[
        "query",
        "workspace",
        s(&model),
        "--point",
        "5,5,5",
        "--json",
    ]);
    assert_eq!(far["arms"][0]["feasible"], false);
    assert_eq!(far["joint"]["feasible"], false);
    let p = loaded.points.row(loaded.points.nrows() / 2).to_vec();
    let text = format!("{},{},{}", p[0], p[1], p[2]);
    let near = json(&["query", "workspace", s(&model), "--point", &text, "--json"]);
    let pdf = near["arms"][0]["pdf"].as_f64().unwrap();
    approx::assert_relative_eq!(pdf, ws.pdf(&p).unwrap(), max_relative = 1e-12);
    assert!(pdf > 0.0);
    // Two arms with bases: the point is taken relative to each base.
    let world = format!("{},{},{}", p[0] + 1.0, p[1] - 2.0, p[2] + 0.5);
    let two = json(&[
        "query",
        "workspace",
        s(&model),
        s(&model),
        "--point",
        &world,
        "--base",
        "1,-2,0.5",
        "--base",
        "1,-2,0.5",
        "--json",
    ]);
    let pdf2 = two["arms"][1]["pdf"].as_f64().unwrap();
    approx::assert_relative_eq!(pdf2, pdf, max_relative = 1e-9);
    approx::assert_relative_eq!(
        two["joint"]["log_pdf_product"].as_f64().unwrap(),
        2.0 * pdf.ln(),
        max_relative = 1e-9
    );
    approx::assert_relative_eq!(
        two["joint"]["log_threshold_product"].as_f64().unwrap(),
        2.0 * ws.threshold().ln(),
        max_relative = 1e-12
    );
    let text_out =
        String::from_utf8(ok(&["query", "workspace", s(&model), "--point", "5,5,5"]).stdout)
            .unwrap();
    assert!(text_out.contains("infeasible"), "{text_out}");

    // Export: the four readMatrix files, read back with the strict parser.
    let exp = tmp.path().join("export");
    ok(&["workspace", "export", s(&model), "-o", s(&exp)]);
    let m: Vec<_> = WORKSPACE_FILES
        .iter()
        .map(|f| read_matrix(&exp.join(f)).unwrap())
        .collect();
    assert_eq!(m[0].dim(), (1, k));
    assert_eq!(m[1].dim(), (3, k));
    assert_eq!(m[2].dim(), (3 * k, 3));
    assert_eq!(m[3].dim(), (1, 1));
    approx::assert_relative_eq!(m[3][[0, 0]], ws.threshold(), max_relative = 1e-12);
    approx::assert_relative_eq!(m[0].sum(), 1.0, epsilon = 1e-9);
    for c in 0..k {
        for d in 0..3 {
            approx::assert_relative_eq!(
                m[1][[d, c]],
                ws.gmm().mean(c).unwrap()[d],
                max_relative = 1e-12
            );
        }
    }
    fails_with_one_line(&["workspace", "export", s(&model), "-o", s(&exp)], "exists");
    ok(&["workspace", "export", s(&model), "-o", s(&exp), "--force"]);

    // Bad input: inverted K range, existing model without --force.
    fails_with_one_line(
        &[
            "train",
            "gmm",
            s(&data),
            "-o",
            s(&tmp.path().join("x.tndm")),
            "--k",
            "5..2",
        ],
        "--k",
    );
    fails_with_one_line(
        &["train", "gmm", s(&data), "-o", s(&model), "--k", "1..2"],
        "exists",
    );
    fails_with_one_line(
        &["query", "workspace", s(&model), "--point", "1,2"],
        "--point",
    );
    fails_with_one_line(
        &[
            "query",
            "workspace",
            s(&model),
            "--point",
            "1,2,3",
            "--base",
            "0,0,0",
            "--base",
            "0,0,0",
        ],
        "--base",
    );
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    fails_with_one_line(
        &[
            "sample",
            "workspace",
            SETUP,
            "--arm",
            "middle",
            "-o",
            s(&tmp.path().join("ws")),
        ],
        "arm `middle`",
    );
    fails_with_one_line(
        &[
            "sample",
            "workspace",
            SETUP,
            "--arm",
            "left",
            "--values-per-joint",
            "0",
            "-o",
            s(&tmp.path().join("ws")),
        ],
        "values per joint",
    );
    let missing = tmp.path().join("missing.tndm");
    fails_with_one_line(
        &["query", "workspace", s(&missing), "--point", "0,0,0.5"],
        "missing.tndm",
    );
    fails_with_one_line(
        &[
            "workspace",
            "export",
            s(&missing),
            "-o",
            s(&tmp.path().join("e")),
        ],
        "missing.tndm",
    );
    fails_with_one_line(
        &[
            "train",
            "gmm",
            s(&tmp.path().join("nodata")),
            "-o",
            s(&tmp.path().join("m.tndm")),
        ],
        "nodata",
    );
    // Initial centres: their count must be the one K, their columns the data's.
    let data = sample(tmp.path(), "1");
    let centres = tmp.path().join("centres.npy");
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
    let pad = 128 - 10 - header.len() - 1;
    npy.extend_from_slice(&((header.len() + pad + 1) as u16).to_le_bytes());
    npy.extend_from_slice(header.as_bytes());
    npy.extend(std::iter::repeat_n(b' ', pad));
    npy.push(b'\n');
    for v in [0.1f64, 0.0, 0.5, -0.1, 0.2, 0.6] {
        npy.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(&centres, npy).unwrap();
    let model = tmp.path().join("c.tndm");
    let args = |k: &'static str| {
        vec![
            "train",
            "gmm",
            s(&data),
            "-o",
            s(&model),
            "--k",
            k,
            "--init-centres",
            s(&centres),
        ]
    };
    fails_with_one_line(&args("1..3"), "expected --k 2");
    let out = tandem(&[args("2"), vec!["--json"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `--reuse-fit`: the two arms of the default setup have byte-identical workspace points
/// (same robot and grid, base frame), so the second arm's model takes the first's fit;
/// the result equals a fresh fit except for the record of the reuse. A different
/// parameter or other points mean a fit, and a note saying why.
#[test]
fn reuse_fit_equals_a_fresh_fit_and_only_when_everything_matches() {
    let tmp = tempfile::tempdir().unwrap();
    let data = |arm: &str, values: &str| {
        let out = tmp.path().join(format!("ws-{arm}-{values}"));
        ok(&[
            "-q",
            "sample",
            "workspace",
            SETUP,
            "--arm",
            arm,
            "--values-per-joint",
            values,
            "-o",
            s(&out),
        ]);
        out
    };
    let (left, right, other) = (data("left", "5"), data("right", "5"), data("right", "4"));
    let fit = |d: &Path, name: &str, extra: &[&str]| {
        let model = tmp.path().join(name);
        let mut args = vec![
            "train",
            "gmm",
            s(d),
            "-o",
            s(&model),
            "--k",
            "1..3",
            "--restarts",
            "2",
            "--seed",
            "7",
        ];
        args.extend(extra);
        (
            String::from_utf8_lossy(&ok(&args).stdout).into_owned(),
            model,
        )
    };
    let (_, left_model) = fit(&left, "left.tndm", &[]);
    let (_, fresh) = fit(&right, "fresh.tndm", &[]);
    let (said, reused) = fit(&right, "reused.tndm", &["--reuse-fit", s(&left_model)]);
    assert!(said.contains("reused the fit of"), "{said}");
    let (a, b) = (
        ModelFile::load(&fresh).unwrap(),
        ModelFile::load(&reused).unwrap(),
    );
    assert_eq!(a.model, b.model);
    let without_reuse: Vec<_> = b
        .meta
        .params
        .iter()
        .filter(|(k, _)| k != "reused_fit")
        .cloned()
        .collect();
    assert_eq!(a.meta.params, without_reuse);
    assert_eq!(a.meta.dataset_hash, b.meta.dataset_hash);
    assert!(b.meta.param("reused_fit").unwrap().contains("left.tndm"));
    assert_eq!(b.meta.param("arm"), Some("right"));

    // Another regulariser, or other points: fitted, with the reason.
    let (said, _) = fit(
        &right,
        "reg.tndm",
        &["--reuse-fit", s(&left_model), "--reg", "0.002"],
    );
    assert!(
        said.contains("not reusing") && said.contains("its reg is 0.001, not 0.002"),
        "{said}"
    );
    let (said, _) = fit(&other, "other.tndm", &["--reuse-fit", s(&left_model)]);
    assert!(
        said.contains("not reusing") && said.contains("other data"),
        "{said}"
    );
    // Not a workspace model: an input error.
    fails_with_one_line(
        &[
            "train",
            "gmm",
            s(&right),
            "-o",
            s(&tmp.path().join("x.tndm")),
            "--reuse-fit",
            s(&tmp.path().join("missing.tndm")),
        ],
        "--reuse-fit",
    );
}

/// Points of a workspace dataset, each as the bits of its three coordinates.
fn point_bits(dir: &Path) -> Vec<[u64; 3]> {
    let p = load_points(dir).unwrap().points;
    p.rows()
        .into_iter()
        .map(|r| [r[0].to_bits(), r[1].to_bits(), r[2].to_bits()])
        .collect()
}

#[test]
fn joints_that_never_move_the_point_get_one_value_and_random_sets_are_off_the_grid() {
    let t = tempfile::tempdir().unwrap();
    let values = |setup: &str, arm: &str, out: &Path| -> Vec<u64> {
        let v = json(&[
            "sample",
            "workspace",
            setup,
            "--arm",
            arm,
            "--values-per-joint",
            "5",
            "-o",
            s(out),
            "--json",
        ]);
        v["values_per_joint"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_u64().unwrap())
            .collect()
    };
    // Fender's arms end at the wrist centre: q5..q7 do not move it. The iiwa 7 of the
    // default setup ends at its flange, which q5 and q6 move.
    let wrist = t.path().join("wrist");
    assert_eq!(
        values("kinematics/fender.toml", "iiwa7", &wrist),
        [5, 5, 5, 5, 1, 1, 1]
    );
    let flange = t.path().join("flange");
    assert_eq!(values(SETUP, "left", &flange), [5, 5, 5, 5, 5, 5, 1]);

    // Random draws: the same bytes at any thread count, another seed other points, and
    // not one of them a grid point.
    let draw = |threads: &str, seed: &str| -> PathBuf {
        let out = t.path().join(format!("random-{threads}-{seed}"));
        ok(&[
            "--threads",
            threads,
            "-q",
            "sample",
            "workspace",
            SETUP,
            "--arm",
            "left",
            "--random",
            "5000",
            "--seed",
            seed,
            "-o",
            s(&out),
        ]);
        out
    };
    let (one, two, other) = (draw("1", "3"), draw("2", "3"), draw("1", "4"));
    let read = |d: &Path| std::fs::read(d.join("points.npy")).unwrap();
    assert_eq!(read(&one), read(&two), "random draws depend on threads");
    assert_ne!(read(&one), read(&other), "the seed changes nothing");
    let drawn = point_bits(&one);
    assert!(drawn.len() > 3000, "{} of 5000 draws kept", drawn.len());
    let grid: std::collections::HashSet<[u64; 3]> = point_bits(&flange).into_iter().collect();
    assert!(
        drawn.iter().all(|p| !grid.contains(p)),
        "a random point is a grid point"
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(one.join("meta.json")).unwrap()).unwrap();
    assert_eq!(
        meta["params"]["random"],
        serde_json::json!({"count": 5000, "seed": 3})
    );

    fails_with_one_line(
        &[
            "sample",
            "workspace",
            SETUP,
            "--arm",
            "left",
            "--random",
            "0",
            "-o",
            s(&t.path().join("zero")),
        ],
        "random configurations: expected at least 1",
    );
}
