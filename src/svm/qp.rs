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

    #[test]
    fn shape_mismatch_is_an_error() {
        assert!(solve_cutting_plane_dual(&[1.0], &[1.0, 2.0], 1.0).is_err());
    }
}
