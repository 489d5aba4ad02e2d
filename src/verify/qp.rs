//! A small dense QP solver for the controller's per-cycle problem:
//! `min 1/2 x^T H x + c^T x  s.t.  a_i^T x >= b_i` with `H` symmetric positive definite.
//!
//! Goldfarb and Idnani's dual active-set method (Math. Programming 27, 1983), in the
//! numerically stable form with `J = L^-T Q` and the upper-triangular `R` kept up to date
//! by Givens rotations. Why this method: the controller's QP has 15 variables and about
//! 30 constraints (joint-velocity boxes and one Gamma row per arm pair), only a few of
//! them active; the dual method starts from the unconstrained minimum and adds violated
//! constraints one at a time, so a cycle costs one Cholesky factorisation and a handful
//! of O(n^2) steps — a few microseconds, where Clarabel's interior point method needs
//! about two orders of magnitude more (tests compare the two on random QPs).
//!
//! Nothing allocates after [`DenseQp::new`]: every buffer is sized for `n` variables and
//! up to `m` constraints.

/// Why a QP could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// `H` is not (numerically) positive definite.
    #[error("QP: the Hessian is not positive definite (pivot {pivot} is {value:e})")]
    NotPositiveDefinite { pivot: usize, value: f64 },
    /// No point satisfies every constraint.
    #[error("QP: the constraints are infeasible (constraint {constraint} cannot be met)")]
    Infeasible { constraint: usize },
    /// Inputs of the wrong size or with non-finite values.
    #[error("QP: {0}")]
    Input(String),
    /// The iteration limit was hit (cycling on a degenerate problem).
    #[error("QP: no solution after {0} iterations")]
    IterationLimit(usize),
}

/// The solution of one [`DenseQp::solve`] call (the point itself is in [`DenseQp::x`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpStats {
    /// `1/2 x^T H x + c^T x` at the solution.
    pub objective: f64,
    /// Constraints active at the solution.
    pub active: usize,
    /// Constraints added or dropped on the way.
    pub iterations: usize,
}

/// Workspace of the Goldfarb–Idnani solver for `n` variables and up to `m` constraints.
#[derive(Debug, Clone)]
pub struct DenseQp {
    n: usize,
    m: usize,
    /// `J`, n x n row-major: starts as `L^-T`, its first `q` columns span the normals of
    /// the active constraints.
    j: Vec<f64>,
    /// `R`, n x n row-major, upper triangular in its leading q x q block.
    r: Vec<f64>,
    x: Vec<f64>,
    /// Multipliers of the active set (plus one for the constraint being added).
    u: Vec<f64>,
    active: Vec<usize>,
    is_active: Vec<bool>,
    d: Vec<f64>,
    z: Vec<f64>,
    rr: Vec<f64>,
    slack: Vec<f64>,
    /// Lengths of the constraint normals of the current problem.
    norms: Vec<f64>,
    chol: Vec<f64>,
}

/// Relative size below which a step direction or a pivot counts as zero.
const EPS: f64 = 1e-13;

impl DenseQp {
    pub fn new(n: usize, m: usize) -> Self {
        DenseQp {
            n,
            m,
            j: vec![0.0; n * n],
            r: vec![0.0; n * n],
            x: vec![0.0; n],
            u: vec![0.0; n + 1],
            active: Vec::with_capacity(n),
            is_active: vec![false; m],
            d: vec![0.0; n],
            z: vec![0.0; n],
            rr: vec![0.0; n],
            slack: vec![0.0; m],
            norms: vec![0.0; m],
            chol: vec![0.0; n * n],
        }
    }

    pub fn variables(&self) -> usize {
        self.n
    }

    pub fn max_constraints(&self) -> usize {
        self.m
    }

    /// The minimiser of the last successful [`DenseQp::solve`].
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// Indices of the constraints active at the last solution.
    pub fn active_set(&self) -> &[usize] {
        &self.active
    }

    /// Multipliers of [`DenseQp::active_set`], in the same order (all >= 0).
    pub fn multipliers(&self) -> &[f64] {
        &self.u[..self.active.len()]
    }

    /// Solves the QP. `h` is n x n row-major (symmetric; the lower triangle is read),
    /// `c` has n values, `a` is `k x n` row-major with one constraint `a_i^T x >= b_i`
    /// per row, `b` has `k <= m` values.
    pub fn solve(
        &mut self,
        h: &[f64],
        c: &[f64],
        a: &[f64],
        b: &[f64],
    ) -> Result<QpStats, QpError> {
        let n = self.n;
        let k = b.len();
        if h.len() != n * n || c.len() != n || a.len() != k * n || k > self.m {
            return Err(QpError::Input(format!(
                "expected H {n}x{n}, c {n}, A kx{n} with k <= {}, got {}, {}, {} values for k = {k}",
                self.m,
                h.len(),
                c.len(),
                a.len()
            )));
        }
        if h.iter().chain(c).chain(a).chain(b).any(|v| !v.is_finite()) {
            return Err(QpError::Input("a value is not finite".into()));
        }
        self.factor(h)?;
        // x = -H^-1 c = -J J^T c.
        for i in 0..n {
            self.d[i] = (0..n).map(|r| self.j[r * n + i] * c[r]).sum();
        }
        for i in 0..n {
            self.x[i] = -(0..n)
                .map(|col| self.j[i * n + col] * self.d[col])
                .sum::<f64>();
        }
        let mut objective = 0.5 * dot(c, &self.x);
        self.active.clear();
        self.is_active[..k].iter_mut().for_each(|v| *v = false);
        let row = |i: usize| &a[i * n..(i + 1) * n];
        for i in 0..k {
            self.norms[i] = dot(row(i), row(i)).sqrt().max(f64::MIN_POSITIVE);
        }
        let max_iterations = 10 * (n + k) + 10;
        let mut iterations = 0;
        loop {
            // Step 1: the most violated constraint (scaled by its normal's length).
            let mut worst = None;
            let mut worst_value = 0.0;
            let x_scale = EPS * (1.0 + norm_inf(&self.x));
            for (i, &bi) in b.iter().enumerate() {
                if self.is_active[i] {
                    continue;
                }
                let s = dot(row(i), &self.x) - bi;
                self.slack[i] = s;
                let tol = 1e-12 * (1.0 + bi.abs()) + x_scale * self.norms[i];
                if s < -tol && s / self.norms[i] < worst_value {
                    worst_value = s / self.norms[i];
                    worst = Some(i);
                }
            }
            let Some(p) = worst else {
                return Ok(QpStats {
                    objective,
                    active: self.active.len(),
                    iterations,
                });
            };
            let np = row(p);
            let mut sp = self.slack[p];
            self.u[self.active.len()] = 0.0;
            // Step 2: move towards satisfying constraint p.
            loop {
                iterations += 1;
                if iterations > max_iterations {
                    return Err(QpError::IterationLimit(iterations));
                }
                let q = self.active.len();
                // d = J^T np, z = J2 d2 (primal direction), r = R^-1 d1 (dual direction).
                for col in 0..n {
                    self.d[col] = (0..n).map(|r| self.j[r * n + col] * np[r]).sum();
                }
                for i in 0..n {
                    self.z[i] = (q..n).map(|col| self.j[i * n + col] * self.d[col]).sum();
                }
                for i in (0..q).rev() {
                    let mut v = self.d[i];
                    for l in i + 1..q {
                        v -= self.r[i * n + l] * self.rr[l];
                    }
                    self.rr[i] = v / self.r[i * n + i];
                }
                // Partial (dual) step: the first active multiplier to reach zero.
                let mut t1 = f64::INFINITY;
                let mut drop_at = None;
                for l in 0..q {
                    if self.rr[l] > 0.0 {
                        let t = self.u[l] / self.rr[l];
                        if t < t1 {
                            t1 = t;
                            drop_at = Some(l);
                        }
                    }
                }
                // Full (primal) step: the length that makes constraint p active.
                let zn = dot(&self.z, np);
                let znorm = norm_inf(&self.z);
                let t2 = if znorm > EPS * (1.0 + norm_inf(np)) && zn > 0.0 {
                    -sp / zn
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    return Err(QpError::Infeasible { constraint: p });
                }
                if !t2.is_finite() {
                    // Only the multipliers move; drop the blocking constraint.
                    for l in 0..q {
                        self.u[l] -= t * self.rr[l];
                    }
                    self.u[q] += t;
                    self.drop_constraint(drop_at.expect("t1 finite"));
                    continue;
                }
                for i in 0..n {
                    self.x[i] += t * self.z[i];
                }
                objective += t * zn * (0.5 * t + self.u[q]);
                for l in 0..q {
                    self.u[l] -= t * self.rr[l];
                }
                self.u[q] += t;
                if t2 <= t1 {
                    // Full step: p joins the active set.
                    if !self.add_constraint(p) {
                        // Dependent on the active normals although z != 0: numerically
                        // degenerate; treat as infeasible rather than loop.
                        return Err(QpError::Infeasible { constraint: p });
                    }
                    break;
                }
                self.drop_constraint(drop_at.expect("t1 finite"));
                sp = dot(np, &self.x) - b[p];
            }
        }
    }

    /// Cholesky `H = L L^T` and `J = L^-T`.
    fn factor(&mut self, h: &[f64]) -> Result<(), QpError> {
        let n = self.n;
        let l = &mut self.chol;
        l.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..n {
            for jj in 0..=i {
                let mut s = h[i * n + jj];
                for kk in 0..jj {
                    s -= l[i * n + kk] * l[jj * n + kk];
                }
                if i == jj {
                    // NaN fails too.
                    if s.is_nan() || s <= EPS * h[i * n + i].abs().max(1e-300) {
                        return Err(QpError::NotPositiveDefinite { pivot: i, value: s });
                    }
                    l[i * n + i] = s.sqrt();
                } else {
                    l[i * n + jj] = s / l[jj * n + jj];
                }
            }
        }
        // J = L^-T is upper triangular: solve L^T J = I column by column.
        let j = &mut self.j;
        j.iter_mut().for_each(|v| *v = 0.0);
        for col in 0..n {
            for row in (0..=col).rev() {
                let mut s = if row == col { 1.0 } else { 0.0 };
                for kk in row + 1..=col {
                    // (L^T)[row][kk] = L[kk][row]
                    s -= l[kk * n + row] * j[kk * n + col];
                }
                j[row * n + col] = s / l[row * n + row];
            }
        }
        Ok(())
    }

    /// Appends constraint `p` (its `d = J^T n_p` is in `self.d`): rotates `d`'s tail
    /// into its entry `q` and the same columns of `J`, then writes `d[..=q]` as column
    /// `q` of `R`. False when the new normal depends on the active ones.
    fn add_constraint(&mut self, p: usize) -> bool {
        let n = self.n;
        let q = self.active.len();
        for jj in (q + 1..n).rev() {
            let (cc, ss) = (self.d[jj - 1], self.d[jj]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            self.d[jj] = 0.0;
            let (mut cc, mut ss) = (cc / h, ss / h);
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                self.d[jj - 1] = -h;
            } else {
                self.d[jj - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            for row in 0..n {
                let t1 = self.j[row * n + jj - 1];
                let t2 = self.j[row * n + jj];
                let a = t1 * cc + t2 * ss;
                self.j[row * n + jj - 1] = a;
                self.j[row * n + jj] = xny * (t1 + a) - t2;
            }
        }
        let norm = self.d[..=q].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if self.d[q].abs() <= EPS * norm.max(1.0) {
            return false;
        }
        for i in 0..=q {
            self.r[i * n + q] = self.d[i];
        }
        self.active.push(p);
        self.is_active[p] = true;
        true
    }

    /// Removes the `l`-th active constraint: deletes column `l` of `R` and restores its
    /// triangular form by Givens rotations, applied to the same columns of `J`.
    fn drop_constraint(&mut self, l: usize) {
        let n = self.n;
        let q = self.active.len();
        let removed = self.active.remove(l);
        self.is_active[removed] = false;
        // Multipliers: remove entry l, keeping the trailing one of the constraint being
        // added (index q) in place at q - 1.
        for i in l..q {
            self.u[i] = self.u[i + 1];
        }
        for col in l..q - 1 {
            for row in 0..n {
                self.r[row * n + col] = self.r[row * n + col + 1];
            }
        }
        for row in 0..n {
            self.r[row * n + q - 1] = 0.0;
        }
        let q = q - 1;
        for jj in l..q {
            let (cc, ss) = (self.r[jj * n + jj], self.r[(jj + 1) * n + jj]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            let (mut cc, mut ss) = (cc / h, ss / h);
            self.r[(jj + 1) * n + jj] = 0.0;
            if cc < 0.0 {
                self.r[jj * n + jj] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[jj * n + jj] = h;
            }
            let xny = ss / (1.0 + cc);
            for col in jj + 1..q {
                let t1 = self.r[jj * n + col];
                let t2 = self.r[(jj + 1) * n + col];
                let a = t1 * cc + t2 * ss;
                self.r[jj * n + col] = a;
                self.r[(jj + 1) * n + col] = xny * (t1 + a) - t2;
            }
            for row in 0..n {
                let t1 = self.j[row * n + jj];
                let t2 = self.j[row * n + jj + 1];
                let a = t1 * cc + t2 * ss;
                self.j[row * n + jj] = a;
                self.j[row * n + jj + 1] = xny * (a + t1) - t2;
            }
        }
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
fn norm_inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    };
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The same QP through Clarabel (`-A x + s = -b`, `s >= 0`), tight tolerances.
    fn clarabel(n: usize, h: &[f64], c: &[f64], a: &[f64], b: &[f64]) -> Vec<f64> {
        let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
        for col in 0..n {
            for row in 0..=col {
                rowval.push(row);
                nzval.push(h[row * n + col]);
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nzval);
        let k = b.len();
        let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
        for col in 0..n {
            for row in 0..k {
                if a[row * n + col] != 0.0 {
                    rowval.push(row);
                    nzval.push(-a[row * n + col]);
                }
            }
            colptr.push(rowval.len());
        }
        let am = CscMatrix::new(k, n, colptr, rowval, nzval);
        let bb: Vec<f64> = b.iter().map(|v| -v).collect();
        let cones = [NonnegativeConeT(k)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-12)
            .tol_feas(1e-12)
            .max_iter(500)
            .build()
            .unwrap();
        let mut solver = DefaultSolver::new(&p, c, &am, &bb, &cones, settings).unwrap();
        solver.solve();
        assert!(
            matches!(solver.solution.status, SolverStatus::Solved),
            "Clarabel: {:?}",
            solver.solution.status
        );
        solver.solution.x.clone()
    }

    /// A random strictly convex QP with box rows on some variables and general rows,
    /// feasible by construction (every row holds at a random point with some slack).
    fn random_qp(rng: &mut ChaCha8Rng) -> (usize, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = rng.random_range(1..=16);
        let r = n + rng.random_range(0..4);
        let m: Vec<f64> = (0..r * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] = (0..r).map(|t| m[t * n + i] * m[t * n + j]).sum::<f64>();
            }
            h[i * n + i] += 0.05;
        }
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
        let feasible: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for i in 0..n {
            if rng.random_bool(0.7) {
                for sign in [1.0, -1.0] {
                    let mut row = vec![0.0; n];
                    row[i] = sign;
                    b.push(sign * feasible[i] - rng.random_range(0.0..0.5));
                    a.extend(row);
                }
            }
        }
        for _ in 0..rng.random_range(0..6) {
            let row: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            b.push(dot(&row, &feasible) - rng.random_range(0.0..0.3));
            a.extend(row);
        }
        (n, h, c, a, b)
    }

    #[test]
    fn matches_clarabel_on_random_qps() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut active_total = 0;
        for case in 0..300 {
            let (n, h, c, a, b) = random_qp(&mut rng);
            let mut qp = DenseQp::new(n, b.len());
            let stats = qp.solve(&h, &c, &a, &b).unwrap();
            let reference = clarabel(n, &h, &c, &a, &b);
            for (i, (x, y)) in qp.x().iter().zip(&reference).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-6 * (1.0 + y.abs()),
                    "case {case}, x[{i}]: {x} vs Clarabel {y}"
                );
            }
            // KKT: H x + c = sum_i u_i a_i over the active set, u >= 0, a_i^T x = b_i there.
            let mut residual: Vec<f64> = (0..n)
                .map(|i| dot(&h[i * n..(i + 1) * n], qp.x()) + c[i])
                .collect();
            for (&i, &u) in qp.active_set().iter().zip(qp.multipliers()) {
                assert!(u >= -1e-12, "case {case}: multiplier {u}");
                let row = &a[i * n..(i + 1) * n];
                assert!((dot(row, qp.x()) - b[i]).abs() < 1e-9);
                for (r, v) in residual.iter_mut().zip(row) {
                    *r -= u * v;
                }
            }
            assert!(
                residual.iter().all(|r| r.abs() < 1e-9),
                "case {case}: {residual:?}"
            );
            active_total += stats.active;
        }
        // The problems are not trivially unconstrained.
        assert!(
            active_total > 300,
            "only {active_total} active constraints in total"
        );
    }

    #[test]
    fn unconstrained_duplicate_and_infeasible() {
        // min 1/2 |x|^2 - (1, 2).x: x = (1, 2).
        let h = [1.0, 0.0, 0.0, 1.0];
        let mut qp = DenseQp::new(2, 4);
        qp.solve(&h, &[-1.0, -2.0], &[], &[]).unwrap();
        assert_eq!(qp.x(), &[1.0, 2.0]);
        // x1 <= 0.5 given twice: x = (1, 0.5), one copy active.
        let a = [0.0, -1.0, 0.0, -1.0];
        let stats = qp.solve(&h, &[-1.0, -2.0], &a, &[-0.5, -0.5]).unwrap();
        assert!((qp.x()[1] - 0.5).abs() < 1e-12 && (qp.x()[0] - 1.0).abs() < 1e-12);
        assert_eq!(stats.active, 1);
        // x0 >= 1 and x0 <= 0.
        let a = [1.0, 0.0, -1.0, 0.0];
        assert!(matches!(
            qp.solve(&h, &[0.0, 0.0], &a, &[1.0, 0.0]),
            Err(QpError::Infeasible { .. })
        ));
        // Not positive definite, wrong sizes, NaN.
        assert!(matches!(
            qp.solve(&[1.0, 0.0, 0.0, -1.0], &[0.0, 0.0], &[], &[]),
            Err(QpError::NotPositiveDefinite { pivot: 1, .. })
        ));
        assert!(matches!(
            qp.solve(&h, &[0.0], &[], &[]),
            Err(QpError::Input(_))
        ));
        assert!(matches!(
            qp.solve(&h, &[f64::NAN, 0.0], &[], &[]),
            Err(QpError::Input(_))
        ));
    }
}
