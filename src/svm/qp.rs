//! The reduced dual QP over the working set of cutting planes, solved with Clarabel.
//!
//! Dual of the 1-slack problem restricted to the working set W (m planes):
//!   max_alpha  sum_t alpha_t delta_t - 1/2 alpha^T G alpha   s.t. alpha >= 0, sum_t alpha_t <= C1,
//! with G_ts = <g_t, g_s>. We solve it in the scaled variable a = alpha / C1 (so the simplex-like
//! constraint sum a <= 1 is O(1) whatever C1 is, which keeps the interior-point method well scaled):
//!   min_a  (C1/2) a^T G a - delta^T a   s.t. -a <= 0, 1^T a <= 1.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};

use super::SvmError;

/// Steps of the pairwise solver per plane before it gives up and calls Clarabel.
const PAIRWISE_STEPS_PER_PLANE: usize = 100;
/// KKT tolerance of the pairwise solver on the scaled gradient (units of delta, an average
/// hinge loss; CPSP stops at epsilon = 1e-3, the exactness test uses 1e-4).
const PAIRWISE_TOL: f64 = 1e-7;

/// Solves the cutting-plane dual, warm-started from `warm` (the previous alpha, 0 for new planes;
/// any length, missing entries count as 0), by pairwise (SMO-style) steps on the simplex.
///
/// With a slack entry x_0 (zero row in G, delta_0 = 0) the scaled problem is a QP over the
/// simplex {x >= 0, sum x = 1}; each step moves mass from the most to the least costly
/// coordinate with an exact line search, O(m) per step, and needs no factorisation (G is often
/// singular). Between cutting-plane iterations the optimum barely moves, so warm starts converge
/// in few steps; if the step budget runs out, Clarabel's interior point method decides.
pub fn solve_cutting_plane_dual_warm(
    gram: &[f64],
    offsets: &[f64],
    c1: f64,
    warm: &[f64],
) -> Result<Vec<f64>, SvmError> {
    let m = offsets.len();
    if gram.len() != m * m {
        return Err(SvmError::QpFailed(format!(
            "Gram matrix has {} entries for {m} planes",
            gram.len()
        )));
    }
    if m == 0 {
        return Ok(Vec::new());
    }
    if !(c1.is_finite() && c1 > 0.0) || gram.iter().chain(offsets).any(|v| !v.is_finite()) {
        return Err(SvmError::QpFailed(
            "non-finite or non-positive input".into(),
        ));
    }
    match pairwise(gram, offsets, c1, warm) {
        Some(alpha) => Ok(alpha),
        None => solve_cutting_plane_dual(gram, offsets, c1),
    }
}

/// The pairwise iteration; `None` when it runs out of steps.
fn pairwise(gram: &[f64], offsets: &[f64], c1: f64, warm: &[f64]) -> Option<Vec<f64>> {
    let m = offsets.len();
    // x[0..m] are the planes (alpha / C1), x[m] the slack of sum x <= 1.
    let mut x: Vec<f64> = (0..m)
        .map(|i| (warm.get(i).copied().unwrap_or(0.0) / c1).max(0.0))
        .collect();
    let total: f64 = x.iter().sum();
    if total > 1.0 {
        x.iter_mut().for_each(|v| *v /= total);
    }
    x.push((1.0 - x[..m].iter().sum::<f64>()).max(0.0));
    let q = |i: usize, j: usize| {
        if i == m || j == m {
            0.0
        } else {
            c1 * gram[i * m + j]
        }
    };
    // Gradient of (1/2) x^T Q x - delta^T x.
    let mut grad: Vec<f64> = (0..=m)
        .map(|i| {
            if i == m {
                0.0
            } else {
                (0..m).map(|j| q(i, j) * x[j]).sum::<f64>() - offsets[i]
            }
        })
        .collect();
    let max_steps = PAIRWISE_STEPS_PER_PLANE * (m + 1);
    for _ in 0..max_steps {
        // up: smallest gradient anywhere; down: largest gradient where there is mass to move.
        let (mut up, mut down) = (0, usize::MAX);
        for i in 0..=m {
            if grad[i] < grad[up] {
                up = i;
            }
            if x[i] > 0.0 && (down == usize::MAX || grad[i] > grad[down]) {
                down = i;
            }
        }
        if down == usize::MAX || grad[down] - grad[up] <= PAIRWISE_TOL {
            return Some(x[..m].iter().map(|v| v * c1).collect());
        }
        let gap = grad[down] - grad[up];
        let curvature = q(up, up) + q(down, down) - 2.0 * q(up, down);
        let step = if curvature > 0.0 {
            (gap / curvature).min(x[down])
        } else {
            x[down]
        };
        if step <= 0.0 {
            break;
        }
        x[up] += step;
        x[down] = if step == x[down] { 0.0 } else { x[down] - step };
        for (i, g) in grad.iter_mut().enumerate().take(m) {
            *g += step * (q(i, up) - q(i, down));
        }
    }
    None
}

/// Solves the cutting-plane dual. `gram` is m x m row-major (symmetric; only the upper triangle is
/// read), `offsets` are the planes' delta_t, `c1` the 1-slack C. Returns alpha (>= 0, sum <= c1).
pub fn solve_cutting_plane_dual(
    gram: &[f64],
    offsets: &[f64],
    c1: f64,
) -> Result<Vec<f64>, SvmError> {
    let m = offsets.len();
    if gram.len() != m * m {
        return Err(SvmError::QpFailed(format!(
            "Gram matrix has {} entries for {m} planes",
            gram.len()
        )));
    }
    if m == 0 {
        return Ok(Vec::new());
    }
    // Upper triangle of P = C1 * G in CSC (column j holds rows 0..=j).
    let mut colptr = Vec::with_capacity(m + 1);
    let mut rowval = Vec::with_capacity(m * (m + 1) / 2);
    let mut nzval = Vec::with_capacity(m * (m + 1) / 2);
    colptr.push(0);
    for j in 0..m {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(c1 * gram[i * m + j]);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(m, m, colptr, rowval, nzval);
    let q: Vec<f64> = offsets.iter().map(|d| -d).collect();
    // A = [-I; 1^T], b = [0; 1], all rows in the nonnegative cone (b - A a >= 0).
    let mut colptr = Vec::with_capacity(m + 1);
    let mut rowval = Vec::with_capacity(2 * m);
    let mut nzval = Vec::with_capacity(2 * m);
    colptr.push(0);
    for j in 0..m {
        rowval.push(j);
        nzval.push(-1.0);
        rowval.push(m);
        nzval.push(1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m + 1, m, colptr, rowval, nzval);
    let mut b = vec![0.0; m + 1];
    b[m] = 1.0;
    let cones = [NonnegativeConeT(m + 1)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(200)
        .build()
        .map_err(|e| SvmError::QpFailed(e.to_string()))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| SvmError::QpFailed(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        status => return Err(SvmError::QpFailed(format!("Clarabel status {status:?}"))),
    }
    // Interior-point iterates are strictly feasible up to tolerance; clip tiny negatives.
    Ok(solver.solution.x.iter().map(|a| a.max(0.0) * c1).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_problem_with_inactive_sum_constraint() {
        // max 1*a0 + 2*a1 - 1/2 (a0^2 + a1^2): unconstrained optimum (1, 2), sum 3 <= 10.
        let alpha = solve_cutting_plane_dual(&[1.0, 0.0, 0.0, 1.0], &[1.0, 2.0], 10.0).unwrap();
        assert!((alpha[0] - 1.0).abs() < 1e-6, "{alpha:?}");
        assert!((alpha[1] - 2.0).abs() < 1e-6, "{alpha:?}");
    }

    #[test]
    fn active_sum_constraint_and_zero_lower_bound() {
        // G = I, delta = (1, 3), C1 = 1: a = (0, 1) with sum multiplier 2, so a0's bound is
        // strictly active (reduced cost -1; a degenerate example would only converge to ~1e-5).
        let alpha = solve_cutting_plane_dual(&[1.0, 0.0, 0.0, 1.0], &[1.0, 3.0], 1.0).unwrap();
        assert!(alpha[0].abs() < 1e-6, "{alpha:?}");
        assert!((alpha[1] - 1.0).abs() < 1e-6, "{alpha:?}");
        // G = I, delta = (2, 2.5), C1 = 2: the sum binds, a = (0.75, 1.25).
        let alpha = solve_cutting_plane_dual(&[1.0, 0.0, 0.0, 1.0], &[2.0, 2.5], 2.0).unwrap();
        assert!((alpha[0] - 0.75).abs() < 1e-6, "{alpha:?}");
        assert!((alpha[1] - 1.25).abs() < 1e-6, "{alpha:?}");
    }

    #[test]
    fn coupled_hessian_with_known_optimum() {
        // G = [[2, 1], [1, 2]], delta = (3, 3), large C1: solve G a = delta -> a = (1, 1).
        let alpha = solve_cutting_plane_dual(&[2.0, 1.0, 1.0, 2.0], &[3.0, 3.0], 1e3).unwrap();
        assert!((alpha[0] - 1.0).abs() < 1e-5, "{alpha:?}");
        assert!((alpha[1] - 1.0).abs() < 1e-5, "{alpha:?}");
    }

    /// Seeded random PSD problems, some with rank-deficient G: the warm pairwise solver and
    /// Clarabel must agree on the dual objective.
    #[test]
    fn pairwise_solver_matches_clarabel() {
        let mut state = 17u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut converged = 0;
        for case in 0..30 {
            let m = 2 + case % 25;
            let r = if case % 3 == 0 { 1 + m / 3 } else { m + 2 };
            let u: Vec<f64> = (0..m * r).map(|_| next() - 0.3).collect();
            let mut gram = vec![0.0; m * m];
            for a in 0..m {
                for b in 0..m {
                    gram[a * m + b] = (0..r).map(|t| u[a * r + t] * u[b * r + t]).sum::<f64>();
                }
            }
            let offsets: Vec<f64> = (0..m).map(|_| next()).collect();
            let c1 = [0.1, 1.0, 50.0, 1e4][case % 4];
            let dual = |alpha: &[f64]| {
                let mut quad = 0.0;
                for a in 0..m {
                    for b in 0..m {
                        quad += alpha[a] * gram[a * m + b] * alpha[b];
                    }
                }
                alpha.iter().zip(&offsets).map(|(a, d)| a * d).sum::<f64>() - 0.5 * quad
            };
            let reference = solve_cutting_plane_dual(&gram, &offsets, c1).unwrap();
            let warm: Vec<f64> = (0..m / 2).map(|_| next() * c1 / m as f64).collect();
            for start in [&[][..], &warm[..]] {
                converged += usize::from(pairwise(&gram, &offsets, c1, start).is_some());
                let alpha = solve_cutting_plane_dual_warm(&gram, &offsets, c1, start).unwrap();
                assert!(alpha.iter().all(|&a| a >= 0.0));
                assert!(alpha.iter().sum::<f64>() <= c1 * (1.0 + 1e-12));
                let (ours, theirs) = (dual(&alpha), dual(&reference));
                assert!(
                    ours >= theirs - 1e-6 * theirs.abs().max(1.0),
                    "case {case}: pairwise {ours} vs Clarabel {theirs}"
                );
            }
        }
        // The fallback is for hard cases, not the rule.
        assert!(
            converged >= 40,
            "pairwise converged in {converged} of 60 solves"
        );
    }

    #[test]
    fn shape_mismatch_is_an_error() {
        assert!(solve_cutting_plane_dual_warm(&[1.0], &[1.0, 2.0], 1.0, &[]).is_err());
        assert!(solve_cutting_plane_dual(&[1.0], &[1.0, 2.0], 1.0).is_err());
    }
}
