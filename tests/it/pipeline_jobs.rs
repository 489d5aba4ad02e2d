//! The pipeline's jobs are the commands they print: every stage of a `tandem run`, run
//! again by hand from the command the run recorded, writes byte-identical datasets,
//! models, exports and plots (with `SOURCE_DATE_EPOCH` set, so models record no clock).
//! Report sections and stamps hold measured timings and are left out. On the default
//! cell (one pair) and on three arms (three pairs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

/// Report sections, the report and the stamps record how long things took.
fn timed(p: &Path) -> bool {
    let s = p.to_string_lossy();
    s.starts_with(".stamps/")
        || s == "report.md"
        || (s.starts_with("report/") && (s.ends_with(".json") || s.ends_with(".md")))
}

/// Runs `tandem run` on tiny budgets (with `extra` options), then every recorded stage
/// command by hand into the same directory, and compares the files. Gives the run's
/// JSON summary.
fn run_and_rerun_by_hand(extra: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let tandem = |args: &[String]| {
        Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args(args)
            .env("SOURCE_DATE_EPOCH", "0")
            // Outside the checkout: the embedded setup and demonstrations are written
            // into the run.
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let budget = [
        "--step",
        "40",
        "--max-per-label",
        "300",
        "--kmax",
        "20",
        "--random-pairs",
        "300000",
        "--random-train-points",
        "300",
        "--test-points",
        "200",
        "--scenarios",
        "1",
        "--max-failures",
        "2",
        "--workspace-values",
        "3",
        "--workspace-heldout",
        "20000",
        "--gmm-k",
        "1..2",
        "--max-fpr",
        "0.9",
        "--min-tpr",
        "0.1",
        // A 3-value grid holds about 11 % of random held-out configurations above delta.
        "--min-reachable-above",
        "0.05",
    ];
    let mut args: Vec<String> = ["run", "--json", "--threads", "2"]
        .map(String::from)
        .to_vec();
    args.extend(budget.iter().map(|s| s.to_string()));
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(["--out".to_string(), run_dir.display().to_string()]);
    let out = tandem(&args);
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    assert_eq!(out.status.code(), Some(0), "{v}");
    let pipeline = files(&run_dir);

    // The same directory again, holding only the run's inputs (the setup and
    // demonstrations it wrote), filled stage by stage from the recorded commands.
    let aside = dir.path().join("pipeline-run");
    std::fs::rename(&run_dir, &aside).unwrap();
    for input in ["kinematics", "datasets/demos"] {
        if !aside.join(input).is_dir() {
            continue; // a setup given by path is not copied into the run
        }
        let to = run_dir.join(input);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(aside.join(input)).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                let sub = to.join(p.file_name().unwrap());
                std::fs::create_dir_all(&sub).unwrap();
                for f in std::fs::read_dir(&p).unwrap() {
                    let f = f.unwrap().path();
                    std::fs::copy(&f, sub.join(f.file_name().unwrap())).unwrap();
                }
            } else {
                std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
            }
        }
    }
    for d in ["datasets", "models", "export", "report"] {
        std::fs::create_dir_all(run_dir.join(d)).unwrap();
    }
    let stages = v["stages"].as_array().unwrap();
    let mut by_hand = 0;
    for s in stages {
        let command = s["command"].as_str().unwrap();
        if command.is_empty() {
            continue; // a subsample the plan did not need
        }
        let words: Vec<String> = command.split(' ').map(String::from).collect();
        assert_eq!(words[0], "tandem", "{command}");
        let out = tandem(&words[1..]);
        // A failing gate is exit 1 (the run records it); anything else is a bad command.
        assert!(
            matches!(out.status.code(), Some(0 | 1)),
            "{command}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        by_hand += 1;
    }
    assert!(by_hand >= 20, "{v}");
    let manual = files(&run_dir);
    let kept = |m: &BTreeMap<PathBuf, Vec<u8>>| -> Vec<PathBuf> {
        m.keys().filter(|p| !timed(p)).cloned().collect()
    };
    assert_eq!(kept(&pipeline), kept(&manual), "the same files");
    let mut compared = 0;
    for p in kept(&pipeline) {
        assert!(pipeline[&p] == manual[&p], "{} differs", p.display());
        compared += 1;
    }
    assert!(compared > 60, "{compared} files compared");
    if let Some(text) = pipeline.get(Path::new("report/verify.json")) {
        v["verify_json"] = String::from_utf8_lossy(text).into_owned().into();
    }
    v["files"] = pipeline
        .keys()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .into();
    v
}

fn has(v: &serde_json::Value, file: &str) -> bool {
    v["files"].as_array().unwrap().iter().any(|f| f == file)
}

#[test]
fn every_stage_of_a_run_is_the_command_it_prints() {
    let v = run_and_rerun_by_hand(&[]);
    // Datasets, models, exports and plots were all among them.
    for f in [
        "datasets/sca-40deg-test-200/features.npy",
        "datasets/sca-random-train-300/features.npy",
        "models/boundary.tndm",
        "models/ds.tndm",
        "export/boundary-svmgrad.txt",
        "export/workspace-right/Sigma.txt",
        "report/verify/fig14-gamma.svg",
    ] {
        assert!(has(&v, f), "{f} missing");
    }
}

/// Three arms: a dataset, boundary, evaluation and export per pair, one GMM per arm,
/// one closed loop moving all three arms under the three boundaries.
#[test]
fn a_run_on_three_arms_trains_every_pair() {
    let setup = concat!(env!("CARGO_MANIFEST_DIR"), "/kinematics/tri-iiwa.toml");
    let v = run_and_rerun_by_hand(&["--setup", setup]);
    let pairs = ["left-right", "left-third", "right-third"];
    let names: Vec<&str> = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    for p in pairs {
        for stage in [
            "sca-split",
            "boundary",
            "boundary-eval",
            "boundary-offgrid-eval",
            "boundary-export",
        ] {
            assert!(
                names.contains(&format!("{stage}-{p}").as_str()),
                "{stage}-{p}: {names:?}"
            );
        }
        for f in [
            format!("datasets/sca-40deg/{p}/features.npy"),
            format!("datasets/sca-40deg-{p}-train/features.npy"),
            format!("datasets/sca-random-{p}-test/labels.npy"),
            format!("models/boundary-{p}.tndm"),
            format!("export/boundary-{p}-svmgrad.txt"),
        ] {
            assert!(has(&v, &f), "{f} missing");
        }
    }
    assert_eq!(names.iter().filter(|n| **n == "verify").count(), 1);
    let verify = names.iter().position(|n| *n == "verify").unwrap();
    let command = v["stages"][verify]["command"].as_str().unwrap();
    assert_eq!(command.matches(".tndm").count(), 3, "{command}");
    for arm in ["left", "right", "third"] {
        assert!(has(&v, &format!("models/workspace-{arm}.tndm")), "{arm}");
    }
    // Each failed scenario is put down to the pair that overlapped first.
    let verify: serde_json::Value =
        serde_json::from_str(v["verify_json"].as_str().unwrap()).unwrap();
    let by_pair = verify["summary"]["failures_by_pair"].as_array().unwrap();
    let named: Vec<&str> = by_pair.iter().map(|p| p[0].as_str().unwrap()).collect();
    assert_eq!(named, pairs);
    let sum: u64 = by_pair.iter().map(|p| p[1].as_u64().unwrap()).sum();
    assert_eq!(
        sum,
        verify["summary"]["failures"].as_u64().unwrap(),
        "{verify}"
    );
    // The Fig. 14 case of three arms: every end effector to the bases' centroid at the
    // paper's target height, all three moving at once.
    assert_eq!(v["plan"]["fig14"], true, "{v}");
    let fig14 = verify["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["scenario"]["kind"] == "fig14")
        .unwrap_or_else(|| panic!("no fig14 scenario: {verify}"));
    let targets = fig14["scenario"]["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 3);
    for t in targets {
        let t: Vec<f64> = t
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let centroid = [1.125833 / 3.0, -0.65, 0.55];
        assert!(
            t.iter().zip(centroid).all(|(a, b)| (a - b).abs() < 1e-6),
            "{t:?}"
        );
    }
    assert_eq!(v["outputs"]["pairs"].as_array().unwrap().len(), 3);
}

/// A setup's own `[boundary]` C and sigma reach the boundary stage of `tandem run`.
#[test]
fn a_setup_with_its_own_c_and_sigma_trains_with_them() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("k");
    std::fs::create_dir_all(&k).unwrap();
    let kin = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("kinematics");
    std::fs::copy(kin.join("iiwa7.toml"), k.join("iiwa7.toml")).unwrap();
    let text = std::fs::read_to_string(kin.join("dual-iiwa.toml")).unwrap();
    let setup = k.join("own-hyper.toml");
    std::fs::write(
        &setup,
        text.replace("[labels]", "[boundary]\nc = 50\nsigma = 0.5\n\n[labels]"),
    )
    .unwrap();
    let v = run_and_rerun_by_hand(&["--setup", setup.to_str().unwrap()]);
    let boundary = v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "boundary")
        .unwrap();
    let command = boundary["command"].as_str().unwrap();
    assert!(command.contains("--c 50 --sigma 0.5"), "{command}");
}
