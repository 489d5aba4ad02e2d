//! Typed errors of the SVM module; every message is one line so the CLI can print it as is.

/// Everything that can go wrong when validating inputs, training or evaluating a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SvmError {
    #[error("k_max (--kmax) must be at least 1")]
    ZeroBasisBudget,
    #[error("{name}: expected {expected}, got {got}")]
    InvalidParameter {
        name: &'static str,
        expected: String,
        got: String,
    },
    #[error("k_max = {k_max} exceeds the number of training points n = {n}")]
    BasisBudgetExceedsPoints { k_max: usize, n: usize },
    #[error("C must be positive and finite, got {0}")]
    NonPositiveC(f64),
    #[error("sigma must be positive and finite, got {0}")]
    NonPositiveSigma(f64),
    #[error("gamma must be positive and finite, got {0}")]
    NonPositiveGamma(f64),
    #[error("epsilon must be positive and finite, got {0}")]
    NonPositiveEpsilon(f64),
    #[error("max_iterations must be at least 1")]
    ZeroIterations,
    #[error("the training set is empty")]
    EmptyTrainingSet,
    #[error(
        "the training set has only one class (every label is {label}); an SVM needs both +1 and -1"
    )]
    SingleClass { label: f64 },
    #[error("feature [{row}, {col}] is not finite ({value})")]
    NonFiniteFeature { row: usize, col: usize, value: f64 },
    #[error("label {row} is {value}; labels must be +1 (boundary) or -1 (collided)")]
    InvalidLabel { row: usize, value: f64 },
    #[error("{features} feature rows but {labels} labels")]
    LabelCountMismatch { features: usize, labels: usize },
    #[error("dimension mismatch: expected {expected} features, got {found}")]
    DimensionMismatch { expected: usize, found: usize },
    #[error("the data have zero features")]
    ZeroDimension,
    #[error("kernel memory budget of {budget} bytes is below the {needed} bytes one chunk of K(B, X) needs; raise it")]
    CacheBudgetTooSmall { budget: usize, needed: usize },
    #[error("exact SVM on {n} points needs a dense {n}x{n} kernel ({bytes} bytes), above the limit of {max_points} points; subsample the training set (e.g. a seeded random 1%, as the paper did) or use CPSP")]
    ExactTooLarge {
        n: usize,
        max_points: usize,
        bytes: u128,
    },
    #[error("the cutting-plane QP failed: {0}")]
    QpFailed(String),
    #[error("linfa-svm failed: {0}")]
    Linfa(String),
    #[error("model is malformed: {0}")]
    MalformedModel(String),
}
