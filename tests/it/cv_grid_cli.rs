//! The CV grid of `tandem train svm --cv` run as separate tasks (`--cv-task K`, one row
//! file each, in any order) and assembled (`--cv-rows DIR`): the same table and the same
//! model file bytes as the in-process `--cv`; incomplete or foreign rows are refused.

use crate::common::{assert_input_error, s, sample_sca, tandem_with_env};

use std::path::Path;
use std::process::Output;

const EPOCH: [(&str, &str); 1] = [("SOURCE_DATE_EPOCH", "1700000000")];

fn train(ds: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["train", "svm", s(ds), "--kmax", "30", "--cv", "3"];
    args.extend([
        "--c-grid",
        "10,1000",
        "--sigma-grid",
        "0.4,1.2",
        "--seed",
        "2",
    ]);
    args.extend(extra);
    tandem_with_env(&args, &EPOCH)
}

fn ok_json(out: Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn cv_tasks_assemble_to_the_in_process_table_and_model() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ds = d.join("ds");
    sample_sca(&ds, &["--step", "60", "--max-per-label", "300"]);
    let whole = d.join("whole.tndm");
    let want = ok_json(train(&ds, &["-o", s(&whole), "--json"]));
    let rows = d.join("rows");
    std::fs::create_dir(&rows).unwrap();
    // 2 x 2 settings x 3 folds = 12 tasks, run out of order.
    for k in (1..=12).rev() {
        let row = rows.join(format!("task-{k}.json"));
        let v = ok_json(train(&ds, &["--cv-task", &k.to_string(), "-o", s(&row)]));
        assert_eq!(v["task"], k);
        assert_eq!(v["fold"], (k - 1) % 3 + 1);
    }
    let assembled = d.join("assembled.tndm");
    let got = ok_json(train(
        &ds,
        &["--cv-rows", s(&rows), "-o", s(&assembled), "--json"],
    ));
    assert_eq!(want["cv"]["rows"].as_array().unwrap().len(), 4);
    assert_eq!(want["cv"], got["cv"]);
    assert_eq!((&want["c"], &want["sigma"]), (&got["c"], &got["sigma"]));
    assert_eq!(
        std::fs::read(&whole).unwrap(),
        std::fs::read(&assembled).unwrap(),
        "the model files differ"
    );

    // A task out of the grid; a task without --cv; an existing row file.
    let row1 = rows.join("task-1.json");
    let x = d.join("x.json");
    assert_input_error(
        &train(&ds, &["--cv-task", "13", "-o", s(&x)]),
        &["--cv-task 13", "1..=12"],
    );
    let out = tandem_with_env(
        &["train", "svm", s(&ds), "--cv-task", "1", "-o", s(&x)],
        &[],
    );
    assert_eq!(out.status.code(), Some(2));
    assert_input_error(
        &train(&ds, &["--cv-task", "1", "-o", s(&row1)]),
        &["exists"],
    );
    // A row of another seed is refused by name; a missing row is named.
    let foreign = d.join("foreign.json");
    let mut args = vec!["train", "svm", s(&ds), "--kmax", "30", "--cv", "3"];
    args.extend([
        "--c-grid",
        "10,1000",
        "--sigma-grid",
        "0.4,1.2",
        "--seed",
        "3",
    ]);
    args.extend(["--cv-task", "1", "-o", s(&foreign)]);
    ok_json(tandem_with_env(&args, &[]));
    std::fs::rename(&foreign, &row1).unwrap();
    assert_input_error(
        &train(&ds, &["--cv-rows", s(&rows), "-o", s(&x)]),
        &["task-1.json", "other inputs", "seed"],
    );
    std::fs::remove_file(&row1).unwrap();
    assert_input_error(
        &train(&ds, &["--cv-rows", s(&rows), "-o", s(&x)]),
        &["no row file of CV task 1 of 12"],
    );
    std::fs::write(&row1, "{\"format\": 3}").unwrap();
    assert_input_error(
        &train(&ds, &["--cv-rows", s(&rows), "-o", s(&x)]),
        &["task-1.json", "not a CV row file"],
    );
    assert!(!x.exists());
}

/// `--tune`: successive halving records its rounds in the model and the evaluation
/// report shows them with the heat map; the same seed gives the same model bytes.
#[test]
fn tuning_records_its_rounds_and_the_report_shows_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ds = d.join("ds");
    sample_sca(&ds, &["--step", "60", "--max-per-label", "300"]);
    let tune = |out: &std::path::Path| {
        let args = [
            "train",
            "svm",
            s(&ds),
            "--kmax",
            "30",
            "--gamma-offset",
            "0.5",
            "--tune",
            "0.8",
            "--tune-points",
            "200",
            "--tune-folds",
            "3",
            "-o",
            s(out),
            "--json",
        ];
        ok_json(tandem_with_env(&args, &EPOCH))
    };
    let one = d.join("one.tndm");
    let v = tune(&one);
    let rounds = v["tune"]["rounds"].as_array().unwrap();
    assert_eq!(rounds.len(), 3);
    // 25 settings, then 9, then 3; the last round on 200 of the 277 distinct pairs.
    let counts: Vec<usize> = rounds
        .iter()
        .map(|r| r["rows"].as_array().unwrap().len())
        .collect();
    assert_eq!(counts, [25, 9, 3]);
    assert_eq!(rounds[2]["points"], 200);
    assert_eq!(
        (&v["c"], &v["sigma"]),
        (&v["tune"]["c"], &v["tune"]["sigma"])
    );
    let two = d.join("two.tndm");
    tune(&two);
    assert_eq!(std::fs::read(&one).unwrap(), std::fs::read(&two).unwrap());
    let (md, plots) = (d.join("eval.md"), d.join("plots"));
    let out = tandem_with_env(
        &[
            "eval",
            s(&one),
            s(&ds),
            "--markdown",
            s(&md),
            "--plots",
            s(&plots),
        ],
        &EPOCH,
    );
    assert!(out.status.code().is_some());
    let md = std::fs::read_to_string(&md).unwrap();
    assert!(
        md.contains("successive halving") && md.contains("round 3: 200 points"),
        "{md}"
    );
    let svg = std::fs::read_to_string(plots.join("tune-heat-map.svg")).unwrap();
    assert!(svg.matches("<rect x=").count() >= 50, "{svg}");
    // Bad input: a floor that is no fraction.
    let x = d.join("x.tndm");
    let bad = tandem_with_env(
        &["train", "svm", s(&ds), "--tune", "1.5", "-o", s(&x)],
        &EPOCH,
    );
    assert_input_error(&bad, &["--tune", "tpr_floor"]);
}
