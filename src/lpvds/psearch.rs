//! The Lyapunov matrix P of a first-order P-QLF fit, searched for the fit itself.
//!
//! Why: with P fixed, the stability-constrained least squares is convex, but how much
//! the constraint `A_k^T P + P A_k <= -eps I` costs depends on P, and the P estimated
//! from direction agreement alone ([`super::fit::estimate_pqlf`]) is only a guess at
//! the best one: on the LASA shapes the constrained fit with it has a third more
//! velocity error than the unconstrained fit. So the objective of the fit, the sum of
//! squared velocity errors of the constrained least squares, is minimised over P
//! directly: Nelder-Mead over a log-Cholesky parametrisation of P (trace normalised to
//! 1; `d (d + 1) / 2 - 1` parameters: 2 in the plane, 5 in space), started from the
//! better of the estimate and the identity (the O1 constraint), so the search never
//! ends worse than either. Infeasible or failed solves count as +infinity.

use nalgebra::DMatrix;

/// P from the parameters: `L` lower triangular with `L_00 = 1`, the other diagonal
/// entries `exp` of their parameters, then `P = L L^T / trace`.
pub fn p_from_params(theta: &[f64], d: usize) -> DMatrix<f64> {
    let mut l = DMatrix::zeros(d, d);
    l[(0, 0)] = 1.0;
    let mut it = theta.iter();
    for i in 0..d {
        for j in 0..=i {
            if i == 0 && j == 0 {
                continue;
            }
            let v = *it.next().unwrap_or(&0.0);
            l[(i, j)] = if i == j { v.exp() } else { v };
        }
    }
    let p = &l * l.transpose();
    let tr = p.trace();
    p / tr
}

/// The parameters of a symmetric positive definite `p` (the inverse of
/// [`p_from_params`] up to scale); `None` when `p` is not positive definite.
pub fn params_from_p(p: &DMatrix<f64>) -> Option<Vec<f64>> {
    let d = p.nrows();
    let l = p.clone().cholesky()?.l();
    let l = &l / l[(0, 0)];
    let mut theta = Vec::with_capacity(d * (d + 1) / 2 - 1);
    for i in 0..d {
        for j in 0..=i {
            if i == 0 && j == 0 {
                continue;
            }
            theta.push(if i == j { l[(i, j)].ln() } else { l[(i, j)] });
        }
    }
    Some(theta)
}

/// Minimises `f` by Nelder-Mead from `x0` with initial steps `step`, for at most
/// `max_evals` evaluations; returns the best point and value. Deterministic.
pub fn nelder_mead(
    mut f: impl FnMut(&[f64]) -> f64,
    x0: &[f64],
    step: f64,
    max_evals: usize,
) -> (Vec<f64>, f64) {
    let n = x0.len();
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let mut evals = 0;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let f0 = eval(x0, &mut evals);
    simplex.push((x0.to_vec(), f0));
    if n == 0 {
        return (x0.to_vec(), f0);
    }
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += step;
        let v = eval(&x, &mut evals);
        simplex.push((x, v));
    }
    let point = |a: &[f64], b: &[f64], t: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(ai, bi)| ai + t * (bi - ai)).collect()
    };
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[n].1);
        if worst.is_finite() && (worst - best).abs() <= 1e-6 * best.abs().max(1e-12) {
            break;
        }
        let mut centroid = vec![0.0; n];
        for (x, _) in &simplex[..n] {
            for (c, xi) in centroid.iter_mut().zip(x) {
                *c += xi / n as f64;
            }
        }
        let xw = simplex[n].0.clone();
        let xr = point(&centroid, &xw, -1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = point(&centroid, &xw, -2.0);
            let fe = eval(&xe, &mut evals);
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let xc = point(&centroid, &xw, 0.5);
            let fc = eval(&xc, &mut evals);
            if fc < simplex[n].1 {
                simplex[n] = (xc, fc);
            } else {
                // Shrink towards the best vertex.
                let x0 = simplex[0].0.clone();
                for v in simplex.iter_mut().skip(1) {
                    v.0 = point(&x0, &v.0, 0.5);
                    v.1 = eval(&v.0, &mut evals);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex.swap_remove(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parametrisation_round_trips_and_normalises_the_trace() {
        let p = DMatrix::from_row_slice(2, 2, &[3.0, 1.0, 1.0, 2.0]);
        let theta = params_from_p(&p).unwrap();
        assert_eq!(theta.len(), 2);
        let q = p_from_params(&theta, 2);
        assert!((q.trace() - 1.0).abs() < 1e-12);
        assert!((&q - &p / 5.0).amax() < 1e-12, "{q}");
        assert_eq!(p_from_params(&[0.0; 5], 3), DMatrix::identity(3, 3) / 3.0);
        assert!(params_from_p(&DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])).is_none());
    }

    #[test]
    fn nelder_mead_finds_a_quadratic_minimum_and_survives_infinities() {
        let f = |x: &[f64]| {
            if x[0] > 3.0 {
                f64::INFINITY
            } else {
                (x[0] - 1.0).powi(2) + 10.0 * (x[1] + 0.5).powi(2)
            }
        };
        let (x, v) = nelder_mead(f, &[2.5, 2.0], 0.5, 400);
        assert!(
            (x[0] - 1.0).abs() < 1e-2 && (x[1] + 0.5).abs() < 1e-2,
            "{x:?}"
        );
        assert!(v < 1e-3);
        // The budget is respected.
        let mut calls = 0;
        let _ = nelder_mead(
            |x: &[f64]| {
                calls += 1;
                x[0] * x[0]
            },
            &[5.0],
            1.0,
            10,
        );
        assert!(calls <= 12, "{calls}");
    }
}
