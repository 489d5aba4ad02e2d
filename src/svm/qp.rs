//! The reduced dual QP over the working set of cutting planes: an exact, warm-started
//! active-set solver, with Clarabel as the fallback (and the reference the tests check it against).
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

use super::kernel::{backward_solve, forward_solve};
use super::SvmError;

/// Solves the cutting-plane dual, warm-started from `warm` (the previous alpha, 0 for new planes;
/// any length, missing entries count as 0).
///
/// With a slack entry (zero row in G, delta = 0) the scaled problem is a QP over the simplex
/// {x >= 0, sum x = 1}, solved exactly by a primal active-set method (see [`active_set`]).
/// Between cutting-plane iterations the optimum barely moves, so the warm start's support is
/// nearly the answer and a solve costs a factorisation of the active planes plus a few pivots.
/// Should the active-set method give up (a cycling guard or a numerically dependent support),
/// Clarabel's interior point method decides.
pub fn solve_cutting_plane_dual_warm(
    gram: &[f64],
    offsets: &[f64],
    c1: f64,
    warm: &[f64],
) -> Result<Vec<f64>, SvmError> {
    solve_reporting_fallback(gram, offsets, c1, warm).map(|(alpha, _)| alpha)
}

/// [`solve_cutting_plane_dual_warm`], also saying whether the active-set solver gave up and
/// Clarabel decided (CPSP counts these in its report).
pub(crate) fn solve_reporting_fallback(
    gram: &[f64],
    offsets: &[f64],
    c1: f64,
    warm: &[f64],
) -> Result<(Vec<f64>, bool), SvmError> {
    let m = offsets.len();
    if gram.len() != m * m {
        return Err(SvmError::QpFailed(format!(
            "Gram matrix has {} entries for {m} planes",
            gram.len()
        )));
    }
    if m == 0 {
        return Ok((Vec::new(), false));
    }
    if !(c1.is_finite() && c1 > 0.0) || gram.iter().chain(offsets).any(|v| !v.is_finite()) {
        return Err(SvmError::QpFailed(
            "non-finite or non-positive input".into(),
        ));
    }
    if let Some(alpha) = active_set(gram, offsets, c1, warm) {
        return Ok((alpha, false));
    }
    Ok((solve_cutting_plane_dual(gram, offsets, c1)?, true))
}

/// Largest scaled pivot (relative to its diagonal entry) treated as a linearly dependent plane.
const DEPENDENT_PIVOT: f64 = 1e-12;
/// KKT tolerance of the active-set solver on the scaled gradient (units of delta).
const ACTIVE_SET_TOL: f64 = 1e-10;
/// Pivots of the active-set solver per plane before it gives up (cycling guard).
const ACTIVE_SET_PIVOTS_PER_PLANE: usize = 20;

/// Variables of the scaled problem: planes 0..m and the slack of sum x <= 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Var {
    Plane(usize),
    Slack,
}

/// Primal active-set method on the simplex {x >= 0 (planes and slack), sum x = 1}.
///
/// Invariant: x is stationary on its support S (the gradient g = Qx - delta is the same value mu
/// on every member of S; mu = 0 while the slack is in S, whose gradient is 0), and zero outside.
/// Each pivot moves the most attractive outsider e in along the direction that keeps S
/// stationary, with an exact line search; when a member of S reaches 0 first it leaves S and e
/// keeps moving in. Both steps solve with a Cholesky factor M of the members' block: Q_SS while
/// the slack is in S, Q_SS + zeta 11^T (the same objective on sum x_S = 1, but positive definite
/// whenever the bordered KKT system is nonsingular) while the sum constraint binds. New members
/// append a row to M; leavers and mode switches refactor (rare, O(s^3)). Exact up to rounding,
/// and the pivot count does not grow with the conditioning of G as first-order steps' does.
fn active_set(gram: &[f64], offsets: &[f64], c1: f64, warm: &[f64]) -> Option<Vec<f64>> {
    let m = offsets.len();
    let q = |i: usize, j: usize| c1 * gram[i * m + j];
    let zeta = (0..m).map(|i| q(i, i)).fold(0.0f64, f64::max).max(1e-300);
    let mut state = ActiveSet {
        m,
        gram,
        c1,
        zeta,
        members: Vec::new(),
        slack_in: true,
        chol: Vec::new(),
    };
    let mut x = vec![0.0; m];
    let mut slack = 1.0;
    // Warm start: the previous support, settled onto the stationary point of a subset of it.
    let mut warm_x: Vec<f64> = (0..m)
        .map(|i| (warm.get(i).copied().unwrap_or(0.0) / c1).max(0.0))
        .collect();
    let total: f64 = warm_x.iter().sum();
    if total > 0.0 {
        if total >= 1.0 {
            warm_x.iter_mut().for_each(|v| *v /= total);
        }
        state.members = (0..m).filter(|&i| warm_x[i] > 0.0).collect();
        state.slack_in = total < 1.0;
        if state.refactor() && state.settle(offsets, &mut warm_x) {
            x = warm_x;
            slack = if state.slack_in {
                (1.0 - x.iter().sum::<f64>()).max(0.0)
            } else {
                0.0
            };
        } else {
            state.members.clear();
            state.slack_in = true;
            state.chol.clear();
        }
    }
    let grad_of = |x: &[f64], members: &[usize]| -> Vec<f64> {
        (0..m)
            .map(|i| members.iter().map(|&l| q(i, l) * x[l]).sum::<f64>() - offsets[i])
            .collect()
    };
    let mut g = grad_of(&x, &state.members);
    let mut entering: Option<Var> = None;
    let max_pivots = ACTIVE_SET_PIVOTS_PER_PLANE * (m + 1) + 100;
    for _ in 0..max_pivots {
        let mu = state.mu(&g);
        let e = match entering {
            Some(e) => e,
            None => {
                // The most attractive outsider; the slack's gradient is 0.
                let mut best = (-ACTIVE_SET_TOL, None);
                for (i, &gi) in g.iter().enumerate() {
                    if !state.members.contains(&i) && gi - mu < best.0 {
                        best = (gi - mu, Some(Var::Plane(i)));
                    }
                }
                if !state.slack_in && -mu < best.0 {
                    best = (-mu, Some(Var::Slack));
                }
                match best.1 {
                    Some(e) => e,
                    None => return Some(x.iter().map(|v| v * c1).collect()),
                }
            }
        };
        // Direction p: +1 on e, p_S keeping S stationary, p_slack keeping sum x = 1.
        let p_s = state.direction(e)?;
        let p_slack = if state.slack_in {
            -(1.0 + p_s.iter().sum::<f64>())
        } else {
            0.0
        };
        // Q p over all planes, then the line search along p.
        let mut qp = vec![0.0; m];
        for (&l, &pl) in state.members.iter().zip(&p_s) {
            for (i, v) in qp.iter_mut().enumerate() {
                *v += q(i, l) * pl;
            }
        }
        if let Var::Plane(j) = e {
            for (i, v) in qp.iter_mut().enumerate() {
                *v += q(i, j);
            }
        }
        let mut slope = state
            .members
            .iter()
            .zip(&p_s)
            .map(|(&l, &pl)| g[l] * pl)
            .sum::<f64>();
        let mut curvature = state
            .members
            .iter()
            .zip(&p_s)
            .map(|(&l, &pl)| qp[l] * pl)
            .sum::<f64>();
        if let Var::Plane(j) = e {
            slope += g[j];
            curvature += qp[j];
        }
        if slope >= 0.0 && entering.is_none() {
            // Rounding left nothing to gain.
            return Some(x.iter().map(|v| v * c1).collect());
        }
        let newton = if slope >= 0.0 {
            0.0
        } else if curvature > 0.0 {
            -slope / curvature
        } else {
            f64::INFINITY
        };
        let mut step = newton;
        let mut blocker: Option<Var> = None;
        for (&l, &pl) in state.members.iter().zip(&p_s) {
            if pl < 0.0 && x[l] / -pl < step {
                step = x[l] / -pl;
                blocker = Some(Var::Plane(l));
            }
        }
        if state.slack_in && p_slack < 0.0 && slack / -p_slack < step {
            step = slack / -p_slack;
            blocker = Some(Var::Slack);
        }
        if !step.is_finite() {
            return None;
        }
        for (&l, &pl) in state.members.iter().zip(&p_s) {
            x[l] = (x[l] + step * pl).max(0.0);
        }
        match e {
            Var::Plane(j) => x[j] += step,
            Var::Slack => slack += step,
        }
        if state.slack_in {
            slack = (slack + step * p_slack).max(0.0);
        }
        for (gi, qi) in g.iter_mut().zip(&qp) {
            *gi += step * qi;
        }
        match blocker {
            None => {
                entering = None;
                if !state.admit(e) {
                    return None;
                }
            }
            Some(b) => {
                entering = Some(e);
                match b {
                    Var::Plane(l) => {
                        x[l] = 0.0;
                        state.members.retain(|&i| i != l);
                    }
                    Var::Slack => {
                        slack = 0.0;
                        state.slack_in = false;
                    }
                }
                if !state.slack_in && state.members.is_empty() {
                    // e alone carries the whole mass: stationary on {e} by itself.
                    state.chol.clear();
                    if !state.admit(e) {
                        return None;
                    }
                    entering = None;
                } else if !state.refactor() {
                    return None;
                }
            }
        }
        if entering.is_none() {
            // Back on a stationary point: re-solve it exactly so rounding does not accumulate.
            let mut refined = x.clone();
            if state.settle(offsets, &mut refined) {
                x = refined;
                slack = if state.slack_in {
                    (1.0 - x.iter().sum::<f64>()).max(0.0)
                } else {
                    0.0
                };
            }
            g = grad_of(&x, &state.members);
        }
    }
    None
}

struct ActiveSet<'a> {
    m: usize,
    gram: &'a [f64],
    c1: f64,
    zeta: f64,
    /// Planes in S, in the order of the rows of `chol`.
    members: Vec<usize>,
    /// Whether the slack is in S (the sum constraint does not bind).
    slack_in: bool,
    /// Row-stored lower-triangular factor of M (see [`active_set`]).
    chol: Vec<Vec<f64>>,
}

impl ActiveSet<'_> {
    fn mat(&self, i: usize, j: usize) -> f64 {
        let z = if self.slack_in { 0.0 } else { self.zeta };
        self.c1 * self.gram[i * self.m + j] + z
    }

    /// The common gradient on S.
    fn mu(&self, g: &[f64]) -> f64 {
        if self.slack_in || self.members.is_empty() {
            0.0
        } else {
            self.members.iter().map(|&l| g[l]).sum::<f64>() / self.members.len() as f64
        }
    }

    /// Appends plane `row` to the factor; false if it is (numerically) dependent on S.
    fn append(&mut self, row: usize) -> bool {
        let b: Vec<f64> = self.members.iter().map(|&l| self.mat(l, row)).collect();
        let mut l = forward_solve(&self.chol, &b);
        let diag2 = self.mat(row, row) - l.iter().map(|v| v * v).sum::<f64>();
        if diag2.is_nan() || diag2 <= DEPENDENT_PIVOT * self.mat(row, row).abs() {
            return false;
        }
        l.push(diag2.sqrt());
        self.chol.push(l);
        self.members.push(row);
        true
    }

    fn refactor(&mut self) -> bool {
        let members = std::mem::take(&mut self.members);
        self.chol.clear();
        members.into_iter().all(|row| self.append(row))
    }

    /// Adds e to S after its Newton step.
    fn admit(&mut self, e: Var) -> bool {
        match e {
            Var::Plane(j) => self.append(j),
            Var::Slack => {
                self.slack_in = true;
                self.refactor()
            }
        }
    }

    fn solve(&self, b: &[f64]) -> Vec<f64> {
        backward_solve(&self.chol, &forward_solve(&self.chol, b))
    }

    /// p_S for entering e (p_e = 1), such that Q p is uniform on S and, while the sum binds,
    /// 1^T p = 0 (entering plane) or sum p_S = -1 (entering slack).
    fn direction(&self, e: Var) -> Option<Vec<f64>> {
        let s = self.members.len();
        if s == 0 {
            return Some(Vec::new());
        }
        let b: Vec<f64> = match e {
            Var::Plane(j) => self.members.iter().map(|&l| self.mat(l, j)).collect(),
            Var::Slack => vec![0.0; s],
        };
        if self.slack_in {
            return Some(self.solve(&b).into_iter().map(|v| -v).collect());
        }
        let ones = self.solve(&vec![1.0; s]);
        let denom: f64 = ones.iter().sum();
        if denom.is_nan() || denom <= 0.0 {
            return None;
        }
        let mb = self.solve(&b);
        Some(match e {
            // M p_S + b = tau 1 with sum p_S = -1.
            Var::Plane(_) => {
                let tau = (mb.iter().sum::<f64>() - 1.0) / denom;
                mb.iter().zip(&ones).map(|(v, o)| tau * o - v).collect()
            }
            Var::Slack => ones.iter().map(|o| -o / denom).collect(),
        })
    }

    /// Moves `x` (feasible, zero outside S) to the stationary point of S, dropping members that
    /// block on the way; false if a factorisation failed.
    fn settle(&mut self, offsets: &[f64], x: &mut [f64]) -> bool {
        loop {
            let s = self.members.len();
            if s == 0 {
                return self.slack_in;
            }
            let d: Vec<f64> = self.members.iter().map(|&l| offsets[l]).collect();
            let target = if self.slack_in {
                self.solve(&d)
            } else {
                let ones = self.solve(&vec![1.0; s]);
                let md = self.solve(&d);
                let denom: f64 = ones.iter().sum();
                if denom.is_nan() || denom <= 0.0 {
                    return false;
                }
                let nu = (1.0 - md.iter().sum::<f64>()) / denom;
                md.iter().zip(&ones).map(|(v, o)| v + nu * o).collect()
            };
            let slack_now = 1.0 - self.members.iter().map(|&l| x[l]).sum::<f64>();
            let slack_target = 1.0 - target.iter().sum::<f64>();
            let mut step = 1.0;
            let mut blocker: Option<Var> = None;
            for (&l, &t) in self.members.iter().zip(&target) {
                if t < 0.0 {
                    let r = x[l] / (x[l] - t);
                    if r < step {
                        step = r;
                        blocker = Some(Var::Plane(l));
                    }
                }
            }
            if self.slack_in && slack_target < 0.0 {
                let r = slack_now.max(0.0) / (slack_now.max(0.0) - slack_target);
                if r < step {
                    step = r;
                    blocker = Some(Var::Slack);
                }
            }
            for (&l, &t) in self.members.iter().zip(&target) {
                x[l] = (x[l] + step * (t - x[l])).max(0.0);
            }
            match blocker {
                None => return true,
                Some(Var::Plane(l)) => {
                    x[l] = 0.0;
                    self.members.retain(|&i| i != l);
                }
                Some(Var::Slack) => self.slack_in = false,
            }
            if !self.slack_in && self.members.is_empty() {
                return false;
            }
            if !self.refactor() {
                return false;
            }
        }
    }
}

/// Solves the cutting-plane dual. `gram` is m x m row-major (symmetric; only the upper triangle is
/// read), `offsets` are the planes' delta_t, `c1` the 1-slack C. Returns alpha (>= 0, sum <= c1).
pub fn solve_cutting_plane_dual(
    gram: &[f64],
    offsets: &[f64],
    c1: f64,
) -> Result<Vec<f64>, SvmError> {
    clarabel_dual(gram, offsets, c1, None).map(|(alpha, _)| alpha)
}

/// Clarabel on the scaled problem; `tol` overrides its gap and feasibility tolerances (1e-8 by
/// default), which the tests tighten to check the active-set solver to 1e-8.
fn clarabel_dual(
    gram: &[f64],
    offsets: &[f64],
    c1: f64,
    tol: Option<f64>,
) -> Result<(Vec<f64>, SolverStatus), SvmError> {
    let m = offsets.len();
    if gram.len() != m * m {
        return Err(SvmError::QpFailed(format!(
            "Gram matrix has {} entries for {m} planes",
            gram.len()
        )));
    }
    if m == 0 {
        return Ok((Vec::new(), SolverStatus::Solved));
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
    let mut builder = DefaultSettingsBuilder::default();
    builder.verbose(false).presolve_enable(false).max_iter(200);
    if let Some(tol) = tol {
        builder.tol_gap_abs(tol).tol_gap_rel(tol).tol_feas(tol);
    }
    let settings = builder
        .build()
        .map_err(|e| SvmError::QpFailed(e.to_string()))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| SvmError::QpFailed(e.to_string()))?;
    solver.solve();
    let status = solver.solution.status;
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        status => return Err(SvmError::QpFailed(format!("Clarabel status {status:?}"))),
    }
    // Interior-point iterates are strictly feasible up to tolerance; clip tiny negatives.
    let alpha = solver.solution.x.iter().map(|a| a.max(0.0) * c1).collect();
    Ok((alpha, status))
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

    /// Seeded random PSD problem: G = U^T U with U r x m (rank-deficient when r < m), shifted
    /// so that planes are correlated like real cutting planes.
    fn random_problem(next: &mut impl FnMut() -> f64, m: usize, r: usize) -> (Vec<f64>, Vec<f64>) {
        let u: Vec<f64> = (0..m * r).map(|_| next() - 0.3).collect();
        let mut gram = vec![0.0; m * m];
        for a in 0..m {
            for b in 0..m {
                gram[a * m + b] = (0..r).map(|t| u[a * r + t] * u[b * r + t]).sum::<f64>();
            }
        }
        let offsets: Vec<f64> = (0..m).map(|_| next()).collect();
        (gram, offsets)
    }

    fn dual_objective(gram: &[f64], offsets: &[f64], alpha: &[f64]) -> f64 {
        let m = offsets.len();
        let mut quad = 0.0;
        for a in 0..m {
            for b in 0..m {
                quad += alpha[a] * gram[a * m + b] * alpha[b];
            }
        }
        alpha.iter().zip(offsets).map(|(a, d)| a * d).sum::<f64>() - 0.5 * quad
    }

    /// The active-set solver against Clarabel on seeded random instances (full rank and
    /// rank-deficient Gram matrices, the sum constraint binding or not, cold and warm starts):
    /// it must always finish, satisfy the KKT conditions and reach Clarabel's objective to 1e-8.
    #[test]
    fn active_set_matches_clarabel_to_1e8() {
        let mut state = 5u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut binding, mut solved) = (0, 0);
        for case in 0..120 {
            let m = 1 + case % 40;
            let r = if case % 3 == 0 { 1 + m / 3 } else { m + 3 };
            let (gram, offsets) = random_problem(&mut next, m, r);
            let c1 = [0.1, 1.0, 50.0, 1e4, 4.5e6][case % 5];
            let (reference, status) = clarabel_dual(&gram, &offsets, c1, Some(1e-10)).unwrap();
            solved += usize::from(status == SolverStatus::Solved);
            let theirs = dual_objective(&gram, &offsets, &reference);
            let warm: Vec<f64> = (0..m).map(|_| next() * 2.0 * c1 / m as f64).collect();
            for start in [&[][..], &warm[..], &reference[..]] {
                let alpha = active_set(&gram, &offsets, c1, start)
                    .unwrap_or_else(|| panic!("case {case}: active set gave up"));
                assert!(alpha.iter().all(|&a| a >= 0.0), "case {case}: {alpha:?}");
                let sum: f64 = alpha.iter().sum();
                assert!(sum <= c1 * (1.0 + 1e-12), "case {case}: sum {sum} > {c1}");
                // KKT: gradient of the dual, offsets - G alpha, equal (= nu) on the support,
                // at most nu elsewhere, nu = 0 unless the sum binds.
                let grad: Vec<f64> = (0..m)
                    .map(|a| offsets[a] - (0..m).map(|b| gram[a * m + b] * alpha[b]).sum::<f64>())
                    .collect();
                let nu = if sum < c1 * (1.0 - 1e-9) {
                    0.0
                } else {
                    binding += 1;
                    (0..m)
                        .filter(|&a| alpha[a] > 0.0)
                        .map(|a| grad[a])
                        .fold(f64::NEG_INFINITY, f64::max)
                };
                for a in 0..m {
                    assert!(
                        grad[a] <= nu + 1e-8,
                        "case {case}: plane {a} {} > {nu}",
                        grad[a]
                    );
                    if alpha[a] > 1e-9 * c1 {
                        assert!((grad[a] - nu).abs() <= 1e-8, "case {case}: plane {a}");
                    }
                }
                // Compared in the scaled problem's units (objective / C1, an average hinge
                // loss: CPSP's epsilon is 1e-3 in them), where both solvers' tolerances live:
                // never worse than Clarabel, and equal to 1e-8 where Clarabel reached its
                // tolerance (it stops at `AlmostSolved` on some rank-deficient, large-C1 cases,
                // where the KKT check above is what certifies the active-set answer).
                let ours = dual_objective(&gram, &offsets, &alpha) / c1;
                let theirs = theirs / c1;
                assert!(
                    ours >= theirs - 1e-12,
                    "case {case}: active set {ours} below Clarabel {theirs}"
                );
                if status == SolverStatus::Solved {
                    assert!(
                        ours - theirs <= 1e-8,
                        "case {case}: active set {ours} vs Clarabel {theirs}"
                    );
                }
            }
        }
        assert!(
            binding > 30,
            "only {binding} solves had the sum constraint binding"
        );
        assert!(solved > 90, "Clarabel solved only {solved} of 120 to 1e-10");
    }

    #[test]
    fn shape_mismatch_is_an_error() {
        assert!(solve_cutting_plane_dual_warm(&[1.0], &[1.0, 2.0], 1.0, &[]).is_err());
        assert!(solve_cutting_plane_dual(&[1.0], &[1.0, 2.0], 1.0).is_err());
    }
}
