//! Exact RBF SVM baseline through linfa-svm's SMO, converted to [`SparseRbfModel`] so it can be
//! compared with CPSP and exported the same way. linfa builds a dense n x n kernel, so this is only
//! for (sub-sampled) sets of a few thousand to a few ten thousand points.

use linfa::prelude::*;
use linfa_svm::Svm;
use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use super::{validate_training_set, SparseRbfModel, SvmError};

/// Parameters of the exact SVM: libsvm-style C, RBF sigma, and the largest training set accepted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExactParams {
    pub c: f64,
    pub sigma: f64,
    /// Refuse n > max_points (the dense kernel needs n^2 * 8 bytes).
    pub max_points: usize,
    /// SMO stopping tolerance (linfa's `eps`).
    pub tolerance: f64,
}

impl ExactParams {
    /// The exact SVM has no basis budget: every support vector is kept.
    pub(crate) fn budget_capped(&self, _k: usize) -> Self {
        self.clone()
    }

    /// `max_points` defaults to what a 2 GiB dense kernel allows (16384 points).
    pub fn new(c: f64, sigma: f64) -> Self {
        Self::with_memory_budget(c, sigma, 2 << 30)
    }

    /// Sets `max_points` to the largest n with n^2 * 8 bytes <= `budget_bytes`.
    pub fn with_memory_budget(c: f64, sigma: f64, budget_bytes: u64) -> Self {
        let max_points = ((budget_bytes / 8) as f64).sqrt().floor() as usize;
        Self {
            c,
            sigma,
            max_points,
            tolerance: 1e-3,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SvmError> {
        if !(self.c.is_finite() && self.c > 0.0) {
            return Err(SvmError::NonPositiveC(self.c));
        }
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(SvmError::NonPositiveSigma(self.sigma));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(SvmError::NonPositiveEpsilon(self.tolerance));
        }
        Ok(())
    }

    /// Trains with SMO (unregularised bias, like libsvm) and returns the support vectors with
    /// weights y_i alpha_i and bias b = -rho, so Gamma(x) = sum_s w_s K(x, x_s) + b.
    pub fn fit(&self, x: ArrayView2<f64>, y: ArrayView1<f64>) -> Result<SparseRbfModel, SvmError> {
        self.validate()?;
        validate_training_set(x, y)?;
        let n = x.nrows();
        if n > self.max_points {
            return Err(SvmError::ExactTooLarge {
                n,
                max_points: self.max_points,
                bytes: (n as u128) * (n as u128) * 8,
            });
        }
        let targets: Array1<bool> = y.iter().map(|&l| l > 0.0).collect();
        let dataset = Dataset::new(x.to_owned(), targets);
        // linfa's Gaussian kernel is exp(-||x - z||^2 / eps), so eps = 2 sigma^2.
        let svm: Svm<f64, bool> = Svm::<f64, bool>::params()
            .pos_neg_weights(self.c, self.c)
            .gaussian_kernel(2.0 * self.sigma * self.sigma)
            .eps(self.tolerance)
            .fit(&dataset)
            .map_err(|e| SvmError::Linfa(e.to_string()))?;
        // linfa keeps every row with |alpha| > 100 eps as a support vector, in training order,
        // and stores alpha already multiplied by y.
        let threshold = 100.0 * f64::EPSILON;
        let support: Vec<usize> = svm
            .alpha
            .iter()
            .enumerate()
            .filter(|(_, a)| a.abs() > threshold)
            .map(|(i, _)| i)
            .collect();
        let basis: Array2<f64> = x.select(Axis(0), &support);
        let weights: Array1<f64> = support.iter().map(|&i| svm.alpha[i]).collect();
        SparseRbfModel::new(self.sigma, -svm.rho, basis, weights)
    }
}

impl crate::learn::Params for ExactParams {
    type Error = SvmError;

    fn check(&self) -> Result<crate::learn::Checked<Self>, SvmError> {
        self.validate()?;
        Ok(crate::learn::Checked::vouched(self.clone()))
    }
}
