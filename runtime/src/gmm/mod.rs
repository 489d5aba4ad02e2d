//! The Gaussian mixture density at run time: full covariances in any dimension, with the
//! caches evaluation needs (log weights, inverse Cholesky factors, log normalisers), and
//! `log_pdf`, `pdf`, posteriors and the most likely component, all allocation-free.
//!
//! This is the density of a workspace model and the scheduling function `theta_k(x)` of
//! an LPV-DS. Fitting (EM, model selection, thresholds) is the toolchain's
//! (`tandem::gmm`), whose `GaussianMixture` wraps a [`Gmm`] and evaluates through it, so
//! a density computed at training time and one computed by a controller agree to the bit.

pub mod exp;
pub mod linalg;
pub mod packed;

use linalg::{cholesky_lower, invert_lower, log_sum_exp};

/// Below this linear mixture density, [`Gmm::posteriors`] returns the uniform `1/K`
/// instead of the (numerically well-defined but meaningless) nearest-component
/// posterior. This is the controller's runtime rule: far outside the learned workspace no
/// local dynamical system should dominate the LPV blend.
pub const POSTERIOR_UNDERFLOW_PDF: f64 = 1e-100;

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// What can go wrong building or evaluating a [`Gmm`]; each variant is one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GmmError {
    /// Explicit parameters that are inconsistent (bad shapes, weights that are negative
    /// or do not sum to one, non-finite values, a covariance that is not positive
    /// definite).
    #[error("model: {0}")]
    InvalidModel(String),
    /// A query point (or buffer) whose dimension differs from the model's.
    #[error("data: expected dimension {expected}, got {got}")]
    DimensionMismatch { expected: usize, got: usize },
    /// A NaN or infinite coordinate.
    #[error("data: expected finite values, got {value} at row {row}, column {column}")]
    NonFiniteData {
        row: usize,
        column: usize,
        value: f64,
    },
}

/// A Gaussian mixture with full covariances in `dim` dimensions.
///
/// Holds the weights, means and covariances, plus caches derived from them on
/// construction (log weights, the inverse Cholesky factor `L^{-1}` of every covariance,
/// and every component's log normaliser `-d/2 ln 2pi - ln det L`).
///
/// All evaluation is in the log domain with log-sum-exp, so points far from every
/// component get a finite (very negative) log-density rather than `-inf`.
///
/// ```
/// use tandem_runtime::Gmm;
/// // One component at (0, 0) with unit covariance.
/// let g = Gmm::from_flat(2, vec![1.0], vec![0.0, 0.0], vec![1.0, 0.0, 0.0, 1.0]).unwrap();
/// let expected = -(2.0 * std::f64::consts::PI).ln();
/// assert!((g.log_pdf(&[0.0, 0.0]).unwrap() - expected).abs() < 1e-15);
/// assert!(g.log_pdf(&[0.0]).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Gmm {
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

impl Gmm {
    /// Validates flat parameters and builds the caches: `weights` (K, non-negative,
    /// summing to 1 within 1e-6; they are renormalised by their sum so that they sum to
    /// one up to rounding), `means` (K x d, row-major) and `covariances` (K x d x d,
    /// row-major, symmetric positive definite).
    pub fn from_flat(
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

    /// Builds the caches from parameters the caller has already validated (the lengths
    /// must match `dim`; the toolchain's EM calls this after its M-step). On a covariance
    /// that is not positive definite returns the offending component index.
    pub fn with_caches(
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
        Ok(Gmm {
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

    /// Covariance of component `k` (d x d, row-major); `None` if `k >= K`.
    pub fn covariance(&self, k: usize) -> Option<&[f64]> {
        let dd = self.dim * self.dim;
        self.covariances.get(k * dd..(k + 1) * dd)
    }

    /// All means, K x d, row-major.
    pub fn means_flat(&self) -> &[f64] {
        &self.means
    }

    /// All covariances, K x d x d, row-major.
    pub fn covariances_flat(&self) -> &[f64] {
        &self.covariances
    }

    /// `log N(x; mu_k, Sigma_k)` for a point of the right dimension (unchecked).
    ///
    /// Workspace models live in 3-D and LPV-DS schedules in 2-D or 3-D: those dimensions
    /// run a copy unrolled at compile time (the generic loops over d-long slices spent most
    /// of an EM iteration on bounds checks and loop control), with the same operations in
    /// the same order, so the same bits.
    #[inline]
    fn component_log_density(&self, k: usize, x: &[f64]) -> f64 {
        match self.dim {
            2 => self.component_log_density_fixed::<2>(k, x),
            3 => self.component_log_density_fixed::<3>(k, x),
            _ => self.component_log_density_generic(k, x),
        }
    }

    /// [`Self::component_log_density`] for `D == self.dim`, unrolled.
    #[inline(always)]
    fn component_log_density_fixed<const D: usize>(&self, k: usize, x: &[f64]) -> f64 {
        let mean = &self.means[k * D..(k + 1) * D];
        let inv_l = &self.inv_chol[k * D * D..(k + 1) * D * D];
        let mut diff = [0.0; D];
        for j in 0..D {
            diff[j] = x[j] - mean[j];
        }
        let mut mahalanobis_sq = 0.0;
        for i in 0..D {
            let z: f64 = (0..=i).map(|j| inv_l[i * D + j] * diff[j]).sum();
            mahalanobis_sq += z * z;
        }
        self.log_norm[k] - 0.5 * mahalanobis_sq
    }

    /// [`Self::component_log_density`] in any dimension.
    #[inline]
    fn component_log_density_generic(&self, k: usize, x: &[f64]) -> f64 {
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

    /// `ln w_k + log N(x; mu_k, Sigma_k)` for every k into `out` (length K). Unchecked:
    /// `x` must have d finite values (for callers that validated their data, such as the
    /// toolchain's E-step).
    #[inline]
    pub fn weighted_log_terms(&self, x: &[f64], out: &mut [f64]) {
        for (k, t) in out.iter_mut().enumerate() {
            *t = self.log_weights[k] + self.component_log_density(k, x);
        }
    }

    /// Mixture log-density of a point of the right dimension (unchecked, as
    /// [`weighted_log_terms`](Self::weighted_log_terms)). The single definition every
    /// evaluation goes through, so `log_pdf`, the toolchain's `score_samples` and its EM
    /// log-likelihood agree to the bit.
    #[inline]
    pub fn log_pdf_unchecked(&self, x: &[f64]) -> f64 {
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
        Ok(self.most_likely_component_unchecked(x))
    }

    /// [`most_likely_component`](Self::most_likely_component) of a validated point.
    pub fn most_likely_component_unchecked(&self, x: &[f64]) -> usize {
        let mut best = (0, f64::NEG_INFINITY);
        for k in 0..self.n_components() {
            let t = self.log_weights[k] + self.component_log_density(k, x);
            if t > best.1 {
                best = (k, t);
            }
        }
        best.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn posteriors_sum_to_one_and_fall_back_to_uniform_far_away() {
        let g = Gmm::from_flat(1, vec![0.25, 0.75], vec![-1.0, 1.0], vec![0.5, 0.5]).unwrap();
        let mut theta = [0.0; 2];
        let log_pdf = g.posteriors(&[0.3], &mut theta).unwrap();
        assert!((theta[0] + theta[1] - 1.0).abs() < 1e-15);
        // theta_1 / theta_0 = (w1 N1) / (w0 N0) with equal variances.
        let ratio = 3.0 * ((-(0.3f64 - 1.0).powi(2) + (0.3f64 + 1.0).powi(2)) / 1.0).exp();
        assert!((theta[1] / theta[0] / ratio - 1.0).abs() < 1e-12);
        assert_eq!(log_pdf, g.log_pdf(&[0.3]).unwrap());
        g.posteriors(&[1e6], &mut theta).unwrap();
        assert_eq!(theta, [0.5, 0.5]);
        assert_eq!(g.most_likely_component(&[0.9]).unwrap(), 1);
        assert!(g.posteriors(&[0.0], &mut [0.0; 3]).is_err());
        assert!(g.log_pdf(&[f64::NAN]).is_err());
    }

    /// The unrolled 2-D and 3-D densities give the generic loop's bits.
    #[test]
    fn unrolled_dimensions_match_the_generic_loop() {
        for dim in [2usize, 3] {
            let k = 4;
            let mut means = Vec::new();
            let mut covariances = Vec::new();
            for c in 0..k {
                means.extend((0..dim).map(|i| 0.3 * c as f64 - 0.1 * i as f64));
                for i in 0..dim {
                    for j in 0..dim {
                        let v = if i == j {
                            0.5 + 0.1 * c as f64
                        } else {
                            0.05 * (i + j) as f64
                        };
                        covariances.push(v);
                    }
                }
            }
            let weights = vec![0.25; k];
            let g = Gmm::from_flat(dim, weights, means, covariances).unwrap();
            for p in 0..50 {
                let x: Vec<f64> = (0..dim)
                    .map(|i| (p as f64 * 0.37 + i as f64).sin())
                    .collect();
                for c in 0..k {
                    let fixed = g.component_log_density(c, &x);
                    let generic = g.component_log_density_generic(c, &x);
                    assert_eq!(fixed.to_bits(), generic.to_bits(), "dim {dim} point {p}");
                }
            }
        }
    }

    #[test]
    fn invalid_parameters_are_refused_with_the_reason() {
        let bad = |w: Vec<f64>, c: Vec<f64>| Gmm::from_flat(1, w, vec![0.0], c).unwrap_err();
        assert!(bad(vec![0.5], vec![1.0]).to_string().contains("sum to 1"));
        assert!(bad(vec![1.0], vec![-1.0])
            .to_string()
            .contains("positive definite"));
        assert!(Gmm::from_flat(0, vec![1.0], vec![], vec![]).is_err());
        assert!(Gmm::from_flat(1, vec![1.0], vec![0.0, 1.0], vec![1.0]).is_err());
    }
}
