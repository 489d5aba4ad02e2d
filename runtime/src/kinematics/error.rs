//! Errors raised while reading robot and setup descriptions or evaluating kinematics.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in the kinematics stage. Each variant renders as one
/// line that names the file and the field (or line) at fault.
#[derive(Debug, thiserror::Error)]
pub enum KinematicsError {
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Malformed TOML or a field of the wrong type / unknown name.
    #[error("{}:{line}: {message}", path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A well-formed file whose content is not acceptable.
    #[error("{}: {field}: {message}", path.display())]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// A joint vector of the wrong length.
    #[error("{robot}: expected {expected} joint values, got {got}")]
    JointCount {
        robot: String,
        expected: usize,
        got: usize,
    },
}

impl KinematicsError {
    /// A well-formed file's field that is not acceptable.
    pub fn invalid(path: &Path, field: impl Into<String>, message: impl Into<String>) -> Self {
        KinematicsError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// A file that cannot be read.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        KinematicsError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Converts a TOML error into one line: file, line number, message.
    #[cfg(feature = "setup")]
    pub(crate) fn toml(path: &Path, text: &str, err: toml::de::Error) -> Self {
        let line = err
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
            .unwrap_or(1);
        KinematicsError::Syntax {
            path: path.to_path_buf(),
            line,
            message: err.message().trim().replace('\n', " "),
        }
    }
}

pub type Result<T, E = KinematicsError> = std::result::Result<T, E>;
