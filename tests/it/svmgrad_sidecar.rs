//! The SVMGrad export's sidecar (`FILE.arms.toml`): which arm's sphere centres are which
//! features; written next to the unchanged SVMGrad text, read back by `import svmgrad`.

use crate::common::{self, assert_input_error, s, tandem};

const MODEL: &str = "models/dual-iiwa/boundary.tndm";

#[test]
fn export_writes_the_sidecar_and_import_records_the_arms() {
    let tmp = tempfile::tempdir().unwrap();
    let txt = tmp.path().join("b.txt");
    let out = common::ok(&[
        "export",
        MODEL,
        "--format",
        "svmgrad",
        "-o",
        s(&txt),
        "--setup",
        "kinematics/dual-iiwa.toml",
    ]);
    let line = String::from_utf8(out.stdout).unwrap();
    assert!(
        line.contains("arms left (features 1..18), right (19..36)"),
        "{line}"
    );
    // The SVMGrad bytes are those of an export without the sidecar (the C++ reader's).
    let plain = tmp.path().join("plain.txt");
    common::ok(&[
        "-q",
        "export",
        MODEL,
        "--format",
        "svmgrad",
        "-o",
        s(&plain),
    ]);
    assert_eq!(std::fs::read(&txt).unwrap(), std::fs::read(&plain).unwrap());
    let sidecar = tmp.path().join("b.txt.arms.toml");
    let text = std::fs::read_to_string(&sidecar).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    assert_eq!(v["setup"].as_str(), Some("dual-iiwa"));
    assert_eq!(v["arm"][0]["name"].as_str(), Some("left"));
    assert_eq!(
        v["arm"][1]["features"].as_array().unwrap()[0].as_integer(),
        Some(19)
    );
    assert_eq!(v["units"].as_str(), Some("m"));

    let native = tmp.path().join("b.tndm");
    let out = common::ok(&["import", "svmgrad", s(&txt), "-o", s(&native)]);
    let line = String::from_utf8(out.stdout).unwrap();
    assert!(
        line.contains("(arms left (features 1..18), right (19..36) of dual-iiwa)"),
        "{line}"
    );
    let info = common::ok(&["model", "info", s(&native)]);
    let info = String::from_utf8(info.stdout).unwrap();
    assert!(info.contains("param arms: left,right"), "{info}");
    assert!(info.contains("param arm_spheres: 6,6"), "{info}");
    // The setup's sha256 came along: verify sca accepts the import as this setup's.
    let shipped = tandem::model::ModelFile::load(&common::root().join(MODEL)).unwrap();
    let sha = shipped.meta.param("setup_sha256").unwrap();
    assert!(
        info.contains(&format!("param setup_sha256: {sha}")),
        "{info}"
    );
}

#[test]
fn an_existing_sidecar_is_not_replaced_and_the_model_not_written_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let txt = tmp.path().join("b.txt");
    std::fs::write(tmp.path().join("b.txt.arms.toml"), "mine\n").unwrap();
    let args = [
        "export",
        MODEL,
        "--format",
        "svmgrad",
        "-o",
        s(&txt),
        "--setup",
        "kinematics/dual-iiwa.toml",
    ];
    assert_input_error(&tandem(&args), &["b.txt.arms.toml"]);
    assert!(!txt.exists(), "the model without its sidecar");
    let mut forced = args.to_vec();
    forced.push("--force");
    common::ok(&forced);
    assert!(txt.exists());
}

#[test]
fn export_refuses_another_setup_and_a_missing_pair() {
    let tmp = tempfile::tempdir().unwrap();
    let txt = tmp.path().join("b.txt");
    let export = |setup: &str, pair: &str| {
        tandem(&[
            "export",
            MODEL,
            "--format",
            "svmgrad",
            "-o",
            s(&txt),
            "--setup",
            setup,
            "--pair",
            pair,
        ])
    };
    assert_input_error(
        &export("kinematics/ur5-panda.toml", "0"),
        &["boundary.tndm", "another setup", "ur5-panda.toml"],
    );
    assert_input_error(
        &export("kinematics/dual-iiwa.toml", "1"),
        &["dual-iiwa.toml", "pair", "no pair 1"],
    );
}

#[test]
fn a_malformed_sidecar_stops_the_import_with_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let txt = tmp.path().join("b.txt");
    common::ok(&[
        "-q",
        "export",
        MODEL,
        "--format",
        "svmgrad",
        "-o",
        s(&txt),
        "--setup",
        "kinematics/dual-iiwa.toml",
    ]);
    let sidecar = tmp.path().join("b.txt.arms.toml");
    let good = std::fs::read_to_string(&sidecar).unwrap();
    let native = tmp.path().join("b.tndm");
    let import = || tandem(&["import", "svmgrad", s(&txt), "-o", s(&native)]);
    std::fs::write(
        &sidecar,
        good.replace("features = [19, 36]", "features = [19, 35]"),
    )
    .unwrap();
    assert_input_error(
        &import(),
        &["b.txt.arms.toml", "arm[1].features", "expected [19, 36]"],
    );
    std::fs::write(&sidecar, good.replace("dim = 36", "dim = \"36\"")).unwrap();
    assert_input_error(&import(), &["b.txt.arms.toml: line 7"]);
    assert!(!native.exists());
}
