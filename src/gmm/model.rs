//! The fitted mixture as the toolchain uses it: a [`tandem_runtime::Gmm`] (parameters,
//! cached factorisations, the per-point density every evaluation goes through) with the
//! ndarray views, batch scores over data sets, information criteria and linfa
//! prediction that fitting and reporting need.

use linfa::traits::PredictInplace;
use ndarray::{Array1, ArrayBase, ArrayView1, ArrayView2, ArrayView3, Data, Ix2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tandem_runtime::gmm::linalg::log_sum_exp_scaled;
use tandem_runtime::gmm::Gmm;

use super::error::GmmError;
use super::CHUNK_SIZE;

pub use tandem_runtime::gmm::POSTERIOR_UNDERFLOW_PDF;

/// A Gaussian mixture with full covariances in `dim` dimensions.
///
/// A [`Gmm`] of the runtime crate (weights, means, covariances and the caches derived
/// from them on construction: log weights, the inverse Cholesky factor `L^{-1}` of every
/// covariance, every component's log normaliser), so a density evaluated here and one
/// evaluated by a controller are the same computation. Only the weights, means and
/// covariances are serialised; deserialisation re-validates them and rebuilds the caches,
/// so a hand-edited file that is not a valid mixture fails to load.
///
/// All evaluation is in the log domain with log-sum-exp, so points far from every
/// component get a finite (very negative) log-density rather than `-inf`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GaussianMixtureRepr", into = "GaussianMixtureRepr")]
pub struct GaussianMixture {
    inner: Gmm,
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
        let d = m.dim();
        GaussianMixtureRepr {
            dim: d,
            weights: m.weights().to_vec(),
            means: m.means_flat().chunks(d).map(<[f64]>::to_vec).collect(),
            covariances: m
                .covariances_flat()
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

impl From<Gmm> for GaussianMixture {
    fn from(inner: Gmm) -> Self {
        GaussianMixture { inner }
    }
}

/// What the runtime's model types hold (`WorkspaceModel::new`, `LpvDsModel::new` take
/// anything that converts into a [`Gmm`]).
impl From<GaussianMixture> for Gmm {
    fn from(m: GaussianMixture) -> Self {
        m.inner
    }
}

impl From<&Gmm> for GaussianMixture {
    fn from(inner: &Gmm) -> Self {
        GaussianMixture {
            inner: inner.clone(),
        }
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

    /// Validates flat parameters and builds the caches ([`Gmm::from_flat`]).
    pub(crate) fn from_flat(
        dim: usize,
        weights: Vec<f64>,
        means: Vec<f64>,
        covariances: Vec<f64>,
    ) -> Result<Self, GmmError> {
        Ok(Gmm::from_flat(dim, weights, means, covariances)?.into())
    }

    /// Builds the caches from already validated parameters ([`Gmm::with_caches`]). On a
    /// covariance that is not positive definite returns the offending component index.
    pub(crate) fn with_caches(
        dim: usize,
        weights: Vec<f64>,
        means: Vec<f64>,
        covariances: Vec<f64>,
    ) -> Result<Self, usize> {
        Gmm::with_caches(dim, weights, means, covariances).map(Into::into)
    }

    /// The runtime mixture this one evaluates through.
    pub fn as_runtime(&self) -> &Gmm {
        &self.inner
    }

    /// Dimension d of the space the mixture lives in.
    pub fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// Number of components K.
    pub fn n_components(&self) -> usize {
        self.inner.n_components()
    }

    /// Mixture weights (K, summing to one).
    pub fn weights(&self) -> &[f64] {
        self.inner.weights()
    }

    /// Mean of component `k` (length d); `None` if `k >= K`.
    pub fn mean(&self, k: usize) -> Option<&[f64]> {
        self.inner.mean(k)
    }

    /// Covariance of component `k` (d x d); `None` if `k >= K`.
    pub fn covariance(&self, k: usize) -> Option<ArrayView2<'_, f64>> {
        ArrayView2::from_shape((self.dim(), self.dim()), self.inner.covariance(k)?).ok()
    }

    /// All means as a K x d matrix.
    pub fn means(&self) -> ArrayView2<'_, f64> {
        means_view(&self.inner)
    }

    /// All covariances as a K x d x d array.
    pub fn covariances(&self) -> ArrayView3<'_, f64> {
        covariances_view(&self.inner)
    }

    pub(crate) fn means_flat(&self) -> &[f64] {
        self.inner.means_flat()
    }

    pub(crate) fn covariances_flat(&self) -> &[f64] {
        self.inner.covariances_flat()
    }

    /// Number of free parameters: `K - 1` weights, `K d` means, `K d (d + 1) / 2`
    /// covariance entries.
    pub fn n_parameters(&self) -> usize {
        let (k, d) = (self.n_components(), self.dim());
        k - 1 + k * d + k * d * (d + 1) / 2
    }

    /// `ln w_k + log N(x; mu_k, Sigma_k)` for every k into `out` (unchecked).
    #[inline]
    pub(crate) fn weighted_log_terms(&self, x: &[f64], out: &mut [f64]) {
        self.inner.weighted_log_terms(x, out)
    }

    /// Mixture log-density of a point of the right dimension (unchecked): the runtime's
    /// single definition, so `log_pdf`, `score_samples` and the EM log-likelihood agree
    /// to the bit.
    #[inline]
    pub(crate) fn log_pdf_unchecked(&self, x: &[f64]) -> f64 {
        self.inner.log_pdf_unchecked(x)
    }

    /// Log of the mixture density at `x`. Allocation-free.
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64, GmmError> {
        Ok(self.inner.log_pdf(x)?)
    }

    /// Mixture density at `x` (`exp` of [`log_pdf`](Self::log_pdf); underflows to 0 far
    /// from the data, where the log form stays informative). Allocation-free.
    pub fn pdf(&self, x: &[f64]) -> Result<f64, GmmError> {
        Ok(self.inner.pdf(x)?)
    }

    /// Posterior probabilities `theta_k(x)` into `out` (length K), uniform `1/K` below
    /// [`POSTERIOR_UNDERFLOW_PDF`] ([`Gmm::posteriors`]). Returns the log-density at `x`.
    /// Allocation-free.
    pub fn posteriors(&self, x: &[f64], out: &mut [f64]) -> Result<f64, GmmError> {
        Ok(self.inner.posteriors(x, out)?)
    }

    /// Index of the component with the largest weighted density at `x` (ties: the lowest
    /// index).
    pub fn most_likely_component(&self, x: &[f64]) -> Result<usize, GmmError> {
        Ok(self.inner.most_likely_component(x)?)
    }

    fn argmax_unchecked(&self, x: &[f64]) -> usize {
        self.inner.most_likely_component_unchecked(x)
    }

    /// Checks that `data` has this model's dimension and only finite values.
    pub(crate) fn check_data(&self, data: &ArrayView2<f64>) -> Result<(), GmmError> {
        if data.ncols() != self.dim() {
            return Err(GmmError::DimensionMismatch {
                expected: self.dim(),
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
        let packed = self.inner.packed3();
        // A fresh Array1 is contiguous, so `as_slice_mut` is always `Some`.
        if let Some(out) = scores.as_slice_mut() {
            out.par_chunks_mut(CHUNK_SIZE)
                .enumerate()
                .for_each(|(c, out_chunk)| {
                    let start = c * CHUNK_SIZE;
                    if let Some(packed) = &packed {
                        // 3-D: all components on lanes, the bits of `log_pdf` (tested
                        // in the runtime).
                        let mut terms = vec![0.0; packed.padded_len()];
                        for (i, o) in out_chunk.iter_mut().enumerate() {
                            let row = start + i;
                            let x = [data[[row, 0]], data[[row, 1]], data[[row, 2]]];
                            packed.weighted_log_terms(x, &mut terms);
                            *o = log_sum_exp_scaled(&mut terms).0;
                        }
                        return;
                    }
                    let mut x = vec![0.0; self.dim()];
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
                let mut x = vec![0.0; self.dim()];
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
                    let mut x = vec![0.0; self.dim()];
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

/// The means of a runtime mixture as a K x d matrix.
pub fn means_view(g: &Gmm) -> ArrayView2<'_, f64> {
    ArrayView2::from_shape((g.n_components(), g.dim()), g.means_flat())
        .expect("means hold K * d values by construction")
}

/// The covariances of a runtime mixture as a K x d x d array.
pub fn covariances_view(g: &Gmm) -> ArrayView3<'_, f64> {
    ArrayView3::from_shape((g.n_components(), g.dim(), g.dim()), g.covariances_flat())
        .expect("covariances hold K * d * d values by construction")
}
