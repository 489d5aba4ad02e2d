//! LPV dynamical systems learned from demonstrations (issue 7).
//!
//! This module owns the whole path from demonstration files to a certified-stable
//! model: reading and validating CSV demonstrations and Savitzky-Golay derivatives
//! ([`demos`], [`savgol`]); the GMM scheduling `theta_k` (via [`crate::gmm`]); least
//! squares on velocities (first order, `x_dot = sum_k theta_k(x) A_k (x - x*)`) or
//! accelerations (second order, SESODS, `A_k = [[0, I], [A1_k, A2_k]]`) under the
//! stability LMIs `A_k^T P + P A_k <= -eps I`, solved with Clarabel's PSD cones
//! ([`fit`], [`sdp`]); the certificate `max_k lambda_max(A_k^T P + P A_k)` and the model
//! type ([`model`]); and reproduction metrics ([`metrics`]; the ds-opt evaluation's
//! own definitions, for comparisons with published figures, in [`dsopt`]). The
//! scheduling GMM is [`schedule`]'s, the P search of P-QLF [`psearch`]'s.
//! [`synthetic`] holds known stable systems for tests and the shipped demonstrations.
//!
//! Clarabel's `sdp` feature needs BLAS/LAPACK: the crate links the system OpenBLAS
//! (Debian `libopenblas-dev`).

pub mod demos;
pub mod dsopt;
pub mod error;
pub mod fit;
pub mod metrics;
pub mod model;
pub mod params;
pub mod psearch;
pub mod savgol;
pub mod schedule;
pub mod sdp;
pub mod synthetic;

pub use demos::{
    load_demonstrations, prepare_demonstrations, read_demonstration, write_demonstration_csv,
    Demonstration, PreparedDemonstration, PreparedDemonstrations,
};
pub use error::LpvDsError;
pub use fit::{fit, fit_directory, fit_prepared, FitReport, LpvDsFit, Stage};
pub use metrics::{dtw_distance, reproduction_path, Metrics, Reproduction, ReproductionOptions};
pub use model::{LpvDs, LpvDsEvaluator};
pub use params::{ComponentCount, Constraint, ConstraintKind, LpvDsParams, Order};
pub use savgol::SavitzkyGolay;
