//! `tandem verify sca --targets FILE` (and `tandem run --verify-targets`): scenarios of
//! one's own, run besides (or with `--no-fig14 --scenarios 0`, instead of) the built-in
//! ones and reported by name; a malformed file is one line naming the file and line.

use crate::common::{assert_input_error, s, tandem};

/// Both arms from the Fig. 14 start, each to a point in front of its own base: far
/// apart, so the targets are reachable without the arms meeting.
const APART: &str = r#"[units]
angle = "deg"

[[scenario]]
name = "apart"
start.left = [0, -40, 0, 70, 0, 0, 0]
start.right = [0, -40, 0, 70, 0, 0, 0]
target.left = [0.6, 0.0, 0.6]
target.right = [0.6, -1.3, 0.75]
"#;

fn verify(targets: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--exact-boundary",
        "--scenarios",
        "0",
        "--no-fig14",
        "--duration",
        "3",
        "--targets",
        s(targets),
    ];
    args.extend(extra);
    tandem(&args)
}

#[test]
fn a_scenario_of_ones_own_runs_and_is_reported_by_name() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("cell.toml");
    std::fs::write(&file, APART).unwrap();
    let md = d.path().join("verify.md");
    let out = verify(&file, &["--json", "--markdown", s(&md)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 1);
    let r = &results[0];
    assert_eq!(r["scenario"]["name"], "apart");
    assert_eq!(r["scenario"]["kind"], "targets");
    assert_eq!(r["failed"], false);
    assert_eq!(r["run"]["reached"], true, "{}", r["run"]);
    // The start is the file's, in rad.
    let start = r["scenario"]["start"].as_array().unwrap();
    assert!((start[1].as_f64().unwrap() - (-40f64).to_radians()).abs() < 1e-12);
    let md = std::fs::read_to_string(&md).unwrap();
    assert!(md.contains("1 from --targets + 0 random"), "{md}");
    assert!(md.contains("| apart |"), "{md}");
    // The text table names it even when it is not among the worst (--worst 0).
    let out = verify(&file, &["--worst", "0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.lines().any(|l| l.starts_with("apart ")), "{text}");
}

#[test]
fn a_malformed_targets_file_is_one_line_and_exit_2() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("bad.toml");
    let check = |text: &str, needles: &[&str]| {
        std::fs::write(&file, text).unwrap();
        assert_input_error(&verify(&file, &[]), needles);
    };
    check(
        &APART.replace("target.right = [0.6, -1.3, 0.75]\n", ""),
        &["bad.toml:5:", "scenario \"apart\"", "expected target.right"],
    );
    check(
        &APART.replace(
            "start.right = [0, -40, 0, 70, 0, 0, 0]",
            "start.right = [0, -40, 0]",
        ),
        &[
            "bad.toml:7:",
            "start.right",
            "expected 7 joint values",
            "got 3",
        ],
    );
    check(
        &APART.replace("target.left = [0.6, 0.0, 0.6]", "target.left = [0.6, 0.0]"),
        &["bad.toml:8:"],
    );
    check(
        &APART.replace("start.left", "start.lfet"),
        &["bad.toml:", "start.lfet", "no such arm", "left, right"],
    );
    check(
        &APART.replace("angle = \"deg\"", "angle = \"grad\""),
        &["bad.toml:2:", "units.angle", "\"deg\" or \"rad\""],
    );
    check(
        &APART.replace(
            "0, -40, 0, 70, 0, 0, 0]\nstart.right",
            "0, -400, 0, 70, 0, 0, 0]\nstart.right",
        ),
        &["bad.toml:6:", "outside its limits"],
    );
    check(
        &APART.replace("[units]\nangle = \"deg\"\n", ""),
        &["bad.toml:", "missing field `units`"],
    );
    let missing = d.path().join("missing.toml");
    assert_input_error(&verify(&missing, &[]), &["missing.toml", "cannot read"]);
}

#[test]
fn run_records_the_targets_in_its_verify_stage() {
    use tandem::pipeline::plan::{RunOptions, RunPlan};
    let options = RunOptions {
        verify_targets: Some("cell.toml".into()),
        scenarios: Some(0),
        ..RunOptions::default()
    };
    let plan = RunPlan::new(&options);
    assert!(
        plan.verifies(),
        "one's own scenarios make a closed-loop stage"
    );
    let arms = ["left".to_string(), "right".to_string()];
    let names = plan.stage_names(&arms, &[String::new()]);
    assert!(names.iter().any(|n| n == "verify"));
    let json = serde_json::to_value(&plan).unwrap();
    assert_eq!(json["verify_targets"], "cell.toml");
    // The verify job's command line carries the file.
    let mut job = tandem::pipeline::VerifyJob::new("setup.toml", vec!["b.tndm".into()], 0);
    job.targets = Some("cell.toml".into());
    assert!(job.command().to_string().contains("--targets cell.toml"));
}
