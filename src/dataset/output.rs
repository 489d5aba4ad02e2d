//! Outputs that appear complete or not at all, and that never replace what tandem did not
//! write: the runtime crate's `output` module (which the native model writer uses too),
//! re-exported, plus what only the toolchain knows: which directories are its datasets
//! ([`DATASET`], recognised by their `meta.json`), so that `--force` may replace them.

use std::fs;
use std::path::Path;

pub use tandem_runtime::output::*;

/// What `--force` may replace at a dataset's path: a dataset directory (`meta.json` of a
/// `tandem-*` format), or a directory holding only such datasets (one per arm pair).
pub const DATASET: Owned<'static> = Owned::DirWhere(
    is_dataset_or_set,
    "a tandem dataset (a directory with tandem's meta.json)",
);

/// A dataset directory written under a temporary name ([`AtomicDir`] of a [`DATASET`]).
pub fn create_dataset_dir(dest: &Path, force: bool) -> Result<AtomicDir, OutputError> {
    AtomicDir::create_as(dest, force, DATASET)
}

fn is_dataset_or_set(dir: &Path) -> bool {
    is_dataset_dir(dir) || is_dataset_set(dir)
}

/// A directory with a `meta.json` whose `format` is one of tandem's.
fn is_dataset_dir(dir: &Path) -> bool {
    let Ok(text) = fs::read_to_string(dir.join("meta.json")) else {
        return false;
    };
    serde_json::from_str::<serde_json::Value>(&text).is_ok_and(|v| {
        v.get("format")
            .and_then(|f| f.as_str())
            .is_some_and(|f| f.starts_with("tandem-"))
    })
}

/// A non-empty directory whose every entry is a tandem dataset directory.
fn is_dataset_set(dir: &Path) -> bool {
    let Ok(entries) = fs::read_dir(dir) else {
        return false;
    };
    let mut any = false;
    for e in entries {
        let Ok(e) = e else { return false };
        if !(e.file_type().is_ok_and(|t| t.is_dir()) && is_dataset_dir(&e.path())) {
            return false;
        }
        any = true;
    }
    any
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dataset(dir: &Path) {
        fs::create_dir_all(dir).unwrap();
        fs::write(dir.join("meta.json"), r#"{"format": "tandem-sca-dataset"}"#).unwrap();
    }

    #[test]
    fn force_replaces_a_dataset_but_never_a_foreign_directory() {
        let t = tempfile::tempdir().unwrap();
        let foreign = t.path().join("thesis");
        fs::create_dir(&foreign).unwrap();
        fs::write(foreign.join("thesis.txt"), "years of work").unwrap();
        let err = create_dataset_dir(&foreign, true).err().unwrap();
        assert!(matches!(err, OutputError::NotOurs { .. }), "{err}");
        assert!(err.to_string().contains("thesis"), "{err}");
        assert_eq!(
            fs::read_to_string(foreign.join("thesis.txt")).unwrap(),
            "years of work"
        );

        let ours = t.path().join("d");
        dataset(&ours);
        assert!(matches!(
            create_dataset_dir(&ours, false),
            Err(OutputError::Exists(_))
        ));
        let out = create_dataset_dir(&ours, true).unwrap();
        dataset(out.path());
        fs::write(out.path().join("new"), "x").unwrap();
        out.commit().unwrap();
        assert!(ours.join("new").exists());
        // Nothing left beside it.
        let left: Vec<_> = fs::read_dir(t.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn a_set_of_datasets_is_ours_but_a_mixed_directory_is_not() {
        let t = tempfile::tempdir().unwrap();
        let set = t.path().join("set");
        dataset(&set.join("a-b"));
        dataset(&set.join("a-c"));
        assert!(DATASET.matches(&set));
        fs::write(set.join("notes.txt"), "mine").unwrap();
        assert!(!DATASET.matches(&set));
        let empty = t.path().join("empty");
        fs::create_dir(&empty).unwrap();
        assert!(!DATASET.matches(&empty));
    }
}
