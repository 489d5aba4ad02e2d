//! Spheres of different radii and surface bands changed the label code: the reference
//! iiwa setups must still give byte-identical datasets. Compares `tandem sample sca` of
//! this build with a baseline binary of main (TANDEM_BASELINE, default
//! /work/baseline/tandem-new); skips with a message when there is none.

use crate::common::{root, s, tandem};

use std::path::{Path, PathBuf};
use std::process::Command;

fn baseline() -> Option<PathBuf> {
    let p = std::env::var_os("TANDEM_BASELINE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/baseline/tandem-new"));
    p.is_file().then_some(p)
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn reference_setups_give_the_baselines_datasets_byte_for_byte() {
    let Some(base) = baseline() else {
        eprintln!("skipped: no baseline binary (set TANDEM_BASELINE to a build of main)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    for (setup, step) in [
        ("kinematics/dual-iiwa.toml", "45"),
        ("kinematics/tri-iiwa.toml", "60"),
    ] {
        let name = Path::new(setup).file_stem().unwrap().to_str().unwrap();
        let ours = tmp.path().join(format!("{name}-ours"));
        let theirs = tmp.path().join(format!("{name}-base"));
        let args = |o: &Path| {
            vec![
                "sample".to_string(),
                "sca".into(),
                setup.into(),
                "--step".into(),
                step.into(),
                "--seed".into(),
                "3".into(),
                "-o".into(),
                s(o).into(),
                "-q".into(),
            ]
        };
        let a: Vec<String> = args(&ours);
        let out = tandem(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = Command::new(&base)
            .args(args(&theirs))
            .current_dir(root())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // One dataset directory per pair, or the dataset itself.
        let dirs = |d: &Path| -> Vec<PathBuf> {
            if d.join("meta.json").is_file() {
                vec![d.to_path_buf()]
            } else {
                let mut v: Vec<PathBuf> = std::fs::read_dir(d)
                    .unwrap()
                    .flatten()
                    .map(|e| e.path())
                    .collect();
                v.sort();
                v
            }
        };
        let (mine, base_dirs) = (dirs(&ours), dirs(&theirs));
        assert_eq!(mine.len(), base_dirs.len(), "{setup}");
        assert!(!mine.is_empty());
        for (m, b) in mine.iter().zip(&base_dirs) {
            let (fm, fb) = (files(m), files(b));
            assert_eq!(
                fm.iter().map(|f| &f.0).collect::<Vec<_>>(),
                fb.iter().map(|f| &f.0).collect::<Vec<_>>()
            );
            for ((n, x), (_, y)) in fm.iter().zip(&fb) {
                if n == "meta.json" {
                    // The output path is recorded; everything else must agree.
                    let strip = |v: &[u8]| {
                        String::from_utf8_lossy(v)
                            .replace(s(&ours), "OUT")
                            .replace(s(&theirs), "OUT")
                    };
                    assert_eq!(strip(x), strip(y), "{setup}: {n}");
                } else {
                    assert!(x == y, "{setup}: {} differs from the baseline's", n);
                }
            }
        }
    }
}
