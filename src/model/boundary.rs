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
    F64(Vec<f64>),
    F32(Vec<f32>),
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
    /// `weights` padded to a multiple of [`LANES`].
    padded_weights: Vec<f64>,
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
        let padded = k.div_ceil(LANES) * LANES;
        let mut padded_weights = weights.clone();
        padded_weights.resize(padded, 0.0);
        let mut blocked = vec![0.0; padded * dim];
        for s in 0..k {
            let (block, lane) = (s / LANES, s % LANES);
            for j in 0..dim {
                blocked[block * dim * LANES + j * LANES + lane] = basis[s * dim + j];
            }
        }
        Ok(RbfBoundary {
            dim,
            sigma,
            bias,
            basis,
            weights,
            exponent_scale,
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
            Blocks::F64(b) => Blocks::F32(b.iter().map(|&v| v as f32).collect()),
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
        grad.fill(0.0);
        let sum = self.run_kernel(x, Some(grad));
        // d/dx exp(-|x - b|^2 / (2 s^2)) = -(1 / s^2) K (x - b) = 2 * scale * K (x - b).
        let factor = 2.0 * self.exponent_scale;
        for g in grad.iter_mut() {
            *g *= factor;
        }
        Ok(self.bias + sum)
    }

    /// Sum of `w_s K_s`; adds `sum_s w_s K_s (x - b_s)` into `grad` when given.
    fn run_kernel(&self, x: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let w = &self.padded_weights;
        let s = self.exponent_scale;
        match &self.blocks {
            Blocks::F64(b) => dispatch_f64(x, b, w, s, grad),
            Blocks::F32(b) => dispatch_f32(x, b, w, s, grad),
        }
    }
}

macro_rules! dispatch {
    ($name:ident, $avx:ident, $t:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn $avx(x: &[f64], b: &[$t], w: &[f64], s: f64, g: Option<&mut [f64]>) -> f64 {
            kernel(x, b, w, s, g)
        }

        fn $name(x: &[f64], b: &[$t], w: &[f64], s: f64, g: Option<&mut [f64]>) -> f64 {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { $avx(x, b, w, s, g) };
            }
            kernel(x, b, w, s, g)
        }
    };
}

dispatch!(dispatch_f64, kernel_avx2_f64, f64);
dispatch!(dispatch_f32, kernel_avx2_f32, f32);

/// The blocked kernel (see the module doc). `blocks` holds `w.len() / LANES` blocks of
/// `x.len() * LANES` values.
#[inline(always)]
fn kernel<T: Copy + Into<f64>>(
    x: &[f64],
    blocks: &[T],
    w: &[f64],
    scale: f64,
    mut grad: Option<&mut [f64]>,
) -> f64 {
    let d = x.len();
    let mut total = [0.0f64; LANES];
    for (block, wb) in blocks.chunks_exact(d * LANES).zip(w.chunks_exact(LANES)) {
        let mut dist = [0.0f64; LANES];
        for (row, &xj) in block.chunks_exact(LANES).zip(x) {
            for l in 0..LANES {
                let t = xj - row[l].into();
                dist[l] += t * t;
            }
        }
        let mut c = [0.0f64; LANES];
        for l in 0..LANES {
            c[l] = wb[l] * exp_nonpositive(scale * dist[l]);
            total[l] += c[l];
        }
        if let Some(g) = grad.as_deref_mut() {
            for ((row, &xj), gj) in block.chunks_exact(LANES).zip(x).zip(g.iter_mut()) {
                let mut p = [0.0f64; LANES];
                for l in 0..LANES {
                    p[l] = c[l] * (xj - row[l].into());
                }
                *gj += tree_sum(&p);
            }
        }
    }
    tree_sum(&total)
}

#[inline(always)]
fn tree_sum(p: &[f64; LANES]) -> f64 {
    ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
}

/// `exp(v)` for `v <= 0` (a squared distance times `-1/(2 sigma^2)`), branch-free so
/// that it vectorises: `v = n ln 2 + r` with `|r| <= ln 2 / 2`, a degree-13 Taylor
/// polynomial for `exp(r)` (truncation error below 2e-17), and `2^n` built from its bits.
/// Below -708 the result is flushed to 0 (`exp(-708)` is about 3e-308: no basis
/// vector that far away contributes).
#[inline(always)]
pub(crate) fn exp_nonpositive(v: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    // Adding 1.5 * 2^52 rounds to an integer and leaves it in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let underflow = v < -708.0;
    let v = if underflow { -708.0 } else { v };
    let t = v * LOG2E + SHIFTER;
    let n = t - SHIFTER;
    let r = (v - n * LN2_HI) - n * LN2_LO;
    // Horner on 1 + r + r^2/2! + ... + r^13/13!.
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // n is in [-1022, 0], so n + 1023 is a valid biased exponent.
    let ni = (t.to_bits() as i64).wrapping_sub(SHIFTER.to_bits() as i64);
    let two_n = f64::from_bits(((ni + 1023) as u64) << 52);
    if underflow {
        0.0
    } else {
        p * two_n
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
            worst = worst.max(((exp_nonpositive(v) - e) / e).abs());
            v -= 0.0137;
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        assert_eq!(exp_nonpositive(-800.0), 0.0);
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-0.0), 1.0);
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
