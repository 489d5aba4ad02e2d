//! Model commands through the binary: fit lpvds, model info, export, import svmgrad,
//! check svmgrad-data, and bad input (exit 2, one line naming the file).

use crate::common::tandem;

use std::path::{Path, PathBuf};
use std::process::Output;

use ndarray::arr2;
use tandem::model::{
    parse_matrix, read_matrix, read_svmgrad, write_svmgrad, write_svmgrad_test_data, Model,
    ModelFile, ModelKind, RbfBoundary, SvmGradTestData, LPVDS_FILES,
};

fn ok(out: &Output) -> String {
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn assert_input_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from: {err}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn fit(dir: &Path, order: &str) -> PathBuf {
    let out = dir.join(format!("ds{order}.tndm"));
    let stdout = ok(&tandem(&[
        "fit",
        "lpvds",
        "datasets/demos/synthetic-2d",
        "-o",
        s(&out),
        "--order",
        order,
        "--k",
        "2",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["saved"], true);
    assert_eq!(v["k"], 2);
    assert!(v["certificate"].as_f64().unwrap() < 0.0);
    assert!(v["rmse"].as_f64().unwrap().is_finite());
    out
}

#[test]
fn fit_first_order_then_info_and_exports() {
    let dir = tempfile::tempdir().unwrap();
    let model = fit(dir.path(), "1");
    let file = ModelFile::load_kind(&model, ModelKind::LpvDs).unwrap();
    let Model::LpvDs(m) = &file.model else {
        panic!()
    };
    assert_eq!(m.order(), 1);
    assert!(m.is_certified());

    let info = ok(&tandem(&["model", "info", s(&model)]));
    assert!(info.contains("kind: LPV-DS"), "{info}");
    assert!(info.contains("certified: true"), "{info}");
    let info: serde_json::Value =
        serde_json::from_str(&ok(&tandem(&["model", "info", s(&model), "--json"]))).unwrap();
    assert_eq!(info["count"], 2);
    assert_eq!(info["details"]["order"], "1");

    let yaml = dir.path().join("ds.yml");
    ok(&tandem(&[
        "export",
        s(&model),
        "--format",
        "lpvds-yaml",
        "-o",
        s(&yaml),
    ]));
    let text = std::fs::read_to_string(&yaml).unwrap();
    assert!(text.contains("K: 2.0") && text.contains("M: 2.0"), "{text}");
    assert!(text.contains("x0_all: ["), "{text}");

    let mats = dir.path().join("ds-mats");
    ok(&tandem(&[
        "export",
        s(&model),
        "--format",
        "multiarm-ds",
        "-o",
        s(&mats),
    ]));
    for name in LPVDS_FILES {
        read_matrix(&mats.join(name)).unwrap();
    }
    let a = read_matrix(&mats.join("A.txt")).unwrap();
    assert_eq!(a.dim(), (4, 2));
    let a_text = std::fs::read_to_string(mats.join("A.txt")).unwrap();
    assert_eq!(parse_matrix(&a_text, &mats).unwrap(), a);
    // No overwrite without --force.
    let again = tandem(&[
        "export",
        s(&model),
        "--format",
        "multiarm-ds",
        "-o",
        s(&mats),
    ]);
    assert_eq!(again.status.code(), Some(2));

    let json = dir.path().join("ds.json");
    ok(&tandem(&[
        "export",
        s(&model),
        "--format",
        "json",
        "-o",
        s(&json),
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["kind"], "LPV-DS");
    assert_eq!(v["model"]["order"], 1);
    assert!(v["model"]["certificate"].as_f64().unwrap() < 0.0);

    // A format that does not fit the kind.
    let out = tandem(&[
        "export",
        s(&model),
        "--format",
        "svmgrad",
        "-o",
        s(&dir.path().join("x.svm")),
    ]);
    assert_input_error(&out, &["svmgrad", "LPV-DS", s(&model)]);
}

#[test]
fn fit_second_order_keeps_order_and_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let model = fit(dir.path(), "2");
    let file = ModelFile::load(&model).unwrap();
    let Model::LpvDs(m) = &file.model else {
        panic!()
    };
    assert_eq!(m.order(), 2);
    assert_eq!(m.state_dim(), 4);
    assert!(m.is_certified());
    let l = m.lyapunov().unwrap();
    assert_eq!(l.p.len(), 16);
    assert_eq!(l.eps, 1e-4);
    let info = ok(&tandem(&["model", "info", s(&model)]));
    assert!(info.contains("order: 2"), "{info}");
    let json = dir.path().join("ds2.json");
    ok(&tandem(&[
        "export",
        s(&model),
        "--format",
        "json",
        "-o",
        s(&json),
    ]));
    // The first-order consumers refuse a second-order model.
    let out = tandem(&[
        "export",
        s(&model),
        "--format",
        "lpvds-yaml",
        "-o",
        s(&dir.path().join("ds2.yml")),
    ]);
    assert_input_error(&out, &["second-order"]);
    let out = tandem(&[
        "export",
        s(&model),
        "--format",
        "multiarm-ds",
        "-o",
        s(&dir.path().join("m2")),
    ]);
    assert_input_error(&out, &["second-order"]);
}

fn small_boundary() -> RbfBoundary {
    RbfBoundary::new(
        3,
        0.6,
        0.25,
        vec![0.0, 1.0, 2.0, 0.5, -0.5, 0.125, 1.0, 1.0, -1.0],
        vec![1.5, -2.0, 0.75],
    )
    .unwrap()
}

#[test]
fn svmgrad_round_trip_and_check() {
    let dir = tempfile::tempdir().unwrap();
    let b = small_boundary();
    let original = dir.path().join("gamma.txt");
    write_svmgrad(&original, &b, false).unwrap();
    let model = dir.path().join("gamma.tndm");
    ok(&tandem(&[
        "import",
        "svmgrad",
        s(&original),
        "-o",
        s(&model),
    ]));
    let back = dir.path().join("back.txt");
    ok(&tandem(&[
        "export",
        s(&model),
        "--format",
        "svmgrad",
        "-o",
        s(&back),
    ]));
    assert_eq!(
        std::fs::read(&original).unwrap(),
        std::fs::read(&back).unwrap()
    );
    assert_eq!(read_svmgrad(&back, Some(3)).unwrap(), b);

    let x = arr2(&[
        [0.1, 0.2, 0.3],
        [1.0, -1.0, 0.5],
        [0.0, 1.0, 2.0],
        [2.0, 2.0, 2.0],
    ]);
    let t = SvmGradTestData::from_boundary(&b, x.view(), &[1.0, -1.0, 1.0, -1.0]).unwrap();
    let data = dir.path().join("test.txt");
    write_svmgrad_test_data(&data, &t, false).unwrap();
    let v: serde_json::Value = serde_json::from_str(&ok(&tandem(&[
        "check",
        "svmgrad-data",
        s(&model),
        s(&data),
        "--json",
    ])))
    .unwrap();
    assert_eq!(v["samples"], 4);
    assert!(v["max_gamma_diff"].as_f64().unwrap() < 1e-12);
    assert!(v["max_gradient_diff"].as_f64().unwrap() < 1e-12);
    let text = ok(&tandem(&["check", "svmgrad-data", s(&model), s(&data)]));
    assert!(text.contains("4 samples"), "{text}");

    // A boundary does not fit multiarm-ds or lpvds-yaml.
    for f in ["multiarm-ds", "lpvds-yaml"] {
        let out = tandem(&[
            "export",
            s(&model),
            "--format",
            f,
            "-o",
            s(&dir.path().join("x")),
        ]);
        assert_input_error(&out, &[f, "boundary"]);
    }
}

#[test]
fn corrupt_model_is_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("gamma.tndm");
    let file = ModelFile::new(
        tandem::model::ModelMeta::now(),
        Model::Boundary(small_boundary()),
    );
    file.save(&model, false).unwrap();
    let mut bytes = std::fs::read(&model).unwrap();
    bytes[20] ^= 0x40;
    std::fs::write(&model, &bytes).unwrap();
    assert_input_error(&tandem(&["model", "info", s(&model)]), &[s(&model)]);
    assert_input_error(
        &tandem(&[
            "export",
            s(&model),
            "--format",
            "json",
            "-o",
            s(&dir.path().join("x.json")),
        ]),
        &[s(&model)],
    );
}

#[test]
fn bad_fit_arguments_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.tndm");
    let r = tandem(&[
        "fit",
        "lpvds",
        "datasets/demos/synthetic-2d",
        "-o",
        s(&out),
        "--order",
        "3",
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(!out.exists());
    let r = tandem(&[
        "fit",
        "lpvds",
        "datasets/demos/synthetic-2d",
        "-o",
        s(&out),
        "--k",
        "zero",
    ]);
    assert_input_error(&r, &["--k"]);
    let r = tandem(&[
        "fit",
        "lpvds",
        "datasets/demos/synthetic-2d",
        "-o",
        s(&out),
        "--order",
        "2",
        "--constraint",
        "o1",
    ]);
    assert_input_error(&r, &["constraint"]);
    let missing = dir.path().join("nothing-here");
    let r = tandem(&["fit", "lpvds", s(&missing), "-o", s(&out)]);
    assert_input_error(&r, &["nothing-here"]);
}
