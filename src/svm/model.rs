//! The trained boundary Gamma(x) = sum_s w_s exp(-||x - b_s||^2 / (2 sigma^2)) + b, shared by CPSP
//! and the exact baseline so both can be evaluated, compared and exported the same way.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, ArrayViewMut1, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::SvmError;

/// Rows per parallel task in [`SparseRbfModel::decision_batch`]; fixed so results never depend on
/// the thread count.
const BATCH_ROWS: usize = 256;

/// A sparse RBF expansion: `basis` is k x d (one basis vector per row), `weights` has k entries
/// (the y*alpha of an exact SVM, or CPSP's expansion coefficients).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SparseRbfModel {
    pub sigma: f64,
    pub bias: f64,
    pub basis: Array2<f64>,
    pub weights: Array1<f64>,
}

impl SparseRbfModel {
    /// Checks the shapes and values so evaluation never indexes out of bounds.
    pub fn new(
        sigma: f64,
        bias: f64,
        basis: Array2<f64>,
        weights: Array1<f64>,
    ) -> Result<Self, SvmError> {
        let model = Self {
            sigma,
            bias,
            basis,
            weights,
        };
        model.validate()?;
        Ok(model)
    }

    /// Re-checks a model that came from deserialisation or was built field by field.
    pub fn validate(&self) -> Result<(), SvmError> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(SvmError::NonPositiveSigma(self.sigma));
        }
        if self.basis.nrows() != self.weights.len() {
            return Err(SvmError::MalformedModel(format!(
                "{} basis vectors but {} weights",
                self.basis.nrows(),
                self.weights.len()
            )));
        }
        if !self.bias.is_finite()
            || self.weights.iter().any(|w| !w.is_finite())
            || self.basis.iter().any(|v| !v.is_finite())
        {
            return Err(SvmError::MalformedModel(
                "non-finite bias, weight or basis entry".into(),
            ));
        }
        Ok(())
    }

    /// Number of basis (support) vectors, the quantity the 2 ms budget caps.
    pub fn n_basis(&self) -> usize {
        self.basis.nrows()
    }

    /// Feature dimension d.
    pub fn dim(&self) -> usize {
        self.basis.ncols()
    }

    /// gamma = 1 / (2 sigma^2).
    pub fn gamma(&self) -> f64 {
        0.5 / (self.sigma * self.sigma)
    }

    fn check_dim(&self, found: usize) -> Result<(), SvmError> {
        if found != self.dim() {
            return Err(SvmError::DimensionMismatch {
                expected: self.dim(),
                found,
            });
        }
        Ok(())
    }

    /// Gamma(x). Positive means the boundary (non-collided) class.
    pub fn decision(&self, x: ArrayView1<f64>) -> Result<f64, SvmError> {
        self.check_dim(x.len())?;
        Ok(self.decision_unchecked(x))
    }

    fn decision_unchecked(&self, x: ArrayView1<f64>) -> f64 {
        let gamma = self.gamma();
        let xs: Vec<f64> = x.iter().copied().collect();
        let mut sum = self.bias;
        self.for_each_basis(|b, w| {
            sum += w * (-gamma * squared_distance(b, &xs)).exp();
        });
        sum
    }

    /// Visits (b_s, w_s) with b_s as a contiguous slice, copying only if the basis is strided
    /// (slices let the distance loop vectorise; this loop is the controller's hot path).
    fn for_each_basis(&self, mut visit: impl FnMut(&[f64], f64)) {
        let d = self.dim();
        match self.basis.as_slice() {
            Some(flat) if d > 0 => {
                for (b, &w) in flat.chunks_exact(d).zip(self.weights.iter()) {
                    visit(b, w);
                }
            }
            _ => {
                let mut row = vec![0.0; d];
                for (b, &w) in self.basis.outer_iter().zip(self.weights.iter()) {
                    row.iter_mut().zip(b.iter()).for_each(|(r, v)| *r = *v);
                    visit(&row, w);
                }
            }
        }
    }

    /// Writes dGamma/dx = sum_s w_s (-1/sigma^2) K_s (x - b_s) into `out` and returns Gamma(x);
    /// both come from one pass over the basis since the controller needs both every cycle.
    pub fn gradient(
        &self,
        x: ArrayView1<f64>,
        mut out: ArrayViewMut1<f64>,
    ) -> Result<f64, SvmError> {
        self.check_dim(x.len())?;
        self.check_dim(out.len())?;
        let gamma = self.gamma();
        let xs: Vec<f64> = x.iter().copied().collect();
        let mut grad = vec![0.0; xs.len()];
        let mut sum = self.bias;
        self.for_each_basis(|b, w| {
            let wk = w * (-gamma * squared_distance(b, &xs)).exp();
            sum += wk;
            let scale = -2.0 * gamma * wk;
            for ((g, bi), xi) in grad.iter_mut().zip(b).zip(&xs) {
                *g += scale * (xi - bi);
            }
        });
        out.assign(&ArrayView1::from(&grad));
        Ok(sum)
    }

    /// Gamma for every row of `x` (n x d), in parallel over fixed blocks of rows.
    pub fn decision_batch(&self, x: ArrayView2<f64>) -> Result<Array1<f64>, SvmError> {
        self.check_dim(x.ncols())?;
        let blocks: Vec<Vec<f64>> = x
            .axis_chunks_iter(Axis(0), BATCH_ROWS)
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|block| {
                block
                    .outer_iter()
                    .map(|row| self.decision_unchecked(row))
                    .collect()
            })
            .collect();
        Ok(blocks.into_iter().flatten().collect())
    }

    /// Fraction of rows whose predicted sign (Gamma >= 0 means +1) matches the label.
    pub fn accuracy(&self, x: ArrayView2<f64>, y: ArrayView1<f64>) -> Result<f64, SvmError> {
        if x.nrows() != y.len() {
            return Err(SvmError::LabelCountMismatch {
                features: x.nrows(),
                labels: y.len(),
            });
        }
        if y.is_empty() {
            return Err(SvmError::EmptyTrainingSet);
        }
        let gamma = self.decision_batch(x)?;
        let correct = gamma
            .iter()
            .zip(y.iter())
            .filter(|(g, l)| (**g >= 0.0) == (**l > 0.0))
            .count();
        Ok(correct as f64 / y.len() as f64)
    }
}

fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum()
}
