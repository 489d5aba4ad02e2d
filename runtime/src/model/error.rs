//! Errors of the model stage: reading, validating and writing model files (native and
//! the C++ runtimes' text formats). Every variant renders as one line that starts with
//! the file concerned and names the field or line at fault.

use std::path::PathBuf;

use super::file::ModelKind;

/// A model whose numbers are inconsistent (dimensions that do not match, non-finite
/// values, a non-positive width, ...). It names the field at fault; [`ModelError::Invalid`]
/// adds the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ValidationError {
    pub field: String,
    pub message: String,
}

impl ValidationError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        ValidationError {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Attaches the file the model came from (or goes to).
    pub fn in_file(self, path: impl Into<PathBuf>) -> ModelError {
        ModelError::Invalid {
            path: path.into(),
            error: self,
        }
    }
}

/// Everything that can go wrong with a model file.
///
/// Messages embed their cause rather than chaining it (`Error::source` is `None`), so
/// that `anyhow`'s `{:#}` prints each message once.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The operating system refused a read, write or rename.
    #[error("{}: cannot {action}: {error}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        error: std::io::Error,
    },
    /// The output path is taken (by an earlier output without `--force`, or by
    /// something tandem did not write) or cannot be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// The first four bytes are not `TNDM`.
    #[error("{}: not a tandem model file (starts with {found:02x?}, expected \"TNDM\")", path.display())]
    BadMagic { path: PathBuf, found: Vec<u8> },
    /// The file ends inside the header, the payload or the checksum.
    #[error("{}: truncated: {what} needs {needed} bytes, the file has {actual}", path.display())]
    Truncated {
        path: PathBuf,
        what: &'static str,
        needed: u64,
        actual: u64,
    },
    /// A format version this build cannot read (written by a newer tandem).
    #[error("{}: format version {found} is not supported (this tandem reads version {supported}); use a newer tandem", path.display())]
    UnsupportedVersion {
        path: PathBuf,
        found: u16,
        supported: u16,
    },
    /// A file of an older layout of its kind, which this build no longer reads.
    #[error("{}: {kind} model of format version {found}, written by an older tandem (this one reads version {current}); {}", path.display(), kind.upgrade_hint())]
    OutdatedVersion {
        path: PathBuf,
        kind: ModelKind,
        found: u16,
        current: u16,
    },
    /// A model-kind byte this build does not know.
    #[error("{}: unknown model kind byte {found}", path.display())]
    UnknownKind { path: PathBuf, found: u8 },
    /// A valid model of another kind than the caller asked for.
    #[error("{}: holds a {found} model, expected a {expected} model", path.display())]
    WrongKind {
        path: PathBuf,
        found: ModelKind,
        expected: ModelKind,
    },
    /// Bytes after the checksum (the header's payload length says where the file ends).
    #[error("{}: {extra} trailing bytes after the checksum", path.display())]
    TrailingBytes { path: PathBuf, extra: u64 },
    /// CRC-32 over header and payload differs from the stored one.
    #[error("{}: checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is corrupt", path.display())]
    Checksum {
        path: PathBuf,
        stored: u32,
        computed: u32,
    },
    /// The checksum is right but the payload is not a valid postcard encoding.
    #[error("{}: payload does not decode as a {kind} model: {message}", path.display())]
    Decode {
        path: PathBuf,
        kind: ModelKind,
        message: String,
    },
    /// The payload decodes but the model is inconsistent.
    #[error("{}: invalid model: {error}", path.display())]
    Invalid {
        path: PathBuf,
        error: ValidationError,
    },
    /// A text file (SVMGrad, readMatrix) that does not follow its format.
    #[error("{}: line {line}: {message}", path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A model that the requested text format cannot represent.
    #[error("{}: cannot export: {message}", path.display())]
    Export { path: PathBuf, message: String },
}

impl ModelError {
    /// A refused read, write or rename of `path`.
    pub fn io(path: impl Into<PathBuf>, action: &'static str, error: std::io::Error) -> Self {
        ModelError::Io {
            path: path.into(),
            action,
            error,
        }
    }

    /// A text file's line that does not follow its format.
    pub fn syntax(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        ModelError::Syntax {
            path: path.into(),
            line,
            message: message.into(),
        }
    }
}

/// Fails on the first NaN or infinity of `values`, naming `field` and the index.
pub fn check_finite(field: &str, values: &[f64]) -> Result<(), ValidationError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(ValidationError::new(
            format!("{field}[{i}]"),
            format!("expected a finite number, got {}", values[i]),
        )),
        None => Ok(()),
    }
}
