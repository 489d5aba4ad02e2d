//! The run directory and the inputs a run writes into it: a run fills a new or empty
//! directory or resumes an earlier run's; without `--setup` / `--demos` from a checkout,
//! the embedded default setup and demonstrations are written into it.

use std::path::{Path, PathBuf};

use super::PipelineError;
use crate::dataset::write_file_atomic;
use crate::kinematics::setup::DEFAULT_SETUP_NAME;
use crate::kinematics::Setup;

/// A run writes into a new or empty directory, or resumes one that holds an earlier
/// run's stamps; anything else is somebody's directory, which it will not fill.
pub(super) fn check_run_dir(out: &Path) -> Result<(), PipelineError> {
    let Ok(meta) = std::fs::symlink_metadata(out) else {
        return Ok(());
    };
    if !meta.is_dir() {
        return Err(PipelineError::invalid(format!(
            "{}: --out: exists and is not a directory; expected a run directory (new, empty, or an earlier run's)",
            out.display()
        )));
    }
    let empty = std::fs::read_dir(out)
        .map_err(PipelineError::io(out))?
        .next()
        .is_none();
    if !empty && !out.join(".stamps").is_dir() {
        return Err(PipelineError::invalid(format!(
            "{}: --out: holds files but no .stamps of an earlier tandem run; choose a new or empty directory",
            out.display()
        )));
    }
    Ok(())
}

/// The setup a run without `--setup` reads (see [`resolve_setup`]), without writing it.
pub(super) fn default_setup() -> Result<Setup, PipelineError> {
    let local = Path::new(DEFAULT_SETUP_NAME);
    Ok(if local.is_file() {
        Setup::from_file(local)?
    } else {
        Setup::embedded_default()?
    })
}

/// The setup file the stages read: `setup`, `kinematics/dual-iiwa.toml` when run from a
/// checkout, else the embedded default written into the run directory.
pub(super) fn resolve_setup(setup: Option<&Path>, out: &Path) -> Result<PathBuf, PipelineError> {
    if let Some(p) = setup {
        return Ok(p.to_path_buf());
    }
    let local = Path::new(DEFAULT_SETUP_NAME);
    if local.is_file() {
        return Ok(local.to_path_buf());
    }
    let setup = Setup::embedded_default()?;
    let dir = out.join("kinematics");
    let name = local.file_name().unwrap_or(local.as_os_str());
    let path = dir.join(name);
    write_if_changed(&path, &setup.text)?;
    for arm in &setup.arms {
        let Some(name) = arm.robot_file.file_name() else {
            return Err(PipelineError::invalid(format!(
                "embedded setup: robot file `{}` has no file name",
                arm.robot_file.display()
            )));
        };
        write_if_changed(&dir.join(name), &arm.robot_text)?;
    }
    Ok(path)
}

/// The demonstrations the DS stage fits: `demos`, the checkout's shipped set, or its
/// embedded copy written into the run directory.
pub(super) fn resolve_demos(demos: Option<&Path>, out: &Path) -> Result<PathBuf, PipelineError> {
    if let Some(d) = demos {
        return Ok(d.to_path_buf());
    }
    let local = Path::new("datasets/demos/synthetic-2d");
    if local.is_dir() {
        return Ok(local.to_path_buf());
    }
    let dir = out.join("datasets/demos/synthetic-2d");
    for (name, text) in EMBEDDED_DEMOS {
        write_if_changed(&dir.join(name), text)?;
    }
    Ok(dir)
}

/// Writes `text` unless the file already holds it (its stage digests stay current).
fn write_if_changed(path: &Path, text: &str) -> Result<(), PipelineError> {
    if std::fs::read_to_string(path).ok().as_deref() == Some(text) {
        return Ok(());
    }
    Ok(write_file_atomic(path, text.as_bytes(), true)?)
}

/// The shipped demonstrations, embedded so `tandem run` works from any directory.
const EMBEDDED_DEMOS: [(&str, &str); 7] = [
    (
        "demo_0.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_0.csv"),
    ),
    (
        "demo_1.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_1.csv"),
    ),
    (
        "demo_2.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_2.csv"),
    ),
    (
        "demo_3.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_3.csv"),
    ),
    (
        "demo_4.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_4.csv"),
    ),
    (
        "demo_5.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_5.csv"),
    ),
    (
        "demo_6.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_6.csv"),
    ),
];
