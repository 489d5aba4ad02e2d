//! `tandem verify sca`: input errors (exit 2, one line), the gate (exit 1 when spheres
//! overlap), JSON, markdown and SVG reports.

use crate::common;
use crate::common::{assert_input_error, s, tandem};

use std::path::Path;

use tandem::model::{Model, ModelFile, ModelMeta, RbfBoundary};

fn save(path: &Path, b: RbfBoundary) {
    ModelFile::new(ModelMeta::now(), Model::Boundary(b))
        .save(path, true)
        .unwrap();
}

/// A boundary that calls everything free (Gamma = 10, zero gradient): the constraint
/// never binds, so the scenarios collide as without it.
fn free_everywhere(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("free.tndm");
    save(
        &p,
        RbfBoundary::new(36, 0.5, 10.0, vec![0.0; 36], vec![0.0]).unwrap(),
    );
    p
}

#[test]
fn input_errors_exit_2_with_one_line() {
    let d = tempfile::tempdir().unwrap();
    let wrong_dim = d.path().join("dim30.tndm");
    save(
        &wrong_dim,
        RbfBoundary::new(30, 0.5, 0.0, vec![0.0; 30], vec![1.0]).unwrap(),
    );
    let out = tandem(&["verify", "sca", "kinematics/dual-iiwa.toml", s(&wrong_dim)]);
    assert_input_error(&out, &["dim30.tndm", "30 features", "36"]);

    let free = free_everywhere(d.path());
    let out = tandem(&[
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        s(&free),
        s(&free),
    ]);
    assert_input_error(&out, &["1 arm pair", "2 model"]);

    let missing = d.path().join("missing.tndm");
    let out = tandem(&["verify", "sca", "kinematics/dual-iiwa.toml", s(&missing)]);
    assert_input_error(&out, &["missing.tndm"]);

    let out = tandem(&[
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        s(&free),
        "--duration",
        "0",
    ]);
    assert_input_error(&out, &["duration"]);

    let out = tandem(&["verify", "sca", "kinematics/nope.toml", s(&free)]);
    assert_input_error(&out, &["nope.toml"]);

    // An existing report is refused before the run, unless --force.
    let md = d.path().join("report.md");
    std::fs::write(&md, "keep").unwrap();
    let out = tandem(&[
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        s(&free),
        "--markdown",
        s(&md),
    ]);
    assert_input_error(&out, &["report.md", "--force"]);
    assert_eq!(std::fs::read_to_string(&md).unwrap(), "keep");
}

#[test]
fn collisions_fail_the_gate_with_reports() {
    let d = tempfile::tempdir().unwrap();
    let free = free_everywhere(d.path());
    let (md, plots, json) = (
        d.path().join("r.md"),
        d.path().join("plots"),
        d.path().join("r.json"),
    );
    // Fig. 14 and one random scenario, 4 s each, with the free-everywhere boundary.
    let verify = |extra: &[&str]| {
        let mut a = vec![
            "verify",
            "sca",
            "kinematics/dual-iiwa.toml",
            s(&free),
            "--scenarios",
            "1",
            "--seed",
            "3",
            "--duration",
            "4",
        ];
        a.extend_from_slice(extra);
        tandem(&a)
    };
    let out = verify(&[
        "-q",
        "--markdown",
        s(&md),
        "--plots",
        s(&plots),
        "--json",
        s(&json),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("gate failed: spheres overlapped in 2 of 2 scenarios"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "-q prints nothing");

    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let summary = &v["summary"];
    assert_eq!(summary["scenarios"], 2);
    assert_eq!(summary["failures"], 2);
    assert_eq!(summary["unconstrained_collisions"], 2);
    assert_eq!(summary["gamma_constraint"], true);
    assert_eq!(v["params"]["seed"], 3);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results[0]["scenario"]["name"], "fig14");
    assert_eq!(results[1]["scenario"]["name"], "random-0000");
    assert!(results[1]["run"]["min_distance"].as_f64().unwrap() < 0.0);
    // Gamma is 10 everywhere: the monitor saw it.
    assert_eq!(results[1]["run"]["min_gamma"].as_f64().unwrap(), 10.0);

    let text = std::fs::read_to_string(&md).unwrap();
    assert!(
        text.contains("**FAIL**") && text.contains("fig14 (FAIL)"),
        "{text}"
    );
    for name in [
        "distance.svg",
        "gamma.svg",
        "fig14-distance.svg",
        "fig14-gamma.svg",
    ] {
        let svg = std::fs::read_to_string(plots.join(name)).unwrap();
        roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(text.contains(name), "{name} not linked");
    }

    // The gate's threshold: two failed scenarios pass `--max-failures 2`, not 1.
    let gate = |n: &str| verify(&["-q", "--max-failures", n]);
    let out = gate("2");
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the gate allows 2"));
    assert_eq!(gate("1").status.code(), Some(1));

    // --no-gamma on the same scenarios, JSON on stdout.
    let out = verify(&["--no-gamma", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let w: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(w["summary"]["gamma_constraint"], false);
    assert_eq!(w["summary"]["failures"], 2);
    assert_eq!(w["results"][1]["scenario"], v["results"][1]["scenario"]);
}

#[test]
fn exact_boundary_keeps_the_arms_apart_and_excludes_models() {
    let out = tandem(&[
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--exact-boundary",
        "--scenarios",
        "2",
        "--seed",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["summary"]["scenarios"], 3);
    assert_eq!(v["summary"]["failures"], 0);
    assert_eq!(v["summary"]["unconstrained_collisions"], 3);
    // Gamma +1 at 0.3 m, held at 2: the spheres stay well apart.
    assert!(v["summary"]["min_distance"].as_f64().unwrap() > 0.05, "{v}");

    let d = tempfile::tempdir().unwrap();
    let free = free_everywhere(d.path());
    for args in [
        vec!["verify", "sca", "kinematics/dual-iiwa.toml"],
        vec![
            "verify",
            "sca",
            "kinematics/dual-iiwa.toml",
            s(&free),
            "--exact-boundary",
        ],
    ] {
        let out = tandem(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
    }
}

/// The Fig. 14 case belongs to the default placement: on a cell where driving the arms
/// to its targets does not make them collide, it is left out (and said so) instead of
/// counting as a passed scenario; with nothing else to verify the command refuses.
#[test]
fn a_fig14_case_that_does_not_apply_is_not_counted() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(common::root().join("kinematics/dual-iiwa.toml"))
        .unwrap()
        .replace("-1.3, 0.144383", "-3.0, 0.144383")
        .replace(
            "{ axis = \"y\", min = -1.4 }",
            "{ axis = \"y\", min = -3.1 }",
        );
    let far = d.path().join("far.toml");
    std::fs::write(&far, text).unwrap();
    std::fs::copy(
        common::root().join("kinematics/iiwa7.toml"),
        d.path().join("iiwa7.toml"),
    )
    .unwrap();
    let out = tandem(&[
        "verify",
        "sca",
        s(&far),
        "--exact-boundary",
        "--scenarios",
        "0",
    ]);
    assert_input_error(
        &out,
        &["no scenario left to verify", "fig14", "default placement"],
    );
    // On the default placement the case collides unconstrained and counts.
    let out = tandem(&[
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--exact-boundary",
        "--scenarios",
        "0",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["summary"]["scenarios"], 1, "{}", v["summary"]);
    assert_eq!(v["summary"]["excluded"], serde_json::json!([]));
}
