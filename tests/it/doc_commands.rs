//! The docs cannot drift from the binary: every command README.md, docs/TUTORIAL.md and
//! docs/RECIPES.md show runs with this build's `tandem` and prints what they show
//! (scripts/doccheck.py); the `tandem run` ones, minutes each in the debug build, are
//! compared by .ci/run on the runs it makes, which this checks it does; the CI recipes
//! call scripts/tandem-ci.sh with the flags .ci/run passes it; and the C++, numpy and
//! Python-package recipes give the same Gamma.

use crate::common::{ok, root, s};

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Stdio};

const DOCS: [&str; 3] = ["README.md", "docs/TUTORIAL.md", "docs/RECIPES.md"];
const RECIPES: [&str; 2] = [
    "docs/recipes/github-actions.yml",
    "docs/recipes/gitlab-ci.yml",
];

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// scripts/doccheck.py --skip-run on the docs: runs every command but `tandem run` and
/// compares the output shown; returns the `tandem run` commands it left to CI.
fn doccheck_skipping_runs() -> BTreeSet<String> {
    let out = Command::new("python3")
        .arg(root().join("scripts/doccheck.py"))
        .args(["--tandem", env!("CARGO_BIN_EXE_tandem"), "--skip-run"])
        .args(DOCS)
        .current_dir(root())
        .output()
        .expect("run python3 scripts/doccheck.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "doccheck failed:\n{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains(" 0 failed"), "{stdout}");
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix("ci: "))
        .map(str::to_string)
        .collect()
}

/// (setup, flags) of every `tandem-ci.sh SETUP FLAGS...` call in TEXT (comments and
/// `echo` lines left out; a call ends at `)`, `|` or the line's end).
fn recipe_calls(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with("echo"))
        .filter_map(|l| l.split_once("tandem-ci.sh ").map(|(_, rest)| rest))
        .map(|rest| {
            let call = rest.split([')', '|']).next().unwrap().trim();
            let (setup, flags) = call.split_once(' ').unwrap_or((call, ""));
            (setup.to_string(), flags.trim().to_string())
        })
        .collect()
}

/// The `--recorded "CMD=LOG"` pairs of .ci/run's doccheck call.
fn recorded_in_ci() -> Vec<(String, String)> {
    read(".ci/run")
        .split("--recorded \"")
        .skip(1)
        .map(|rest| {
            let arg = rest.split('"').next().unwrap();
            let (cmd, log) = arg.rsplit_once('=').unwrap();
            (cmd.to_string(), log.to_string())
        })
        .collect()
}

#[test]
fn every_command_the_docs_show_runs_and_prints_what_they_show() {
    let left_to_ci = doccheck_skipping_runs();
    // Each `tandem run` the docs show is compared by .ci/run against a run it makes.
    let recorded: BTreeSet<String> = recorded_in_ci().into_iter().map(|(c, _)| c).collect();
    for cmd in &left_to_ci {
        assert!(
            recorded.contains(cmd),
            "`{cmd}` is shown but .ci/run records no run of it"
        );
    }
    assert!(left_to_ci.contains("tandem run --quick"), "{left_to_ci:?}");
}

#[test]
fn readme_is_short_and_keeps_its_links() {
    let readme = read("README.md");
    let lines = readme.lines().count();
    assert!(lines < 200, "README.md has {lines} lines");
    // .ci/run takes the test command from the block after this marker.
    assert!(readme.contains("<!-- ci:test -->\n```sh\ncargo test --workspace\n```"));
    // Every relative link and image of the README and the docs names a file that exists.
    for doc in DOCS.iter().chain(&["docs/CONCEPTS.md", "docs/RESULTS.md"]) {
        let text = read(doc);
        let dir = Path::new(doc).parent().unwrap();
        for part in text.split("](").skip(1) {
            let target = part.split(')').next().unwrap();
            if target.contains("://") || target.starts_with('#') {
                continue;
            }
            let p = root().join(dir).join(target);
            assert!(p.exists(), "{doc}: link to {target}, which does not exist");
        }
    }
}

#[test]
fn ci_recipes_call_the_script_with_the_flags_ci_runs() {
    let ci = recipe_calls(&read(".ci/run"));
    assert_eq!(ci.len(), 1, ".ci/run's calls of tandem-ci.sh: {ci:?}");
    let (ci_setup, ci_flags) = &ci[0];
    assert!(ci_flags.contains("--quick"), "{ci_flags}");
    let docs = read("docs/RECIPES.md");
    for recipe in RECIPES {
        let text = read(recipe);
        let calls = recipe_calls(&text);
        assert_eq!(calls.len(), 1, "{recipe}: {calls:?}");
        let (setup, flags) = &calls[0];
        assert_eq!(flags, ci_flags, "{recipe} and .ci/run pass different flags");
        assert_eq!(
            Path::new(setup).file_name(),
            Path::new(ci_setup).file_name(),
            "{recipe} gates another setup than .ci/run"
        );
        assert!(
            docs.contains(&text),
            "docs/RECIPES.md does not show {recipe} as it is"
        );
    }
    // The run the script makes there is the one the docs show with its output.
    let run = format!("tandem run --setup {ci_setup} {ci_flags}");
    let recorded = recorded_in_ci();
    assert!(
        recorded.iter().any(|(c, _)| *c == run),
        ".ci/run does not compare `{run}`: {recorded:?}"
    );
    // ...and the logs it compares are the ones the two runs write.
    let ci_run = read("scripts/ci-run.sh");
    assert!(ci_run.contains("\"$t\" run --quick) | tee \"$out/run.log\""));
    assert!(recorded.contains(&(
        "tandem run --quick".to_string(),
        "target/ci-run/run.log".to_string()
    )));
    assert!(read(".ci/run").contains("| tee target/ci-cell/run.log"));
    let script = read("scripts/tandem-ci.sh");
    assert!(script.contains("\"$tandem\" setup check \"$setup\""));
    assert!(script.contains("\"$tandem\" run --setup \"$setup\" \"$@\""));
    assert!(script.contains("GITHUB_STEP_SUMMARY"));
}

/// The block after the line `after` in TEXT: the lines of the next fenced block.
fn block_after(text: &str, after: &str) -> Vec<String> {
    let rest = &text[text.find(after).unwrap_or_else(|| panic!("no `{after}`"))..];
    rest.lines()
        .skip_while(|l| !l.starts_with("```"))
        .skip(1)
        .skip_while(|l| !l.starts_with("```"))
        .skip(1)
        .take_while(|l| !l.starts_with("```"))
        .map(str::to_string)
        .collect()
}

#[test]
fn cpp_and_python_recipes_give_the_same_gamma() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    let model = "models/dual-iiwa/boundary.tndm";
    ok(&[
        "export",
        model,
        "--format",
        "json",
        "-o",
        s(&d("boundary.json")),
    ]);
    ok(&[
        "export",
        model,
        "--format",
        "svmgrad",
        "-o",
        s(&d("boundary.txt")),
    ]);
    let rows = d("rows");
    ok(&[
        "-q",
        "sample",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--step",
        "40",
        "--max-per-label",
        "3",
        "--seed",
        "1",
        "-o",
        s(&rows),
    ]);
    let py = root().join("docs/recipes/gamma.py");
    let python = |extra: &[&str]| {
        let out = Command::new("python3")
            .arg(&py)
            .args(["boundary.json", "rows"])
            .args(extra)
            .current_dir(dir.path())
            .output()
            .expect("run python3");
        assert!(
            out.status.success(),
            "gamma.py: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let printed = python(&[]);
    let docs = read("docs/RECIPES.md");
    let shown = block_after(
        &docs,
        "python3 docs/recipes/gamma.py boundary.json rows\n```",
    );
    // The same rows, labels and verdicts; Gamma to 1e-9: numpy's matrix product (the
    // squared distances) rounds differently across numpy versions and CPUs (13 digits
    // of one row moved by 4e-12 between numpy releases).
    let printed_lines: Vec<&str> = printed.lines().collect();
    assert_eq!(
        printed_lines.len(),
        shown.len(),
        "{printed_lines:?} vs {shown:?}"
    );
    for (p, d) in printed_lines.iter().zip(&shown) {
        let (p, d): (Vec<&str>, Vec<&str>) = (
            p.split_whitespace().collect(),
            d.split_whitespace().collect(),
        );
        assert_eq!(
            (p[0], p[2]),
            (d[0], d[2]),
            "docs/RECIPES.md shows another row"
        );
        let (gp, gd): (f64, f64) = (p[1].parse().unwrap(), d[1].parse().unwrap());
        assert!(
            (gp - gd).abs() <= 1e-9 * gd.abs().max(1.0),
            "docs/RECIPES.md shows Gamma {gd}, gamma.py printed {gp}"
        );
    }
    // The recipes' sources are shown as they are.
    for src in [
        "docs/recipes/svmgrad_gamma.cpp",
        "docs/recipes/gamma.py",
        "docs/recipes/package.py",
    ] {
        assert!(
            docs.contains(&read(src)),
            "docs/RECIPES.md does not show {src} as it is"
        );
    }
    let gammas: Vec<f64> = printed
        .lines()
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    // The package's recipe (python/tests runs it against this output) shows the same
    // rows' Gamma, from the runtime's kernel: equal up to rounding.
    let package = block_after(
        &docs,
        "python3 docs/recipes/package.py models/dual-iiwa/boundary.tndm rows kinematics/dual-iiwa.toml\n```",
    );
    assert_eq!(package.len(), gammas.len() + 1, "{package:?}");
    for (line, g) in package.iter().zip(&gammas) {
        let p: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!(
            (p - g).abs() <= 1e-9 * g.abs().max(1.0),
            "package {p} vs numpy {g}"
        );
    }
    if Command::new("g++").arg("--version").output().is_err() {
        eprintln!("g++ not installed: the C++ recipe is not compiled");
        return;
    }
    let exe = d("svmgrad_gamma");
    let cc = Command::new("g++")
        .args(["-O2", "-Wall", "-Werror", "-o", s(&exe)])
        .arg(root().join("docs/recipes/svmgrad_gamma.cpp"))
        .output()
        .unwrap();
    assert!(
        cc.status.success(),
        "g++: {}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let features = python(&["6", "--features"]);
    let mut child = Command::new(&exe)
        .arg(d("boundary.txt"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(features.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let cpp: Vec<Vec<f64>> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(cpp.len(), gammas.len());
    for (row, g) in cpp.iter().zip(&gammas) {
        assert_eq!(row.len(), 37, "Gamma and 36 gradient components");
        // The SVMGrad text rounds the basis to its printed digits (docs/FORMATS.md, 2).
        assert!(
            (row[0] - g).abs() <= 1e-6 * g.abs().max(1.0),
            "C++ {} vs Python {g}",
            row[0]
        );
    }
}
