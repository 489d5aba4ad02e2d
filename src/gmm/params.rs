//! Hyper-parameters of an EM fit, builder style like linfa's.

use serde::{Deserialize, Serialize};

use super::error::GmmError;

/// Default covariance regulariser: scikit-learn's `reg_covar`. The reference pipeline
/// used 1e-3 on positions in metres; pass that explicitly to reproduce it.
pub const DEFAULT_REG: f64 = 1e-6;
/// Default tolerance on the change of the mean (per-point) log-likelihood between two
/// EM iterations, in nats; scikit-learn's `tol`.
pub const DEFAULT_TOL: f64 = 1e-3;
/// Default cap on EM iterations (M-steps) per restart; scikit-learn's `max_iter`.
pub const DEFAULT_MAX_ITER: usize = 100;
/// Default number of independent restarts; scikit-learn's `n_init`. One k-means-seeded
/// run is usually enough on well-separated workspace data; raise it for selection over
/// many K where local optima matter.
pub const DEFAULT_N_RESTARTS: usize = 1;
/// Default number of Lloyd (k-means) iterations run after k-means++ seeding. The hard
/// k-means assignment then initialises EM, like scikit-learn's `init_params="kmeans"`.
pub const DEFAULT_LLOYD_ITERS: usize = 10;

/// Configuration of a Gaussian-mixture fit with full covariances.
///
/// Built with [`GmmParams::new`] and the chained setters (named like the public fields,
/// which stay readable and writable); [`GmmParams::check`] validates it, and every
/// fitting entry point calls `check` first.
///
/// Restart `r` (0-based) draws its k-means++ seeding from a `ChaCha8Rng` seeded with
/// [`seed`](Self::seed) on stream `r`, so restarts are independent of each other and of
/// how many there are: restart `r` of a multi-restart fit is exactly
/// [`GmmParams::fit_restart`] with index `r`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmParams {
    /// Number of components K (>= 1).
    pub n_components: usize,
    /// Added to every covariance diagonal (finite, >= 0); see [`GmmParams::reg`].
    pub reg: f64,
    /// Tolerance on the change of the mean log-likelihood (finite, > 0).
    pub tol: f64,
    /// Maximum EM iterations per restart (>= 1).
    pub max_iter: usize,
    /// Number of independent restarts (>= 1).
    pub n_restarts: usize,
    /// Lloyd iterations after k-means++ seeding (0 allowed).
    pub lloyd_iters: usize,
    /// Seed of the k-means++ seeding.
    pub seed: u64,
    /// Start EM from these `n_components x dim` centres (row-major) and their hard
    /// assignment, as after k-means, instead of k-means++ and Lloyd: for comparisons with
    /// another implementation from the same start. Every restart would then start alike,
    /// so a fit runs one EM.
    #[serde(default)]
    pub initial_centres: Option<Vec<f64>>,
}

impl GmmParams {
    /// Parameters for a mixture of `n_components` Gaussians with every other setting at
    /// its default.
    pub fn new(n_components: usize) -> Self {
        GmmParams {
            n_components,
            reg: DEFAULT_REG,
            tol: DEFAULT_TOL,
            max_iter: DEFAULT_MAX_ITER,
            n_restarts: DEFAULT_N_RESTARTS,
            lloyd_iters: DEFAULT_LLOYD_ITERS,
            seed: 0,
            initial_centres: None,
        }
    }

    /// Sets the number of components K.
    pub fn n_components(mut self, n_components: usize) -> Self {
        self.n_components = n_components;
        self
    }

    /// Sets the value added to every covariance diagonal after each M-step. It keeps
    /// covariances positive definite on degenerate data (collinear or repeated points,
    /// a component collapsing onto a few points) and is in the data's squared units.
    pub fn reg(mut self, reg: f64) -> Self {
        self.reg = reg;
        self
    }

    /// Sets the convergence tolerance: EM stops once the mean log-likelihood changes by
    /// less than `tol` (absolute, nats per point) between two iterations.
    pub fn tol(mut self, tol: f64) -> Self {
        self.tol = tol;
        self
    }

    /// Sets the maximum number of EM iterations (M-steps) per restart.
    pub fn max_iter(mut self, max_iter: usize) -> Self {
        self.max_iter = max_iter;
        self
    }

    /// Sets the number of independent restarts; the one with the highest final mean
    /// log-likelihood wins (ties: the lowest restart index).
    pub fn n_restarts(mut self, n_restarts: usize) -> Self {
        self.n_restarts = n_restarts;
        self
    }

    /// Sets the number of Lloyd iterations after k-means++ seeding (0: the k-means++
    /// centres' hard assignment initialises EM directly).
    pub fn lloyd_iters(mut self, lloyd_iters: usize) -> Self {
        self.lloyd_iters = lloyd_iters;
        self
    }

    /// Sets the random seed of the k-means++ seeding.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Starts EM from given centres (`n_components x dim`, row-major) instead of the
    /// k-means++ seeding and Lloyd iterations; see [`GmmParams::initial_centres`].
    pub fn initial_centres(mut self, centres: Vec<f64>) -> Self {
        self.initial_centres = Some(centres);
        self
    }

    /// EM runs a fit makes: `n_restarts`, or 1 from given initial centres (the restarts
    /// differ only in their seeding, which the centres replace).
    pub fn effective_restarts(&self) -> usize {
        if self.initial_centres.is_some() {
            self.n_restarts.min(1)
        } else {
            self.n_restarts
        }
    }

    /// Validates the parameters: `n_components >= 1`, `reg` finite and `>= 0`, `tol`
    /// finite and `> 0`, `max_iter >= 1`, `n_restarts >= 1`.
    pub(crate) fn validate(&self) -> Result<(), GmmError> {
        let invalid = |name, expected, got: String| GmmError::InvalidParameter {
            name,
            expected,
            got,
        };
        if self.n_components < 1 {
            return Err(invalid("n_components", "at least 1", "0".into()));
        }
        if !(self.reg.is_finite() && self.reg >= 0.0) {
            return Err(invalid("reg", "a finite value >= 0", self.reg.to_string()));
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(invalid("tol", "a finite value > 0", self.tol.to_string()));
        }
        if self.max_iter < 1 {
            return Err(invalid("max_iter", "at least 1", "0".into()));
        }
        if self.n_restarts < 1 {
            return Err(invalid("n_restarts", "at least 1", "0".into()));
        }
        if let Some(c) = &self.initial_centres {
            if c.is_empty() || c.len() % self.n_components != 0 {
                return Err(invalid(
                    "initial_centres",
                    "n_components rows of equal length",
                    format!("{} numbers for {} components", c.len(), self.n_components),
                ));
            }
            if let Some(v) = c.iter().find(|v| !v.is_finite()) {
                return Err(invalid("initial_centres", "finite numbers", v.to_string()));
            }
        }
        Ok(())
    }
}

impl crate::learn::Params for GmmParams {
    type Error = GmmError;

    fn check(&self) -> Result<crate::learn::Checked<Self>, GmmError> {
        self.validate()?;
        Ok(crate::learn::Checked::vouched(self.clone()))
    }
}
