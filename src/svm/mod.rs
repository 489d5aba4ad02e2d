//! Sparse RBF SVMs for the self-collision boundary Gamma (docs/CONCEPTS.md).
//!
//! This module owns training and evaluating Gamma(x) = sum_s w_s exp(-||x - b_s||^2 / (2 sigma^2)) + b:
//! - [`cpsp`]: Cutting-Plane Subspace Pursuit (Joachims & Yu 2009), the 1-slack cutting-plane SVM
//!   whose solution is kept in the span of at most `k_max` basis vectors, because the controller
//!   evaluates Gamma and its gradient every 2 ms and the paper caps the basis at 3000;
//! - [`exact`]: an exact SMO SVM (linfa-svm) on small (sub-sampled) sets, as the accuracy baseline;
//! - [`SparseRbfModel`]: the common model both produce, with value, gradient and batch evaluation.
//!
//! Data are `ndarray` views: features `ArrayView2<f64>` (n x d), labels `ArrayView1<f64>` in
//! {-1, +1} (+1 boundary / non-collided, -1 collided). Dataset loading, CLI and file export live
//! elsewhere.
pub mod cpsp;
pub mod cv;
pub mod error;
pub mod exact;
mod kernel;
pub mod learner;
pub mod metrics;
pub mod model;
pub mod params;
mod preimage;
pub mod qp;
mod shrink;
pub mod synthetic;
pub mod tune;

pub use cpsp::{fit, fit_with_progress, CpspProfile, CpspReport, IterationInfo};
pub use error::SvmError;
pub use exact::ExactParams;
pub use learner::{CpspFit, Labelled, RbfSvmParams};
pub use model::SparseRbfModel;
pub use params::{sigma_from_gamma, BasisMethod, CpspParams};

use ndarray::{ArrayView1, ArrayView2};

/// Rejects training sets no SVM can be fitted to, before any memory is allocated for them.
pub fn validate_training_set(x: ArrayView2<f64>, y: ArrayView1<f64>) -> Result<(), SvmError> {
    if x.nrows() != y.len() {
        return Err(SvmError::LabelCountMismatch {
            features: x.nrows(),
            labels: y.len(),
        });
    }
    if x.nrows() == 0 {
        return Err(SvmError::EmptyTrainingSet);
    }
    if x.ncols() == 0 {
        return Err(SvmError::ZeroDimension);
    }
    for (row, values) in x.outer_iter().enumerate() {
        if let Some((col, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SvmError::NonFiniteFeature { row, col, value });
        }
    }
    let mut positives = 0usize;
    for (row, &value) in y.iter().enumerate() {
        if value == 1.0 {
            positives += 1;
        } else if value != -1.0 {
            return Err(SvmError::InvalidLabel { row, value });
        }
    }
    if positives == 0 || positives == y.len() {
        return Err(SvmError::SingleClass { label: y[0] });
    }
    Ok(())
}
