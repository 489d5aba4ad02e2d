//! Errors of the LPV-DS stage: reading demonstrations, configuring and solving a fit,
//! and evaluating a model.

use std::path::PathBuf;

use crate::gmm::GmmError;

/// Everything that can go wrong in [`crate::lpvds`]. Each variant renders as one line;
/// data errors name the file and, where there is one, the 1-based line and column
/// (the header is line 1), so a CLI can print them as they are.
#[derive(Debug, thiserror::Error)]
pub enum LpvDsError {
    /// A file or directory that could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A demonstration directory without any `*.csv` file.
    #[error("{}: no demonstration files (*.csv) in the directory", dir.display())]
    EmptyDirectory { dir: PathBuf },
    /// No demonstrations were passed to a fit.
    #[error("demonstrations: expected at least one, got none")]
    NoDemonstrations,
    /// A header that is not `t, x1..xd[, v1..vd][, a1..ad]`.
    #[error("{}:1: header: {message}", file.display())]
    Header { file: PathBuf, message: String },
    /// A field that is not a number.
    #[error("{}:{line}:{column}: expected a number, got {text:?}", file.display())]
    Parse {
        file: PathBuf,
        line: usize,
        column: usize,
        text: String,
    },
    /// A row with more or fewer fields than the header.
    #[error("{}:{line}: expected {expected} fields, got {got}", file.display())]
    RowLength {
        file: PathBuf,
        line: usize,
        expected: usize,
        got: usize,
    },
    /// A NaN or infinite value.
    #[error("{}:{line}:{column}: expected a finite value in column {name}, got {value}", file.display())]
    NonFinite {
        file: PathBuf,
        line: usize,
        column: usize,
        name: String,
        value: f64,
    },
    /// A time stamp that does not strictly increase.
    #[error("{}:{line}: time {time} does not increase (previous sample at {previous})", file.display())]
    NonMonotonicTime {
        file: PathBuf,
        line: usize,
        time: f64,
        previous: f64,
    },
    /// Fewer samples than the Savitzky-Golay window that must differentiate them.
    #[error("{}: {samples} samples, fewer than the Savitzky-Golay window of {window}", file.display())]
    TooFewSamples {
        file: PathBuf,
        samples: usize,
        window: usize,
    },
    /// A demonstration whose dimension differs from the first one's.
    #[error("{}: dimension {got}, but {} has dimension {expected}", file.display(), reference.display())]
    DimensionMismatch {
        file: PathBuf,
        expected: usize,
        got: usize,
        reference: PathBuf,
    },
    /// Arrays of one in-memory demonstration with inconsistent shapes.
    #[error("{}: {message}", file.display())]
    Shape { file: PathBuf, message: String },
    /// A parameter outside its valid range, or incompatible with another.
    #[error("invalid parameter {name}: expected {expected}, got {got}")]
    InvalidParameter {
        name: &'static str,
        expected: &'static str,
        got: String,
    },
    /// The scheduling GMM could not be fitted or evaluated.
    #[error("gmm: {0}")]
    Gmm(#[from] GmmError),
    /// The conic solver did not reach an optimum (infeasible, numerical trouble, ...).
    #[error("{stage}: conic solver stopped with status {status}")]
    Solver { stage: &'static str, status: String },
    /// A fit whose stability certificate is not negative.
    #[error("stability certificate {certificate:.3e} (largest eigenvalue of A_k^T P + P A_k) is not negative; set allow_unstable to keep such a fit")]
    Unstable { certificate: f64 },
    /// A model built or deserialised from inconsistent parts.
    #[error("model: {0}")]
    InvalidModel(String),
    /// A query whose length does not match the model.
    #[error("input {name}: expected length {expected}, got {got}")]
    InputLength {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    /// An evaluation that does not exist for the model's order (velocity of a
    /// second-order model, acceleration of a first-order one).
    #[error("model of order {order} has no {what}")]
    WrongOrder { order: usize, what: &'static str },
}
