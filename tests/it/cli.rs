//! The `tandem` binary end to end: fixtures through the CLI, and bad input giving one
//! line that names the file and field, exit code 2, never a panic.

use crate::common::{assert_input_error, ok, root, tandem};

use std::path::Path;
use std::process::Command;

fn iiwa7_text() -> String {
    std::fs::read_to_string(root().join("kinematics/iiwa7.toml")).unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn fk_json_matches_reference_fixture() {
    for (file, ee) in [
        ("kinematics/iiwa7.toml", [0.617098, 0.300144, 0.798402]),
        ("kinematics/iiwa14.toml", [0.626258, 0.302978, 0.835954]),
    ] {
        let out = tandem(&[
            "robot",
            "fk",
            file,
            "--q",
            "0.3,-0.5,0.2,1.0,-0.4,0.6,0.1",
            "--json",
        ]);
        assert!(out.status.success());
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let got: Vec<f64> = serde_json::from_value(v["end_effector"].clone()).unwrap();
        for k in 0..3 {
            assert!((got[k] - ee[k]).abs() < 1e-6, "{file}: {got:?}");
        }
        let points: Vec<[f64; 3]> = serde_json::from_value(v["points"].clone()).unwrap();
        assert_eq!(points.len(), 6);
        assert_eq!(points[5].to_vec(), got);
    }
    // The six points of the iiwa 7 (docs/REFERENCE-FACTS.md, 4 decimals).
    let out = tandem(&[
        "robot",
        "fk",
        "kinematics/iiwa7.toml",
        "--q",
        "0.3,-0.5,0.2,1.0,-0.4,0.6,0.1",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points: Vec<[f64; 3]> = serde_json::from_value(v["points"].clone()).unwrap();
    let want = [[0.0916, 0.0283, 0.5155], [0.3611, 0.1467, 0.7068]];
    for (p, w) in [points[2], points[4]].iter().zip(want) {
        for k in 0..3 {
            assert!((p[k] - w[k]).abs() < 5.1e-5);
        }
    }
}

#[test]
fn fk_in_degrees_equals_fk_in_radians() {
    let deg: Vec<String> = [0.3f64, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1]
        .iter()
        .map(|v| v.to_degrees().to_string())
        .collect();
    let a = tandem(&[
        "robot",
        "fk",
        "kinematics/iiwa7.toml",
        "--q",
        &deg.join(","),
        "--deg",
        "--json",
    ]);
    let b = tandem(&[
        "robot",
        "fk",
        "kinematics/iiwa7.toml",
        "--q",
        "0.3,-0.5,0.2,1.0,-0.4,0.6,0.1",
        "--json",
    ]);
    let (a, b): (serde_json::Value, serde_json::Value) = (
        serde_json::from_slice(&a.stdout).unwrap(),
        serde_json::from_slice(&b.stdout).unwrap(),
    );
    let (ea, eb): (Vec<f64>, Vec<f64>) = (
        serde_json::from_value(a["end_effector"].clone()).unwrap(),
        serde_json::from_value(b["end_effector"].clone()).unwrap(),
    );
    for k in 0..3 {
        assert!((ea[k] - eb[k]).abs() < 1e-12);
    }
}

/// `setup check` names the mesh-truth thresholds of a cell of URDF arms (here the default
/// cell with the derived iiwa 7 geometry: the sphere band less the radii sum) beside the
/// sphere rule, and leaves them out for DH arms, which have no geometry to judge by.
#[test]
fn setup_check_names_the_mesh_truth_of_urdf_cells() {
    let text = |args: &[&str]| String::from_utf8(ok(args).stdout).unwrap();
    let mesh = text(&["setup", "check", "kinematics/dual-iiwa-mesh.toml"]);
    assert!(
        mesh.contains(
            "mesh truth (--truth mesh): collided on contact, boundary band [0.1, 0.13] m of collision-geometry distance"
        ),
        "{mesh}"
    );
    // The same arm poses as the default cell: the same grid counts after the filters.
    assert!(
        mesh.contains("18x13x18x13x2x3x1  328536          133328"),
        "{mesh}"
    );
    let dh = text(&["setup", "check", "kinematics/dual-iiwa.toml"]);
    assert!(!dh.contains("mesh truth"), "{dh}");
}

#[test]
fn setup_check_counts_match_reference_section_8() {
    for (step, per_arm, pairs) in [("40", 9286u64, 86_229_796u64), ("30", 27_992, 783_552_064)] {
        let out = tandem(&[
            "setup",
            "check",
            "kinematics/dual-iiwa.toml",
            "--step",
            step,
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["arms"][0]["accepted"], per_arm);
        assert_eq!(v["arms"][1]["accepted"], per_arm);
        assert_eq!(v["pairs"][0]["brute_force_pairs"], pairs);
    }
    // The default 20 deg grid: 328,536 configurations per arm, 133,328 after filtering.
    let out = tandem(&["setup", "check", "kinematics/dual-iiwa.toml", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["arms"][0]["configurations"], 328_536);
    assert_eq!(v["arms"][0]["accepted"], 133_328);
    assert_eq!(v["pairs"][0]["brute_force_pairs"], 17_776_355_584u64);
}

/// `tandem run` on tiny budgets (a 40 deg grid, 30 basis vectors, a 3-value workspace
/// grid): every stage, its outputs, the skip-when-current logic and the failed-gate exit.
#[test]
fn run_makes_every_model_and_skips_current_stages() {
    let dir = tempfile::tempdir().unwrap();
    let out_arg = dir.path().join("run");
    // A private copy of the demonstrations, so the test can change one.
    let demos = dir.path().join("demos");
    std::fs::create_dir(&demos).unwrap();
    for e in std::fs::read_dir(root().join("datasets/demos/synthetic-2d")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, demos.join(p.file_name().unwrap())).unwrap();
    }
    let run = |gates: [&str; 2]| {
        let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args([
                "run",
                "--json",
                "--step",
                "40",
                "--max-per-label",
                "400",
                // 60, not fewer: the loose TPR gate below must sit clear of a toy
                // boundary's noise (30 basis vectors gave 48-53 % across CPSP versions).
                "--kmax",
                "60",
                "--random-pairs",
                "400000",
                "--random-train-points",
                "400",
                "--scenarios",
                "2",
                // A 60-basis model is not safe in closed loop; the stage must still run
                // and report.
                "--max-failures",
                "3",
                "--workspace-values",
                "3",
                "--workspace-heldout",
                "20000",
                "--gmm-k",
                "1..2",
                "--max-fpr",
                gates[0],
                "--min-tpr",
                gates[1],
                // A 3-value grid holds about 11 % of random held-out configurations
                // above delta (K = 2, measured): the gate is checked, not the model.
                "--min-reachable-above",
                "0.05",
                "--out",
            ])
            .arg(&out_arg)
            .arg("--demos")
            .arg(&demos)
            .env("SOURCE_DATE_EPOCH", "0")
            // Outside the checkout: the embedded setup is written into the run.
            .current_dir(dir.path())
            .output()
            .unwrap();
        let v = serde_json::from_slice::<serde_json::Value>(&out.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
        (out.status.code(), v)
    };
    let ran = |v: &serde_json::Value| -> Vec<String> {
        v["stages"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s["skipped"] == false)
            .map(|s| s["name"].as_str().unwrap().to_string())
            .collect()
    };
    const LOOSE: [&str; 2] = ["0.5", "0.5"];
    let (code, v) = run(LOOSE);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["setup"], "dual-iiwa");
    assert_eq!(v["passed"], true);
    assert_eq!(ran(&v).len(), 24, "{v}");
    let check = tandem(&[
        "setup",
        "check",
        "kinematics/dual-iiwa.toml",
        "--step",
        "40",
        "--json",
    ]);
    let c: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    assert_eq!(v["arms"], c["arms"]);
    assert!(out_arg.join("kinematics/dual-iiwa.toml").is_file());
    for f in [
        "datasets/sca-40deg/meta.json",
        "datasets/sca-40deg-train/meta.json",
        "datasets/sca-40deg-test/meta.json",
        "datasets/sca-random-train-400/meta.json",
        "datasets/sca-random-test/meta.json",
        "datasets/workspace-left/meta.json",
        "datasets/workspace-right-heldout/meta.json",
        "models/boundary.tndm",
        "models/workspace-left.tndm",
        "models/workspace-right.tndm",
        "models/ds.tndm",
        "export/boundary-svmgrad.txt",
        "export/workspace-left/prior.txt",
        "export/workspace-right/Sigma.txt",
        "export/ds/A.txt",
        "export/ds.yml",
        "report/boundary.json",
        "report/boundary-offgrid.json",
        "report/verify.json",
        "report/verify/fig14-gamma.svg",
        "report/workspace-left.json",
        "report/workspace-right/workspace-log-pdf.svg",
        "report/ds.json",
        "report.md",
    ] {
        assert!(out_arg.join(f).is_file(), "{f} missing");
    }
    for m in ["boundary", "workspace-left", "ds"] {
        let p = out_arg.join(format!("models/{m}.tndm"));
        let info = tandem(&["model", "info", p.to_str().unwrap(), "--json"]);
        assert!(
            info.status.success(),
            "{m}: {}",
            String::from_utf8_lossy(&info.stderr)
        );
    }
    let report = std::fs::read_to_string(out_arg.join("report.md")).unwrap();
    assert!(
        report.starts_with("# tandem run: dual-iiwa\n\n**PASS**"),
        "{report}"
    );
    for link in [
        "](report/boundary/gamma-histogram.svg)",
        "](report/verify/fig14-distance.svg)",
    ] {
        assert!(report.contains(link), "{link}: {report}");
    }
    assert!(report.contains("### Closed-loop verification"), "{report}");
    // The boundary trained on both halves' training parts, grid then off-grid.
    let info = tandem(&[
        "model",
        "info",
        out_arg.join("models/boundary.tndm").to_str().unwrap(),
        "--json",
    ]);
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.contains("sca-40deg-train") && info.contains("sca-random-train-400"),
        "{info}"
    );

    // Nothing changed: every stage is current.
    let (code, v) = run(LOOSE);
    assert_eq!(code, Some(0));
    assert!(ran(&v).is_empty(), "{v}");
    // One demonstration file changed, not its numbers: the DS is refitted and
    // evaluated, and as the model file comes out byte-identical (SOURCE_DATE_EPOCH),
    // its exports stay current.
    let demo = demos.join("demo_0.csv");
    let text = std::fs::read_to_string(&demo).unwrap();
    std::fs::write(&demo, format!("{text}\n")).unwrap();
    let (_, v) = run(LOOSE);
    assert_eq!(ran(&v), ["ds", "ds-eval"], "{v}");
    // Its numbers changed: the DS and everything made from it are redone.
    let moved: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            // The second data row's first coordinate, nudged.
            if i == 2 {
                let (x, rest) = l.split_once(',').unwrap();
                format!("{},{rest}\n", x.trim().parse::<f64>().unwrap() + 1e-3)
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(&demo, moved).unwrap();
    let (_, v) = run(LOOSE);
    assert_eq!(
        ran(&v),
        ["ds", "ds-eval", "ds-export", "ds-export-yaml"],
        "{v}"
    );
    // A gate the model cannot meet: only the evaluations rerun, the run exits 1 and
    // the report says which gates failed.
    let (code, v) = run(["0.0", "1.0"]);
    assert_eq!(code, Some(1), "{v}");
    assert_eq!(ran(&v), ["boundary-eval", "boundary-offgrid-eval"], "{v}");
    assert_eq!(
        v["failed_gates"],
        serde_json::json!(["boundary-eval", "boundary-offgrid-eval"])
    );
    let report = std::fs::read_to_string(out_arg.join("report.md")).unwrap();
    assert!(
        report.contains("**FAIL**: gates failed in boundary-eval, boundary-offgrid-eval"),
        "{report}"
    );
    // ... and what to try, first of all a larger boundary and C and sigma for the cell.
    assert!(
        report.contains("What to try:\n\n- a boundary with more basis vectors (`--kmax`"),
        "{report}"
    );
    assert!(report.contains("--cv 5"), "{report}");
    assert!(!report.contains("--workspace-values"), "{report}");
}

#[test]
fn robot_file_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "malformed.toml",
            "name = \n".to_string(),
            vec!["malformed.toml:1:"],
        ),
        (
            "unknown.toml",
            iiwa7_text().replace("[dh]", "colour = \"orange\"\n[dh]"),
            vec!["unknown.toml:", "unknown field `colour`"],
        ),
        (
            "nojoints.toml",
            iiwa7_text().split("[[joint]]").next().unwrap().to_string()
                + "[[point]]\nname = \"p\"\nat = \"end_effector\"\nradius = 0.1\n",
            vec!["nojoints.toml", "joint"],
        ),
        (
            "inverted.toml",
            iiwa7_text().replacen("limit = [-170, 170]", "limit = [170, -170]", 1),
            vec!["inverted.toml", "joint[0].limit", "lower < upper"],
        ),
        (
            "nan.toml",
            iiwa7_text().replacen("limit = [-120, 120]", "limit = [nan, 120]", 1),
            vec!["nan.toml", "joint[1]", "finite"],
        ),
        (
            "frame.toml",
            iiwa7_text().replace("at = { frame = 4 }", "at = { frame = 9 }"),
            vec!["frame.toml", "point[3].at.frame", "frame 9 does not exist"],
        ),
        (
            "noconv.toml",
            iiwa7_text().replace("[convention]", "[no_convention]"),
            vec!["noconv.toml:", "unknown field `no_convention`"],
        ),
        (
            "radius.toml",
            iiwa7_text().replacen("radius = 0.10", "radius = -0.1", 1),
            vec!["radius.toml", "point[0].radius"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = write(d, name, &text);
        assert_input_error(&tandem(&["robot", "show", &p]), &needles);
    }
}

#[test]
fn q_of_the_wrong_length_or_not_a_number() {
    let out = tandem(&["robot", "fk", "kinematics/iiwa7.toml", "--q", "0.1,0.2,0.3"]);
    assert_input_error(&out, &["iiwa7", "expected 7 joint values, got 3"]);
    let out = tandem(&["robot", "fk", "kinematics/iiwa7.toml", "--q", "0.1,x,0.3"]);
    assert_input_error(&out, &["--q", "`x` is not a finite number"]);
}

#[test]
fn urdf_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let urdf = std::fs::read_to_string(root().join("kinematics/iiwa14.urdf")).unwrap();
    let robot = std::fs::read_to_string(root().join("kinematics/iiwa14-urdf.toml")).unwrap();
    write(d, "iiwa14.urdf", &urdf);
    // A tip that is not below the base: no chain.
    write(
        d,
        "floating.urdf",
        &urdf.replacen("type=\"revolute\"", "type=\"floating\"", 1),
    );
    let cases = [
        (
            "nochain.toml",
            robot
                .replace("base_link = \"link_0\"", "base_link = \"link_4\"")
                .replace("tip_link = \"link_ee\"", "tip_link = \"link_2\""),
            vec![
                "iiwa14.urdf",
                "urdf.tip_link",
                "no chain of joints leads from link `link_4` to link `link_2`",
            ],
        ),
        (
            "nolink.toml",
            robot.replace("tip_link = \"link_ee\"", "tip_link = \"gripper\""),
            vec!["iiwa14.urdf", "urdf.tip_link", "`gripper` does not exist"],
        ),
        (
            "floating.toml",
            robot.replace("file = \"iiwa14.urdf\"", "file = \"floating.urdf\""),
            vec!["floating.urdf", "joint `joint_1`", "unsupported joint type"],
        ),
        (
            "badpoint.toml",
            robot.replace("at = { link = \"link_4\" }", "at = { link = \"link_9\" }"),
            vec![
                "badpoint.toml",
                "point[3].at.link",
                "link `link_9` is not on the chain",
            ],
        ),
    ];
    for (name, text, needles) in cases {
        let p = write(d, name, &text);
        assert_input_error(&tandem(&["robot", "show", &p]), &needles);
    }
}

#[test]
fn setup_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "iiwa7.toml", &iiwa7_text());
    let setup = std::fs::read_to_string(root().join("kinematics/dual-iiwa.toml")).unwrap();
    let cases = [
        (
            "nogrid.toml",
            setup.replace("q7 = { fixed = 0 }", ""),
            vec!["nogrid.toml", "grid.q7", "missing"],
        ),
        (
            "outside.toml",
            setup.replace(
                "q5 = { values = [-170, 10] }",
                "q5 = { values = [-190, 10] }",
            ),
            vec!["outside.toml", "grid.q5.values", "within the joint limits"],
        ),
        (
            "pair.toml",
            setup.replace(
                "arms = [\"left\", \"right\"]",
                "arms = [\"left\", \"middle\"]",
            ),
            vec!["pair.toml", "pair[0].arms", "no arm named `middle`"],
        ),
        (
            "band.toml",
            setup.replace("boundary = [0.30, 0.33]", "boundary = [0.33, 0.30]"),
            vec!["band.toml", "labels.boundary", "b- < b+"],
        ),
        (
            "filter.toml",
            setup.replace("{ axis = \"y\", max = 0.1 }", "{ axis = \"w\", max = 0.1 }"),
            vec!["filter.toml", "arm[0].filter[0].axis"],
        ),
        (
            "robot.toml",
            setup.replacen("robot = \"iiwa7.toml\"", "robot = \"nothere.toml\"", 1),
            vec!["nothere.toml", "cannot read"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = write(d, name, &text);
        assert_input_error(&tandem(&["setup", "check", &p]), &needles);
    }
}

#[test]
fn usage_errors_exit_2() {
    let out = tandem(&["robot", "fk"]);
    assert_eq!(out.status.code(), Some(2));
    let out = tandem(&["setup", "check", "does-not-exist.toml"]);
    assert_input_error(&out, &["does-not-exist.toml", "cannot read"]);
}

/// `tandem run --no-fig14 --no-ds`: the closed loop runs only the random scenarios (the
/// Fig. 14 case belongs to the default placement), and no DS is fitted (a cell without
/// its own demonstrations yet).
#[test]
fn run_without_the_fig14_case_and_the_ds() {
    let dir = tempfile::tempdir().unwrap();
    let out_arg = dir.path().join("run");
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args([
            "run",
            "--json",
            "--step",
            "60",
            "--max-per-label",
            "300",
            // The 60 deg grid's test half has 80 free rows: 120 basis vectors keep the
            // loose 50 % TPR gate clear of a toy boundary's noise (30 gave 48-53 %).
            "--kmax",
            "120",
            "--random-pairs",
            "200000",
            "--random-train-points",
            "300",
            "--scenarios",
            "2",
            "--max-failures",
            "2",
            "--no-fig14",
            "--no-ds",
            "--workspace-values",
            "3",
            "--workspace-heldout",
            "20000",
            "--gmm-k",
            "1..2",
            "--max-fpr",
            "0.5",
            "--min-tpr",
            "0.5",
            "--min-reachable-above",
            "0.05",
            "--out",
        ])
        .arg(&out_arg)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    let verify = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "verify")
        .unwrap_or_else(|| panic!("no verify stage: {v}"));
    assert!(
        verify["command"].as_str().unwrap().contains("--no-fig14"),
        "{verify}"
    );
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_arg.join("report/verify.json")).unwrap())
            .unwrap();
    assert_eq!(run["summary"]["scenarios"], 2, "{}", run["summary"]);
    let report = std::fs::read_to_string(out_arg.join("report.md")).unwrap();
    assert!(report.contains("2 random scenarios, at most"), "{report}");
    let stages: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert!(!stages.iter().any(|n| n.starts_with("ds")), "{stages:?}");
    assert!(v["outputs"]["ds_model"].is_null(), "{v}");
    assert!(!out_arg.join("models/ds.tndm").exists());
    assert_eq!(v["passed"], true, "{v}");
}

/// `tandem run --from-models DIR`: another run's models, given to a run of the same plan,
/// are taken (the same boundary and mixtures, byte-identical exports); a changed fit
/// parameter retrains, saying why; a corrupt model, or a directory holding none, is
/// exit 2 on one line naming it, before anything is created.
#[test]
fn a_run_takes_given_models_only_when_they_are_its_fits() {
    use tandem::model::ModelFile;
    let dir = tempfile::tempdir().unwrap();
    // Tiny budgets, no off-grid pairs, closed loop or DS: a run takes about a second.
    let run_kmax = |out: &Path, kmax: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            "--json",
            "--threads",
            "1",
            "--step",
            "60",
            "--max-per-label",
            "300",
            "--random-pairs",
            "0",
            "--scenarios",
            "0",
            "--no-ds",
            "--workspace-values",
            "3",
            "--gmm-k",
            "1..2",
            "--max-fpr",
            "1",
            "--min-tpr",
            "0",
            "--min-reachable-above",
            "0",
            "--kmax",
            kmax,
            "--out",
        ];
        args.push(out.to_str().unwrap());
        args.extend(extra);
        tandem(&args)
    };
    let run = |out: &Path, extra: &[&str]| run_kmax(out, "20", extra);
    let json = |out: &std::process::Output| -> serde_json::Value {
        serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)))
    };
    let fit = |v: &serde_json::Value, stage: &str| -> String {
        let s = v["stages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"] == stage);
        let s = s.unwrap_or_else(|| panic!("no stage {stage}: {v}"));
        s["fit"]
            .as_str()
            .unwrap_or_else(|| panic!("{s}"))
            .to_string()
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let va = json(&run(&a, &[]));
    let models = a.join("models");
    let from = models.to_str().unwrap();
    assert_eq!(fit(&va, "boundary"), "trained", "{va}");
    assert!(
        fit(&va, "workspace-right-gmm").starts_with("reused from "),
        "{va}"
    );

    let vb = json(&run(&b, &["--from-models", from]));
    for (stage, model) in [
        ("boundary", "boundary"),
        ("workspace-left-gmm", "workspace-left"),
        ("workspace-right-gmm", "workspace-right"),
    ] {
        let note = fit(&vb, stage);
        let given = models.join(format!("{model}.tndm"));
        assert!(
            note.starts_with(&format!("reused from {} (sha256:", given.display())),
            "{note}"
        );
        let load = |d: &Path| ModelFile::load(&d.join(format!("models/{model}.tndm"))).unwrap();
        assert_eq!(load(&a).model, load(&b).model, "{model}");
        assert!(load(&b)
            .meta
            .param("data")
            .unwrap()
            .contains(b.to_str().unwrap()));
    }
    for f in [
        "export/boundary-svmgrad.txt",
        "export/workspace-left/Sigma.txt",
    ] {
        let read = |d: &Path| std::fs::read(d.join(f)).unwrap();
        assert!(read(&a) == read(&b), "{f} differs");
    }
    let report = std::fs::read_to_string(b.join("report.md")).unwrap();
    assert!(
        report.contains("| boundary | ran; reused from "),
        "{report}"
    );

    // Another budget: the boundary is retrained, saying why; the GMMs stay current.
    let vc = json(&run_kmax(&b, "21", &["--from-models", from]));
    let note = fit(&vc, "boundary");
    assert!(
        note.starts_with("trained; not reusing ") && note.ends_with("(its kmax is 20, not 21)"),
        "{note}"
    );
    assert!(
        fit(&vc, "workspace-left-gmm").starts_with("reused from "),
        "{vc}"
    );

    let bad = dir.path().join("bad");
    std::fs::create_dir(&bad).unwrap();
    let never = dir.path().join("never");
    assert_input_error(
        &run(&never, &["--from-models", bad.to_str().unwrap()]),
        &["--from-models", "holds none of boundary.tndm"],
    );
    let bytes = std::fs::read(models.join("boundary.tndm")).unwrap();
    std::fs::write(bad.join("boundary.tndm"), &bytes[..bytes.len() / 2]).unwrap();
    let corrupt = bad.join("boundary.tndm");
    assert_input_error(
        &run(&never, &["--from-models", bad.to_str().unwrap()]),
        &["--from-models: ", corrupt.to_str().unwrap(), "truncated"],
    );
    assert!(!never.exists(), "a refused run created its directory");
}
