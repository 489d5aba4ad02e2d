//! Helpers shared by the tests that run the `tandem` binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `tandem` from the repository root.
pub fn tandem(args: &[&str]) -> Output {
    tandem_with_env(args, &[])
}

/// Runs `tandem` from the repository root with extra environment variables (e.g.
/// `SOURCE_DATE_EPOCH` for byte-identical model files).
pub fn tandem_with_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .envs(env.iter().copied())
        .current_dir(root())
        .output()
        .expect("run tandem")
}

/// Runs `tandem` and requires success.
pub fn ok(args: &[&str]) -> Output {
    let out = tandem(args);
    assert!(
        out.status.success(),
        "tandem {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// An input error: exit code 2, one line on stderr containing every needle, no panic.
pub fn assert_input_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from: {err}");
    }
}

/// `tandem -q sample sca kinematics/dual-iiwa.toml EXTRA... -o OUT`, which must succeed.
pub fn sample_sca(out: &Path, extra: &[&str]) {
    let mut args = vec!["-q", "sample", "sca", "kinematics/dual-iiwa.toml"];
    args.extend(extra);
    args.extend(["-o", s(out)]);
    ok(&args);
}

/// `tandem -q dataset split DS --test-fraction F --seed SEED -o PREFIX`, which must
/// succeed; returns PREFIX-train and PREFIX-test.
pub fn split_dataset(ds: &Path, prefix: &Path, fraction: &str, seed: &str) -> [PathBuf; 2] {
    ok(&[
        "-q",
        "dataset",
        "split",
        s(ds),
        "--test-fraction",
        fraction,
        "--seed",
        seed,
        "-o",
        s(prefix),
    ]);
    ["-train", "-test"].map(|p| {
        let mut name = prefix.as_os_str().to_owned();
        name.push(p);
        name.into()
    })
}

/// The authors' published Fender boundaries and test points (`../shared/published/
/// svmgrad-fender`, or `TANDEM_PUBLISHED_FENDER`), or `None` with a message when this
/// machine has no copy: a user's clone does not carry them.
pub fn published_fender(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("TANDEM_PUBLISHED_FENDER")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/published/svmgrad-fender"));
    if dir.join("36D-540k-CPSP-Model-Fender.txt").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "skipping {test}: the published Fender models are not at {} (set TANDEM_PUBLISHED_FENDER)",
            dir.display()
        );
        None
    }
}
