//! Savitzky-Golay smoothing and differentiation: a least-squares polynomial fitted to a
//! sliding window of samples, evaluated (or differentiated) at each sample.
//!
//! The weights are computed from the actual time stamps of each window, so slightly
//! jittered sampling (time stamps rounded in a CSV file) and non-uniform sampling are
//! handled exactly; on uniform samples they are the classical Savitzky-Golay
//! convolution coefficients. At the edges the window is shifted inside the series and
//! the polynomial is evaluated at the edge sample (not at the window centre), which is
//! exact for polynomials up to the filter order.

#![allow(clippy::needless_range_loop)] // index loops mirror the normal-equation algebra

use ndarray::{Array2, ArrayView2};

use super::error::LpvDsError;

/// Largest supported polynomial order; higher orders are ill-conditioned and never
/// needed for trajectory derivatives.
pub const MAX_ORDER: usize = 6;

/// A Savitzky-Golay filter: `window` samples (odd, > `order`), polynomial `order`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SavitzkyGolay {
    window: usize,
    order: usize,
}

impl SavitzkyGolay {
    /// A filter over `window` samples (odd, at least 3, greater than `order`) fitting a
    /// polynomial of `order` (1 to [`MAX_ORDER`]).
    pub fn new(window: usize, order: usize) -> Result<Self, LpvDsError> {
        if window < 3 || window % 2 == 0 {
            return Err(LpvDsError::InvalidParameter {
                name: "sg_window",
                expected: "an odd number of samples >= 3",
                got: window.to_string(),
            });
        }
        if order == 0 || order > MAX_ORDER || order >= window {
            return Err(LpvDsError::InvalidParameter {
                name: "sg_order",
                expected: "a polynomial order in 1..=6 and below sg_window",
                got: order.to_string(),
            });
        }
        Ok(SavitzkyGolay { window, order })
    }

    /// Window length in samples.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Polynomial order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Classical convolution coefficients for unit sample spacing, evaluated at the
    /// window centre: `sum_j c_j y_{i-h+j}` estimates the `deriv`-th derivative at `i`.
    /// `None` when `deriv > order`.
    pub fn coefficients(&self, deriv: usize) -> Option<Vec<f64>> {
        let half = (self.window / 2) as f64;
        let times: Vec<f64> = (0..self.window).map(|j| j as f64 - half).collect();
        local_polynomial_weights(&times, 0.0, self.order, deriv)
    }

    /// The `deriv`-th derivative (0: smoothed values) of every column of `values`
    /// (`n x d`, one row per time stamp in `time`). `None` when there are fewer samples
    /// than the window, `time` and `values` disagree in length, `deriv > order`, or a
    /// window has coincident time stamps.
    pub fn apply(
        &self,
        time: &[f64],
        values: ArrayView2<f64>,
        deriv: usize,
    ) -> Option<Array2<f64>> {
        let n = time.len();
        if n < self.window || values.nrows() != n || deriv > self.order {
            return None;
        }
        let half = self.window / 2;
        let mut out = Array2::zeros(values.raw_dim());
        for i in 0..n {
            let start = i.saturating_sub(half).min(n - self.window);
            let window_times = &time[start..start + self.window];
            let weights = local_polynomial_weights(window_times, time[i], self.order, deriv)?;
            for c in 0..values.ncols() {
                out[[i, c]] = weights
                    .iter()
                    .enumerate()
                    .map(|(j, w)| w * values[[start + j, c]])
                    .sum();
            }
        }
        Some(out)
    }
}

/// Weights `w` such that `sum_j w_j y_j` is the `deriv`-th derivative at `t_eval` of the
/// least-squares polynomial of `order` through `(times_j, y_j)`. `None` when
/// `deriv > order`, there are not more samples than `order`, or the normal equations
/// are singular (coincident time stamps).
pub fn local_polynomial_weights(
    times: &[f64],
    t_eval: f64,
    order: usize,
    deriv: usize,
) -> Option<Vec<f64>> {
    if deriv > order || times.len() <= order || order > MAX_ORDER {
        return None;
    }
    let (lo, hi) = times
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
            (lo.min(t), hi.max(t))
        });
    // Scale time to O(1) so the powers in the normal equations stay well conditioned.
    let scale = (hi - lo) / (times.len() - 1) as f64;
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let p = order + 1;
    let tau: Vec<f64> = times.iter().map(|t| (t - t_eval) / scale).collect();
    let mut normal = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for &u in &tau {
        let mut powers = [1.0; 2 * MAX_ORDER + 1];
        for e in 1..2 * p - 1 {
            powers[e] = powers[e - 1] * u;
        }
        for a in 0..p {
            for b in 0..p {
                normal[a][b] += powers[a + b];
            }
        }
    }
    // z = N^{-1} e_deriv; the derivative weight of sample j is deriv! * z . v_j / scale^deriv.
    let mut rhs = [0.0; MAX_ORDER + 1];
    rhs[deriv] = 1.0;
    let z = solve_small(&mut normal, &mut rhs, p)?;
    let factorial: f64 = (1..=deriv).map(|k| k as f64).product();
    let factor = factorial / scale.powi(deriv as i32);
    Some(
        tau.iter()
            .map(|&u| {
                let mut power = 1.0;
                let mut dot = 0.0;
                for m in 0..p {
                    dot += z[m] * power;
                    power *= u;
                }
                factor * dot
            })
            .collect(),
    )
}

/// Gaussian elimination with partial pivoting on the leading `p x p` block.
fn solve_small(
    a: &mut [[f64; MAX_ORDER + 1]; MAX_ORDER + 1],
    b: &mut [f64; MAX_ORDER + 1],
    p: usize,
) -> Option<[f64; MAX_ORDER + 1]> {
    let norm = (0..p).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    for col in 0..p {
        let pivot = (col..p).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-13 * norm {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..p {
            let f = a[row][col] / a[col][col];
            for k in col..p {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; MAX_ORDER + 1];
    for row in (0..p).rev() {
        let s: f64 = (row + 1..p).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}
