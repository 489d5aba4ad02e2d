//! The fitted mixture: parameters, cached factorisations, and density evaluation.

use linfa::traits::PredictInplace;
use ndarray::{Array1, ArrayBase, ArrayView1, ArrayView2, ArrayView3, Data, Ix2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::error::GmmError;
use super::linalg::{cholesky_lower, invert_lower, log_sum_exp};
use super::CHUNK_SIZE;

/// Below this linear mixture density, [`GaussianMixture::posteriors`] returns the uniform
/// `1/K` instead of the (numerically well-defined but meaningless) nearest-component
/// posterior. This is the controller's runtime rule: far outside the learned workspace no
/// local dynamical system should dominate the LPV blend.
pub const POSTERIOR_UNDERFLOW_PDF: f64 = 1e-100;

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// A Gaussian mixture with full covariances in `dim` dimensions.
///
/// Holds the weights, means and covariances, plus caches derived from them on
/// construction (log weights, the inverse Cholesky factor `L^{-1}` of every covariance,
/// and every component's log normaliser `-d/2 ln 2pi - ln det L`). Only the weights,
/// means and covariances are serialised; deserialisation re-validates them and rebuilds
/// the caches, so a hand-edited file that is not a valid mixture fails to load.
///
/// All evaluation is in the log domain with log-sum-exp, so points far from every
/// component get a finite (very negative) log-density rather than `-inf`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GaussianMixtureRepr", into = "GaussianMixtureRepr")]
pub struct GaussianMixture {
    dim: usize,
    weights: Vec<f64>,
    /// `K x d`, row-major.
    means: Vec<f64>,
    /// `K x d x d`, row-major, symmetric.
    covariances: Vec<f64>,
    log_weights: Vec<f64>,
    /// `K x d x d`: `L_k^{-1}` where `Sigma_k = L_k L_k^T`; lower triangular.
    inv_chol: Vec<f64>,
    /// `-d/2 ln(2 pi) - sum_i ln L_k[i][i]`.
    log_norm: Vec<f64>,
}

/// Serialised form of [`GaussianMixture`]: nested rows so the JSON reads as matrices.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct GaussianMixtureRepr {
    dim: usize,
    weights: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Vec<Vec<f64>>>,
}

impl From<GaussianMixture> for GaussianMixtureRepr {
    fn from(m: GaussianMixture) -> Self {
        let d = m.dim;
        GaussianMixtureRepr {
            dim: d,
            weights: m.weights.clone(),
            means: m.means.chunks(d).map(<[f64]>::to_vec).collect(),
            covariances: m
                .covariances
                .chunks(d * d)
                .map(|c| c.chunks(d).map(<[f64]>::to_vec).collect())
                .collect(),
        }
    }
}

impl TryFrom<GaussianMixtureRepr> for GaussianMixture {
    type Error = GmmError;

    fn try_from(r: GaussianMixtureRepr) -> Result<Self, GmmError> {
        let d = r.dim;
        let k = r.weights.len();
        if r.means.len() != k || r.covariances.len() != k {
            return Err(GmmError::InvalidModel(format!(
                "{k} weights but {} means and {} covariances",
                r.means.len(),
                r.covariances.len()
            )));
        }
        let mut means = Vec::with_capacity(k * d);
        let mut covariances = Vec::with_capacity(k * d * d);
        for (c, (mean, cov)) in r.means.iter().zip(&r.covariances).enumerate() {
            if mean.len() != d || cov.len() != d || cov.iter().any(|row| row.len() != d) {
                return Err(GmmError::InvalidModel(format!(
                    "component {c}: mean or covariance is not of dimension {d}"
                )));
            }
            means.extend_from_slice(mean);
            for row in cov {
                covariances.extend_from_slice(row);
            }
        }
        GaussianMixture::from_flat(d, r.weights, means, covariances)
    }
}

impl GaussianMixture {
    /// Builds a mixture from explicit parameters: `weights` (K, non-negative, summing to
    /// 1 within 1e-6; they are renormalised exactly), `means` (K x d) and `covariances`
    /// (K x d x d, symmetric positive definite).
    pub fn new(
        weights: ArrayView1<f64>,
        means: ArrayView2<f64>,
        covariances: ArrayView3<f64>,
    ) -> Result<Self, GmmError> {
        let k = weights.len();
        let d = means.ncols();
        if means.nrows() != k || covariances.shape() != [k, d, d] {
            return Err(GmmError::InvalidModel(format!(
                "expected means {k} x {d} and covariances {k} x {d} x {d}, got means {:?} and covariances {:?}",
                means.shape(),
                covariances.shape()
            )));
        }
        GaussianMixture::from_flat(
            d,
            weights.iter().copied().collect(),
            means.iter().copied().collect(),
            covariances.iter().copied().collect(),
        )
    }

    /// Validates flat parameters and builds the caches. Weights are renormalised by
    /// their sum so that they sum to one up to rounding.
    pub(crate) fn from_flat(
        dim: usize,
        weights: Vec<f64>,
        means: Vec<f64>,
        covariances: Vec<f64>,
    ) -> Result<Self, GmmError> {
        let k = weights.len();
        if k == 0 || dim == 0 {
            return Err(GmmError::InvalidModel(format!(
                "expected at least one component and one dimension, got {k} components of dimension {dim}"
            )));
        }
        if means.len() != k * dim || covariances.len() != k * dim * dim {
            return Err(GmmError::InvalidModel(format!(
                "parameter lengths do not match {k} components of dimension {dim}"
            )));
        }
        if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(GmmError::InvalidModel(
                "weights must be finite and >= 0".into(),
            ));
        }
        let total: f64 = weights.iter().sum();
        if (total - 1.0).abs() > 1e-6 {
            return Err(GmmError::InvalidModel(format!(
                "weights must sum to 1, got {total}"
            )));
        }
        if means.iter().chain(&covariances).any(|v| !v.is_finite()) {
            return Err(GmmError::InvalidModel(
                "means and covariances must be finite".into(),
            ));
        }
        for (c, cov) in covariances.chunks(dim * dim).enumerate() {
            for i in 0..dim {
                for j in 0..i {
                    let (a, b) = (cov[i * dim + j], cov[j * dim + i]);
                    if (a - b).abs() > 1e-9 * (a.abs() + b.abs()).max(f64::MIN_POSITIVE) {
                        return Err(GmmError::InvalidModel(format!(
                            "component {c}: covariance is not symmetric"
                        )));
                    }
                }
            }
        }
        let weights: Vec<f64> = weights.iter().map(|w| w / total).collect();
        Self::with_caches(dim, weights, means, covariances).map_err(|component| {
            GmmError::InvalidModel(format!(
                "component {component}: covariance is not positive definite"
            ))
        })
    }

    /// Builds the caches from already validated parameters. On a covariance that is not
    /// positive definite returns the offending component index.
    pub(crate) fn with_caches(
        dim: usize,
        weights: Vec<f64>,
        means: Vec<f64>,
        covariances: Vec<f64>,
    ) -> Result<Self, usize> {
        let k = weights.len();
        let dd = dim * dim;
        let mut inv_chol = vec![0.0; k * dd];
        let mut log_norm = vec![0.0; k];
        let mut l = vec![0.0; dd];
        for c in 0..k {
            if !cholesky_lower(&covariances[c * dd..(c + 1) * dd], dim, &mut l) {
                return Err(c);
            }
            invert_lower(&l, dim, &mut inv_chol[c * dd..(c + 1) * dd]);
            let half_log_det: f64 = (0..dim).map(|i| l[i * dim + i].ln()).sum();
            log_norm[c] = -0.5 * dim as f64 * LN_2PI - half_log_det;
        }
        let log_weights = weights.iter().map(|w| w.ln()).collect();
        Ok(GaussianMixture {
            dim,
            weights,
            means,
            covariances,
            log_weights,
            inv_chol,
            log_norm,
        })
    }

    /// Dimension d of the space the mixture lives in.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of components K.
    pub fn n_components(&self) -> usize {
        self.weights.len()
    }

    /// Mixture weights (K, summing to one).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Mean of component `k` (length d); `None` if `k >= K`.
    pub fn mean(&self, k: usize) -> Option<&[f64]> {
        self.means.get(k * self.dim..(k + 1) * self.dim)
    }

    /// Covariance of component `k` (d x d); `None` if `k >= K`.
    pub fn covariance(&self, k: usize) -> Option<ArrayView2<'_, f64>> {
        let dd = self.dim * self.dim;
        let flat = self.covariances.get(k * dd..(k + 1) * dd)?;
        ArrayView2::from_shape((self.dim, self.dim), flat).ok()
    }

    /// All means as a K x d matrix.
    pub fn means(&self) -> ArrayView2<'_, f64> {
        ArrayView2::from_shape((self.n_components(), self.dim), &self.means)
            .expect("means hold K * d values by construction")
    }

    /// All covariances as a K x d x d array.
    pub fn covariances(&self) -> ArrayView3<'_, f64> {
        ArrayView3::from_shape((self.n_components(), self.dim, self.dim), &self.covariances)
            .expect("covariances hold K * d * d values by construction")
    }

    pub(crate) fn means_flat(&self) -> &[f64] {
        &self.means
    }

    pub(crate) fn covariances_flat(&self) -> &[f64] {
        &self.covariances
    }

    /// Number of free parameters: `K - 1` weights, `K d` means, `K d (d + 1) / 2`
    /// covariance entries.
    pub fn n_parameters(&self) -> usize {
        let (k, d) = (self.n_components(), self.dim);
        k - 1 + k * d + k * d * (d + 1) / 2
    }

    /// `log N(x; mu_k, Sigma_k)` for a point of the right dimension (unchecked).
    #[inline]
    fn component_log_density(&self, k: usize, x: &[f64]) -> f64 {
        let d = self.dim;
        let mean = &self.means[k * d..(k + 1) * d];
        let inv_l = &self.inv_chol[k * d * d..(k + 1) * d * d];
        let mut mahalanobis_sq = 0.0;
        for (i, row) in inv_l.chunks_exact(d).enumerate() {
            let z: f64 = row[..=i]
                .iter()
                .zip(x)
                .zip(mean)
                .map(|((m, xi), mu)| m * (xi - mu))
                .sum();
            mahalanobis_sq += z * z;
        }
        self.log_norm[k] - 0.5 * mahalanobis_sq
    }

    /// `ln w_k + log N(x; mu_k, Sigma_k)` for every k into `out` (unchecked).
    #[inline]
    pub(crate) fn weighted_log_terms(&self, x: &[f64], out: &mut [f64]) {
        for (k, t) in out.iter_mut().enumerate() {
            *t = self.log_weights[k] + self.component_log_density(k, x);
        }
    }

    /// Mixture log-density of a point of the right dimension (unchecked). The single
    /// definition every public evaluation goes through, so `log_pdf`, `score_samples`
    /// and the EM log-likelihood agree to the bit.
    #[inline]
    pub(crate) fn log_pdf_unchecked(&self, x: &[f64]) -> f64 {
        log_sum_exp(
            (0..self.n_components())
                .map(|k| self.log_weights[k] + self.component_log_density(k, x)),
        )
    }

    fn check_point(&self, x: &[f64]) -> Result<(), GmmError> {
        if x.len() != self.dim {
            return Err(GmmError::DimensionMismatch {
                expected: self.dim,
                got: x.len(),
            });
        }
        if let Some((column, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(GmmError::NonFiniteData {
                row: 0,
                column,
                value,
            });
        }
        Ok(())
    }

    /// Log of the mixture density at `x`. Allocation-free.
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64, GmmError> {
        self.check_point(x)?;
        Ok(self.log_pdf_unchecked(x))
    }

    /// Mixture density at `x` (`exp` of [`log_pdf`](Self::log_pdf); underflows to 0 far
    /// from the data, where the log form stays informative). Allocation-free.
    pub fn pdf(&self, x: &[f64]) -> Result<f64, GmmError> {
        self.log_pdf(x).map(f64::exp)
    }

    /// Posterior probabilities `theta_k(x) = w_k N_k(x) / sum_j w_j N_j(x)` into `out`
    /// (length K), computed in the log domain. When the mixture density at `x` is below
    /// [`POSTERIOR_UNDERFLOW_PDF`] (including every term being `-inf`), `out` is set to
    /// the uniform `1/K`: the runtime rule for LPV scheduling far from the data.
    /// Returns the log-density at `x`. Allocation-free.
    pub fn posteriors(&self, x: &[f64], out: &mut [f64]) -> Result<f64, GmmError> {
        self.check_point(x)?;
        if out.len() != self.n_components() {
            return Err(GmmError::DimensionMismatch {
                expected: self.n_components(),
                got: out.len(),
            });
        }
        self.weighted_log_terms(x, out);
        let log_pdf = log_sum_exp(out.iter().copied());
        if log_pdf == f64::NEG_INFINITY || log_pdf < POSTERIOR_UNDERFLOW_PDF.ln() {
            out.fill(1.0 / self.n_components() as f64);
        } else {
            for t in out.iter_mut() {
                *t = (*t - log_pdf).exp();
            }
        }
        Ok(log_pdf)
    }

    /// Index of the component with the largest weighted density at `x` (ties: the lowest
    /// index).
    pub fn most_likely_component(&self, x: &[f64]) -> Result<usize, GmmError> {
        self.check_point(x)?;
        Ok(self.argmax_unchecked(x))
    }

    fn argmax_unchecked(&self, x: &[f64]) -> usize {
        let mut best = (0, f64::NEG_INFINITY);
        for k in 0..self.n_components() {
            let t = self.log_weights[k] + self.component_log_density(k, x);
            if t > best.1 {
                best = (k, t);
            }
        }
        best.0
    }

    /// Checks that `data` has this model's dimension and only finite values.
    pub(crate) fn check_data(&self, data: &ArrayView2<f64>) -> Result<(), GmmError> {
        if data.ncols() != self.dim {
            return Err(GmmError::DimensionMismatch {
                expected: self.dim,
                got: data.ncols(),
            });
        }
        check_finite(data)
    }

    /// Per-point log-likelihood of every row of `data` (n x d), computed in parallel over
    /// fixed chunks of rows.
    pub fn score_samples(&self, data: ArrayView2<f64>) -> Result<Array1<f64>, GmmError> {
        self.check_data(&data)?;
        let mut scores = Array1::zeros(data.nrows());
        // A fresh Array1 is contiguous, so `as_slice_mut` is always `Some`.
        if let Some(out) = scores.as_slice_mut() {
            out.par_chunks_mut(CHUNK_SIZE)
                .enumerate()
                .for_each(|(c, out_chunk)| {
                    let start = c * CHUNK_SIZE;
                    let mut x = vec![0.0; self.dim];
                    for (i, o) in out_chunk.iter_mut().enumerate() {
                        copy_row(&data, start + i, &mut x);
                        *o = self.log_pdf_unchecked(&x);
                    }
                });
        }
        Ok(scores)
    }

    /// Sum of the per-point log-likelihoods, summed within fixed chunks and then over the
    /// chunks in order, so the value does not depend on the thread count.
    pub(crate) fn total_log_likelihood_unchecked(&self, data: &ArrayView2<f64>) -> f64 {
        let n_chunks = data.nrows().div_ceil(CHUNK_SIZE);
        let chunk_sums: Vec<f64> = (0..n_chunks)
            .into_par_iter()
            .map(|c| {
                let mut x = vec![0.0; self.dim];
                let mut sum = 0.0;
                for row in c * CHUNK_SIZE..((c + 1) * CHUNK_SIZE).min(data.nrows()) {
                    copy_row(data, row, &mut x);
                    sum += self.log_pdf_unchecked(&x);
                }
                sum
            })
            .collect();
        chunk_sums.iter().sum()
    }

    /// Mean per-point log-likelihood of `data`. Equal to the last entry of the EM history
    /// when `data` is the training set.
    pub fn mean_log_likelihood(&self, data: ArrayView2<f64>) -> Result<f64, GmmError> {
        self.check_data(&data)?;
        if data.nrows() == 0 {
            return Err(GmmError::EmptyData);
        }
        Ok(self.total_log_likelihood_unchecked(&data) / data.nrows() as f64)
    }

    /// Bayesian information criterion `-2 n mean_ll + p ln n` on `data` (lower is better).
    pub fn bic(&self, data: ArrayView2<f64>) -> Result<f64, GmmError> {
        let mean = self.mean_log_likelihood(data)?;
        Ok(self.bic_from_mean_log_likelihood(mean, data.nrows()))
    }

    /// Akaike information criterion `-2 n mean_ll + 2 p` on `data` (lower is better).
    pub fn aic(&self, data: ArrayView2<f64>) -> Result<f64, GmmError> {
        let mean = self.mean_log_likelihood(data)?;
        Ok(self.aic_from_mean_log_likelihood(mean, data.nrows()))
    }

    /// BIC from an already computed mean log-likelihood over `n_points` points.
    pub fn bic_from_mean_log_likelihood(&self, mean_log_likelihood: f64, n_points: usize) -> f64 {
        let n = n_points as f64;
        -2.0 * n * mean_log_likelihood + self.n_parameters() as f64 * n.ln()
    }

    /// AIC from an already computed mean log-likelihood over `n_points` points.
    pub fn aic_from_mean_log_likelihood(&self, mean_log_likelihood: f64, n_points: usize) -> f64 {
        -2.0 * n_points as f64 * mean_log_likelihood + 2.0 * self.n_parameters() as f64
    }

    /// Most likely component of every row of `data`.
    pub fn predict_components(&self, data: ArrayView2<f64>) -> Result<Array1<usize>, GmmError> {
        self.check_data(&data)?;
        let mut labels = Array1::zeros(data.nrows());
        self.predict_into(&data, &mut labels);
        Ok(labels)
    }

    fn predict_into(&self, data: &ArrayView2<f64>, labels: &mut Array1<usize>) {
        if let Some(out) = labels.as_slice_mut() {
            out.par_chunks_mut(CHUNK_SIZE)
                .enumerate()
                .for_each(|(c, out_chunk)| {
                    let mut x = vec![0.0; self.dim];
                    for (i, o) in out_chunk.iter_mut().enumerate() {
                        copy_row(data, c * CHUNK_SIZE + i, &mut x);
                        *o = self.argmax_unchecked(&x);
                    }
                });
        }
    }
}

/// linfa prediction: the most likely component of every row.
///
/// linfa's trait has no error channel, and this crate does not panic on bad input, so:
/// a target array of the wrong length is replaced by one of the right length, and rows
/// of the wrong dimension or with non-finite values get the label `usize::MAX` ("no
/// component"). Use [`GaussianMixture::predict_components`] to get an error instead.
impl<D: Data<Elem = f64>> PredictInplace<ArrayBase<D, Ix2>, Array1<usize>> for GaussianMixture {
    fn predict_inplace(&self, x: &ArrayBase<D, Ix2>, y: &mut Array1<usize>) {
        let view = x.view();
        if y.len() != view.nrows() || y.as_slice().is_none() {
            *y = Array1::zeros(view.nrows());
        }
        if self.check_data(&view).is_err() {
            y.fill(usize::MAX);
            return;
        }
        self.predict_into(&view, y);
    }

    fn default_target(&self, x: &ArrayBase<D, Ix2>) -> Array1<usize> {
        Array1::zeros(x.nrows())
    }
}

/// Copies row `row` of `data` into `out` (whatever the array's memory layout).
#[inline]
pub(crate) fn copy_row(data: &ArrayView2<f64>, row: usize, out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(data.row(row)) {
        *o = *v;
    }
}

/// First non-finite value of `data` in row-major order, as an error.
pub(crate) fn check_finite(data: &ArrayView2<f64>) -> Result<(), GmmError> {
    for (row, r) in data.outer_iter().enumerate() {
        if let Some((column, &value)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(GmmError::NonFiniteData { row, column, value });
        }
    }
    Ok(())
}
