//! Gaussian mixture models: EM fitting with full covariances, model selection over the
//! number of components, and density evaluation.
//!
//! This module owns the probabilistic model of an arm's reachable workspace (a GMM over
//! end-effector positions, with the density threshold delta separating "inside" from
//! "outside") and the scheduling functions of the LPV dynamical systems (the posteriors
//! `theta_k(x)` of the same kind of GMM). Nothing here is specific to 3-D: the dimension
//! is whatever the data has.
//!
//! - [`GmmParams`]: hyper-parameters and [`GmmParams::fit`] (EM with k-means++ / Lloyd
//!   seeding, independent seeded restarts, log-sum-exp responsibilities, Cholesky
//!   factors, a covariance regulariser). Also `linfa::traits::Fit`.
//! - [`GaussianMixture`]: the fitted model (serde), with `log_pdf`, `pdf`, `posteriors`,
//!   `score_samples`, `bic`, `aic`, and `linfa` prediction of the most likely component.
//! - [`select_components`]: fits K over a range and picks the BIC/AIC minimiser.
//! - [`threshold_quantile`]: the workspace threshold delta.
//! - [`fit_workspace_model`]: fits, selects and thresholds a workspace model.
//!
//! The density itself (and its Cholesky and log-sum-exp kernels) is the runtime crate's
//! [`tandem_runtime::Gmm`], which [`GaussianMixture`] wraps: a controller evaluates
//! exactly what was fitted here.
//!
//! Written here rather than taken from linfa-clustering, whose GMM continues restarts
//! from the previous state, lacks log-sum-exp, BIC and per-sample scores.
//!
//! Every pass over the data runs in parallel over fixed chunks of [`CHUNK_SIZE`] rows
//! whose results are combined in chunk order, so a fit is bit-identical for a given seed
//! whatever the rayon thread count.

pub mod em;
pub mod error;
pub mod model;
pub mod params;
pub mod select;
pub mod workspace;

pub use em::{FitReport, EMPTY_COMPONENT_MASS};
pub use error::GmmError;
pub use model::{covariances_view, means_view, GaussianMixture, POSTERIOR_UNDERFLOW_PDF};
pub use params::GmmParams;
pub use select::{
    select_components, threshold_quantile, Criterion, Selection, SelectionRow, Threshold,
};
pub use tandem_runtime::gmm::Gmm;
pub use workspace::{fit_workspace_model, WorkspaceFit, DEFAULT_THRESHOLD_QUANTILE};

/// Rows per parallel work item. Fixed (not derived from the thread count) so that
/// floating-point sums are associated the same way on any machine.
pub const CHUNK_SIZE: usize = 4096;
