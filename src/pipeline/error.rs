//! The pipeline's error: any stage's error, a job whose parameters or inputs do not fit,
//! and context saying which file or step an error came from.

use std::fmt::Display;
use std::path::PathBuf;

use crate::dataset::{DatasetError, OutputError};
use crate::gmm::GmmError;
use crate::kinematics::KinematicsError;
use crate::lpvds::LpvDsError;
use crate::model::{ModelError, ValidationError};
use crate::report::{PlotError, ReportError};
use crate::sca::{GridError, SampleError};
use crate::svm::SvmError;
use crate::verify::VerifyError;

/// Why a job failed. Stage errors are kept whole (their text is the message); context
/// wraps an error with what was being done, as the command line prints it:
/// `sampling kinematics/dual-iiwa.toml: <cause>`.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error(transparent)]
    Sample(#[from] SampleError),
    #[error(transparent)]
    Grid(#[from] GridError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Svm(#[from] SvmError),
    #[error(transparent)]
    Gmm(#[from] GmmError),
    #[error(transparent)]
    LpvDs(#[from] LpvDsError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Validation(#[from] ValidationError),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Verify(#[from] VerifyError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A file the pipeline itself reads or writes (stamps, the run directory).
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A job's parameters, or its inputs, do not fit together (a usage error: exit 2).
    #[error("{0}")]
    Invalid(String),
    /// `source`, while doing `context`.
    #[error("{context}")]
    Context {
        context: String,
        #[source]
        source: Box<PipelineError>,
    },
}

impl PipelineError {
    pub fn invalid(message: impl Into<String>) -> Self {
        PipelineError::Invalid(message.into())
    }

    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| PipelineError::Io { path, source }
    }
}

/// `.context(..)` for results whose error converts into [`PipelineError`], in the manner
/// of `anyhow::Context`, so that the printed chain names the step that failed.
pub trait Context<T> {
    fn context(self, context: impl Display) -> Result<T, PipelineError>;
    fn with_context<D: Display>(self, context: impl FnOnce() -> D) -> Result<T, PipelineError>;
}

impl<T, E: Into<PipelineError>> Context<T> for Result<T, E> {
    fn context(self, context: impl Display) -> Result<T, PipelineError> {
        self.map_err(|e| PipelineError::Context {
            context: context.to_string(),
            source: Box::new(e.into()),
        })
    }

    fn with_context<D: Display>(self, context: impl FnOnce() -> D) -> Result<T, PipelineError> {
        self.map_err(|e| PipelineError::Context {
            context: context().to_string(),
            source: Box::new(e.into()),
        })
    }
}

/// Returns early with [`PipelineError::Invalid`].
macro_rules! invalid {
    ($($t:tt)*) => { return Err($crate::pipeline::PipelineError::Invalid(format!($($t)*))) };
}
pub(crate) use invalid;
