//! The pipeline as typed jobs: everything `tandem` does to files, as values a program
//! can build, check, serialise, run and print.
//!
//! Each job (sample, split, subsample, train boundary / workspace, one CV task, fit DS,
//! evaluate, verify, export) is a serde struct with `check()` (its parameters on their own),
//! `run(&self, progress)` (the work, through the stages' public APIs; it returns what
//! it made and never prints) and a `Display` that prints the equivalent `tandem ...`
//! command, so every stage of a run is a command a user can rerun by hand. The command
//! line (`src/cli/`) parses flags into these jobs and prints their outputs.
//!
//! ```
//! use tandem::pipeline::{Silent, SampleScaJob, SplitJob};
//! # let dir = tempfile::tempdir().unwrap();
//! # let setup = concat!(env!("CARGO_MANIFEST_DIR"), "/kinematics/dual-iiwa.toml");
//! let mut sample = SampleScaJob::new(setup, dir.path().join("sca-40deg"));
//! sample.step_deg = Some(40.0);
//! sample.max_per_label = Some(500);
//! let written = sample.run(&mut Silent).unwrap(); // one dataset per arm pair
//! assert!(sample.to_string().contains(" --step 40 --max-per-label 500 --seed 0 -o "));
//! let split = SplitJob {
//!     dataset: written[0].path.clone(),
//!     test_fraction: 0.5,
//!     seed: 0,
//!     prefix: dir.path().join("sca-40deg"),
//!     force: false,
//! };
//! let out = split.run(&mut Silent).unwrap(); // sca-40deg-train, sca-40deg-test
//! assert!(out.halves[1].ends_with("sca-40deg-test"));
//! ```
//!
//! [`plan`] turns a setup and the run's options into the list of stages of `tandem
//! run`; [`run`] executes it, skipping stages whose [`stamp`] is current, and
//! assembles the run's report.

pub mod args;
pub mod command;
pub mod cv_grid;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod export;
pub mod fit;
pub mod hyper;
pub mod meta;
pub mod plan;
pub mod progress;
pub mod query;
pub mod reuse;
pub mod run;
mod run_dir;
pub mod sample;
pub mod setup_view;
pub mod spheres;
pub mod stamp;
pub mod train;
pub mod verify;

use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use command::CommandLine;
pub use cv_grid::CvTaskJob;
pub(crate) use error::invalid;
pub use error::{Context, PipelineError};
pub use progress::{Progress, Silent};

pub use dataset::{SplitJob, SplitOutput, SubsampleJob};
pub use eval::{EvaluateJob, EvaluateOutput, Evaluation};
pub use export::{ExportFormat, ExportJob, ExportOutput};
pub use fit::{DsConstraint, FitDsJob, FitDsOutput};
pub use plan::{RunOptions, RunPlan};
pub use run::{RunOutcome, StageRecord};
pub use sample::{SampleScaJob, SampleWorkspaceJob};
pub use spheres::{FitSpheresJob, SpheresWritten};
pub use train::{
    BoundaryMethod, CvSpec, TrainBoundaryJob, TrainBoundaryOutput, TrainWorkspaceJob,
    TrainWorkspaceOutput, TuneSpec, WorkspaceFitOutcome,
};
pub use verify::{VerifyJob, VerifyOutput};

/// Any job: one stage of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "job", rename_all = "kebab-case")]
pub enum Job {
    SampleSca(SampleScaJob),
    SampleWorkspace(SampleWorkspaceJob),
    Split(SplitJob),
    Subsample(SubsampleJob),
    TrainBoundary(TrainBoundaryJob),
    TrainWorkspace(TrainWorkspaceJob),
    FitDs(FitDsJob),
    Evaluate(EvaluateJob),
    Verify(VerifyJob),
    Export(ExportJob),
}

/// What any job made.
#[derive(Debug, Clone)]
pub enum JobOutput {
    SampleSca(Vec<crate::dataset::WrittenDataset>),
    SampleWorkspace(crate::dataset::WrittenWorkspace),
    Split(SplitOutput),
    Subsample(PathBuf),
    TrainBoundary(TrainBoundaryOutput),
    TrainWorkspace(TrainWorkspaceOutput),
    FitDs(FitDsOutput),
    Evaluate(EvaluateOutput),
    Verify(VerifyOutput),
    Export(ExportOutput),
}

impl JobOutput {
    /// A quality gate failed: an evaluation's, the closed loop's, or a DS fit that
    /// found no stability certificate (and saved nothing).
    pub fn gate_failed(&self) -> bool {
        match self {
            JobOutput::Evaluate(e) => !e.verdict.passed,
            JobOutput::Verify(v) => v.gate_failed(),
            JobOutput::FitDs(f) => !f.saved,
            _ => false,
        }
    }
}

impl Job {
    pub fn check(&self) -> Result<(), PipelineError> {
        match self {
            Job::SampleSca(j) => j.check(),
            Job::SampleWorkspace(j) => j.check(),
            Job::Split(j) => j.check(),
            Job::Subsample(j) => j.check(),
            Job::TrainBoundary(j) => j.check(),
            Job::TrainWorkspace(j) => j.check(),
            Job::FitDs(j) => j.check(),
            Job::Evaluate(j) => j.check(),
            Job::Verify(j) => j.check(),
            Job::Export(j) => j.check(),
        }
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<JobOutput, PipelineError> {
        Ok(match self {
            Job::SampleSca(j) => JobOutput::SampleSca(j.run(progress)?),
            Job::SampleWorkspace(j) => JobOutput::SampleWorkspace(j.run(progress)?),
            Job::Split(j) => JobOutput::Split(j.run(progress)?),
            Job::Subsample(j) => JobOutput::Subsample(j.run(progress)?),
            Job::TrainBoundary(j) => JobOutput::TrainBoundary(j.run(progress)?),
            Job::TrainWorkspace(j) => JobOutput::TrainWorkspace(j.run(progress)?),
            Job::FitDs(j) => JobOutput::FitDs(j.run(progress)?),
            Job::Evaluate(j) => JobOutput::Evaluate(j.run(progress)?),
            Job::Verify(j) => JobOutput::Verify(j.run(progress)?),
            Job::Export(j) => JobOutput::Export(j.run(progress)?),
        })
    }

    /// The equivalent command line.
    pub fn command(&self) -> CommandLine {
        match self {
            Job::SampleSca(j) => j.command(),
            Job::SampleWorkspace(j) => j.command(),
            Job::Split(j) => j.command(),
            Job::Subsample(j) => j.command(),
            Job::TrainBoundary(j) => j.command(),
            Job::TrainWorkspace(j) => j.command(),
            Job::FitDs(j) => j.command(),
            Job::Evaluate(j) => j.command(),
            Job::Verify(j) => j.command(),
            Job::Export(j) => j.command(),
        }
    }

    /// The files and directories the job reads (a stamp digests their contents).
    pub fn inputs(&self) -> Vec<PathBuf> {
        match self {
            Job::SampleSca(j) => setup_inputs(&j.setup),
            Job::SampleWorkspace(j) => setup_inputs(&j.setup),
            Job::Split(j) => vec![j.dataset.clone()],
            Job::Subsample(j) => vec![j.dataset.clone()],
            Job::TrainBoundary(j) => {
                let mut v = j.data.clone();
                v.extend(j.reuse_fit.clone());
                v
            }
            Job::TrainWorkspace(j) => {
                let mut v = vec![j.data.clone()];
                v.extend(j.init_centres.clone());
                v.extend(j.reuse_fit.clone());
                v
            }
            Job::FitDs(j) => {
                let mut v = vec![j.demos.clone()];
                v.extend(j.p_file.clone());
                v
            }
            Job::Evaluate(j) => vec![j.model.clone(), j.data.clone()],
            Job::Verify(j) => {
                let mut v = setup_inputs(&j.setup);
                v.extend(j.models.iter().cloned());
                v.extend(j.targets.clone());
                v
            }
            Job::Export(j) => [Some(&j.model), j.setup.as_ref()]
                .into_iter()
                .flatten()
                .cloned()
                .collect(),
        }
    }

    /// The files and directories the job writes (a stage is current only when they
    /// all exist).
    pub fn outputs(&self) -> Vec<PathBuf> {
        let section = |md: &Option<PathBuf>, js: &Option<PathBuf>, plots: &Option<PathBuf>| {
            [md, js, plots]
                .into_iter()
                .flatten()
                .filter(|p| p.as_path() != std::path::Path::new("-"))
                .cloned()
                .collect()
        };
        match self {
            Job::SampleSca(j) => vec![j.output.clone()],
            Job::SampleWorkspace(j) => vec![j.output.clone()],
            Job::Split(j) => SplitJob::halves(&j.prefix).to_vec(),
            Job::Subsample(j) => vec![j.output.clone()],
            Job::TrainBoundary(j) => vec![j.output.clone()],
            Job::TrainWorkspace(j) => vec![j.output.clone()],
            Job::FitDs(j) => vec![j.output.clone()],
            Job::Evaluate(j) => section(&j.markdown, &j.json, &j.plots),
            Job::Verify(j) => section(&j.markdown, &j.json, &j.plots),
            Job::Export(j) => match (&j.setup, j.format) {
                (Some(_), ExportFormat::Svmgrad) => {
                    vec![j.output.clone(), crate::model::arms_sidecar_path(&j.output)]
                }
                _ => vec![j.output.clone()],
            },
        }
    }
}

/// Writes several text files so that none appears unless all were written: each goes
/// to a temporary file first (refusing existing outputs without `force`), and only when
/// every one is complete are they renamed into place.
pub fn write_texts_together(files: &[(PathBuf, String)], force: bool) -> Result<(), PipelineError> {
    use std::io::Write as _;
    let mut pending = Vec::with_capacity(files.len());
    for (path, text) in files {
        let (out, mut f) = crate::dataset::AtomicFile::create(path, force)?;
        f.write_all(text.as_bytes())
            .and_then(|()| f.sync_all())
            .map_err(PipelineError::io(path.clone()))?;
        pending.push(out);
    }
    for out in pending {
        out.commit()?;
    }
    Ok(())
}

/// `Display` of jobs: the equivalent command line.
macro_rules! display_as_command {
    ($($job:ty),* $(,)?) => {$(
        impl fmt::Display for $job {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                self.command().fmt(f)
            }
        }
    )*};
}

display_as_command!(
    Job,
    SampleScaJob,
    SampleWorkspaceJob,
    SplitJob,
    SubsampleJob,
    TrainBoundaryJob,
    CvTaskJob,
    TrainWorkspaceJob,
    FitDsJob,
    EvaluateJob,
    VerifyJob,
    ExportJob,
);

/// A setup file and what it makes a stage read besides: its robot files and, for URDF
/// robots, the URDF and the spheres sidecar (a refit of the spheres must redo the
/// sampling). Only the setup when it does not load (the stage then fails on its own).
fn setup_inputs(setup: &std::path::Path) -> Vec<PathBuf> {
    let mut v = vec![setup.to_path_buf()];
    if let Ok(s) = crate::kinematics::Setup::from_file(setup) {
        let dir = setup.parent().unwrap_or(std::path::Path::new(""));
        for arm in &s.arms {
            let robot = dir.join(&arm.robot_file);
            let mut files = Vec::new();
            if let Ok(src) = crate::kinematics::urdf_robot_source(&robot) {
                files.push(src.urdf);
                files.extend(src.spheres);
            }
            files.push(robot);
            for f in files {
                if !v.contains(&f) {
                    v.push(f);
                }
            }
        }
    }
    v
}
