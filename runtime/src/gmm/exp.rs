//! The exponential of the mixture's log-sum-exp: pure Rust, branch-free, so that a loop
//! over many arguments vectorises (the toolchain's E-step runs it on 4 f64 lanes), and
//! made only of IEEE-754 basic operations and bit manipulation, so it gives the same bits
//! on every platform, at any vector width, in the toolchain and in a controller.
//!
//! The algorithm is fdlibm's `e_exp.c` (Sun Microsystems, 1993; the one musl and many
//! libms derive from), with its branches turned into clamps: `x = n ln2 + r` with
//! `|r| <= ln2 / 2` (Cody-Waite, `ln2` in two parts), `exp(r)` by fdlibm's rational
//! approximation (error below 1 ulp), and the scaling by `2^n` done as two exact
//! multiplications by powers of two so that subnormal results round once.

/// `1.5 * 2^52`: adding it rounds a double of magnitude below `2^51` to an integer (ties
/// to even) held in the low mantissa bits.
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` split so that `n * LN2_HI` is exact for `|n| < 2^20`.
const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
const P1: f64 = 1.666_666_666_666_660_2e-1;
const P2: f64 = -2.777_777_777_701_559_3e-3;
const P3: f64 = 6.613_756_321_437_934e-5;
const P4: f64 = -1.653_390_220_546_525_2e-6;
const P5: f64 = 4.138_136_797_057_238_5e-8;
/// Above this `exp` overflows (`ln(f64::MAX) = 709.78...`), below the lower one it is 0
/// (`exp(-745.14) < 2^-1075`, half the smallest subnormal). The clamped arguments still
/// overflow / underflow in the final scaling.
const CLAMP_HI: f64 = 710.0;
const CLAMP_LO: f64 = -746.0;

/// `e^x`, within 1 ulp of the exact value (tested against `f64::exp` over the whole
/// range, subnormal results included); `exp(0) = 1` exactly, `exp(-inf) = 0`,
/// `exp(inf) = inf`, NaN gives NaN.
///
/// Branch-free: inlined into a loop it vectorises. Every mixture evaluation
/// ([`log_sum_exp`](super::linalg::log_sum_exp) and
/// [`log_sum_exp_scaled`](super::linalg::log_sum_exp_scaled)) uses this function, so the
/// log-density a controller computes and the log-likelihood EM recorded share its bits.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    // Clamps are selects, not branches; NaN fails both tests and stays NaN.
    let x = if x > CLAMP_HI { CLAMP_HI } else { x };
    let x = if x < CLAMP_LO { CLAMP_LO } else { x };
    // n = round(x / ln 2), as a double and as the integer in the low mantissa bits.
    let shifted = x * LOG2_E + ROUND_SHIFT;
    let n = shifted - ROUND_SHIFT;
    let n_int = (shifted.to_bits() as i64).wrapping_sub(ROUND_SHIFT.to_bits() as i64);
    let hi = x - n * LN2_HI;
    let lo = n * LN2_LO;
    let r = hi - lo;
    let t = r * r;
    let c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))));
    let y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    // 2^n as 2^n1 * 2^n2 with n1 = floor(n / 2), n2 = n - n1, both normal exponents for
    // n in [-1076, 1024]; (n + 1100) is positive, so the shift is a logical one (AVX2
    // has no 64-bit arithmetic shift). Wrapping: a NaN argument gives garbage exponents
    // here and NaN anyway.
    let n1 = ((n_int.wrapping_add(1100) as u64) >> 1) as i64 - 550;
    let n2 = n_int.wrapping_sub(n1);
    let scale1 = f64::from_bits((n1.wrapping_add(1023) as u64) << 52);
    let scale2 = f64::from_bits((n2.wrapping_add(1023) as u64) << 52);
    y * scale1 * scale2
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two non-negative finite doubles.
    fn ulps(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn special_values() {
        assert_eq!(exp(0.0).to_bits(), 1f64.to_bits());
        assert_eq!(exp(-0.0).to_bits(), 1f64.to_bits());
        assert_eq!(exp(f64::NEG_INFINITY).to_bits(), 0f64.to_bits());
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(-746.0), 0.0);
        assert_eq!(exp(-1e300), 0.0);
        assert_eq!(exp(-f64::MAX), 0.0);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(1e300), f64::INFINITY);
        assert!(exp(709.78).is_finite());
        // The smallest subnormal and the underflow edge.
        assert_eq!(exp(-745.13), f64::from_bits(1));
        assert_eq!(exp(-745.2), 0.0);
    }

    /// Within 1 ulp of the platform's `exp` (itself correctly rounded or nearly so)
    /// over [-746, 710] on a dense deterministic grid, subnormal results included.
    #[test]
    fn within_one_ulp_of_libm_over_the_whole_range() {
        let mut worst = 0;
        let n: u64 = 2_000_000;
        for i in 0..=n {
            // A grid that is not aligned with multiples of ln 2 / 2.
            let x = -746.0 + 1456.0 * (i as f64 / n as f64) + 1e-7 * ((i * 7919) % 1000) as f64;
            let (ours, libm) = (exp(x), x.exp());
            if libm == f64::INFINITY {
                assert_eq!(ours, libm, "x = {x}");
                continue;
            }
            let e = ulps(ours, libm);
            assert!(e <= 1, "x = {x}: {ours:e} vs {libm:e} ({e} ulp)");
            worst = worst.max(e);
        }
        assert!(worst <= 1);
    }

    /// The arguments EM sees: `t - max` in [-40, 0], where almost all the mass is, and
    /// tiny ones near 0.
    #[test]
    fn within_one_ulp_where_the_responsibilities_are() {
        for i in 0..=1_000_000 {
            let x = -40.0 * i as f64 / 1e6;
            assert!(ulps(exp(x), x.exp()) <= 1, "x = {x}");
            let tiny = -(i as f64) * 1e-12;
            assert!(ulps(exp(tiny), tiny.exp()) <= 1, "x = {tiny}");
        }
    }
}
