//! `tandem sample sca` and `tandem dataset ...` end to end: byte-identical outputs
//! across modes, shards and threads; split/subsample/export invariants; numpy reads the
//! files; bad input is refused with one line and exit code 2.

use crate::common;
use crate::common::{assert_input_error, ok, root, s, tandem, tandem_with_env};

use std::path::Path;
use std::process::Command;

/// Every file of a dataset directory, sorted, with contents.
fn dir_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

const SETUP: &str = "kinematics/dual-iiwa.toml";

#[test]
fn pruned_brute_force_and_threads_give_identical_bytes() {
    let d = tempfile::tempdir().unwrap();
    // The 40 deg grid with joints into `name`, with extra flags and environment.
    let sample = |name: &str, extra: &[&str], env: &[(&str, &str)]| {
        let out = d.path().join(name);
        let mut args = vec![
            "-q",
            "sample",
            "sca",
            SETUP,
            "--step",
            "40",
            "--keep-joints",
        ];
        args.extend(["-o", s(&out)]);
        args.extend(extra);
        let run = tandem_with_env(&args, env);
        assert!(
            run.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        dir_bytes(&out)
    };
    let want = sample("a", &["--threads", "2"], &[]);
    assert_eq!(
        want.len(),
        7,
        "features, labels, pairs, joints, multiplicity, equivalents, meta"
    );
    assert_eq!(want, sample("b", &["--brute-force"], &[]));
    assert_eq!(want, sample("c", &["--threads", "1"], &[]));
    // Through the page cache instead of direct I/O: the same bytes.
    assert_eq!(want, sample("e", &[], &[("TANDEM_DIRECT_IO", "0")]));
}

#[test]
fn shards_merge_to_the_unsharded_bytes() {
    let d = tempfile::tempdir().unwrap();
    for extra in [
        &[][..],
        &["--max-per-label", "20000", "--seed", "3"][..],
        &["--keep-fraction", "0.05", "--keep-joints"][..],
        &["--all-rows", "--max-per-label", "20000"][..],
    ] {
        let whole = d.path().join("whole");
        let mut args = vec![
            "-q",
            "sample",
            "sca",
            SETUP,
            "--step",
            "40",
            "--force",
            "-o",
            s(&whole),
        ];
        args.extend(extra);
        ok(&args);
        let mut parts = Vec::new();
        for i in 1..=3 {
            let p = d.path().join(format!("part{i}"));
            let shard = format!("{i}/3");
            let mut args = vec![
                "-q",
                "sample",
                "sca",
                SETUP,
                "--step",
                "40",
                "--force",
                "--shard",
                &shard,
                "-o",
                s(&p),
            ];
            args.extend(extra);
            ok(&args);
            parts.push(p);
        }
        let merged = d.path().join("merged");
        // Shards may be given in any order.
        ok(&[
            "-q",
            "dataset",
            "merge",
            s(&parts[2]),
            s(&parts[0]),
            s(&parts[1]),
            "-o",
            s(&merged),
            "--force",
        ]);
        assert_eq!(dir_bytes(&whole), dir_bytes(&merged), "{extra:?}");
    }
}

/// Off-grid draws sharded by their 4096-draw chunks merge to the unsharded run's bytes,
/// also with more shards than chunks (an empty shard) and shards of uneven size.
#[test]
fn random_shards_merge_to_the_unsharded_bytes() {
    let d = tempfile::tempdir().unwrap();
    for (draws, n) in [("30000", 3), ("5000", 3)] {
        let sample = |out: &Path, shard: Option<String>| {
            let mut args = vec!["-q", "sample", "sca", SETUP, "--random", draws];
            args.extend(["--seed", "7", "--force", "-o", s(out)]);
            if let Some(sh) = &shard {
                args.extend(["--shard", sh.as_str()]);
            }
            ok(&args);
        };
        let whole = d.path().join("whole");
        sample(&whole, None);
        let parts: Vec<_> = (1..=n)
            .map(|i| {
                let p = d.path().join(format!("part{i}"));
                sample(&p, Some(format!("{i}/{n}")));
                p
            })
            .collect();
        let rows: Vec<u64> = parts
            .iter()
            .map(|p| info(p)["rows"].as_u64().unwrap())
            .collect();
        assert!(rows.iter().sum::<u64>() == info(&whole)["rows"].as_u64().unwrap());
        if draws == "5000" {
            assert_eq!(rows[0], 0, "2 chunks over 3 shards: the first is empty");
        } else {
            assert!(rows.iter().all(|r| *r > 0), "{rows:?}");
        }
        let merged = d.path().join("merged");
        let mut args = vec!["-q", "dataset", "merge"];
        args.extend(parts.iter().rev().map(|p| s(p)));
        args.extend(["-o", s(&merged), "--force"]);
        ok(&args);
        assert_eq!(dir_bytes(&whole), dir_bytes(&merged), "--random {draws}");
    }
    // Shards of another seed are not merged with these.
    let other = d.path().join("other");
    ok(&[
        "-q",
        "sample",
        "sca",
        SETUP,
        "--random",
        "5000",
        "--seed",
        "8",
        "--shard",
        "1/3",
        "-o",
        s(&other),
    ]);
    let out = tandem(&[
        "dataset",
        "merge",
        s(&other),
        s(&d.path().join("part2")),
        s(&d.path().join("part3")),
        "-o",
        s(&d.path().join("bad")),
    ]);
    assert_input_error(&out, &["sampling.seed"]);
}

fn info(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&ok(&["dataset", "info", s(dir), "--json"]).stdout).unwrap()
}

#[test]
fn split_subsample_and_export() {
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("ds");
    ok(&[
        "-q",
        "sample",
        "sca",
        SETUP,
        "--step",
        "40",
        "--max-per-label",
        "3000",
        "-o",
        s(&ds),
    ]);
    let prefix = d.path().join("sp");
    ok(&[
        "-q",
        "dataset",
        "split",
        s(&ds),
        "--test-fraction",
        "0.25",
        "--seed",
        "9",
        "-o",
        s(&prefix),
    ]);
    let (train, test) = (d.path().join("sp-train"), d.path().join("sp-test"));
    let (tr, te) = (info(&train), info(&test));
    assert_eq!(te["counts"]["kept"]["collided"], 750);
    assert_eq!(te["counts"]["kept"]["boundary"], 750);
    assert_eq!(tr["counts"]["kept"]["collided"], 2250);
    assert_eq!(tr["rows"], 4500);
    // Disjoint and complete: the pairs of both halves are the original pairs.
    let pairs = |dir: &Path| {
        let bytes = std::fs::read(dir.join("pairs.npy")).unwrap();
        let data = &bytes[128..];
        let mut v: Vec<[u8; 16]> = data.chunks(16).map(|c| c.try_into().unwrap()).collect();
        v.sort();
        v
    };
    let mut both = pairs(&train);
    both.extend(pairs(&test));
    both.sort();
    assert_eq!(both, pairs(&ds));
    // Deterministic.
    let again = d.path().join("again");
    ok(&[
        "-q",
        "dataset",
        "split",
        s(&ds),
        "--test-fraction",
        "0.25",
        "--seed",
        "9",
        "-o",
        s(&again),
    ]);
    assert_eq!(dir_bytes(&test), dir_bytes(&d.path().join("again-test")));

    let sub = d.path().join("sub");
    ok(&[
        "-q",
        "dataset",
        "subsample",
        s(&ds),
        "-n",
        "1001",
        "--seed",
        "1",
        "-o",
        s(&sub),
    ]);
    let v = info(&sub);
    assert_eq!(v["rows"], 1001);
    assert_eq!(v["counts"]["kept"]["collided"], 501);

    let svm = d.path().join("sub.svm");
    ok(&[
        "-q",
        "dataset",
        "export",
        s(&sub),
        "--format",
        "svmlight",
        "-o",
        s(&svm),
    ]);
    let text = std::fs::read_to_string(&svm).unwrap();
    assert_eq!(text.lines().count(), 1001);
    for line in text.lines() {
        let mut it = line.split(' ');
        assert!(matches!(it.next(), Some("+1") | Some("-1")));
        let idx: Vec<usize> = it
            .map(|f| f.split(':').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(idx, (1..=36).collect::<Vec<_>>());
    }
    let csv = d.path().join("sub.csv");
    ok(&[
        "-q",
        "dataset",
        "export",
        s(&sub),
        "--format",
        "csv",
        "-o",
        s(&csv),
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.starts_with("left.P0.x,left.P0.y,left.P0.z,"));
    assert!(header.ends_with("right.P5.z,label"));
    assert_eq!(text.lines().count(), 1002);
}

#[test]
fn random_off_grid_sets_are_deterministic_and_labelled_by_the_rule() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    ok(&[
        "-q",
        "sample",
        "sca",
        SETUP,
        "--random",
        "200000",
        "--seed",
        "4",
        "-o",
        s(&a),
        "--threads",
        "1",
    ]);
    ok(&[
        "-q",
        "sample",
        "sca",
        SETUP,
        "--random",
        "200000",
        "--seed",
        "4",
        "-o",
        s(&b),
        "--threads",
        "2",
    ]);
    assert_eq!(dir_bytes(&a), dir_bytes(&b));
    let v = info(&a);
    assert_eq!(v["sampling"]["drawn"], 200000);
    let rows = v["rows"].as_u64().unwrap();
    assert!(rows > 100, "only {rows} kept");
    // Re-derive each label from the stored f32 features.
    let feats = std::fs::read(a.join("features.npy")).unwrap();
    let labels = std::fs::read(a.join("labels.npy")).unwrap();
    let f: Vec<f32> = feats[128..]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let joints = std::fs::read(a.join("joints.npy")).unwrap();
    assert_eq!(joints.len() - 128, rows as usize * 14 * 4);
    for (r, l) in labels[128..].iter().enumerate() {
        let x = &f[r * 36..(r + 1) * 36];
        let mut dmin = f64::INFINITY;
        for k in 0..6 {
            for m in 6..12 {
                let d: f64 = (0..3)
                    .map(|c| (x[3 * k + c] as f64 - x[3 * m + c] as f64).powi(2))
                    .sum();
                dmin = dmin.min(d.sqrt());
            }
        }
        match *l as i8 {
            -1 => assert!(dmin < 0.2 + 1e-6, "row {r}: {dmin}"),
            1 => assert!(
                (0.3 - 1e-6..=0.33 + 1e-6).contains(&dmin),
                "row {r}: {dmin}"
            ),
            other => panic!("label {other}"),
        }
    }
}

#[test]
fn numpy_opens_the_arrays() {
    let probe = Command::new("python3")
        .args(["-c", "import numpy"])
        .output();
    if !probe.map(|o| o.status.success()).unwrap_or(false) {
        // CI installs numpy (.ci/run); elsewhere the check is optional.
        assert!(std::env::var_os("CI").is_none(), "numpy is required in CI");
        eprintln!("numpy not installed: skipping");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("ds");
    ok(&[
        "-q",
        "sample",
        "sca",
        SETUP,
        "--step",
        "40",
        "--keep-fraction",
        "0.01",
        "--keep-joints",
        "-o",
        s(&ds),
    ]);
    let rows = info(&ds)["rows"].as_u64().unwrap();
    let script = format!(
        "import numpy as np, json, sys\n\
         d = sys.argv[1]\n\
         f = np.load(d + '/features.npy'); l = np.load(d + '/labels.npy')\n\
         p = np.load(d + '/pairs.npy'); j = np.load(d + '/joints.npy')\n\
         assert f.shape == ({rows}, 36) and f.dtype == np.float32, f.shape\n\
         assert l.shape == ({rows},) and l.dtype == np.int8\n\
         assert p.shape == ({rows}, 2) and p.dtype == np.uint64\n\
         assert j.shape == ({rows}, 14)\n\
         assert set(np.unique(l)) <= {{-1, 1}}\n\
         m = json.load(open(d + '/meta.json'))\n\
         assert m['counts']['kept']['collided'] == int((l == -1).sum())\n"
    );
    let out = Command::new("python3")
        .args(["-c", &script, s(&ds)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn bad_input_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("ds");
    ok(&["-q", "sample", "sca", SETUP, "--step", "60", "-o", s(&ds)]);
    assert_input_error(
        &tandem(&["sample", "sca", SETUP, "--step", "60", "-o", s(&ds)]),
        &["exists; pass --force"],
    );
    assert_input_error(
        &tandem(&[
            "sample",
            "sca",
            SETUP,
            "--step",
            "60",
            "--shard",
            "4/3",
            "-o",
            s(&d.path().join("x")),
        ]),
        &["--shard 4/3"],
    );
    assert_input_error(
        &tandem(&[
            "sample",
            "sca",
            SETUP,
            "--shard",
            "two",
            "-o",
            s(&d.path().join("x")),
        ]),
        &["--shard", "I/N"],
    );
    assert_input_error(
        &tandem(&[
            "sample",
            "sca",
            SETUP,
            "--keep-fraction",
            "1.5",
            "-o",
            s(&d.path().join("x")),
        ]),
        &["--keep-fraction"],
    );
    // An output below a regular file cannot be created.
    let file = d.path().join("file");
    std::fs::write(&file, "x").unwrap();
    assert_input_error(
        &tandem(&[
            "sample",
            "sca",
            SETUP,
            "--step",
            "60",
            "-o",
            s(&file.join("sub")),
        ]),
        &["file"],
    );
    assert!(!d.path().join("x").exists());
    // Shards of different setups are not merged.
    let other = d.path().join("other.toml");
    let text = std::fs::read_to_string(root().join(SETUP))
        .unwrap()
        .replace("max = 0.1", "max = 0.2");
    std::fs::write(&other, text).unwrap();
    std::fs::copy(
        root().join("kinematics/iiwa7.toml"),
        d.path().join("iiwa7.toml"),
    )
    .unwrap();
    let (p1, p2) = (d.path().join("p1"), d.path().join("p2"));
    ok(&[
        "-q",
        "sample",
        "sca",
        SETUP,
        "--step",
        "60",
        "--shard",
        "1/2",
        "-o",
        s(&p1),
    ]);
    ok(&[
        "-q",
        "sample",
        "sca",
        s(&other),
        "--step",
        "60",
        "--shard",
        "2/2",
        "-o",
        s(&p2),
    ]);
    assert_input_error(
        &tandem(&[
            "dataset",
            "merge",
            s(&p1),
            s(&p2),
            "-o",
            s(&d.path().join("m")),
        ]),
        &["other inputs", "setup.sha256"],
    );
    assert_input_error(
        &tandem(&["dataset", "merge", s(&p1), "-o", s(&d.path().join("m"))]),
        &["shard 2/2 is missing"],
    );
    assert_input_error(
        &tandem(&["dataset", "info", s(d.path())]),
        &["no meta.json"],
    );
    // A truncated array is refused on open.
    let labels = ds.join("labels.npy");
    let bytes = std::fs::read(&labels).unwrap();
    std::fs::write(&labels, &bytes[..bytes.len() - 3]).unwrap();
    assert_input_error(
        &tandem(&["dataset", "info", s(&ds)]),
        &["labels.npy", "expected"],
    );
}

/// A dataset written before rows were distinct (no multiplicity fields in meta.json)
/// still opens, reads as one row per configuration pair, and splits without leaking.
#[test]
fn datasets_from_before_distinct_rows_still_open() {
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("old");
    common::sample_sca(&ds, &["--step", "60", "--all-rows"]);
    let path = ds.join("meta.json");
    let mut meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    for key in ["has_multiplicity", "has_equivalents"] {
        meta.as_object_mut().unwrap().remove(key).unwrap();
    }
    for key in [
        "distinct_configurations",
        "labelled_multiplicity",
        "kept_multiplicity",
    ] {
        meta["counts"].as_object_mut().unwrap().remove(key).unwrap();
    }
    meta["sampling"]
        .as_object_mut()
        .unwrap()
        .remove("rows")
        .unwrap();
    std::fs::write(&path, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
    let v = info(&ds);
    assert_eq!(v["sampling"]["rows"], "all");
    assert_eq!(v["rows"], 25_920);
    assert_eq!(v["total_multiplicity"], 25_920);
    assert_eq!(v["distinct_rows"], 277);
    let [train, test] = common::split_dataset(&ds, &d.path().join("sp"), "0.5", "0");
    let (tr, te) = (info(&train), info(&test));
    assert_eq!(
        tr["rows"].as_u64().unwrap() + te["rows"].as_u64().unwrap(),
        25_920
    );
    assert_eq!(
        tr["distinct_rows"].as_u64().unwrap() + te["distinct_rows"].as_u64().unwrap(),
        277
    );
}
