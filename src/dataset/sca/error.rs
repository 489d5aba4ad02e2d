//! The dataset stage's error type, and the two constructors every file of [`super`]
//! uses (an invalid file named by its path, an I/O error on a path).

use std::path::{Path, PathBuf};

use super::super::npy::NpyError;
use super::super::output::OutputError;

/// Errors of the dataset stage.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error(transparent)]
    Npy(#[from] NpyError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
    /// Writing failed (the message names the file), e.g. a full disk.
    #[error("{0}")]
    Write(String),
}

pub(super) fn invalid(path: &Path, message: impl Into<String>) -> DatasetError {
    DatasetError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

pub(super) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}
