//! The few dense-matrix kernels a mixture needs (and the toolchain's EM with it), on
//! flat row-major `d x d` slices.
//!
//! Written out rather than taken from nalgebra so that they run without allocation on
//! the per-point path, and so that their floating-point operation order (and hence the
//! bits of a fitted model) is fixed by this file (and `exp.rs`) alone.

use super::exp::exp;

/// Cholesky factor `L` (lower triangular, row-major, upper part zeroed) of the symmetric
/// matrix `a`, so that `a = L L^T`. Only the lower triangle of `a` is read.
///
/// Returns `false` when a pivot is not safely positive: below `16 d eps` times the
/// corresponding diagonal entry of `a`, i.e. within rounding of a singular matrix. This
/// relative test makes rank-deficient covariances (collinear data with `reg = 0`) fail
/// loudly instead of yielding a factor with a pivot of 1e-17 and an absurd density.
pub fn cholesky_lower(a: &[f64], d: usize, l: &mut [f64]) -> bool {
    debug_assert_eq!(a.len(), d * d);
    debug_assert_eq!(l.len(), d * d);
    l.fill(0.0);
    let rel_floor = 16.0 * d as f64 * f64::EPSILON;
    for i in 0..d {
        for j in 0..=i {
            let mut s = a[i * d + j];
            for k in 0..j {
                s -= l[i * d + k] * l[j * d + k];
            }
            if i == j {
                let diag = a[i * d + i];
                if !(s.is_finite() && s > 0.0 && s > rel_floor * diag) {
                    return false;
                }
                l[i * d + i] = s.sqrt();
            } else {
                l[i * d + j] = s / l[j * d + j];
            }
        }
    }
    true
}

/// Inverse `M = L^{-1}` of a lower-triangular `L` with positive diagonal (row-major;
/// `M` is lower triangular too, upper part zeroed).
pub fn invert_lower(l: &[f64], d: usize, m: &mut [f64]) {
    debug_assert_eq!(l.len(), d * d);
    debug_assert_eq!(m.len(), d * d);
    m.fill(0.0);
    for j in 0..d {
        m[j * d + j] = 1.0 / l[j * d + j];
        for i in (j + 1)..d {
            let mut s = 0.0;
            for k in j..i {
                s += l[i * d + k] * m[k * d + j];
            }
            m[i * d + j] = -s / l[i * d + i];
        }
    }
}

/// `log(sum_k exp(t_k))`, never overflowing or underflowing to a wrong answer: the
/// maximum is factored out first (a second pass over `terms`, hence `Clone`). `-inf` terms
/// contribute nothing; all terms `-inf` (or none) give `-inf`. [`log_sum_exp_scaled`]
/// computes the same bits and keeps the scaled terms. The exponential is
/// [`super::exp::exp`] (pure Rust, the same bits everywhere), the sum runs in term order.
#[inline]
pub fn log_sum_exp<I>(terms: I) -> f64
where
    I: IntoIterator<Item = f64>,
    I::IntoIter: Clone,
{
    let terms = terms.into_iter();
    let max = terms.clone().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return f64::NEG_INFINITY;
    }
    let scaled_sum: f64 = terms.map(|t| exp(t - max)).sum();
    max + scaled_sum.ln()
}

/// [`log_sum_exp`] of `terms` (the same bits), replacing each term by `exp(t_k - max)`;
/// returns the log-sum-exp and the sum of the scaled terms, so that `exp(t_k - lse)` is
/// `terms[k] / sum` without a second exponential (EM's responsibilities). With every term
/// `-inf` (or none) returns `(-inf, 0)` and leaves the terms as they were.
///
/// Always inlined, so that inside a caller compiled for AVX2 the maximum and the
/// exponentials run on 4 lanes (the sum stays sequential, in term order).
#[inline(always)]
pub fn log_sum_exp_scaled(terms: &mut [f64]) -> (f64, f64) {
    // Exact whatever the association; `if` rather than `f64::max` (no NaN here: the
    // terms of finite data are finite or -inf) so that it vectorises.
    let max = terms
        .iter()
        .fold(f64::NEG_INFINITY, |m, &t| if t > m { t } else { m });
    if max == f64::NEG_INFINITY {
        return (f64::NEG_INFINITY, 0.0);
    }
    for t in terms.iter_mut() {
        *t = exp(*t - max);
    }
    let scaled_sum: f64 = terms.iter().copied().sum();
    (max + scaled_sum.ln(), scaled_sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_reconstructs_and_inverse_is_inverse() {
        let a = [4.0, 2.0, 0.6, 2.0, 2.0, 0.5, 0.6, 0.5, 3.0];
        let mut l = [0.0; 9];
        assert!(cholesky_lower(&a, 3, &mut l));
        for i in 0..3 {
            for j in 0..3 {
                let llt: f64 = (0..3).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                assert!((llt - a[i * 3 + j]).abs() < 1e-12, "({i},{j})");
            }
        }
        let mut m = [0.0; 9];
        invert_lower(&l, 3, &mut m);
        for i in 0..3 {
            for j in 0..3 {
                let ml: f64 = (0..3).map(|k| m[i * 3 + k] * l[k * 3 + j]).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((ml - expected).abs() < 1e-12, "({i},{j})");
            }
        }
    }

    #[test]
    fn cholesky_rejects_singular_and_indefinite() {
        // Rank one: v v^T with v = (1, 2, 3).
        let v = [1.0, 2.0, 3.0];
        let a: Vec<f64> = (0..9).map(|i| v[i / 3] * v[i % 3]).collect();
        let mut l = [0.0; 9];
        assert!(!cholesky_lower(&a, 3, &mut l));
        assert!(!cholesky_lower(&[1.0, 2.0, 2.0, 1.0], 2, &mut l[..4]));
        assert!(!cholesky_lower(&[f64::NAN], 1, &mut l[..1]));
    }

    #[test]
    fn log_sum_exp_is_stable() {
        let naive: f64 = [1.0f64, 2.0, 3.0].iter().map(|t| t.exp()).sum::<f64>().ln();
        assert!((log_sum_exp([1.0, 2.0, 3.0]) - naive).abs() < 1e-14);
        // exp(-1000) underflows; the log-domain sum does not.
        let lse = log_sum_exp([-1000.0, -1000.0]);
        assert!((lse - (-1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp([f64::NEG_INFINITY, -5.0]), -5.0);
        assert_eq!(log_sum_exp([f64::NEG_INFINITY; 3]), f64::NEG_INFINITY);
        assert_eq!(log_sum_exp(std::iter::empty()), f64::NEG_INFINITY);
    }

    /// The in-place variant returns the bits of the iterator one and terms that sum to it.
    #[test]
    fn log_sum_exp_scaled_matches_log_sum_exp() {
        for case in 0..200 {
            let mut terms: Vec<f64> = (0..1 + case % 23)
                .map(|k| -((case * 31 + k * 17) % 97) as f64 * 0.731 - 400.0 * (case % 3) as f64)
                .collect();
            if case % 5 == 0 {
                terms[0] = f64::NEG_INFINITY;
            }
            let lse = log_sum_exp(terms.iter().copied());
            let (scaled_lse, sum) = log_sum_exp_scaled(&mut terms);
            assert_eq!(lse.to_bits(), scaled_lse.to_bits(), "case {case}");
            if lse == f64::NEG_INFINITY {
                assert_eq!(sum, 0.0);
                continue;
            }
            let total: f64 = terms.iter().map(|e| e / sum).sum();
            assert!((total - 1.0).abs() < 1e-14, "case {case}: {total}");
        }
        let mut none = [f64::NEG_INFINITY; 2];
        assert_eq!(log_sum_exp_scaled(&mut none), (f64::NEG_INFINITY, 0.0));
    }
}
