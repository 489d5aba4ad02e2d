//! Stage stamps: a stage of a run is current, and skipped, when its stamp
//! (`<out>/.stamps/<stage>`) holds the digest of its job and of its inputs' contents and
//! its outputs exist. A re-run after an interruption, or after changing one input,
//! redoes only what depends on the change.
//!
//! A dataset directory is identified by its `meta.json` (what made it: setup text and
//! hash, grid, rule, seeds, counts, checksums) and its files' sizes, so a 1 GB dataset
//! is not hashed byte by byte; model files and demonstrations are hashed whole.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{Job, PipelineError};
use crate::dataset::write_file_atomic;

/// Bumped when a job writes something else than before for the same job, so that stamps
/// of the earlier tandem are not current (2: `sample sca` writes one row per distinct
/// feature vector, and splits group rows by their features; 3: stamps digest the job's
/// serialised form instead of its command line; 4: CPSP cuts between the previous best point
/// and the working-set solution in one pass, and fills the basis faster once converged; 5:
/// `fit lpvds` defaults to the P-QLF constraint with a searched P, which its job does not
/// name; 6: CPSP's kernel rows use a vectorised f32 exponential and the transposed data, and
/// log-sum-exp (every GMM density, EM's responsibilities) takes the maximum first). A
/// change to one kind of job bumps [`kind_outputs_version`] instead, so that
/// the stages of other kinds stay current.
pub const STAGE_OUTPUTS_VERSION: &str = "6";

/// Per-kind counterpart of [`STAGE_OUTPUTS_VERSION`] (`sample workspace` 2: every joint
/// that never moves the end effector gets one value, as the last joint did).
pub fn kind_outputs_version(job: &Job) -> Option<&'static str> {
    match job {
        Job::SampleWorkspace(_) => Some("sample-workspace 2"),
        _ => None,
    }
}

/// A stamp as read back: whether the stage's gate failed and how long it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamp {
    pub gate_failed: bool,
    pub seconds: f64,
}

/// The stamps of one run directory.
#[derive(Debug, Clone)]
pub struct Stamps {
    dir: PathBuf,
}

impl Stamps {
    /// The stamps under `run_dir/.stamps`.
    pub fn new(run_dir: &Path) -> Self {
        Stamps {
            dir: run_dir.join(".stamps"),
        }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, stage: &str) -> PathBuf {
        self.dir.join(stage)
    }

    /// The stamp of `stage` when it holds `key` (the stage is then current if its
    /// outputs exist).
    pub fn current(&self, stage: &str, key: &str) -> Option<Stamp> {
        let text = std::fs::read_to_string(self.path(stage)).ok()?;
        let rest = text.strip_prefix(key)?;
        let mut fields = rest.split_whitespace();
        let gate_failed = fields.next() == Some("gate-failed");
        let seconds = fields.next().and_then(|t| t.parse().ok()).unwrap_or(0.0);
        Some(Stamp {
            gate_failed,
            seconds,
        })
    }

    /// Removes the stamp of `stage` while it runs: an interrupted stage is redone.
    pub fn clear(&self, stage: &str) -> Result<(), PipelineError> {
        let path = self.path(stage);
        match std::fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(PipelineError::Io { path, source: e }),
        }
    }

    /// Records that `stage` ran with `key`.
    pub fn write(&self, stage: &str, key: &str, stamp: Stamp) -> Result<(), PipelineError> {
        let status = if stamp.gate_failed {
            "gate-failed"
        } else {
            "ok"
        };
        let text = format!("{key} {status} {:.3}\n", stamp.seconds);
        Ok(write_file_atomic(&self.path(stage), text.as_bytes(), true)?)
    }
}

/// Digest of a stage: the tool version, the job's serialised form and its inputs'
/// contents.
pub fn stage_key(job: &Job) -> Result<String, PipelineError> {
    let mut h = Sha256::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update(STAGE_OUTPUTS_VERSION.as_bytes());
    h.update(b"\0");
    h.update(serde_json::to_string(job)?.as_bytes());
    if let Some(v) = kind_outputs_version(job) {
        h.update(b"\x02");
        h.update(v.as_bytes());
    }
    for p in job.inputs() {
        h.update(b"\x01");
        digest_path(&mut h, &p)?;
    }
    Ok(hex(&h.finalize()))
}

fn digest_path(h: &mut Sha256, path: &Path) -> Result<(), PipelineError> {
    let io = |p: &Path| PipelineError::io(p.to_path_buf());
    let meta = std::fs::metadata(path).map_err(io(path))?;
    if meta.is_file() {
        h.update(std::fs::read(path).map_err(io(path))?);
        return Ok(());
    }
    let mut entries: Vec<_> = std::fs::read_dir(path)
        .map_err(io(path))?
        .collect::<std::io::Result<_>>()
        .map_err(io(path))?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let p = e.path();
        h.update(e.file_name().as_encoded_bytes());
        let m = e.metadata().map_err(io(&p))?;
        let small_text = matches!(
            p.extension().and_then(|x| x.to_str()),
            Some("json" | "csv" | "txt" | "toml")
        );
        if m.is_dir() {
            digest_path(h, &p)?;
        } else if small_text {
            h.update(std::fs::read(&p).map_err(io(&p))?);
        } else {
            h.update(m.len().to_le_bytes());
        }
    }
    Ok(())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{ExportFormat, ExportJob};

    #[test]
    fn a_stamp_is_current_for_its_key_and_inputs_only() {
        let dir = tempfile::tempdir().unwrap();
        let model = dir.path().join("m.tndm");
        std::fs::write(&model, b"model bytes").unwrap();
        let job = Job::Export(ExportJob::new(
            &model,
            ExportFormat::Json,
            dir.path().join("m.json"),
        ));
        let key = stage_key(&job).unwrap();
        let stamps = Stamps::new(dir.path());
        crate::dataset::output::create_dir_all(stamps.dir()).unwrap();
        assert_eq!(stamps.current("export", &key), None);
        let stamp = Stamp {
            gate_failed: true,
            seconds: 1.5,
        };
        stamps.write("export", &key, stamp).unwrap();
        assert_eq!(stamps.current("export", &key), Some(stamp));
        // Another job, or the same job on changed input bytes, has another key.
        let other = Job::Export(ExportJob::new(
            &model,
            ExportFormat::Svmgrad,
            dir.path().join("m.txt"),
        ));
        assert_ne!(stage_key(&other).unwrap(), key);
        std::fs::write(&model, b"other bytes").unwrap();
        let changed = stage_key(&job).unwrap();
        assert_ne!(changed, key);
        assert_eq!(stamps.current("export", &changed), None);
        stamps.clear("export").unwrap();
        assert_eq!(stamps.current("export", &key), None);
    }
}
