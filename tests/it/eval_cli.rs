//! `tandem eval` and `tandem report compare` on a small dataset with hand-made
//! boundaries: metrics, gates and exit codes, JSON, markdown, SVG that parses.

use crate::common;
use crate::common::{assert_input_error, s, sample_sca, tandem, tandem_with_env};

use std::path::{Path, PathBuf};
use std::process::Output;

use tandem::model::{Model, ModelFile, ModelMeta, RbfBoundary};

fn save(path: &Path, b: RbfBoundary) {
    ModelFile::new(ModelMeta::now(), Model::Boundary(b))
        .save(path, true)
        .unwrap();
}

/// A dataset of the 60 deg grid (every pair, duplicates included, so the basis below
/// covers its rows), a constant boundary and a Parzen-like one whose basis is every 10th
/// row weighted by its label.
fn fixtures(d: &Path) -> (PathBuf, [PathBuf; 3]) {
    let ds = d.join("ds");
    let out = tandem(&[
        "-q",
        "sample",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--step",
        "60",
        "--all-rows",
        "--max-per-label",
        "1500",
        "-o",
        s(&ds),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(ds.join("features.npy")).unwrap();
    let f: Vec<f64> = bytes[128..]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
        .collect();
    let labels: Vec<f64> = std::fs::read(ds.join("labels.npy")).unwrap()[128..]
        .iter()
        .map(|&b| b as i8 as f64)
        .collect();
    let mut basis = Vec::new();
    let mut weights = Vec::new();
    for r in (0..labels.len()).step_by(10) {
        basis.extend_from_slice(&f[r * 36..(r + 1) * 36]);
        weights.push(labels[r]);
    }
    let paths = [
        d.join("free.tndm"),
        d.join("collided.tndm"),
        d.join("parzen.tndm"),
    ];
    save(
        &paths[0],
        RbfBoundary::new(36, 0.5, 1.0, vec![0.0; 36], vec![0.0]).unwrap(),
    );
    save(
        &paths[1],
        RbfBoundary::new(36, 0.5, -1.0, vec![0.0; 36], vec![0.0]).unwrap(),
    );
    save(
        &paths[2],
        RbfBoundary::new(36, 0.1, 0.0, basis, weights).unwrap(),
    );
    (ds, paths)
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

#[test]
fn gates_exit_codes_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (ds, [free, collided, parzen]) = fixtures(d);

    // Everything called free: TPR 1, FPR 1 (all 1500 collided pairs are false positives).
    let out = tandem(&["eval", s(&free), s(&ds), "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let v = json(&out);
    assert_eq!(
        (v["fpr"].as_f64(), v["tpr"].as_f64()),
        (Some(1.0), Some(1.0))
    );
    assert_eq!(v["confusion"]["fp"], 1500);
    assert_eq!(v["passed"], true);

    let out = tandem(&["eval", s(&free), s(&ds), "--max-fpr", "0.01"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gate failed: FPR 100.0000% is above the maximum 1.0000% (by 99.0000 points)"),
        "{err}"
    );

    let out = tandem(&["eval", s(&collided), s(&ds), "--min-tpr", "0.5", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(json(&out)["passed"], false);

    // The Parzen boundary separates this data well; its gates pass and reports are written.
    let md = d.join("report.md");
    let plots = d.join("plots");
    let metrics = d.join("metrics.json");
    let out = tandem(&[
        "eval",
        s(&parzen),
        s(&ds),
        "--max-fpr",
        "0.2",
        "--min-tpr",
        "0.8",
        "--markdown",
        s(&md),
        "--plots",
        s(&plots),
        "--json",
        s(&metrics),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&metrics).unwrap()).unwrap();
    assert!(v["acc"].as_f64().unwrap() > 0.8, "{v}");
    assert_eq!(v["n_sv"], 300);
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.contains("| FPR (collided called free) |") && text.contains("**PASS**"));
    for name in ["gamma-histogram.svg", "threshold-sweep.svg"] {
        let svg = std::fs::read_to_string(plots.join(name)).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        assert!(
            doc.descendants()
                .filter(|n| n.has_tag_name("rect") || n.has_tag_name("polyline"))
                .count()
                > 3
        );
    }

    let chart = d.join("compare.svg");
    let out = tandem(&[
        "report",
        "compare",
        s(&free),
        s(&parzen),
        "--data",
        s(&ds),
        "-o",
        s(&chart),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v.as_array().unwrap().len(), 2);
    let svg = std::fs::read_to_string(&chart).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect();
    assert!(
        texts.iter().any(|t| t == "1-FPR") && texts.iter().any(|t| t == "parzen"),
        "{texts:?}"
    );

    // Bad input: a fraction out of range, a dataset of the wrong dimension.
    let out = tandem(&["eval", s(&parzen), s(&ds), "--max-fpr", "5"]);
    assert_eq!(out.status.code(), Some(2));
    let wrong = d.join("wrong.tndm");
    save(
        &wrong,
        RbfBoundary::new(3, 0.5, 0.0, vec![0.0; 3], vec![1.0]).unwrap(),
    );
    let out = tandem(&["eval", s(&wrong), s(&ds)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("takes 3 features, the dataset has 36"));
}

#[test]
fn train_svm_then_eval_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ds = d.join("ds");
    let out = tandem(&[
        "-q",
        "sample",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--step",
        "60",
        "--max-per-label",
        "800",
        "-o",
        s(&ds),
    ]);
    assert!(out.status.success());
    let model = d.join("b.tndm");
    let out = tandem(&[
        "train",
        "svm",
        s(&ds),
        "-o",
        s(&model),
        "--kmax",
        "80",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["n_basis"], 80);
    let out = tandem(&["eval", s(&model), s(&ds), "--json"]);
    let e = json(&out);
    assert!(e["acc"].as_f64().unwrap() > 0.85, "{e}");
    assert_eq!(e["n_sv"], 80);
    let info = tandem(&["model", "info", s(&model), "--json"]);
    assert!(info.status.success());
    let line_search = |info: &serde_json::Value| {
        info["meta"]["params"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p[0] == "line_search")
            .map(|p| p[1].clone())
    };
    assert_eq!(line_search(&json(&info)), Some("true".into()));
    // SVM-perf's plain iteration is still there and learns as well.
    let plain = d.join("plain.tndm");
    let out = tandem(&[
        "train",
        "svm",
        s(&ds),
        "-o",
        s(&plain),
        "--kmax",
        "80",
        "--no-line-search",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let e = json(&tandem(&["eval", s(&plain), s(&ds), "--json"]));
    assert!(e["acc"].as_f64().unwrap() > 0.85, "{e}");
    let info = tandem(&["model", "info", s(&plain), "--json"]);
    assert_eq!(line_search(&json(&info)), Some("false".into()));
    // CV picks a setting from the grid and records the table.
    let cv_model = d.join("cv.tndm");
    let out = tandem(&[
        "train",
        "svm",
        s(&ds),
        "-o",
        s(&cv_model),
        "--kmax",
        "40",
        "--cv",
        "2",
        "--c-grid",
        "10,100",
        "--sigma-grid",
        "0.5",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["cv"]["rows"].as_array().unwrap().len(), 2);
    assert!([10.0, 100.0].contains(&v["c"].as_f64().unwrap()));
    // Bad input: budget above the training set, a malformed memory size, an existing output.
    for args in [
        vec![
            "train",
            "svm",
            s(&ds),
            "-o",
            s(&d.join("x.tndm")),
            "--kmax",
            "5000",
        ],
        vec![
            "train",
            "svm",
            s(&ds),
            "-o",
            s(&d.join("x.tndm")),
            "--memory",
            "lots",
        ],
        vec!["train", "svm", s(&ds), "-o", s(&model)],
        vec![
            "train",
            "svm",
            s(&ds),
            "-o",
            s(&d.join("x.tndm")),
            "--cv",
            "2",
            "--select",
            "best",
        ],
    ] {
        let out = tandem(&args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stderr)
                .trim_end()
                .lines()
                .count(),
            1
        );
    }
    assert!(!d.join("x.tndm").exists());
}

#[test]
fn train_svm_on_grid_and_offgrid_pairs_together() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sample = |extra: &[&str], setup: &str, out: &Path| {
        let mut a = vec!["-q", "sample", "sca", setup, "-o", s(out)];
        a.extend_from_slice(extra);
        let o = tandem(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (grid, random) = (d.join("grid"), d.join("random"));
    let setup = "kinematics/dual-iiwa.toml";
    sample(&["--step", "60", "--max-per-label", "300"], setup, &grid);
    sample(&["--random", "300000", "--seed", "4"], setup, &random);
    let rows = |p: &Path| -> u64 {
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(p.join("meta.json")).unwrap()).unwrap();
        m["rows"].as_u64().unwrap()
    };
    let (n_grid, n_random) = (rows(&grid), rows(&random));
    assert!(n_random > 100, "{n_random} off-grid pairs");
    let model = d.join("both.tndm");
    let out = tandem(&[
        "train",
        "svm",
        s(&grid),
        s(&random),
        "-o",
        s(&model),
        "--kmax",
        "60",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info = json(&tandem(&["model", "info", s(&model), "--json"]));
    let param = |name: &str| {
        info["meta"]["params"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p[0] == name)
            .map(|p| p[1].as_str().unwrap().to_string())
            .unwrap()
    };
    assert_eq!(param("n_points"), (n_grid + n_random).to_string());
    assert_eq!(param("data"), format!("{}, {}", s(&grid), s(&random)));
    // The union's identity differs from either part's.
    let single = d.join("grid.tndm");
    let out = tandem(&["train", "svm", s(&grid), "-o", s(&single), "--kmax", "60"]);
    assert!(out.status.success());
    let hash = |m: &Path| {
        json(&tandem(&["model", "info", s(m), "--json"]))["meta"]["dataset_hash"].clone()
    };
    assert_ne!(hash(&model), hash(&single));

    // A dataset of another setup (the right arm moved) is refused, naming its meta.json.
    let other = d.join("kin");
    std::fs::create_dir(&other).unwrap();
    std::fs::copy(
        common::root().join("kinematics/iiwa7.toml"),
        other.join("iiwa7.toml"),
    )
    .unwrap();
    let text = std::fs::read_to_string(common::root().join(setup))
        .unwrap()
        .replace("[0.0, -1.3, 0.144383]", "[0.0, -1.2, 0.144383]");
    assert_ne!(
        text,
        std::fs::read_to_string(common::root().join(setup)).unwrap()
    );
    std::fs::write(other.join("moved.toml"), text).unwrap();
    let moved = d.join("moved");
    sample(
        &["--step", "60", "--max-per-label", "300"],
        s(&other.join("moved.toml")),
        &moved,
    );
    let out = tandem(&[
        "train",
        "svm",
        s(&grid),
        s(&moved),
        "-o",
        s(&d.join("x.tndm")),
        "--kmax",
        "60",
    ]);
    common::assert_input_error(&out, &["moved/meta.json", "setup.sha256"]);
    assert!(!d.join("x.tndm").exists());
}

#[test]
fn markdown_links_plots_relative_to_itself() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (ds, models) = fixtures(d);
    let md = d.join("reports/boundary.md");
    let plots = d.join("plots");
    let out = tandem(&[
        "eval",
        s(&models[2]),
        s(&ds),
        "--markdown",
        s(&md),
        "--plots",
        s(&plots),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&md).unwrap();
    let links: Vec<&str> = text.lines().filter(|l| l.starts_with("![")).collect();
    assert!(!links.is_empty(), "{text}");
    for l in links {
        let target = l.split("](").nth(1).unwrap().trim_end_matches(')');
        assert!(target.starts_with("../plots/"), "{l}");
        assert!(md.parent().unwrap().join(target).is_file(), "{l}");
    }
}

/// `--gamma G` (libsvm's parameter) trains the model `--sigma 1/sqrt(2G)` does; the two
/// flags exclude each other and a bad gamma is refused naming the flag.
#[test]
fn train_svm_accepts_gamma_instead_of_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ds = d.join("ds");
    sample_sca(&ds, &["--step", "40", "--max-per-label", "300"]);
    let train = |name: &str, width: [&str; 2]| {
        let model = d.join(name);
        let mut args = vec!["-q", "train", "svm", s(&ds)];
        args.extend(["-o", s(&model), "--kmax", "40"]);
        args.extend(width);
        (tandem_with_env(&args, &[("SOURCE_DATE_EPOCH", "0")]), model)
    };
    // gamma 2 <=> sigma 0.5.
    let (a, by_gamma) = train("g.tndm", ["--gamma", "2"]);
    let (b, by_sigma) = train("s.tndm", ["--sigma", "0.5"]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    assert_eq!(
        std::fs::read(&by_gamma).unwrap(),
        std::fs::read(&by_sigma).unwrap()
    );
    let (c, other) = train("o.tndm", ["--gamma", "3"]);
    assert!(c.status.success());
    assert_ne!(
        std::fs::read(&other).unwrap(),
        std::fs::read(&by_sigma).unwrap()
    );
    for bad in ["0", "-1", "inf"] {
        let (out, _) = train("bad.tndm", ["--gamma", bad]);
        assert_input_error(&out, &["--gamma"]);
    }
    let both = tandem(&[
        "train",
        "svm",
        s(&ds),
        "-o",
        s(&d.join("x.tndm")),
        "--gamma",
        "2",
        "--sigma",
        "0.5",
    ]);
    // A clap usage error: exit 2, the conflict on its first line.
    assert_eq!(both.status.code(), Some(2));
    let err = String::from_utf8_lossy(&both.stderr);
    let first = err.lines().next().unwrap_or_default();
    assert!(
        first.contains("--gamma") && first.contains("--sigma"),
        "{err}"
    );
}
