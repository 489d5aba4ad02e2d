//! CPSP hyper-parameters, linfa style: build with [`CpspParams::new`], adjust with the chained
//! setters, and [`CpspParams::check`] (also run by `fit`) rejects bad values with a typed error.

use serde::{Deserialize, Serialize};

use super::SvmError;

/// How new basis vectors are chosen for a cutting plane's residual.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BasisMethod {
    /// RBF fixed-point pre-image iteration (SVM-perf `--i 2`): basis vectors need not be training
    /// points, which is what lets k_max = 3000 represent a 540 k-point problem well.
    FixedPointPreimage,
    /// Pick the best-scoring candidate training point without iterating. With k_max = n every
    /// training point is put in the basis up front, which makes CPSP the exact (unapproximated)
    /// 1-slack cutting-plane method; used to check the optimiser against the exact objective.
    TrainingPoints,
}

/// The RBF width sigma of a kernel exp(-gamma ||x - x'||^2) (libsvm's and SVM-perf's
/// parameter): sigma = 1 / sqrt(2 gamma), so that gamma = 1 / (2 sigma^2).
pub fn sigma_from_gamma(gamma: f64) -> Result<f64, SvmError> {
    if !(gamma.is_finite() && gamma > 0.0) {
        return Err(SvmError::NonPositiveGamma(gamma));
    }
    Ok((0.5 / gamma).sqrt())
}

/// Parameters of [`super::cpsp::fit`].
///
/// **C convention.** `c` is libsvm's C: the problem solved is
/// `min 1/2 ||w||^2 + C sum_i max(0, 1 - y_i f(x_i))`, so the same C gives the same model as
/// libsvm/linfa (up to the bias, see `bias`). CPSP solves it as the 1-slack problem
/// `min 1/2 ||w||^2 + C1 xi` s.t. for every c in {0,1}^n:
/// `(1/n) sum_i c_i y_i f(x_i) >= (1/n) sum_i c_i - xi`, with `C1 = C n`. SVM-perf 3.10 writes the
/// same problem with its slack in percent (xi_perf = 100 xi), hence its `C_perf = C n / 100`
/// (the paper's conversion). `epsilon` is in the units of xi (an average hinge loss), so
/// SVM-perf's default `-e 0.1` (percent) corresponds to `epsilon = 1e-3`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CpspParams {
    /// Hard cap on the number of basis vectors (the 2 ms run-time budget).
    pub k_max: usize,
    /// libsvm-style C (see the type docs for the mapping to SVM-perf).
    pub c: f64,
    /// RBF width: K(x, z) = exp(-||x - z||^2 / (2 sigma^2)), gamma = 1 / (2 sigma^2).
    pub sigma: f64,
    /// Stop when the most violated constraint exceeds the working-set slack by at most this much.
    pub epsilon: f64,
    /// Upper bound on cutting-plane iterations (each adds at most one plane and one basis vector).
    pub max_iterations: usize,
    /// Seed of the candidate choice for pre-images; same seed, same model bits.
    pub seed: u64,
    /// Bytes allowed for the K(B, X) cache (f32, k x n) plus one recomputation block.
    pub cache_bytes: usize,
    /// Learn a bias the SVM-perf way (`--b 1`: a constant feature 1, so b is regularised with w).
    /// Off by default like the paper's `--b 0`.
    pub bias: bool,
    /// After convergence, keep adding basis vectors (SVM-perf fills its budget).
    pub fill_basis: bool,
    /// While filling, stop after this many consecutive iterations without a relative primal
    /// improvement of 1e-4; `None` fills to k_max no matter what (SVM-perf's behaviour).
    pub fill_patience: Option<usize>,
    /// Drop a plane from the working set after it was inactive (alpha ~ 0) this many iterations.
    pub drop_inactive_after: usize,
    /// Basis vector selection.
    pub basis_method: BasisMethod,
    /// Basis vectors added per iteration while |B| < k_max (each a pre-image of the plane's
    /// residual after the previous ones were projected out). SVM-perf adds 1; more cuts the
    /// number of (full-data) iterations needed to fill the budget.
    pub basis_per_iteration: usize,
    /// Basis vectors added per iteration once the gap is within epsilon and the iterations only
    /// fill the budget: the plane barely moves there, so its residual is pre-imaged in larger
    /// steps and the (k x n) pass is paid fewer times.
    #[serde(default = "default_fill_basis_per_iteration")]
    pub fill_basis_per_iteration: usize,
    /// Plane members (seeded subsample) the pre-image iteration sums over. Both counts are
    /// treated as at least 1. Keep it large: once the basis is good, g and P_B g nearly cancel and
    /// a small subsample's noise swamps the residual (4096 cost 9% primal on the bench); it only
    /// pays on the huge, early planes of large n.
    pub preimage_members: usize,
    /// OCAS-style iterations (Franc & Sonnenburg 2009): keep the best point found so far, move it
    /// by an exact line search towards each working-set solution, and cut at a point between the
    /// two (`cutting_point`) instead of at the working-set solution itself. Takes several times
    /// fewer iterations at the same one read of K(B, X) per iteration; stops when the best
    /// point's primal is within C1 epsilon of the working-set dual, the same guarantee as
    /// SVM-perf's test. `false` gives the plain CPSP iteration.
    #[serde(default = "default_line_search")]
    pub line_search: bool,
    /// Where the cut is taken with `line_search`: (1 - mu) w_best + mu w_working_set, mu in
    /// [0, 1] (OCAS uses 0.1).
    #[serde(default = "default_cutting_point")]
    pub cutting_point: f64,
    /// Pre-image sums with the runtime's vectorised (blocked, AVX2 where available) f64 kernel
    /// expansion instead of term by term; `false` keeps the term-by-term sums.
    #[serde(default = "default_line_search")]
    pub blocked_preimage: bool,
    /// Leave points that stay well outside the margin out of the sweeps over K(B, X), and
    /// check the gap on every point before stopping (SVM-light's shrinking; with
    /// `line_search` only). `false` sweeps every point every iteration.
    #[serde(default = "default_line_search")]
    pub shrinking: bool,
}

fn default_line_search() -> bool {
    true
}

fn default_fill_basis_per_iteration() -> usize {
    32
}

fn default_cutting_point() -> f64 {
    0.1
}

impl CpspParams {
    /// Defaults follow the paper's SVM-perf run (`--i 2 --b 0`, `-e 0.1`).
    pub fn new(k_max: usize, c: f64, sigma: f64) -> Self {
        Self {
            k_max,
            c,
            sigma,
            epsilon: 1e-3,
            max_iterations: 100_000,
            seed: 0,
            // 8 GiB holds the full f32 K(B, X) of 540k points x 3000 basis vectors (6.5 GB)
            // with room for the data on a 24 GiB machine.
            cache_bytes: 8 << 30,
            bias: false,
            fill_basis: true,
            fill_patience: Some(50),
            drop_inactive_after: 50,
            basis_method: BasisMethod::FixedPointPreimage,
            basis_per_iteration: 8,
            fill_basis_per_iteration: default_fill_basis_per_iteration(),
            preimage_members: 32_768,
            line_search: default_line_search(),
            cutting_point: default_cutting_point(),
            blocked_preimage: true,
            shrinking: true,
        }
    }

    pub fn epsilon(mut self, epsilon: f64) -> Self {
        self.epsilon = epsilon;
        self
    }
    pub fn max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    pub fn cache_bytes(mut self, cache_bytes: usize) -> Self {
        self.cache_bytes = cache_bytes;
        self
    }
    pub fn bias(mut self, bias: bool) -> Self {
        self.bias = bias;
        self
    }
    pub fn fill_basis(mut self, fill_basis: bool) -> Self {
        self.fill_basis = fill_basis;
        self
    }
    pub fn fill_patience(mut self, fill_patience: Option<usize>) -> Self {
        self.fill_patience = fill_patience;
        self
    }
    pub fn drop_inactive_after(mut self, iterations: usize) -> Self {
        self.drop_inactive_after = iterations;
        self
    }
    pub fn basis_per_iteration(mut self, count: usize) -> Self {
        self.basis_per_iteration = count;
        self
    }
    pub fn fill_basis_per_iteration(mut self, count: usize) -> Self {
        self.fill_basis_per_iteration = count;
        self
    }
    pub fn preimage_members(mut self, count: usize) -> Self {
        self.preimage_members = count;
        self
    }
    pub fn line_search(mut self, line_search: bool) -> Self {
        self.line_search = line_search;
        self
    }
    pub fn blocked_preimage(mut self, on: bool) -> Self {
        self.blocked_preimage = on;
        self
    }
    pub fn shrinking(mut self, on: bool) -> Self {
        self.shrinking = on;
        self
    }
    pub fn cutting_point(mut self, mu: f64) -> Self {
        self.cutting_point = mu;
        self
    }
    pub fn basis_method(mut self, basis_method: BasisMethod) -> Self {
        self.basis_method = basis_method;
        self
    }

    /// gamma = 1 / (2 sigma^2).
    /// The same parameters with `k_max` lowered to at most `k`.
    pub(crate) fn budget_capped(&self, k: usize) -> Self {
        Self {
            k_max: self.k_max.min(k),
            ..self.clone()
        }
    }

    pub fn gamma(&self) -> f64 {
        0.5 / (self.sigma * self.sigma)
    }

    /// Checks the data-independent parameters; `fit` additionally checks them against the data.
    pub(crate) fn validate(&self) -> Result<(), SvmError> {
        if self.k_max == 0 {
            return Err(SvmError::ZeroBasisBudget);
        }
        if !(self.c.is_finite() && self.c > 0.0) {
            return Err(SvmError::NonPositiveC(self.c));
        }
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(SvmError::NonPositiveSigma(self.sigma));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(SvmError::NonPositiveEpsilon(self.epsilon));
        }
        if self.max_iterations == 0 {
            return Err(SvmError::ZeroIterations);
        }
        if !(0.0..=1.0).contains(&self.cutting_point) {
            return Err(SvmError::InvalidParameter {
                name: "cutting_point",
                expected: "a number in [0, 1]".into(),
                got: self.cutting_point.to_string(),
            });
        }
        Ok(())
    }
}

impl crate::learn::Params for CpspParams {
    type Error = SvmError;

    fn check(&self) -> Result<crate::learn::Checked<Self>, SvmError> {
        self.validate()?;
        Ok(crate::learn::Checked::vouched(self.clone()))
    }
}
