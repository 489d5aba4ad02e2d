//! The self-collision boundary at run time: a sparse RBF expansion
//! `Gamma(x) = sum_s w_s exp(-||x - b_s||^2 / (2 sigma^2)) + bias` (docs/CONCEPTS.md),
//! its feature gradient, and its joint-space gradient for an arm pair.
//!
//! Evaluation allocates nothing. The basis is stored a second time in blocks of
//! [`LANES`] basis vectors laid out dimension-major (`block[j * LANES + l]` is feature `j`
//! of basis vector `l`), so that the distance and gradient loops run across basis
//! vectors without horizontal reductions and the compiler vectorises them; on x86-64 a
//! copy of each kernel compiled for AVX2 + FMA is picked at run time, with a portable
//! fallback (SSE2 on a generic x86-64 build).
//!
//! Two evaluation paths ([`BasisPrecision`]):
//!
//! - `F64`, the reference: f64 arithmetic throughout; the exponential is a branch-free
//!   polynomial (relative error below 1e-15) so that it vectorises too.
//! - `F32`, the fast path (3x the f64 one with AVX2: 8 lanes per register instead of 4,
//!   half the memory, a shorter exponential): distances, exponentials and gradient
//!   sums in f32, on a copy of the basis shifted to its centroid `c` (inputs are
//!   shifted the same way), so that the rounding of `||x||^2 - 2 x.b + ||b||^2` scales
//!   with the basis' spread, not with the distance to the world origin. Gamma and the
//!   lane reductions are summed in f64.
//!
//! Error of the `F32` path (what [`RbfBoundary::f32_error_bound`] computes; u = 2^-24,
//! `x' = x - c`, `R^2 = max_s ||b_s - c||^2`, `B_j = max_s |b_sj - c_j|`,
//! `A(x) = sum_s |w_s| K_s(x)`, `m` blocks of [`LANES`] basis vectors):
//! every kernel value `w_s K_s` is off by a relative `delta = exp(E) (1 + u)^(C + 2) - 1`
//! with `E = 1.01 |scale| (d + 14) u (||x'||^2 + R^2)` (rounding of the inputs, the
//! `d`-term dot product and the distance, times `|scale| = 1 / (2 sigma^2)`) and `C` the
//! exponential's relative error in units of u (tested: at most [`F32_EXP_ULPS`]); so
//! `|Gamma_f32 - Gamma| <= A(x) delta + t` and
//! `|dGamma/dx_j f32 - dGamma/dx_j| <= 2 |scale| A(x) (|x'_j| + B_j) ((1 + delta) (1 + u)^(m + 2) - 1) + t_j`,
//! where `t`, `t_j` cover the kernel values flushed to zero (`exp(-87)` and below, and
//! inputs so far from the basis that all of them are) and f32 subnormals. These are worst
//! cases: for the bench model (36 features, sigma 0.7333, 3000 basis vectors at random
//! configurations, weights in [-10, 10]) at 300 random configurations the Gamma bound
//! is 1.5e-5 A(x) (median; A ~ 1.4e3, |Gamma| ~ 37, so about 0.02 absolute) while the
//! observed error is 4e-9 A(x) (5e-6 absolute); the gradient bound is 0.4% of
//! |dGamma/dx|, the observed error 4e-7 of it.
//!
//! Files: this one holds the model ([`RbfBoundary`]) and its evaluation layouts;
//! `kernels.rs` the blocked f64 / f32 kernels, their lane types and the vectorised
//! exponentials; `pair.rs` the arm-pair evaluator of `Gamma(q_i, q_j)`.

use serde::{Deserialize, Serialize};

use super::error::check_finite;
use super::error::ValidationError;

mod kernels;
mod pair;
#[cfg(test)]
mod tests;

pub use kernels::STACK_DIM;
use kernels::{dispatch_f32, dispatch_f64, Kernel, Row32, GROUP};
pub use pair::{check_pair_gradients, check_pair_joints, PairBoundaryEvaluator, PairOptions};

/// Basis vectors per block of the evaluation layout.
pub const LANES: usize = 8;

/// Which evaluation path a boundary uses (module doc): `F64`, the reference, or `F32`,
/// f32 arithmetic on a centred f32 copy of the basis, within
/// [`RbfBoundary::f32_error_bound`] of the exact value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BasisPrecision {
    #[default]
    F64,
    F32,
}

#[derive(Debug, Clone, PartialEq)]
enum Blocks {
    /// `ceil(k / LANES) * dim` rows: row `block * dim + j` holds feature `j` of the
    /// block's basis vectors.
    F64(Vec<[f64; LANES]>),
    F32(F32Basis),
}

/// Largest feature dimension the `F32` path takes (its per-call buffers live on the
/// stack: 9 KiB at this size).
pub const F32_MAX_DIM: usize = 256;

/// Tested bound on the relative error of the f32 exponential, in units of 2^-24
/// (`exp_f32_error_is_bounded`).
pub const F32_EXP_ULPS: f64 = 2.0;

/// Blocks per group of the f32 kernel: 8 x 8 f32 lanes = 8 AVX2 accumulators.
const GROUP32: usize = 8;

/// Below this argument the f32 exponential flushes to 0 (`exp(-87)` = 1.6e-38 is just
/// above the smallest normal f32).
const F32_EXP_FLOOR: f32 = -87.0;

/// The `F32` evaluation copy: the basis shifted to its centroid and rounded to f32.
#[derive(Debug, Clone, PartialEq)]
struct F32Basis {
    /// Centroid of the exact basis; the kernel works on `x - center`, `b_s - center`.
    center: Vec<f64>,
    /// As [`Blocks::F64`], padded to whole groups of [`GROUP32`] blocks, centred.
    blocks: Vec<Row32>,
    /// `||b_s - center||^2` of the rounded copy, one row per block.
    norms: Vec<Row32>,
    /// The weights rounded to f32 (0 on padding lanes), one row per block.
    weights: Vec<Row32>,
    /// `-1 / (2 sigma^2)` rounded to f32.
    scale: f32,
    /// `||x - center||^2` beyond which every kernel value is below `exp(-87.5)`: the
    /// kernel then returns 0 without running (and f32 cannot overflow below it).
    far: f64,
}

/// Centroid of a `k x dim` basis, `R^2 = max_s ||b_s - c||^2`, `B_j = max_s |b_sj - c_j|`.
struct Centred {
    center: Vec<f64>,
    radius2: f64,
    abs_max: Vec<f64>,
}

fn centred(basis: &[f64], dim: usize) -> Centred {
    let k = basis.len() / dim;
    let mut center = vec![0.0; dim];
    for row in basis.chunks_exact(dim) {
        for (c, &v) in center.iter_mut().zip(row) {
            *c += v;
        }
    }
    center.iter_mut().for_each(|c| *c /= k as f64);
    let (mut radius2, mut abs_max) = (0.0f64, vec![0.0f64; dim]);
    for row in basis.chunks_exact(dim) {
        let mut r2 = 0.0;
        for ((m, &c), &v) in abs_max.iter_mut().zip(&center).zip(row) {
            *m = m.max((v - c).abs());
            r2 += (v - c) * (v - c);
        }
        radius2 = radius2.max(r2);
    }
    Centred {
        center,
        radius2,
        abs_max,
    }
}

impl F32Basis {
    /// The f32 copy, or why f32 cannot hold this boundary.
    fn build(b: &RbfBoundary) -> Result<Self, ValidationError> {
        let (dim, k) = (b.dim, b.weights.len());
        if dim > F32_MAX_DIM {
            return Err(ValidationError::new(
                "dim",
                format!("the f32 path takes at most {F32_MAX_DIM} features, got {dim}"),
            ));
        }
        let scale = b.exponent_scale as f32;
        if !(scale.is_finite() && -scale >= f32::MIN_POSITIVE) {
            return Err(ValidationError::new(
                "sigma",
                format!("{} is outside the f32 range of the kernel width", b.sigma),
            ));
        }
        let st = centred(&b.basis, dim);
        let far = (st.radius2.sqrt() + (87.5 / -b.exponent_scale).sqrt()).powi(2);
        // Squared distances up to 4 far (and d-term dot products) stay far below f32::MAX.
        if far.is_nan() || far > 1e30 {
            return Err(ValidationError::new(
                "basis",
                format!(
                    "a spread of {:.3e} (radius) at sigma {} is outside the f32 range",
                    st.radius2.sqrt(),
                    b.sigma
                ),
            ));
        }
        if let Some(w) = b.weights.iter().find(|w| !(**w as f32).is_finite()) {
            return Err(ValidationError::new(
                "weights",
                format!("{w} is outside the f32 range"),
            ));
        }
        let padded = k.div_ceil(LANES * GROUP32) * LANES * GROUP32;
        let mut weights = vec![Row32::default(); padded / LANES];
        let mut blocks = vec![[0.0f32; LANES]; padded / LANES * dim];
        for s in 0..k {
            let (block, lane) = (s / LANES, s % LANES);
            weights[block].0[lane] = b.weights[s] as f32;
            for j in 0..dim {
                blocks[block * dim + j][lane] = (b.basis[s * dim + j] - st.center[j]) as f32;
            }
        }
        let norms = block_norms(&blocks, dim)
            .iter()
            .map(|n| Row32(n.map(|v| v as f32)))
            .collect();
        let blocks = blocks.into_iter().map(Row32).collect();
        Ok(F32Basis {
            center: st.center,
            blocks,
            norms,
            weights,
            scale,
            far,
        })
    }
}

/// A sparse RBF boundary `Gamma` over `dim` features.
///
/// The runtime twin of `tandem::svm::SparseRbfModel` (`sigma`, `bias`, the `k x d`
/// basis and the `k` weights `y_s alpha_s`).
///
/// ```
/// use tandem_runtime::model::RbfBoundary;
/// // One basis vector at the origin of a 2-D space, weight 2, sigma 1, bias -1.
/// let g = RbfBoundary::new(2, 1.0, -1.0, vec![0.0, 0.0], vec![2.0]).unwrap();
/// let mut grad = [0.0; 2];
/// let gamma = g.gamma_gradient(&[1.0, 0.0], &mut grad).unwrap();
/// let k = (-0.5f64).exp();
/// assert!((gamma - (2.0 * k - 1.0)).abs() < 1e-15);
/// assert!((grad[0] + 2.0 * k).abs() < 1e-15 && grad[1] == 0.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RbfBoundary {
    dim: usize,
    sigma: f64,
    bias: f64,
    /// `k x dim`, row-major.
    basis: Vec<f64>,
    weights: Vec<f64>,
    /// `-1 / (2 sigma^2)`.
    exponent_scale: f64,
    /// Evaluation layout (see the module doc); the last block is padded with weight 0.
    blocks: Blocks,
    /// `weights` padded to a multiple of [`LANES`], one array per block.
    padded_weights: Vec<[f64; LANES]>,
    /// `||b_s||^2` of the evaluation copy, one array per block.
    norms: Vec<[f64; LANES]>,
}

impl RbfBoundary {
    /// Builds a boundary from `dim`, the kernel width `sigma` (> 0), `bias`, the basis
    /// (`k x dim`, row-major) and one weight per basis vector (`k >= 1`). Every number
    /// must be finite.
    pub fn new(
        dim: usize,
        sigma: f64,
        bias: f64,
        basis: Vec<f64>,
        weights: Vec<f64>,
    ) -> Result<Self, ValidationError> {
        if dim == 0 {
            return Err(ValidationError::new("dim", "expected at least 1 feature"));
        }
        if weights.is_empty() {
            return Err(ValidationError::new(
                "weights",
                "expected at least one basis vector",
            ));
        }
        if Some(basis.len()) != weights.len().checked_mul(dim) {
            return Err(ValidationError::new(
                "basis",
                format!(
                    "expected {} x {dim} = {} values for {} weights, got {}",
                    weights.len(),
                    weights.len().saturating_mul(dim),
                    weights.len(),
                    basis.len()
                ),
            ));
        }
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(ValidationError::new(
                "sigma",
                format!("expected a finite width > 0, got {sigma}"),
            ));
        }
        if !bias.is_finite() {
            return Err(ValidationError::new(
                "bias",
                format!("expected a finite number, got {bias}"),
            ));
        }
        check_finite("weights", &weights)?;
        check_finite("basis", &basis)?;
        let exponent_scale = -1.0 / (2.0 * sigma * sigma);
        if !exponent_scale.is_finite() {
            return Err(ValidationError::new(
                "sigma",
                format!("{sigma} is too small: 1 / (2 sigma^2) overflows"),
            ));
        }
        let k = weights.len();
        // Whole groups of blocks, so the kernel has no remainder loop.
        let padded = k.div_ceil(LANES * GROUP) * LANES * GROUP;
        let mut padded_weights = vec![[0.0; LANES]; padded / LANES];
        for (s, &w) in weights.iter().enumerate() {
            padded_weights[s / LANES][s % LANES] = w;
        }
        let mut blocked = vec![[0.0; LANES]; padded / LANES * dim];
        for s in 0..k {
            let (block, lane) = (s / LANES, s % LANES);
            for j in 0..dim {
                blocked[block * dim + j][lane] = basis[s * dim + j];
            }
        }
        Ok(RbfBoundary {
            dim,
            sigma,
            bias,
            basis,
            weights,
            exponent_scale,
            norms: block_norms(&blocked, dim),
            blocks: Blocks::F64(blocked),
            padded_weights,
        })
    }

    /// The same boundary evaluated on the `precision` path. `F32` fails when the
    /// boundary does not fit f32 ranges (more than [`F32_MAX_DIM`] features, a width or
    /// spread whose squared distances could overflow, a weight beyond f32).
    pub fn with_precision(mut self, precision: BasisPrecision) -> Result<Self, ValidationError> {
        if self.precision() == precision {
            return Ok(self);
        }
        match precision {
            BasisPrecision::F32 => {
                self.blocks = Blocks::F32(F32Basis::build(&self)?);
                // The f64 blocks are gone; their padded weights and norms go too.
                self.padded_weights = Vec::new();
                self.norms = Vec::new();
                Ok(self)
            }
            // Rebuild from the exact basis, which the f32 copy never replaces.
            BasisPrecision::F64 => {
                RbfBoundary::new(self.dim, self.sigma, self.bias, self.basis, self.weights)
            }
        }
    }

    pub fn precision(&self) -> BasisPrecision {
        match self.blocks {
            Blocks::F64(_) => BasisPrecision::F64,
            Blocks::F32(_) => BasisPrecision::F32,
        }
    }

    /// Number of features.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of basis vectors (support vectors).
    pub fn basis_count(&self) -> usize {
        self.weights.len()
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    pub fn bias(&self) -> f64 {
        self.bias
    }

    /// The same boundary with `offset` subtracted from Gamma everywhere (the bias
    /// lowered by `offset`). A safety margin that travels with the model into every
    /// export: a pair is called free only `offset` above the SVM's decision surface, and
    /// a controller holding Gamma >= 2 (paper 001 eq. 17d) holds the learned Gamma at
    /// `2 + offset`. The gradient is unchanged.
    pub fn with_gamma_offset(mut self, offset: f64) -> Result<Self, ValidationError> {
        let bias = self.bias - offset;
        if !bias.is_finite() {
            return Err(ValidationError::new(
                "bias",
                format!("expected a finite bias after the offset {offset}, got {bias}"),
            ));
        }
        self.bias = bias;
        Ok(self)
    }

    /// The basis, `basis_count x dim`, row-major.
    pub fn basis(&self) -> &[f64] {
        &self.basis
    }

    /// Basis vector `s`.
    pub fn basis_vector(&self, s: usize) -> Option<&[f64]> {
        self.basis.get(s * self.dim..(s + 1) * self.dim)
    }

    /// The weights `y_s alpha_s`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn check_input(&self, x: &[f64]) -> Result<(), ValidationError> {
        if x.len() != self.dim {
            return Err(ValidationError::new(
                "x",
                format!("expected {} features, got {}", self.dim, x.len()),
            ));
        }
        check_finite("x", x)
    }

    /// `Gamma(x)`. Fails when `x` has the wrong length or a non-finite value.
    pub fn gamma(&self, x: &[f64]) -> Result<f64, ValidationError> {
        self.check_input(x)?;
        Ok(self.bias + self.run_kernel(x, None))
    }

    /// `Gamma(x)`, with `dGamma/dx` written into `grad` (length `dim`).
    pub fn gamma_gradient(&self, x: &[f64], grad: &mut [f64]) -> Result<f64, ValidationError> {
        self.check_input(x)?;
        if grad.len() != self.dim {
            return Err(ValidationError::new(
                "grad",
                format!("expected {} values, got {}", self.dim, grad.len()),
            ));
        }
        let sum = self.run_kernel(x, Some(grad));
        Ok(self.bias + sum)
    }

    /// `sum_s w_s K_s`; writes `dGamma/dx` into `grad` when given.
    fn run_kernel(&self, x: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let (w, n, s) = (&self.padded_weights, &self.norms, self.exponent_scale);
        match &self.blocks {
            Blocks::F64(b) => dispatch_f64(
                x,
                &Kernel {
                    blocks: b,
                    norms: n,
                    weights: w,
                    scale: s,
                },
                grad,
            ),
            Blocks::F32(b) => dispatch_f32(x, b, s, grad),
        }
    }

    /// A bound on the error of the `F32` path at `x` (module doc): returns the bound on
    /// `|Gamma_f32(x) - Gamma(x)|` and writes the per-feature bounds on `dGamma/dx` into
    /// `grad_bound`. Valid whichever path this boundary uses; fails where `F32` would
    /// ([`with_precision`](Self::with_precision)) or on a bad `x`. A diagnostic: it costs
    /// an exact f64 pass over the basis and allocates.
    pub fn f32_error_bound(
        &self,
        x: &[f64],
        grad_bound: &mut [f64],
    ) -> Result<f64, ValidationError> {
        self.check_input(x)?;
        if grad_bound.len() != self.dim {
            return Err(ValidationError::new(
                "grad_bound",
                format!("expected {} values, got {}", self.dim, grad_bound.len()),
            ));
        }
        let blocks = F32Basis::build(self)?.blocks.len() / self.dim;
        let st = centred(&self.basis, self.dim);
        let u = f64::from(f32::EPSILON) / 2.0;
        let (d, scale) = (self.dim as f64, -self.exponent_scale);
        let xc: Vec<f64> = x.iter().zip(&st.center).map(|(a, c)| a - c).collect();
        let xx: f64 = xc.iter().map(|v| v * v).sum();
        // A(x) = sum_s |w_s| K_s, exactly (in f64).
        let a: f64 = self
            .basis
            .chunks_exact(self.dim)
            .zip(&self.weights)
            .map(|(b, w)| {
                let r2: f64 = x.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum();
                w.abs() * (self.exponent_scale * r2).exp()
            })
            .sum();
        let e = 1.01 * scale * (d + 14.0) * u * (xx + st.radius2);
        let delta = e.exp() * (1.0 + u).powf(F32_EXP_ULPS + 2.0) - 1.0;
        // Flushed kernel values (below exp(-87) computed, so below exp(-87 + e) exactly)
        // and subnormal products.
        let w_max = self.weights.iter().fold(0.0f64, |m, w| m.max(w.abs()));
        let k = self.weights.len() as f64;
        let tiny = k * (w_max * (-87.0 + e).exp() + 2f64.powi(-140));
        let grad_delta = (1.0 + delta) * (1.0 + u).powf(blocks as f64 + 2.0) - 1.0;
        for ((g, &xj), &bj) in grad_bound.iter_mut().zip(&xc).zip(&st.abs_max) {
            *g = 2.0 * scale * (xj.abs() + bj) * (a * grad_delta + tiny);
        }
        Ok(a * delta + tiny)
    }
}

/// `||b_s||^2` of the stored (possibly rounded) basis, per block.
fn block_norms<T: Copy + Into<f64>>(blocks: &[[T; LANES]], dim: usize) -> Vec<[f64; LANES]> {
    blocks
        .chunks_exact(dim)
        .map(|block| {
            let mut n = [0.0; LANES];
            for row in block {
                for l in 0..LANES {
                    let v: f64 = row[l].into();
                    n[l] += v * v;
                }
            }
            n
        })
        .collect()
}
