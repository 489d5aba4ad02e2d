//! Errors of the Gaussian-mixture stage.

/// Everything that can go wrong when configuring, fitting or evaluating a Gaussian
/// mixture. Each variant renders as one line naming the parameter (or datum) at fault
/// and what was expected, so a CLI can print it as is.
#[derive(Debug, thiserror::Error)]
pub enum GmmError {
    /// A `GmmParams` field, or another argument, outside its valid range.
    #[error("invalid parameter {name}: expected {expected}, got {got}")]
    InvalidParameter {
        name: &'static str,
        expected: &'static str,
        got: String,
    },
    /// The data set has no rows.
    #[error("data: expected at least one point, got none")]
    EmptyData,
    /// The data set has rows but no columns.
    #[error("data: expected at least one dimension, got zero columns")]
    ZeroDimension,
    /// Fewer points than mixture components: EM cannot place every component.
    #[error("data: expected at least {n_components} points for {n_components} components, got {n_points}")]
    TooFewPoints {
        n_points: usize,
        n_components: usize,
    },
    /// A NaN or infinite coordinate in the data.
    #[error("data: expected finite values, got {value} at row {row}, column {column}")]
    NonFiniteData {
        row: usize,
        column: usize,
        value: f64,
    },
    /// Data (or a query point) whose dimension differs from the model's.
    #[error("data: expected dimension {expected}, got {got}")]
    DimensionMismatch { expected: usize, got: usize },
    /// A covariance matrix whose Cholesky factorisation failed even after regularisation.
    /// With `reg = 0` this happens on degenerate (e.g. collinear) data; a positive `reg`
    /// prevents it.
    #[error(
        "component {component}: covariance is not positive definite (increase reg, now {reg})"
    )]
    SingularCovariance { component: usize, reg: f64 },
    /// A model built from explicit parameters that are inconsistent (bad shapes, weights
    /// that are negative or do not sum to one, non-finite values).
    #[error("model: {0}")]
    InvalidModel(String),
    /// An empty or inverted component range in model selection.
    #[error("invalid parameter k_range: expected a non-empty range starting at 1 or more, got {start}..={end}")]
    InvalidRange { start: usize, end: usize },
    /// An error reported by linfa's dataset machinery (only on the `linfa::traits::Fit` path).
    #[error("linfa: {0}")]
    Linfa(#[from] linfa::Error),
}

/// The runtime mixture's errors are a subset of these, with the same messages.
impl From<tandem_runtime::GmmError> for GmmError {
    fn from(e: tandem_runtime::GmmError) -> Self {
        use tandem_runtime::GmmError as R;
        match e {
            R::InvalidModel(m) => GmmError::InvalidModel(m),
            R::DimensionMismatch { expected, got } => GmmError::DimensionMismatch { expected, got },
            R::NonFiniteData { row, column, value } => {
                GmmError::NonFiniteData { row, column, value }
            }
        }
    }
}
