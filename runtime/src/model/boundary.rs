//! The self-collision boundary at run time: a sparse RBF expansion
//! `Gamma(x) = sum_s w_s exp(-||x - b_s||^2 / (2 sigma^2)) + bias` (REFERENCE.md §3),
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

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::kinematics::{ArmPair, ArmState};

use super::error::check_finite;
use super::error::ValidationError;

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

/// What the kernel reads: the blocked basis, its squared norms, the padded weights and
/// `-1 / (2 sigma^2)`.
struct Kernel<'a, T> {
    blocks: &'a [[T; LANES]],
    norms: &'a [[f64; LANES]],
    weights: &'a [[f64; LANES]],
    scale: f64,
}

/// Whether the AVX2 + FMA kernels can run here (x86-64 only; elsewhere the portable
/// kernels always run).
#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_avx2_f64(x: &[f64], k: &Kernel<f64>, g: Option<&mut [f64]>) -> f64 {
    kernel::<f64, Fused>(x, k, g)
}

fn dispatch_f64(x: &[f64], k: &Kernel<f64>, g: Option<&mut [f64]>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { kernel_avx2_f64(x, k, g) };
    }
    kernel::<f64, Separate>(x, k, g)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_avx2_f32(x: &[f64], k: &F32Basis, scale: f64, g: Option<&mut [f64]>) -> f64 {
    kernel32::<Avx2>(x, k, scale, g)
}

fn dispatch_f32(x: &[f64], k: &F32Basis, scale: f64, g: Option<&mut [f64]>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { kernel_avx2_f32(x, k, scale, g) };
    }
    kernel32::<Portable>(x, k, scale, g)
}

/// `a * b + c`, fused where the CPU has FMA (inside the AVX2 f64 kernel) and as two
/// operations elsewhere (a software `fma` would be slow).
trait MulAdd {
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

struct Separate;
struct Fused;

impl MulAdd for Separate {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// Blocks whose kernel values are computed before their gradient terms are added, so
/// that each per-lane gradient accumulator is loaded and stored once per group.
const GROUP: usize = 4;

/// Largest feature dimension whose per-lane gradient sums are kept on the stack
/// (8 KiB); above it each group's lanes are reduced as it is done (slower, still
/// allocation-free).
pub const STACK_DIM: usize = 128;

/// The blocked kernel. Squared distances come from `||x||^2 - 2 x.b + ||b||^2` (one
/// fused multiply-add per basis coordinate instead of a subtraction and a product; in
/// f64 the cancellation costs at most about `4e-16 (||x||^2 + ||b||^2)` absolute, far
/// below any kernel width in use), and the gradient from
/// `sum_s c_s (x - b_s) = x sum_s c_s - sum_s c_s b_s` with `c_s = w_s K_s`.
#[inline(always)]
fn kernel<T: Copy + Into<f64>, A: MulAdd>(
    x: &[f64],
    k: &Kernel<T>,
    grad: Option<&mut [f64]>,
) -> f64 {
    let d = x.len();
    let xx = x.iter().fold(0.0, |acc, &v| A::mul_add(v, v, acc));
    let mut total = [0.0f64; LANES];
    // Per-lane sums of c_s b_s (only the first d rows are used).
    let mut lane_grad = [[0.0f64; LANES]; STACK_DIM];
    let mut grad = grad;
    if let Some(g) = grad.as_deref_mut() {
        g.fill(0.0);
    }
    let groups = k.blocks.chunks_exact(d * GROUP).zip(
        k.norms
            .chunks_exact(GROUP)
            .zip(k.weights.chunks_exact(GROUP)),
    );
    for (group, (norms, weights)) in groups {
        let blocks: [&[[T; LANES]]; GROUP] = std::array::from_fn(|g| &group[g * d..(g + 1) * d]);
        // GROUP * LANES independent accumulators hide the multiply-add latency.
        let mut dot = [[0.0f64; LANES]; GROUP];
        for (j, &xj) in x.iter().enumerate() {
            for (dg, b) in dot.iter_mut().zip(&blocks) {
                let row = &b[j];
                for l in 0..LANES {
                    dg[l] = A::mul_add(xj, row[l].into(), dg[l]);
                }
            }
        }
        let mut c = [[0.0f64; LANES]; GROUP];
        for g in 0..GROUP {
            let mut e = [0.0f64; LANES];
            for l in 0..LANES {
                let dist = A::mul_add(-2.0, dot[g][l], xx + norms[g][l]).max(0.0);
                e[l] = k.scale * dist;
            }
            exp_lanes::<A>(&mut e);
            for l in 0..LANES {
                c[g][l] = weights[g][l] * e[l];
                total[l] += c[g][l];
            }
        }
        match grad.as_deref_mut() {
            None => {}
            Some(_) if d <= STACK_DIM => {
                for (j, acc) in lane_grad[..d].iter_mut().enumerate() {
                    let mut a = *acc;
                    for (cg, b) in c.iter().zip(&blocks) {
                        let row = &b[j];
                        for l in 0..LANES {
                            a[l] = A::mul_add(cg[l], row[l].into(), a[l]);
                        }
                    }
                    *acc = a;
                }
            }
            Some(out) => {
                for (j, o) in out.iter_mut().enumerate() {
                    let mut a = [0.0f64; LANES];
                    for (cg, b) in c.iter().zip(&blocks) {
                        let row = &b[j];
                        for l in 0..LANES {
                            a[l] = A::mul_add(cg[l], row[l].into(), a[l]);
                        }
                    }
                    *o += tree_sum(&a);
                }
            }
        }
    }
    let sum = tree_sum(&total);
    if let Some(g) = grad {
        if d <= STACK_DIM {
            for (gj, acc) in g.iter_mut().zip(&lane_grad) {
                *gj = tree_sum(acc);
            }
        }
        // d/dx K_s = 2 scale K_s (x - b_s), scale = -1 / (2 sigma^2).
        let factor = 2.0 * k.scale;
        for (gj, &xj) in g.iter_mut().zip(x) {
            *gj = factor * (xj * sum - *gj);
        }
    }
    sum
}

#[inline(always)]
fn tree_sum(p: &[f64; LANES]) -> f64 {
    ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
}

/// Eight f32 lanes aligned to an AVX2 register (so that no load splits a cache line).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
struct Row32([f32; LANES]);

/// The operations of the f32 kernel on eight lanes: an AVX2 register inside
/// [`kernel_avx2_f32`], a plain array (which the compiler vectorises as the target
/// allows) in the portable kernel. Written with explicit AVX2 intrinsics because the
/// auto-vectoriser left the 8 x 8 f32 accumulators of the dot-product loop scalar.
trait F32x8: Copy {
    fn splat(v: f32) -> Self;
    fn load(a: &Row32) -> Self;
    fn store(self, out: &mut Row32);
    fn add(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    /// `self * b + c`: fused with AVX2 + FMA, two roundings in the portable kernel.
    fn mul_add(self, b: Self, c: Self) -> Self;
    fn max(self, b: Self) -> Self;
    /// Lanes below `floor` raised to `floor`, and a mask of 1 (kept) / 0 (was below).
    fn clamp_below(self, floor: f32) -> (Self, Self);
    /// `2^n` from `t = n + 1.5 * 2^23` (the shifter trick), `n` in [-126, 127].
    fn pow2_shifted(self) -> Self;
}

#[derive(Clone, Copy)]
struct Portable([f32; LANES]);

impl F32x8 for Portable {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Portable([v; LANES])
    }
    #[inline(always)]
    fn load(a: &Row32) -> Self {
        Portable(a.0)
    }
    #[inline(always)]
    fn store(self, out: &mut Row32) {
        out.0 = self.0;
    }
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| self.0[l] + b.0[l]))
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| self.0[l] * b.0[l]))
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        Portable(std::array::from_fn(|l| self.0[l] * b.0[l] + c.0[l]))
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| self.0[l].max(b.0[l])))
    }
    #[inline(always)]
    fn clamp_below(self, floor: f32) -> (Self, Self) {
        let below = self.0.map(|v| v < floor);
        (
            Portable(std::array::from_fn(|l| {
                if below[l] {
                    floor
                } else {
                    self.0[l]
                }
            })),
            Portable(below.map(|b| if b { 0.0 } else { 1.0 })),
        )
    }
    #[inline(always)]
    fn pow2_shifted(self) -> Self {
        Portable(self.0.map(|t| {
            let n = t.to_bits().wrapping_sub(EXP32_SHIFTER.to_bits());
            f32::from_bits(n.wrapping_add(127) << 23)
        }))
    }
}

#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Avx2(std::arch::x86_64::__m256);

// SAFETY (every `unsafe` block of this impl): these methods (private to this module)
// are only called inside `kernel_avx2_f32` and the tests' AVX2 wrappers, which run only
// where `has_avx2_fma()` holds; the aligned loads and stores go through references to
// whole `Row32`s, which are 32-byte aligned.
#[cfg(target_arch = "x86_64")]
impl F32x8 for Avx2 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        unsafe { Avx2(std::arch::x86_64::_mm256_set1_ps(v)) }
    }
    #[inline(always)]
    fn load(a: &Row32) -> Self {
        unsafe { Avx2(std::arch::x86_64::_mm256_load_ps(a.0.as_ptr())) }
    }
    #[inline(always)]
    fn store(self, out: &mut Row32) {
        unsafe { std::arch::x86_64::_mm256_store_ps(out.0.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        unsafe { Avx2(std::arch::x86_64::_mm256_add_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        unsafe { Avx2(std::arch::x86_64::_mm256_mul_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        unsafe { Avx2(std::arch::x86_64::_mm256_fmadd_ps(self.0, b.0, c.0)) }
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        // Like f32::max for the one NaN-free use: max(dist, 0).
        unsafe { Avx2(std::arch::x86_64::_mm256_max_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn clamp_below(self, floor: f32) -> (Self, Self) {
        use std::arch::x86_64::*;
        unsafe {
            let f = _mm256_set1_ps(floor);
            let below = _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, f);
            (
                Avx2(_mm256_blendv_ps(self.0, f, below)),
                Avx2(_mm256_andnot_ps(below, _mm256_set1_ps(1.0))),
            )
        }
    }
    #[inline(always)]
    fn pow2_shifted(self) -> Self {
        use std::arch::x86_64::*;
        unsafe {
            let n = _mm256_sub_epi32(
                _mm256_castps_si256(self.0),
                _mm256_set1_epi32(EXP32_SHIFTER.to_bits() as i32),
            );
            let e = _mm256_slli_epi32::<23>(_mm256_add_epi32(n, _mm256_set1_epi32(127)));
            Avx2(_mm256_castsi256_ps(e))
        }
    }
}

/// The f32 kernel: [`kernel`] on the centred f32 copy, [`GROUP32`] blocks at a time.
/// Dot products run over the `d` features (f32, one multiply-add per coordinate), the
/// per-lane gradient sums `sum_s c_s b'_s` over the `m` blocks (f32); `sum_s c_s` and
/// every lane reduction are in f64. `scale` is the exact `-1 / (2 sigma^2)`, for the
/// final gradient factor.
#[inline(always)]
fn kernel32<V: F32x8>(x: &[f64], k: &F32Basis, scale: f64, grad: Option<&mut [f64]>) -> f64 {
    let d = x.len();
    debug_assert!(d <= F32_MAX_DIM);
    let mut xs = [0.0f32; F32_MAX_DIM];
    let mut xx = 0.0f64;
    for ((s, &v), &c) in xs.iter_mut().zip(x).zip(&k.center) {
        *s = (v - c) as f32;
        xx += f64::from(*s) * f64::from(*s);
    }
    let xs = &xs[..d];
    if xx.is_nan() || xx > k.far {
        // Every kernel value is below exp(-87.5): what the lanes would flush to 0.
        if let Some(g) = grad {
            g.fill(0.0);
        }
        return 0.0;
    }
    let xx32 = V::splat(xx as f32);
    let mut total = [0.0f64; LANES];
    let mut lane_grad = [Row32::default(); F32_MAX_DIM];
    let lane_grad = &mut lane_grad[..d];
    let want_grad = grad.is_some();
    let groups = k.blocks.chunks_exact(d * GROUP32).zip(
        k.norms
            .chunks_exact(GROUP32)
            .zip(k.weights.chunks_exact(GROUP32)),
    );
    for (group, (norms, weights)) in groups {
        let blocks: [&[Row32]; GROUP32] = std::array::from_fn(|g| &group[g * d..][..d]);
        // GROUP32 independent accumulators hide the multiply-add latency.
        let mut dot = [V::splat(0.0); GROUP32];
        for j in 0..d {
            let xj = V::splat(xs[j]);
            for (acc, b) in dot.iter_mut().zip(&blocks) {
                *acc = xj.mul_add(V::load(&b[j]), *acc);
            }
        }
        let mut c = [V::splat(0.0); GROUP32];
        for g in 0..GROUP32 {
            let dist = V::splat(-2.0)
                .mul_add(dot[g], xx32.add(V::load(&norms[g])))
                .max(V::splat(0.0));
            c[g] = V::load(&weights[g]).mul(exp32(V::splat(k.scale).mul(dist)));
            let mut lanes = Row32::default();
            c[g].store(&mut lanes);
            for (t, &v) in total.iter_mut().zip(&lanes.0) {
                *t += f64::from(v);
            }
        }
        if want_grad {
            for (j, acc) in lane_grad.iter_mut().enumerate() {
                let mut a = V::load(acc);
                for (cg, b) in c.iter().zip(&blocks) {
                    a = cg.mul_add(V::load(&b[j]), a);
                }
                a.store(acc);
            }
        }
    }
    let sum = tree_sum(&total);
    if let Some(g) = grad {
        // Translation-invariant: sum_s c_s (x - b_s) = x' sum_s c_s - sum_s c_s b'_s.
        let factor = 2.0 * scale;
        for ((gj, &xj), acc) in g.iter_mut().zip(xs).zip(lane_grad.iter()) {
            let t = tree_sum(&acc.0.map(f64::from));
            *gj = factor * (f64::from(xj) * sum - t);
        }
    }
    sum
}

/// Adding 1.5 * 2^23 rounds an f32 in [-2^22, 2^22] to an integer and leaves it in the
/// low mantissa bits.
const EXP32_SHIFTER: f32 = 12_582_912.0;

/// `exp(v)` on every lane in f32 for `v <= 0` (the single-precision twin of
/// [`exp_lanes`]): `v = n ln 2 + r` with a two-part (Cody-Waite) `ln 2` whose high part
/// times `n` is exact, the Cephes `expf` polynomial on `|r| <= ln 2 / 2`, and `2^n` from
/// its bits. Below -87 the result is flushed to 0. Relative error at most
/// [`F32_EXP_ULPS`] units of 2^-24 (tested).
#[inline(always)]
fn exp32<V: F32x8>(v: V) -> V {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4; // 355 / 512: 9 bits, so n * LN2_HI is exact
    const LN2_LO: f32 = -2.121_944_4e-4;
    const P: [f32; 6] = [
        1.987_569_1e-4,
        1.398_199_9e-3,
        8.333_452e-3,
        4.166_579_6e-2,
        1.666_666_5e-1,
        0.5, // Cephes: 5.0000001201e-1, which rounds to 0.5 in f32
    ];
    let (x, keep) = v.clamp_below(F32_EXP_FLOOR);
    let t = x.mul_add(V::splat(LOG2E), V::splat(EXP32_SHIFTER));
    let n = t.add(V::splat(-EXP32_SHIFTER));
    let r = n.mul_add(V::splat(-LN2_HI), x);
    let r = n.mul_add(V::splat(-LN2_LO), r);
    let mut p = V::splat(P[0]);
    for &c in &P[1..] {
        p = p.mul_add(r, V::splat(c));
    }
    // exp(r) = 1 + r + r^2 p(r); n is in [-126, 0], a normal power of two.
    let e = p.mul_add(r.mul(r), r).add(V::splat(1.0));
    e.mul(t.pow2_shifted()).mul(keep)
}

/// `exp(v)` on every lane for `v <= 0` (a squared distance times `-1/(2 sigma^2)`),
/// branch-free and one stage at a time so that each stage is a vector operation:
/// `v = n ln 2 + r` with `|r| <= ln 2 / 2`, a degree-13 Taylor polynomial for `exp(r)`
/// (truncation error below 2e-17), and `2^n` built from its bits. Below -708 the
/// result is flushed to 0 (`exp(-708)` is about 3e-308: no basis vector that far away
/// contributes).
#[inline(always)]
fn exp_lanes<A: MulAdd>(v: &mut [f64; LANES]) {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // Adding 1.5 * 2^52 rounds to an integer and leaves it in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    const COEFFS: [f64; 14] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let mut keep = [0.0f64; LANES];
    let mut t = [0.0f64; LANES];
    let mut r = [0.0f64; LANES];
    for l in 0..LANES {
        keep[l] = if v[l] < -708.0 { 0.0 } else { 1.0 };
        let x = if v[l] < -708.0 { -708.0 } else { v[l] };
        t[l] = A::mul_add(x, LOG2E, SHIFTER);
        let n = t[l] - SHIFTER;
        r[l] = A::mul_add(-n, LN2_LO, A::mul_add(-n, LN2_HI, x));
    }
    let mut p = [COEFFS[0]; LANES];
    for &c in &COEFFS[1..] {
        for l in 0..LANES {
            p[l] = A::mul_add(p[l], r[l], c);
        }
    }
    for l in 0..LANES {
        // n is in [-1022, 0], so n + 1023 is a valid biased exponent.
        let bits = t[l]
            .to_bits()
            .wrapping_sub(SHIFTER.to_bits())
            .wrapping_add(1023)
            << 52;
        v[l] = p[l] * f64::from_bits(bits) * keep[l];
    }
}

/// Options of a [`PairBoundaryEvaluator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairOptions {
    /// Scale each arm's joint gradient to unit length (the reference QP's behaviour;
    /// off by default, which gives the true `dGamma/dq`). A zero gradient stays zero.
    pub normalise_arm_gradients: bool,
}

/// `Gamma` and `dGamma/dq` of an arm pair from joint angles, through the pair's feature
/// map `f(q_i, q_j)` and its vector-Jacobian product. Holds the kinematic states and
/// buffers, so evaluation allocates nothing.
///
/// With the `setup` feature (the pair from the embedded default setup):
///
#[cfg_attr(feature = "setup", doc = "```")]
#[cfg_attr(not(feature = "setup"), doc = "```ignore")]
/// use tandem_runtime::kinematics::Setup;
/// use tandem_runtime::model::{PairBoundaryEvaluator, PairOptions, RbfBoundary};
/// let setup = Setup::embedded_default().unwrap();
/// let pair = setup.arm_pair(0);
/// let d = pair.feature_dim();
/// let boundary = RbfBoundary::new(d, 0.5, 0.1, vec![0.0; d], vec![1.0]).unwrap();
/// let mut eval = PairBoundaryEvaluator::new(pair, boundary, PairOptions::default()).unwrap();
/// let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
/// let gamma = eval.gamma_gradient(&[0.0; 7], &[0.0; 7], &mut gi, &mut gj).unwrap();
/// assert!(gamma.is_finite());
/// ```
#[derive(Debug, Clone)]
pub struct PairBoundaryEvaluator {
    pair: ArmPair,
    boundary: RbfBoundary,
    options: PairOptions,
    state_i: ArmState,
    state_j: ArmState,
    features: Vec<f64>,
    feature_gradient: Vec<f64>,
}

/// Checks the joint vectors of a pair evaluation: each arm's joint count, finite values.
/// Every evaluator of `Gamma(q_i, q_j)` calls it first (the learned one here, the
/// verifier's exact stand-in).
pub fn check_pair_joints(pair: &ArmPair, qi: &[f64], qj: &[f64]) -> Result<(), ValidationError> {
    for (name, q, n) in [
        ("q_i", qi, pair.first.dof()),
        ("q_j", qj, pair.second.dof()),
    ] {
        if q.len() != n {
            return Err(ValidationError::new(
                name,
                format!("expected {n} joint values, got {}", q.len()),
            ));
        }
        check_finite(name, q)?;
    }
    Ok(())
}

/// Checks the output buffers of `dGamma/dq_i`, `dGamma/dq_j`: each arm's joint count.
pub fn check_pair_gradients(
    pair: &ArmPair,
    grad_qi: &[f64],
    grad_qj: &[f64],
) -> Result<(), ValidationError> {
    for (name, g, n) in [
        ("grad_q_i", grad_qi, pair.first.dof()),
        ("grad_q_j", grad_qj, pair.second.dof()),
    ] {
        if g.len() != n {
            return Err(ValidationError::new(
                name,
                format!("expected {n} values, got {}", g.len()),
            ));
        }
    }
    Ok(())
}

impl PairBoundaryEvaluator {
    /// Fails when the boundary's dimension is not the pair's feature dimension.
    pub fn new(
        pair: ArmPair,
        boundary: RbfBoundary,
        options: PairOptions,
    ) -> Result<Self, ValidationError> {
        let d = pair.feature_dim();
        if boundary.dim() != d {
            return Err(ValidationError::new(
                "dim",
                format!(
                    "boundary has {} features, the arm pair {}/{} has {d}",
                    boundary.dim(),
                    pair.first.name,
                    pair.second.name
                ),
            ));
        }
        Ok(PairBoundaryEvaluator {
            state_i: pair.first.new_state(),
            state_j: pair.second.new_state(),
            features: vec![0.0; d],
            feature_gradient: vec![0.0; d],
            pair,
            boundary,
            options,
        })
    }

    pub fn boundary(&self) -> &RbfBoundary {
        &self.boundary
    }

    pub fn pair(&self) -> &ArmPair {
        &self.pair
    }

    /// Features of the last evaluation.
    pub fn features(&self) -> &[f64] {
        &self.features
    }

    /// `dGamma/dx` of the last [`gamma_gradient`](Self::gamma_gradient) call.
    pub fn feature_gradient(&self) -> &[f64] {
        &self.feature_gradient
    }

    /// `Gamma(f(q_i, q_j))`.
    pub fn gamma(&mut self, qi: &[f64], qj: &[f64]) -> Result<f64, ValidationError> {
        check_pair_joints(&self.pair, qi, qj)?;
        self.pair.features(
            qi,
            qj,
            &mut self.state_i,
            &mut self.state_j,
            &mut self.features,
        );
        self.boundary.gamma(&self.features)
    }

    /// `Gamma` and `dGamma/dq_i`, `dGamma/dq_j` (optionally each scaled to unit length).
    pub fn gamma_gradient(
        &mut self,
        qi: &[f64],
        qj: &[f64],
        grad_qi: &mut [f64],
        grad_qj: &mut [f64],
    ) -> Result<f64, ValidationError> {
        check_pair_joints(&self.pair, qi, qj)?;
        check_pair_gradients(&self.pair, grad_qi, grad_qj)?;
        self.pair.features(
            qi,
            qj,
            &mut self.state_i,
            &mut self.state_j,
            &mut self.features,
        );
        let gamma = self
            .boundary
            .gamma_gradient(&self.features, &mut self.feature_gradient)?;
        self.pair.pull_back(
            &mut self.state_i,
            &mut self.state_j,
            &self.feature_gradient,
            grad_qi,
            grad_qj,
        );
        if self.options.normalise_arm_gradients {
            for g in [grad_qi, grad_qj] {
                let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm > 0.0 {
                    g.iter_mut().for_each(|v| *v /= norm);
                }
            }
        }
        Ok(gamma)
    }

    /// World positions of every collision point of both arms at the last evaluation.
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.state_i
            .points
            .iter()
            .chain(&self.state_j.points)
            .map(|p| p.coords)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_matches_std() {
        let mut worst: f64 = 0.0;
        let mut v: f64 = 0.0;
        while v > -700.0 {
            let e = v.exp();
            let (mut a, mut b) = ([v; LANES], [v; LANES]);
            exp_lanes::<Separate>(&mut a);
            exp_lanes::<Fused>(&mut b);
            worst = worst
                .max(((a[3] - e) / e).abs())
                .max(((b[5] - e) / e).abs());
            v -= 0.0137;
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        let mut a = [-800.0, 0.0, -0.0, -708.5, -707.9, -1e300, -1.0, -2.0];
        exp_lanes::<Separate>(&mut a);
        assert_eq!(&a[..4], &[0.0, 1.0, 1.0, 0.0]);
        assert!((a[4] / (-707.9f64).exp() - 1.0).abs() < 1e-15 && a[5] == 0.0);
    }

    #[test]
    fn blocked_matches_naive() {
        let (d, k) = (5, 19);
        let basis: Vec<f64> = (0..k * d)
            .map(|i| ((i * 37) % 11) as f64 * 0.1 - 0.5)
            .collect();
        let weights: Vec<f64> = (0..k).map(|i| (i as f64 - 9.0) * 0.3).collect();
        let b = RbfBoundary::new(d, 0.7, 0.2, basis.clone(), weights.clone()).unwrap();
        let x = [0.1, -0.2, 0.3, 0.05, 0.0];
        let mut naive = 0.2;
        let mut ng = [0.0; 5];
        for s in 0..k {
            let bs = &basis[s * d..(s + 1) * d];
            let r2: f64 = x.iter().zip(bs).map(|(a, b)| (a - b) * (a - b)).sum();
            let kv = (-r2 / (2.0 * 0.49)).exp();
            naive += weights[s] * kv;
            for j in 0..d {
                ng[j] += weights[s] * (-1.0 / 0.49) * kv * (x[j] - bs[j]);
            }
        }
        for p in [BasisPrecision::F64, BasisPrecision::F32] {
            let b = b.clone().with_precision(p).unwrap();
            let mut g = [0.0; 5];
            let gamma = b.gamma_gradient(&x, &mut g).unwrap();
            let tol = if p == BasisPrecision::F64 {
                1e-14
            } else {
                1e-6
            };
            assert!((gamma - naive).abs() < tol, "{p:?}: {gamma} vs {naive}");
            assert!((b.gamma(&x).unwrap() - gamma).abs() < 1e-15);
            for j in 0..d {
                assert!((g[j] - ng[j]).abs() < tol, "{p:?} grad {j}");
            }
        }
    }

    /// Runs `f` on the portable kernels and, where the CPU has them, on the AVX2 ones.
    fn both_paths(
        mut f: impl FnMut(&str, &dyn Fn(&[f64], &F32Basis, f64, Option<&mut [f64]>) -> f64),
    ) {
        f("portable", &|x, k, s, g| kernel32::<Portable>(x, k, s, g));
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() {
            // SAFETY: checked just above.
            f("avx2", &|x, k, s, g| unsafe { kernel_avx2_f32(x, k, s, g) });
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn exp32_avx2(v: &mut [f32; LANES]) {
        let mut row = Row32(*v);
        exp32(Avx2::load(&row)).store(&mut row);
        *v = row.0;
    }

    fn exp32_portable(v: &mut [f32; LANES]) {
        *v = exp32(Portable(*v)).0;
    }

    #[test]
    fn exp_f32_error_is_bounded() {
        let u = f64::from(f32::EPSILON) / 2.0;
        let mut worst = [0.0f64; 2];
        let mut v = 0.0f32;
        let mut count = 0;
        while v > F32_EXP_FLOOR {
            let mut lanes = [0.0f32; LANES];
            for (l, x) in lanes.iter_mut().enumerate() {
                // Neighbouring f32 values too, not only the grid.
                *x = f32::from_bits(v.to_bits() + l as u32).max(F32_EXP_FLOOR);
            }
            let exact = lanes.map(|x| f64::from(x).exp());
            let mut a = lanes;
            exp32_portable(&mut a);
            let mut paths = vec![(0, a)];
            #[cfg(target_arch = "x86_64")]
            if has_avx2_fma() {
                let mut b = lanes;
                // SAFETY: checked just above.
                unsafe { exp32_avx2(&mut b) };
                paths.push((1, b));
            }
            for (p, out) in paths {
                for l in 0..LANES {
                    let rel = (f64::from(out[l]) - exact[l]).abs() / exact[l] / u;
                    worst[p] = worst[p].max(rel);
                }
            }
            v -= 0.000_731;
            count += 1;
        }
        assert!(count > 100_000);
        assert!(
            worst.iter().all(|w| *w <= F32_EXP_ULPS),
            "worst relative error {worst:?} ulps (bound {F32_EXP_ULPS})"
        );
        let mut a = [-87.5, 0.0, -0.0, -1e30, -86.99, -1.0, f32::MIN, -87.0];
        exp32_portable(&mut a);
        assert_eq!([a[0], a[1], a[2], a[3], a[6]], [0.0, 1.0, 1.0, 0.0, 0.0]);
        assert!(a[4] > 0.0 && a[7] > 0.0 && a[7].is_normal());
    }

    /// A 36-D boundary at the scale of an arm pair: basis vectors around a point away
    /// from the origin, some far from the rest.
    fn wide_boundary(k: usize, sigma: f64) -> RbfBoundary {
        let d = 36;
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let basis: Vec<f64> = (0..k * d)
            .map(|i| 0.8 * (i % 3) as f64 - 0.6 + 0.9 * next())
            .collect();
        let weights = (0..k).map(|_| 20.0 * next() - 10.0).collect();
        RbfBoundary::new(d, sigma, 0.25, basis, weights).unwrap()
    }

    #[test]
    fn f32_kernels_stay_within_their_bound() {
        for (k, sigma) in [(300, 0.7333), (100, 0.3), (70, 2.0)] {
            let b64 = wide_boundary(k, sigma);
            let b32 = b64.clone().with_precision(BasisPrecision::F32).unwrap();
            let Blocks::F32(f32b) = &b32.blocks else {
                panic!("f32 layout expected")
            };
            let mut checked = 0;
            both_paths(|name, run| {
                for t in 0..40 {
                    // Near a basis vector, between them, and out of reach of all.
                    let s = (t * 7) % k;
                    let shift = [0.0, 0.05, 0.3, 1.0, 50.0][t % 5];
                    let x: Vec<f64> = b64
                        .basis_vector(s)
                        .unwrap()
                        .iter()
                        .enumerate()
                        .map(|(j, v)| v + shift * ((j % 5) as f64 - 2.0) / 2.0)
                        .collect();
                    let (mut g64, mut g32, mut gb) = ([0.0; 36], [0.0; 36], [0.0; 36]);
                    // The f64 kernel sum without the bias, whose rounding would hide
                    // sums far below it.
                    let exact = b64.run_kernel(&x, Some(&mut g64));
                    let fast = run(&x, f32b, b64.exponent_scale, Some(&mut g32));
                    let bound = b64.f32_error_bound(&x, &mut gb).unwrap();
                    // The bound is at least 3e-7 A(x); the factor covers the f64
                    // reference's own rounding (about 1e-15 A(x)).
                    assert!(
                        (fast - exact).abs() <= bound * (1.0 + 1e-6),
                        "{name} k {k} sigma {sigma} x {t}: {fast} vs {exact}, bound {bound}"
                    );
                    for j in 0..36 {
                        assert!(
                            (g32[j] - g64[j]).abs() <= gb[j] * (1.0 + 1e-6),
                            "{name} k {k} x {t} grad {j}: {} vs {}, bound {}",
                            g32[j],
                            g64[j],
                            gb[j]
                        );
                    }
                    assert_eq!(run(&x, f32b, b64.exponent_scale, None), fast);
                    checked += 1;
                }
            });
            assert!(checked >= 40);
        }
    }

    #[test]
    fn f32_rejects_what_it_cannot_hold() {
        let big = RbfBoundary::new(
            F32_MAX_DIM + 1,
            1.0,
            0.0,
            vec![0.0; F32_MAX_DIM + 1],
            vec![1.0],
        );
        assert!(big.unwrap().with_precision(BasisPrecision::F32).is_err());
        let narrow = RbfBoundary::new(1, 1e-30, 0.0, vec![0.0], vec![1.0]).unwrap();
        assert!(narrow.with_precision(BasisPrecision::F32).is_err());
        let spread = RbfBoundary::new(1, 1.0, 0.0, vec![0.0, 1e20], vec![1.0, 1.0]).unwrap();
        assert!(spread.with_precision(BasisPrecision::F32).is_err());
        let heavy = RbfBoundary::new(1, 1.0, 0.0, vec![0.0], vec![1e39]).unwrap();
        let err = heavy.with_precision(BasisPrecision::F32).unwrap_err();
        assert_eq!(err.field, "weights");
    }
}
