//! Bad input across every subcommand, as a careless or hostile user gives it: each case
//! must end with exit code 2 (an input error) in one line on stderr that names the file
//! or flag and the field at fault, without a panic, and must leave the working directory
//! exactly as it was (no partial output, no temporary, nothing deleted).

use crate::common;
use crate::common::{root, s};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Everything the cases refer to, made once in a temporary directory.
struct World {
    _dir: tempfile::TempDir,
    d: PathBuf,
}

impl World {
    fn p(&self, rel: &str) -> String {
        s(&self.d.join(rel)).to_string()
    }
}

fn run<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run tandem")
}

fn ok(args: &[&str]) {
    let out = run(args);
    assert!(
        out.status.success(),
        "tandem {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Path -> (size, first bytes digest) of every entry under `dir`.
fn listing(dir: &Path) -> BTreeMap<PathBuf, (bool, u64, u32)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let m = std::fs::symlink_metadata(&p).unwrap();
            let crc = if m.is_file() {
                crc32fast::hash(&std::fs::read(&p).unwrap())
            } else {
                0
            };
            if m.is_dir() {
                stack.push(p.clone());
            }
            out.insert(p, (m.is_dir(), m.len(), crc));
        }
    }
    out
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// The shipped robot and setup with `from` replaced by `to` (the replacement must apply).
fn variant(src: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(root().join(src)).unwrap();
    assert!(text.contains(from), "{src} has no `{from}`");
    text.replacen(from, to, 1)
}

fn world() -> World {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_path_buf();
    let w = World { _dir: dir, d };
    let k = w.d.join("k");
    for f in [
        "dual-iiwa.toml",
        "iiwa7.toml",
        "iiwa14.urdf",
        "iiwa14-urdf.toml",
    ] {
        std::fs::create_dir_all(&k).unwrap();
        std::fs::copy(root().join("kinematics").join(f), k.join(f)).unwrap();
    }
    let robot = |name: &str, from: &str, to: &str| {
        write(&k.join(name), &variant("kinematics/iiwa7.toml", from, to));
    };
    robot("nan.toml", "d = 0.40", "d = nan");
    robot("mm.toml", "d = 0.34", "d = 340");
    robot("huge.toml", "d = 0.40", "d = 1e308");
    robot(
        "noconv.toml",
        "[convention]\nname = \"sca-reference\"\nros_urdf_signs = [1, -1, 1, -1, 1, -1, 1]",
        "",
    );
    robot("dupjoint.toml", "name = \"q2\"", "name = \"q1\"");
    robot("limits.toml", "limit = [-170, 170]", "limit = [170, -170]");
    robot("radius.toml", "radius = 0.10", "radius = -0.10");
    robot("velocity.toml", "velocity = 98", "velocity = 0");
    robot("syntax.toml", "alpha = 90", "alpha = = 90");
    robot("unknown.toml", "alpha = 90", "alpha = 90\nalhpa = 90");
    robot("badframe.toml", "at = { frame = 4 }", "at = { frame = 40 }");
    let urdf = std::fs::read_to_string(k.join("iiwa14.urdf")).unwrap();
    write(
        &k.join("undeclared.urdf"),
        &urdf.replacen("<child link=\"link_3\"/>", "<child link=\"link_33\"/>", 1),
    );
    write(
        &k.join("malformed.urdf"),
        &urdf.replacen("</joint>", "</jont>", 1),
    );
    let urdf_robot = |name: &str, file: &str| {
        write(
            &k.join(name),
            &variant(
                "kinematics/iiwa14-urdf.toml",
                "file = \"iiwa14.urdf\"",
                &format!("file = \"{file}\""),
            ),
        );
    };
    urdf_robot("undeclared-urdf.toml", "undeclared.urdf");
    urdf_robot("malformed-urdf.toml", "malformed.urdf");
    write(
        &k.join("nobase-urdf.toml"),
        &variant(
            "kinematics/iiwa14-urdf.toml",
            "base_link = \"link_0\"",
            "base_link = \"link_00\"",
        ),
    );
    let setup = |name: &str, from: &str, to: &str| {
        write(
            &k.join(name),
            &variant("kinematics/dual-iiwa.toml", from, to),
        );
    };
    setup(
        "norobot.toml",
        "robot = \"iiwa7.toml\"",
        "robot = \"gone.toml\"",
    );
    setup(
        "unknownjoint.toml",
        "q7 = { fixed = 0 }",
        "q7 = { fixed = 0 }\nq9 = { fixed = 0 }",
    );
    setup("values.toml", "values = [-170, 10]", "values = [-190, 10]");
    setup(
        "hyper.toml",
        "[labels]",
        "[boundary]\nc = 223\nsigma = -0.7\n\n[labels]",
    );
    setup(
        "range.toml",
        "q1 = { step = 20 }",
        "q1 = { from = -200, to = 170, step = 20 }",
    );
    setup(
        "pair.toml",
        "arms = [\"left\", \"right\"]",
        "arms = [\"left\", \"middle\"]",
    );
    setup(
        "base.toml",
        "xyz = [0.0, 0.0, 0.0]",
        "xyz = [nan, 0.0, 0.0]",
    );
    setup(
        "empty-filter.toml",
        "{ axis = \"z\", min = 0.34 }",
        "{ axis = \"z\", min = 30 }",
    );
    setup("other.toml", "-1.3, 0.144383", "-1.0, 0.144383");
    // A dataset, a model, a second setup's dataset, shards of two seeds.
    let ds = w.p("ds");
    ok(&[
        "-q",
        "sample",
        "sca",
        &w.p("k/dual-iiwa.toml"),
        "--step",
        "60",
        "--max-per-label",
        "300",
        "-o",
        &ds,
    ]);
    ok(&[
        "-q",
        "sample",
        "sca",
        &w.p("k/other.toml"),
        "--step",
        "60",
        "--max-per-label",
        "300",
        "-o",
        &w.p("other-ds"),
    ]);
    ok(&[
        "-q",
        "train",
        "svm",
        &ds,
        "-o",
        &w.p("b.tndm"),
        "--kmax",
        "30",
    ]);
    for (i, seed) in [(1, "0"), (2, "1")] {
        ok(&[
            "-q",
            "sample",
            "sca",
            &w.p("k/dual-iiwa.toml"),
            "--step",
            "60",
            "--shard",
            &format!("{i}/2"),
            "--seed",
            seed,
            "--max-per-label",
            "100",
            "-o",
            &w.p(&format!("shard{i}")),
        ]);
    }
    // Corrupted copies of the dataset.
    let copy = |name: &str| {
        let to = w.d.join(name);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(&ds).unwrap().flatten() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
        to
    };
    let flipped = copy("flipped");
    let mut bytes = std::fs::read(flipped.join("features.npy")).unwrap();
    bytes[1000] ^= 0x10;
    std::fs::write(flipped.join("features.npy"), bytes).unwrap();
    let counts = copy("counts");
    let meta = std::fs::read_to_string(counts.join("meta.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&meta).unwrap();
    let c = v["counts"]["kept"]["collided"].as_u64().unwrap();
    v["counts"]["kept"]["collided"] = (c + 3).into();
    v["counts"]["kept"]["boundary"] =
        (v["counts"]["kept"]["boundary"].as_u64().unwrap() - 3).into();
    std::fs::write(counts.join("meta.json"), v.to_string()).unwrap();
    let truncated = copy("truncated");
    let bytes = std::fs::read(truncated.join("features.npy")).unwrap();
    std::fs::write(truncated.join("features.npy"), &bytes[..bytes.len() - 144]).unwrap();
    let badmeta = copy("badmeta");
    std::fs::write(badmeta.join("meta.json"), "{\"format\": ").unwrap();
    // Only one label: the boundary rows of the dataset, with a meta that says so.
    let one = copy("oneclass");
    let labels = std::fs::read(one.join("labels.npy")).unwrap();
    let rows: Vec<usize> = (0..labels.len() - 128)
        .filter(|i| labels[128 + i] == 1)
        .collect();
    let keep = |file: &str, width: usize| {
        let b = std::fs::read(one.join(file)).unwrap();
        let (head, data) = b.split_at(128);
        // The shape in the header, padded with spaces to keep its length.
        let old = format!("({},", labels.len() - 128).into_bytes();
        let new = format!("({},", rows.len()).into_bytes();
        let at = head
            .windows(old.len())
            .position(|w| w == old.as_slice())
            .unwrap();
        let mut out = head[..at].to_vec();
        out.extend_from_slice(&new);
        let rest = &head[at + old.len()..];
        let pad = old.len() - new.len();
        let nl = rest.len() - 1;
        out.extend_from_slice(&rest[..nl - pad]);
        out.extend(std::iter::repeat_n(b' ', pad));
        out.push(b'\n');
        for r in &rows {
            out.extend_from_slice(&data[r * width..(r + 1) * width]);
        }
        std::fs::write(one.join(file), out).unwrap();
    };
    keep("features.npy", 144);
    keep("labels.npy", 1);
    keep("pairs.npy", 16);
    if one.join("multiplicity.npy").exists() {
        keep("multiplicity.npy", 8);
    }
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("meta.json")).unwrap()).unwrap();
    v["counts"]["kept"]["collided"] = 0.into();
    v["counts"]["kept"]["boundary"] = rows.len().into();
    v["rows"] = rows.len().into();
    v.as_object_mut().unwrap().remove("checksums");
    std::fs::write(one.join("meta.json"), v.to_string()).unwrap();
    // Somebody's things, which --force must never touch.
    write(&w.d.join("thesis/thesis.txt"), "years of work");
    write(&w.d.join("notes.txt"), "mine");
    write(&w.d.join("afile"), "x");
    write(&w.d.join("existing.json"), "{}");
    write(&w.d.join("not-a-model.tndm"), "hello");
    write(&w.d.join("bad.svmgrad"), "36 2 0.0\n0.5\nnot-a-number\n");
    write(&w.d.join("demos-bad/demo_0.csv"), "t,x,y\n0,1\n");
    std::fs::create_dir_all(w.d.join("plots-taken/gamma-histogram.svg")).unwrap();
    w
}

/// One bad input: the arguments (`@/` stands for the world's directory), the exit
/// code, and what the one-line message must contain.
struct Case {
    args: &'static str,
    code: i32,
    needles: &'static [&'static str],
}

const fn bad(args: &'static str, needles: &'static [&'static str]) -> Case {
    Case {
        args,
        code: 2,
        needles,
    }
}

const CASES: &[Case] = &[
    // Robot files.
    bad("robot show @/k/missing.toml", &["missing.toml"]),
    bad(
        "robot show @/k/nan.toml",
        &["nan.toml", "joint[2].d", "finite"],
    ),
    bad("robot show @/k/mm.toml", &["mm.toml", "units.length", "mm"]),
    bad("robot show @/k/huge.toml", &["huge.toml", "units.length"]),
    bad("robot show @/k/noconv.toml", &["noconv.toml", "convention"]),
    bad(
        "robot show @/k/dupjoint.toml",
        &["dupjoint.toml", "joint[1].name"],
    ),
    bad(
        "robot show @/k/limits.toml",
        &["limits.toml", "joint[0].limit"],
    ),
    bad(
        "robot show @/k/radius.toml",
        &["radius.toml", "point[0].radius"],
    ),
    bad(
        "robot show @/k/velocity.toml",
        &["velocity.toml", "joint[0].velocity"],
    ),
    bad("robot show @/k/syntax.toml", &["syntax.toml:"]),
    bad("robot show @/k/unknown.toml", &["unknown.toml", "alhpa"]),
    bad(
        "robot show @/k/badframe.toml",
        &["badframe.toml", "point[3].at.frame"],
    ),
    bad(
        "robot show @/k/undeclared-urdf.toml",
        &["undeclared.urdf:", "link_33", "not declared"],
    ),
    bad("robot show @/k/malformed-urdf.toml", &["malformed.urdf:"]),
    bad(
        "robot show @/k/nobase-urdf.toml",
        &["nobase-urdf.toml", "urdf.base_link", "link_00"],
    ),
    bad(
        "robot fk @/k/iiwa7.toml --q 0.1,0.2",
        &["expected 7 joint values"],
    ),
    bad(
        "robot fk @/k/iiwa7.toml --q 0.1,x,0,0,0,0,0",
        &["--q", "`x`"],
    ),
    // Global options.
    bad("--threads 0 robot show @/k/iiwa7.toml", &["--threads"]),
    bad(
        "--threads 100000 robot show @/k/iiwa7.toml",
        &["--threads 100000", "at most"],
    ),
    // Setups.
    bad("setup check @/k/missing.toml", &["missing.toml"]),
    bad(
        "setup check @/k/norobot.toml",
        &["norobot.toml", "arm[0].robot", "gone.toml"],
    ),
    bad(
        "setup check @/k/dual-iiwa.toml --step 1e-9",
        &["dual-iiwa.toml", "joint 1", "coarser"],
    ),
    bad("setup check @/k/dual-iiwa.toml --step 0", &["step"]),
    bad(
        "setup check @/k/unknownjoint.toml",
        &["unknownjoint.toml", "grid.q9"],
    ),
    bad(
        "setup check @/k/values.toml",
        &["values.toml", "grid.q5.values[0]", "-190", "deg"],
    ),
    bad(
        "setup check @/k/range.toml",
        &["range.toml", "grid.q1", "-200", "[-170, 170] deg"],
    ),
    bad("setup check @/k/pair.toml", &["pair.toml", "middle"]),
    bad(
        "setup check @/k/hyper.toml",
        &["hyper.toml", "boundary.sigma", "positive"],
    ),
    bad("setup check @/k/base.toml", &["base.toml", "arm[0].base"]),
    // Sampling.
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 -o @/thesis --force",
        &["thesis", "not a tandem dataset"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 -o @/notes.txt --force",
        &["notes.txt", "not a tandem dataset"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 -o /dev/null --force",
        &["/dev/null", "not a tandem dataset"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 -o @/ds",
        &["ds", "exists", "--force"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 -o @/afile/ds",
        &["afile", "not a directory"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 --shard 0/2 -o @/new",
        &["--shard 0/2"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 --keep-fraction 2 -o @/new",
        &["--keep-fraction"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 60 --max-per-label 0 -o @/new",
        &["--max-per-label"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --random 0 -o @/new",
        &["--random"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 2 -o @/new",
        &["configurations needs up to", "GB", "coarser --step"],
    ),
    bad(
        "sample sca @/k/dual-iiwa.toml --step 0.5 -o @/new",
        &["configurations per arm", "coarser --step"],
    ),
    bad(
        "sample sca @/k/mm-setup.toml --step 60 -o @/new",
        &["mm.toml", "units.length"],
    ),
    bad(
        "sample workspace @/k/dual-iiwa.toml --arm middle -o @/new",
        &["middle"],
    ),
    bad(
        "sample workspace @/k/dual-iiwa.toml --arm left -o @/thesis --force",
        &["thesis", "not a tandem dataset"],
    ),
    // Datasets.
    bad("dataset info @/thesis", &["thesis", "no meta.json"]),
    bad(
        "dataset info @/flipped",
        &["flipped/features.npy", "checksum"],
    ),
    bad(
        "dataset info @/counts",
        &["counts/meta.json", "counts.kept"],
    ),
    bad("dataset info @/truncated", &["truncated/features.npy"]),
    bad("dataset info @/badmeta", &["badmeta/meta.json", "line"]),
    bad(
        "dataset split @/ds --test-fraction 1.5 -o @/sp",
        &["--test-fraction"],
    ),
    bad(
        "dataset split @/flipped --test-fraction 0.5 -o @/sp",
        &["flipped/features.npy", "checksum"],
    ),
    bad(
        "dataset subsample @/ds -n 100 -o @/thesis --force",
        &["thesis", "not a tandem dataset"],
    ),
    bad(
        "dataset export @/ds --format csv -o @/thesis --force",
        &["thesis", "not a regular file"],
    ),
    bad(
        "dataset merge @/ds @/ds -o @/merged",
        &["ds", "not a shard"],
    ),
    bad(
        "dataset merge @/shard1 @/shard2 -o @/merged",
        &["shard2", "sampling.seed: 1 vs 0"],
    ),
    // Training.
    bad("train svm @/missing -o @/m.tndm", &["missing"]),
    bad("train svm @/ds -o @/m.tndm --kmax 0", &["--kmax"]),
    bad("train svm @/ds -o @/b.tndm", &["b.tndm", "exists"]),
    bad(
        "train svm @/ds -o @/not-a-model.tndm --force --kmax 20",
        &["not-a-model.tndm", "a tandem model file"],
    ),
    bad("train svm @/ds -o @/m.tndm --sigma -1", &["sigma", "-1"]),
    bad(
        "train svm @/ds -o @/m.tndm --kmax lots",
        &["--kmax", "lots", "tandem train svm --help"],
    ),
    bad("sample sca", &["<SETUP>", "tandem sample sca --help"]),
    bad(
        "train svm @/counts -o @/m.tndm --kmax 20",
        &["counts/meta.json", "counts.kept"],
    ),
    bad("train gmm @/ds -o @/m.tndm", &["ds"]),
    // Evaluation.
    bad(
        "eval @/b.tndm @/other-ds",
        &["other-ds", "--allow-other-setup"],
    ),
    bad(
        "eval @/b.tndm @/oneclass",
        &["oneclass", "no collided (-1) pairs", "FPR"],
    ),
    bad("eval @/b.tndm @/ds --max-fpr 2", &["--max-fpr"]),
    bad(
        "eval @/b.tndm @/ds --json @/existing.json",
        &["existing.json", "exists"],
    ),
    bad(
        "eval @/b.tndm @/ds --json @/thesis --force",
        &["thesis", "not a regular file"],
    ),
    bad(
        "eval @/b.tndm @/ds --plots @/afile",
        &["afile", "not a directory"],
    ),
    bad(
        "eval @/b.tndm @/ds --json @/out.json --plots @/plots-taken",
        &["gamma-histogram.svg"],
    ),
    bad(
        "eval @/not-a-model.tndm @/ds",
        &["not-a-model.tndm", "not a tandem model file"],
    ),
    bad("eval @/b.tndm @/ds --max-rmse 1", &["--max-rmse", "LPV-DS"]),
    bad(
        "eval @/b.tndm @/flipped",
        &["flipped/features.npy", "checksum"],
    ),
    bad(
        "report compare @/b.tndm --data @/ds -o @/thesis --force",
        &["thesis", "not a regular file"],
    ),
    // Closed loop.
    bad(
        "verify sca @/k/other.toml @/b.tndm --scenarios 2",
        &["b.tndm", "--allow-other-setup"],
    ),
    bad(
        "verify sca @/k/dual-iiwa.toml @/b.tndm --scenarios 2 --plots @/afile",
        &["afile", "not a directory"],
    ),
    bad(
        "verify sca @/k/dual-iiwa.toml @/b.tndm @/b.tndm --scenarios 2",
        &["dual-iiwa.toml", "model"],
    ),
    // Models and exports.
    bad(
        "model info @/not-a-model.tndm",
        &["not-a-model.tndm", "TNDM"],
    ),
    bad(
        "export @/b.tndm --format svmgrad -o @/thesis --force",
        &["thesis", "not a regular file"],
    ),
    bad(
        "import svmgrad @/bad.svmgrad -o @/m.tndm",
        &["bad.svmgrad", "line"],
    ),
    bad("query workspace @/b.tndm --point 0,0,1", &["b.tndm"]),
    bad(
        "query boundary @/b.tndm --setup @/k/other.toml --q 0,0,0,0,0,0,0 --q 0,0,0,0,0,0,0",
        &["b.tndm", "--allow-other-setup"],
    ),
    bad(
        "check svmgrad-data @/b.tndm @/bad.svmgrad",
        &["bad.svmgrad"],
    ),
    bad("workspace export @/b.tndm -o @/ws-out", &["b.tndm"]),
    // The main job.
    bad("run --quick --out @/afile", &["afile", "not a directory"]),
    bad("run --quick --out @/thesis", &["thesis", ".stamps"]),
    bad(
        "run --quick --setup @/k/missing.toml --out @/new-run",
        &["missing.toml"],
    ),
    // Demonstrations.
    bad("fit lpvds @/missing-demos -o @/m.tndm", &["missing-demos"]),
    bad("fit lpvds @/demos-bad -o @/m.tndm", &["demo_0.csv"]),
];

#[test]
fn every_bad_input_is_one_line_exit_2_and_leaves_the_disk_alone() {
    let w = world();
    // A setup whose robot is typed in mm under "m".
    write(
        &w.d.join("k/mm-setup.toml"),
        &variant(
            "kinematics/dual-iiwa.toml",
            "robot = \"iiwa7.toml\"",
            "robot = \"mm.toml\"",
        ),
    );
    assert!(CASES.len() >= 60, "{} cases", CASES.len());
    let mut failures = Vec::new();
    for case in CASES {
        let args: Vec<String> = case
            .args
            .split_whitespace()
            .map(|a| a.replace("@/", &format!("{}/", w.d.display())))
            .collect();
        let before = listing(&w.d);
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        let after = listing(&w.d);
        let mut why = Vec::new();
        if out.status.code() != Some(case.code) {
            why.push(format!(
                "exit {:?}, expected {}",
                out.status.code(),
                case.code
            ));
        }
        if err.contains("panicked") {
            why.push("panicked".into());
        }
        if err.trim_end().lines().count() != 1 {
            why.push("not one line".into());
        }
        if err.matches("(os error").count() > 1 {
            why.push("an OS error printed twice".into());
        }
        if err.contains("Some(") || err.contains("{ ") {
            why.push("Rust debug formatting".into());
        }
        for n in case.needles {
            let n = n.replace("@/", &format!("{}/", w.d.display()));
            if !err.contains(&n) {
                why.push(format!("no `{n}`"));
            }
        }
        if before != after {
            let added: Vec<_> = after.keys().filter(|k| !before.contains_key(*k)).collect();
            let changed: Vec<_> = before
                .iter()
                .filter(|(k, v)| after.get(*k) != Some(v))
                .map(|(k, _)| k)
                .collect();
            why.push(format!(
                "disk changed: added {added:?}, changed or removed {changed:?}"
            ));
        }
        if !why.is_empty() {
            failures.push(format!(
                "tandem {}: {}\n    stderr: {}",
                case.args,
                why.join("; "),
                err.trim_end()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    for args in [
        &["robot", "show", "kinematics/iiwa7.toml"][..],
        &[
            "setup",
            "check",
            "kinematics/dual-iiwa.toml",
            "--step",
            "60",
        ][..],
    ] {
        // The reading end is closed before tandem writes: every write fails with EPIPE.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args(args)
            .current_dir(root())
            .stdout(writer)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(err.is_empty(), "{args:?}: {err}");
    }
}

#[test]
fn empty_outputs_succeed_with_a_warning_and_steps_print_as_typed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let setup = d.join("empty-filter.toml");
    std::fs::copy(root().join("kinematics/iiwa7.toml"), d.join("iiwa7.toml")).unwrap();
    write(
        &setup,
        &variant(
            "kinematics/dual-iiwa.toml",
            "{ axis = \"z\", min = 0.34 }",
            "{ axis = \"z\", min = 30 }",
        ),
    );
    let out = run(&[
        "sample",
        "sca",
        s(&setup),
        "--step",
        "60",
        "-o",
        s(&d.join("empty")),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning:") && err.contains("no rows") && err.contains("filters"),
        "{err}"
    );

    let ds = d.join("ds");
    common::sample_sca(&ds, &["--step", "60", "--max-per-label", "5"]);
    let out = run(&[
        "dataset",
        "split",
        s(&ds),
        "--test-fraction",
        "0.01",
        "-o",
        s(&d.join("sp")),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning:") && err.contains("sp-test") && err.contains("empty"),
        "{err}"
    );

    let out = run(&["dataset", "info", s(&ds)]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("step 60 deg"), "{text}");
    assert!(
        text.contains("rule paper") && text.contains("at most 5 per label"),
        "{text}"
    );
    assert!(text.contains("checksums: every array matches"), "{text}");
}
