//! The self-collision boundary at run time: a sparse RBF expansion
//! `Gamma(x) = sum_s w_s exp(-||x - b_s||^2 / (2 sigma^2)) + bias` (REFERENCE.md §3),
//! its feature gradient, and its joint-space gradient for an arm pair.
//!
//! Evaluation allocates nothing. The basis is stored a second time in blocks of
//! [`LANES`] basis vectors laid out dimension-major (`block[j * LANES + l]` is feature `j`
//! of basis vector `l`), so that the distance and gradient loops run across basis
//! vectors without horizontal reductions and the compiler vectorises them; on x86-64 a
//! copy of the kernel compiled for AVX2 is picked at run time. The exponential is a
//! branch-free polynomial (relative error below 1e-15) so that it vectorises too.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::kinematics::{ArmPair, ArmState};

use super::error::ValidationError;
use super::text::check_finite;

/// Basis vectors per block of the evaluation layout.
pub const LANES: usize = 8;

/// How the evaluation copy of the basis is stored. Arithmetic is `f64` either way;
/// `F32` halves the memory traffic at the cost of rounding the basis to `f32` (a
/// relative perturbation of about 6e-8 of each coordinate).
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
    F32(Vec<[f32; LANES]>),
}

/// A sparse RBF boundary `Gamma` over `dim` features.
///
/// The runtime twin of `tandem::svm::SparseRbfModel` (`sigma`, `bias`, the `k x d`
/// basis and the `k` weights `y_s alpha_s`).
///
/// ```
/// use tandem::model::RbfBoundary;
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

    /// The same boundary with its evaluation copy stored at `precision`.
    pub fn with_precision(mut self, precision: BasisPrecision) -> Self {
        let current = self.precision();
        if current == precision {
            return self;
        }
        self.blocks = match self.blocks {
            Blocks::F64(b) => {
                let rounded: Vec<[f32; LANES]> = b.iter().map(|r| r.map(|v| v as f32)).collect();
                self.norms = block_norms(&rounded, self.dim);
                Blocks::F32(rounded)
            }
            Blocks::F32(_) => {
                // Rebuild from the exact basis rather than widening the rounded copy.
                return RbfBoundary::new(self.dim, self.sigma, self.bias, self.basis, self.weights)
                    .expect("a validated boundary stays valid");
            }
        };
        self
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
            Blocks::F32(b) => dispatch_f32(
                x,
                &Kernel {
                    blocks: b,
                    norms: n,
                    weights: w,
                    scale: s,
                },
                grad,
            ),
        }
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

macro_rules! dispatch {
    ($name:ident, $avx:ident, $t:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn $avx(x: &[f64], k: &Kernel<$t>, g: Option<&mut [f64]>) -> f64 {
            kernel::<$t, Fused>(x, k, g)
        }

        fn $name(x: &[f64], k: &Kernel<$t>, g: Option<&mut [f64]>) -> f64 {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { $avx(x, k, g) };
            }
            kernel::<$t, Separate>(x, k, g)
        }
    };
}

dispatch!(dispatch_f64, kernel_avx2_f64, f64);
dispatch!(dispatch_f32, kernel_avx2_f32, f32);

/// `a * b + c`, fused where the CPU has FMA (inside the AVX2 kernel) and as two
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
/// ```
/// use tandem::kinematics::Setup;
/// use tandem::model::{PairBoundaryEvaluator, PairOptions, RbfBoundary};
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

    fn check_q(&self, qi: &[f64], qj: &[f64]) -> Result<(), ValidationError> {
        for (name, q, n) in [
            ("q_i", qi, self.pair.first.dof()),
            ("q_j", qj, self.pair.second.dof()),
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

    /// `Gamma(f(q_i, q_j))`.
    pub fn gamma(&mut self, qi: &[f64], qj: &[f64]) -> Result<f64, ValidationError> {
        self.check_q(qi, qj)?;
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
        self.check_q(qi, qj)?;
        for (name, g, n) in [
            ("grad_q_i", &*grad_qi, self.pair.first.dof()),
            ("grad_q_j", &*grad_qj, self.pair.second.dof()),
        ] {
            if g.len() != n {
                return Err(ValidationError::new(
                    name,
                    format!("expected {n} values, got {}", g.len()),
                ));
            }
        }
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
            let b = b.clone().with_precision(p);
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
}
