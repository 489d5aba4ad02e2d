//! The blocked evaluation kernels of [`super::RbfBoundary`]: the f64 kernel (portable, and
//! AVX2 + FMA picked at run time), the f32 kernel on eight-lane types (a plain array, or
//! an AVX2 register written with intrinsics), and the branch-free exponentials that let
//! both vectorise.

use super::{F32Basis, F32_EXP_FLOOR, F32_MAX_DIM, GROUP32, LANES};

/// What the kernel reads: the blocked basis, its squared norms, the padded weights and
/// `-1 / (2 sigma^2)`.
pub(super) struct Kernel<'a, T> {
    pub(super) blocks: &'a [[T; LANES]],
    pub(super) norms: &'a [[f64; LANES]],
    pub(super) weights: &'a [[f64; LANES]],
    pub(super) scale: f64,
}

/// Whether the AVX2 + FMA kernels can run here (x86-64 only; elsewhere the portable
/// kernels always run).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(super) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn kernel_avx2_f64(x: &[f64], k: &Kernel<f64>, g: Option<&mut [f64]>) -> f64 {
    kernel::<f64, Fused>(x, k, g)
}

pub(super) fn dispatch_f64(x: &[f64], k: &Kernel<f64>, g: Option<&mut [f64]>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { kernel_avx2_f64(x, k, g) };
    }
    kernel::<f64, Separate>(x, k, g)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn kernel_avx2_f32(
    x: &[f64],
    k: &F32Basis,
    scale: f64,
    g: Option<&mut [f64]>,
) -> f64 {
    kernel32::<Avx2>(x, k, scale, g)
}

pub(super) fn dispatch_f32(x: &[f64], k: &F32Basis, scale: f64, g: Option<&mut [f64]>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports the features the function is compiled for.
        return unsafe { kernel_avx2_f32(x, k, scale, g) };
    }
    kernel32::<Portable>(x, k, scale, g)
}

/// `a * b + c`, fused where the CPU has FMA (inside the AVX2 f64 kernel) and as two
/// operations elsewhere (a software `fma` would be slow).
pub(super) trait MulAdd {
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

pub(super) struct Separate;
pub(super) struct Fused;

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
pub(super) const GROUP: usize = 4;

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
pub(super) fn kernel<T: Copy + Into<f64>, A: MulAdd>(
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
pub(super) fn tree_sum(p: &[f64; LANES]) -> f64 {
    ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
}

/// Eight f32 lanes aligned to an AVX2 register (so that no load splits a cache line).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
pub(super) struct Row32(pub(super) [f32; LANES]);

/// The operations of the f32 kernel on eight lanes: an AVX2 register inside
/// [`kernel_avx2_f32`], a plain array (which the compiler vectorises as the target
/// allows) in the portable kernel. Written with explicit AVX2 intrinsics because the
/// auto-vectoriser left the 8 x 8 f32 accumulators of the dot-product loop scalar.
pub(super) trait F32x8: Copy {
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
pub(super) struct Portable(pub(super) [f32; LANES]);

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
pub(super) struct Avx2(std::arch::x86_64::__m256);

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
pub(super) fn kernel32<V: F32x8>(
    x: &[f64],
    k: &F32Basis,
    scale: f64,
    grad: Option<&mut [f64]>,
) -> f64 {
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
pub(super) const EXP32_SHIFTER: f32 = 12_582_912.0;

/// `exp(v)` on every lane in f32 for `v <= 0` (the single-precision twin of
/// [`exp_lanes`]): `v = n ln 2 + r` with a two-part (Cody-Waite) `ln 2` whose high part
/// times `n` is exact, the Cephes `expf` polynomial on `|r| <= ln 2 / 2`, and `2^n` from
/// its bits. Below -87 the result is flushed to 0. Relative error at most
/// [`F32_EXP_ULPS`] units of 2^-24 (tested).
#[inline(always)]
pub(super) fn exp32<V: F32x8>(v: V) -> V {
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
pub(super) fn exp_lanes<A: MulAdd>(v: &mut [f64; LANES]) {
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
