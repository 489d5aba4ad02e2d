//! Fitting an [`LpvDs`] to demonstrations: smoothing, GMM scheduling, least squares on
//! velocities (order 1) or accelerations (order 2) under stability LMIs solved as
//! conic programs (second-order cone epigraph of the residual norm plus PSD cones),
//! certificate, and reproduction metrics.
//!
//! The least-squares objective is compressed before it reaches the solver: with
//! regressors `phi_i = [theta_ik s_i]_k` (length `K n`), output row `r` of every
//! `A_k` is the vector `b_r`, and `sum_i ||y_i - B phi_i||^2 =
//! sum_r ||L^T b_r - L^{-1} h_r||^2 + const` where `G = sum_i phi_i phi_i^T = L L^T`
//! and `h_r = sum_i phi_i y_ir`. The cone then has `1 + d K n` entries whatever the
//! number of samples.

#![allow(clippy::needless_range_loop)] // index loops mirror the matrix algebra

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use ndarray::{concatenate, Array2, ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use super::demos::{
    load_demonstrations, prepare_demonstrations, Demonstration, PreparedDemonstrations,
};
use super::error::LpvDsError;
use super::metrics::{evaluate, median_sample_interval, Metrics, ReproductionOptions};
use super::model::LpvDs;
use super::params::{Constraint, LpvDsParams, Order};
use super::psearch::{nelder_mead, p_from_params, params_from_p};
use super::schedule::scheduling_gmm;
use super::sdp::{svec_index, svec_len, Affine, ConicProgram};
use crate::gmm::{GaussianMixture, SelectionRow};

/// Soft-margin weight of the P estimation: an upper bound on the fraction of samples
/// allowed inside the margin (nu-SVM style), so a few noisy samples near the target
/// cannot dictate P.
pub const PQLF_NU: f64 = 0.1;

impl std::fmt::Display for Stage {
    /// What the fit is doing, for a spinner.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stage::Loading => f.write_str("loading demonstrations"),
            Stage::Smoothing => f.write_str("smoothing (Savitzky-Golay)"),
            Stage::Gmm => f.write_str("fitting the scheduling GMM"),
            Stage::PEstimation => f.write_str("estimating P"),
            Stage::Sdp => f.write_str("solving the stability SDP"),
            Stage::Alternation {
                iteration,
                objective,
            } => write!(f, "alternation {iteration} (objective {objective:.4e})"),
            Stage::Certificate => f.write_str("computing the certificate"),
            Stage::Reproduction => f.write_str("reproducing the demonstrations"),
        }
    }
}

impl crate::learn::Fit<[Demonstration]> for crate::learn::Checked<LpvDsParams> {
    type Model = LpvDsFit;
    type Error = LpvDsError;

    fn fit(
        &self,
        demos: &[Demonstration],
        progress: &mut dyn crate::learn::Progress,
    ) -> Result<LpvDsFit, LpvDsError> {
        let fitted = fit(demos, self, |s| progress.message(&s.to_string()));
        progress.finish();
        fitted
    }
}

/// Pipeline stage, reported to the progress callback as it starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stage {
    /// Reading the CSV files ([`fit_directory`] only).
    Loading,
    /// Savitzky-Golay derivatives, target, shift.
    Smoothing,
    /// Fitting (or checking) the scheduling GMM.
    Gmm,
    /// Estimating P (Pqlf; the initial P of the alternation; the certificate P of an
    /// unconstrained fit).
    PEstimation,
    /// Solving the constrained least squares.
    Sdp,
    /// One A-step of the second-order alternation finished (1-based), with its
    /// objective (sum of squared acceleration errors).
    Alternation { iteration: usize, objective: f64 },
    /// Computing the stability certificate.
    Certificate,
    /// Integrating the model from the demonstrations' starts.
    Reproduction,
}

/// How a fit went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    pub n_demonstrations: usize,
    pub n_samples: usize,
    /// The attractor used (files' coordinates).
    pub target: Vec<f64>,
    /// The BIC table when K was selected (empty otherwise).
    pub gmm_selection: Vec<SelectionRow>,
    /// Sum over samples of the squared error of the modelled derivative (velocity for
    /// order 1, acceleration for order 2) of the returned model.
    pub objective: f64,
    /// The same for unconstrained least squares (a lower bound).
    pub unconstrained_objective: f64,
    /// Objective after every A-step (one entry unless alternating).
    pub objective_history: Vec<f64>,
    /// Number of A-steps solved (alternation iterations for `Alternating`).
    pub alternations: usize,
    /// Soft margin of the estimated P (Pqlf) or largest feasible margin of the
    /// final P (Alternating, Unconstrained).
    pub p_margin: Option<f64>,
    /// Reproduction metrics (when `reproduce`).
    pub metrics: Option<Metrics>,
}

/// A fitted model with its report.
#[derive(Debug, Clone)]
pub struct LpvDsFit {
    pub model: LpvDs,
    pub report: FitReport,
}

/// Loads every `*.csv` of `dir` and fits them.
pub fn fit_directory(
    dir: &Path,
    params: &LpvDsParams,
    mut progress: impl FnMut(Stage),
) -> Result<LpvDsFit, LpvDsError> {
    params.validate()?;
    progress(Stage::Loading);
    let demos = load_demonstrations(dir)?;
    fit(&demos, params, progress)
}

/// Fits an LPV-DS to raw demonstrations (see [`LpvDsParams`] for every choice).
pub fn fit(
    demos: &[Demonstration],
    params: &LpvDsParams,
    mut progress: impl FnMut(Stage),
) -> Result<LpvDsFit, LpvDsError> {
    params.validate()?;
    if demos.is_empty() {
        return Err(LpvDsError::NoDemonstrations);
    }
    progress(Stage::Smoothing);
    let prepared = prepare_demonstrations(demos, &params.filter()?, params.target.as_deref())?;
    fit_prepared(&prepared, params, progress)
}

/// Fits an LPV-DS to prepared demonstrations (positions relative to the target).
pub fn fit_prepared(
    prepared: &PreparedDemonstrations,
    params: &LpvDsParams,
    mut progress: impl FnMut(Stage),
) -> Result<LpvDsFit, LpvDsError> {
    params.validate()?;
    if prepared.demos.is_empty() {
        return Err(LpvDsError::NoDemonstrations);
    }
    let d = prepared.dim;
    let order = params.order;
    let n = d * order.as_usize();
    let x = prepared.stack(|p| p.position.view());
    let v = prepared.stack(|p| p.velocity.view());
    let (states, outputs) = match order {
        Order::First => (x.clone(), v.clone()),
        Order::Second => (
            concatenate![Axis(1), x, v],
            prepared.stack(|p| p.acceleration.view()),
        ),
    };

    progress(Stage::Gmm);
    let (gmm, gmm_selection) = scheduling_gmm(states.view(), v.view(), params)?;
    let theta = posteriors(&gmm, states.view())?;
    let regression = Regression::new(states.view(), outputs.view(), theta.view())?;
    let unconstrained = regression.unconstrained()?;
    let unconstrained_objective = regression.sse(&unconstrained);
    let floor = 1e-3 / n as f64;

    let mut objective_history = Vec::new();
    let mut p_margin = None;
    let (b, p) = match &params.constraint {
        Constraint::Unconstrained => {
            progress(Stage::PEstimation);
            let a = assemble(order, d, &unconstrained);
            // The most favourable P: if even it gives a positive certificate, no
            // quadratic Lyapunov function certifies the fit.
            let p = match max_margin_p(&a, floor) {
                Ok((p, margin)) => {
                    p_margin = Some(margin);
                    p
                }
                Err(_) => DMatrix::identity(n, n),
            };
            objective_history.push(unconstrained_objective);
            (unconstrained, p)
        }
        Constraint::O1 => {
            progress(Stage::Sdp);
            let p = DMatrix::identity(n, n);
            let (b, obj) = regression.solve_a_step(order, d, &p, params.eps)?;
            objective_history.push(obj);
            (b, p)
        }
        Constraint::Pqlf => {
            progress(Stage::PEstimation);
            let (p, margin) =
                estimate_pqlf(prepared, params.pqlf_max_points, params.pqlf_min_distance)?;
            p_margin = Some(margin);
            progress(Stage::Sdp);
            let (b, obj, p) = if params.pqlf_search_evals > 0 && order == Order::First {
                search_p(&regression, d, &p, params.eps, params.pqlf_search_evals)?
            } else {
                let (b, obj) = regression.solve_a_step(order, d, &p, params.eps)?;
                (b, obj, p)
            };
            objective_history.push(obj);
            (b, p)
        }
        Constraint::GivenP(rows) => {
            if rows.len() != n {
                return Err(LpvDsError::InvalidParameter {
                    name: "constraint P",
                    expected: "n x n with n = d (order 1) or 2d (order 2)",
                    got: format!("{} x {} for n = {n}", rows.len(), rows.len()),
                });
            }
            let p = DMatrix::from_fn(n, n, |i, j| 0.5 * (rows[i][j] + rows[j][i]));
            progress(Stage::Sdp);
            let (b, obj) = regression.solve_a_step(order, d, &p, params.eps)?;
            objective_history.push(obj);
            (b, p)
        }
        Constraint::Alternating => {
            progress(Stage::PEstimation);
            let a0 = assemble(order, d, &unconstrained);
            let (p0, _) = max_margin_p(&a0, floor)?;
            progress(Stage::Sdp);
            let (mut p, (mut b, mut obj)) = match regression.solve_a_step(order, d, &p0, params.eps)
            {
                Ok(step) => (p0, step),
                Err(_) => {
                    // The unconstrained fit's best P admits no stable A_k (its
                    // off-diagonal block is near singular): start from the P of a
                    // critically damped system with the data's time scale instead.
                    let p_ref = reference_p(x.view(), outputs.view(), d, floor)?;
                    let step = regression.solve_a_step(order, d, &p_ref, params.eps)?;
                    (p_ref, step)
                }
            };
            objective_history.push(obj);
            progress(Stage::Alternation {
                iteration: 1,
                objective: obj,
            });
            while objective_history.len() < params.max_alternations {
                let (p_new, margin) = max_margin_p(&assemble(order, d, &b), floor)?;
                p_margin = Some(margin);
                let Ok((b_new, obj_new)) = regression.solve_a_step(order, d, &p_new, params.eps)
                else {
                    break;
                };
                objective_history.push(obj_new);
                progress(Stage::Alternation {
                    iteration: objective_history.len(),
                    objective: obj_new,
                });
                let improvement = obj - obj_new;
                if obj_new < obj {
                    p = p_new;
                    b = b_new;
                    obj = obj_new;
                }
                if improvement <= params.alternation_tol * obj.abs().max(f64::MIN_POSITIVE) {
                    break;
                }
            }
            (b, p)
        }
    };

    progress(Stage::Certificate);
    let a = assemble(order, d, &b);
    let objective = regression.sse(&b);
    let a_flat: Vec<f64> = a.iter().flat_map(row_major).collect();
    let model = LpvDs::new(
        order,
        gmm,
        a_flat,
        row_major(&p),
        prepared.target.clone(),
        params.eps,
        params.constraint.kind(),
    )?;
    if model.certificate() >= 0.0 && !params.allow_unstable {
        return Err(LpvDsError::Unstable {
            certificate: model.certificate(),
        });
    }

    let metrics = if params.reproduce {
        progress(Stage::Reproduction);
        let opts = ReproductionOptions {
            dt: params
                .reproduction_dt
                .unwrap_or_else(|| median_sample_interval(prepared)),
            time_limit_factor: params.time_limit_factor,
            convergence_tol: params.convergence_tol,
        };
        Some(evaluate(&model, prepared, &opts)?)
    } else {
        None
    };
    let alternations = objective_history.len();
    Ok(LpvDsFit {
        model,
        report: FitReport {
            n_demonstrations: prepared.demos.len(),
            n_samples: prepared.n_samples(),
            target: prepared.target.clone(),
            gmm_selection,
            objective,
            unconstrained_objective,
            objective_history,
            alternations,
            p_margin,
            metrics,
        },
    })
}

/// The A rows, their objective and P of a searched P-QLF fit.
type SearchedFit = (Vec<DMatrix<f64>>, f64, DMatrix<f64>);

/// The P-QLF fit with P searched ([`super::psearch`]) from the better of `p0` and the
/// identity; returns the A rows, their objective and P.
fn search_p(
    regression: &Regression,
    d: usize,
    p0: &DMatrix<f64>,
    eps: f64,
    max_evals: usize,
) -> Result<SearchedFit, LpvDsError> {
    let objective = |p: &DMatrix<f64>| {
        regression
            .solve_a_step(Order::First, d, p, eps)
            .map_or(f64::INFINITY, |(_, obj)| obj)
    };
    let eye = DMatrix::identity(d, d) / d as f64;
    let start = [p0.clone(), eye]
        .into_iter()
        .filter_map(|p| params_from_p(&p).map(|t| (objective(&p), t)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, t)| t)
        .unwrap_or_else(|| vec![0.0; d * (d + 1) / 2 - 1]);
    let (theta, _) = nelder_mead(|t| objective(&p_from_params(t, d)), &start, 0.3, max_evals);
    let p = p_from_params(&theta, d);
    let (b, obj) = regression.solve_a_step(Order::First, d, &p, eps)?;
    Ok((b, obj, p))
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

/// `n x K` posteriors of every state row.
pub fn posteriors(
    gmm: &GaussianMixture,
    states: ArrayView2<f64>,
) -> Result<Array2<f64>, LpvDsError> {
    let k = gmm.n_components();
    let mut theta = Array2::zeros((states.nrows(), k));
    let mut row_buf = vec![0.0; states.ncols()];
    let mut out = vec![0.0; k];
    for (i, row) in states.rows().into_iter().enumerate() {
        for (b, v) in row_buf.iter_mut().zip(row) {
            *b = *v;
        }
        gmm.posteriors(&row_buf, &mut out)?;
        for (t, o) in theta.row_mut(i).iter_mut().zip(&out) {
            *t = *o;
        }
    }
    Ok(theta)
}

/// Full `A_k` (`n x n`) from the fitted rows `B_k` (`d x n`).
pub fn assemble(order: Order, d: usize, b: &[DMatrix<f64>]) -> Vec<DMatrix<f64>> {
    b.iter()
        .map(|bk| match order {
            Order::First => bk.clone(),
            Order::Second => {
                let mut a = DMatrix::zeros(2 * d, 2 * d);
                for i in 0..d {
                    a[(i, d + i)] = 1.0;
                }
                a.view_mut((d, 0), (d, 2 * d)).copy_from(bk);
                a
            }
        })
        .collect()
}

/// Normal equations of `y_i = sum_k theta_ik B_k s_i` (`B_k`: `d x m`).
struct Regression {
    k: usize,
    m: usize,
    d: usize,
    g: DMatrix<f64>,
    h: DMatrix<f64>,
    yy: f64,
}

impl Regression {
    fn new(
        states: ArrayView2<f64>,
        outputs: ArrayView2<f64>,
        theta: ArrayView2<f64>,
    ) -> Result<Self, LpvDsError> {
        let (k, m, d) = (theta.ncols(), states.ncols(), outputs.ncols());
        let km = k * m;
        let mut g = DMatrix::zeros(km, km);
        let mut h = DMatrix::zeros(km, d);
        let mut yy = 0.0;
        let mut phi = vec![0.0; km];
        for i in 0..states.nrows() {
            for kk in 0..k {
                for c in 0..m {
                    phi[kk * m + c] = theta[[i, kk]] * states[[i, c]];
                }
            }
            for a in 0..km {
                if phi[a] == 0.0 {
                    continue;
                }
                for b in a..km {
                    g[(a, b)] += phi[a] * phi[b];
                }
                for r in 0..d {
                    h[(a, r)] += phi[a] * outputs[[i, r]];
                }
            }
            yy += outputs.row(i).iter().map(|y| y * y).sum::<f64>();
        }
        for a in 0..km {
            for b in 0..a {
                g[(a, b)] = g[(b, a)];
            }
        }
        Ok(Regression { k, m, d, g, h, yy })
    }

    /// Cholesky factor of `G` with a tiny ridge: components with almost no posterior
    /// mass make `G` singular, and the ridge then pulls their rows to zero instead of
    /// failing.
    fn cholesky_lower(&self) -> Result<DMatrix<f64>, LpvDsError> {
        let km = self.k * self.m;
        let ridge = 1e-10 * (self.g.trace() / km as f64).max(f64::MIN_POSITIVE);
        let g = &self.g + DMatrix::identity(km, km) * ridge;
        g.cholesky().map(|c| c.l()).ok_or(LpvDsError::Solver {
            stage: "least squares",
            status: "normal equations are not positive definite (degenerate demonstrations?)"
                .into(),
        })
    }

    fn b_from_rows(&self, value: impl Fn(usize, usize) -> f64) -> Vec<DMatrix<f64>> {
        // value(r, j): entry j = k m + c of output row r.
        (0..self.k)
            .map(|kk| DMatrix::from_fn(self.d, self.m, |r, c| value(r, kk * self.m + c)))
            .collect()
    }

    fn unconstrained(&self) -> Result<Vec<DMatrix<f64>>, LpvDsError> {
        let l = self.cholesky_lower()?;
        let chol = nalgebra::Cholesky::new(&l * l.transpose()).ok_or(LpvDsError::Solver {
            stage: "least squares",
            status: "singular normal equations".into(),
        })?;
        let sol = chol.solve(&self.h);
        Ok(self.b_from_rows(|r, j| sol[(j, r)]))
    }

    /// Sum of squared errors of `B`.
    fn sse(&self, b: &[DMatrix<f64>]) -> f64 {
        let mut total = self.yy;
        for r in 0..self.d {
            let br = DVector::from_fn(self.k * self.m, |j, _| b[j / self.m][(r, j % self.m)]);
            total += (br.transpose() * &self.g * &br)[(0, 0)] - 2.0 * self.h.column(r).dot(&br);
        }
        total.max(0.0)
    }

    /// Variable index of entry `j = k m + c` of output row `r`.
    fn var(&self, r: usize, j: usize) -> usize {
        (j / self.m) * self.d * self.m + r * self.m + j % self.m
    }

    /// Least squares subject to `A_k^T P + P A_k <= -eps I` for every k.
    fn solve_a_step(
        &self,
        order: Order,
        d: usize,
        p: &DMatrix<f64>,
        eps: f64,
    ) -> Result<(Vec<DMatrix<f64>>, f64), LpvDsError> {
        let km = self.k * self.m;
        let n = self.m;
        let l = self.cholesky_lower()?;
        let mut prog = ConicProgram::new();
        let vars = prog.add_variables(self.k * self.d * self.m);
        let t = prog.add_variable();
        prog.minimise(t, 1.0);
        let mut tail = Vec::with_capacity(self.d * km);
        for r in 0..self.d {
            let c = l
                .solve_lower_triangular(&self.h.column(r).into_owned())
                .ok_or(LpvDsError::Solver {
                    stage: "least squares",
                    status: "singular Cholesky factor".into(),
                })?;
            for i in 0..km {
                let mut e = Affine::constant(-c[i]);
                for j in i..km {
                    e.add_term(vars.start + self.var(r, j), l[(j, i)]);
                }
                tail.push(e);
            }
        }
        prog.add_second_order_cone(Affine::var(t, 1.0), tail);
        for kk in 0..self.k {
            let a = a_affine(order, d, kk, vars.start);
            let mut neg = lyapunov_affine(&a, p, n);
            for e in neg.iter_mut() {
                *e = e.scaled(-1.0);
            }
            for i in 0..n {
                neg[i * n + i].constant -= eps;
            }
            prog.add_psd(n, &neg);
        }
        let sol = prog.solve().map_err(|f| LpvDsError::Solver {
            stage: "stability-constrained least squares",
            status: f.0,
        })?;
        let b = self.b_from_rows(|r, j| sol.x[vars.start + self.var(r, j)]);
        let obj = self.sse(&b);
        Ok((b, obj))
    }
}

/// `A_k` of component `k` as affine expressions of the fit variables (row-major `n x n`):
/// order 1 all entries are variables; order 2 the top rows are the constant `[0, I]`.
fn a_affine(order: Order, d: usize, k: usize, offset: usize) -> Vec<Affine> {
    let m = d * order.as_usize();
    let mut a = vec![Affine::default(); m * m];
    let var = |r: usize, c: usize| Affine::var(offset + k * d * m + r * m + c, 1.0);
    match order {
        Order::First => {
            for r in 0..d {
                for c in 0..d {
                    a[r * m + c] = var(r, c);
                }
            }
        }
        Order::Second => {
            for r in 0..d {
                a[r * m + d + r] = Affine::constant(1.0);
                for c in 0..m {
                    a[(d + r) * m + c] = var(r, c);
                }
            }
        }
    }
    a
}

/// `A^T P + P A` for affine `A` and numeric `P`.
fn lyapunov_affine(a: &[Affine], p: &DMatrix<f64>, n: usize) -> Vec<Affine> {
    let mut out = vec![Affine::default(); n * n];
    for i in 0..n {
        for j in 0..n {
            let e = &mut out[i * n + j];
            for l in 0..n {
                e.add_scaled(&a[l * n + i], p[(l, j)]);
                e.add_scaled(&a[l * n + j], p[(i, l)]);
            }
        }
    }
    out
}

/// Symmetric `n x n` matrix of affine expressions over `svec_len(n)` variables.
fn symmetric_affine(n: usize, offset: usize) -> Vec<Affine> {
    let mut m = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            m.push(Affine::var(offset + svec_index(i, j), 1.0));
        }
    }
    m
}

fn symmetric_from(x: &[f64], n: usize, offset: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| x[offset + svec_index(i, j)])
}

/// Adds `P - floor I >= 0` and `trace(P) = 1` for the symmetric variable block.
fn add_p_normalisation(prog: &mut ConicProgram, p: &[Affine], n: usize, floor: f64) {
    let mut shifted = p.to_vec();
    for i in 0..n {
        shifted[i * n + i].constant -= floor;
    }
    prog.add_psd(n, &shifted);
    let mut trace = Affine::constant(-1.0);
    for i in 0..n {
        trace.add_scaled(&p[i * n + i], 1.0);
    }
    prog.add_equalities(vec![trace]);
}

/// The P (`trace(P) = 1`, `P >= floor I`) maximising the common margin `lambda` with
/// `A_k^T P + P A_k <= -lambda I` for all k; returns `(P, lambda)`. `lambda > 0` iff a
/// common quadratic Lyapunov function exists (up to `floor`).
pub fn max_margin_p(a: &[DMatrix<f64>], floor: f64) -> Result<(DMatrix<f64>, f64), LpvDsError> {
    let n = a.first().map_or(0, |m| m.nrows());
    let mut prog = ConicProgram::new();
    let pv = prog.add_variables(svec_len(n));
    let lambda = prog.add_variable();
    prog.minimise(lambda, -1.0);
    let p = symmetric_affine(n, pv.start);
    for ak in a {
        let mut neg = vec![Affine::default(); n * n];
        for i in 0..n {
            for j in 0..n {
                // -(A^T P + P A)_ij
                let e = &mut neg[i * n + j];
                for l in 0..n {
                    e.add_scaled(&p[l * n + j], -ak[(l, i)]);
                    e.add_scaled(&p[i * n + l], -ak[(l, j)]);
                }
            }
            neg[i * n + i].add_term(lambda, -1.0);
        }
        prog.add_psd(n, &neg);
    }
    add_p_normalisation(&mut prog, &p, n, floor);
    let sol = prog.solve().map_err(|f| LpvDsError::Solver {
        stage: "P estimation (maximum margin)",
        status: f.0,
    })?;
    Ok((symmetric_from(&sol.x, n, pv.start), sol.x[lambda]))
}

/// P of a quadratic Lyapunov function `V = x^T P x` whose gradient agrees with the
/// demonstrated velocities, for the `Pqlf` constraint.
///
/// Choice made here: a soft maximum-margin SDP on directions. With unit vectors
/// `u_i = x_i / |x_i|` and `w_i = xdot_i / |xdot_i|` (so fast and slow, near and far
/// samples count alike), maximise `gamma - 1/(nu n) sum_i s_i` subject to
/// `u_i^T P w_i <= -gamma + s_i`, `s_i >= 0`, `P >= 1e-3/d I`, `trace(P) = 1`
/// (`nu` = [`PQLF_NU`]). `gamma` is the worst-case (soft) agreement between `-grad V`
/// and the demonstrations; the slacks let at most a fraction `nu` of samples violate
/// it. Samples closer to the target than `min_distance` times their demonstration's
/// initial distance are skipped: there the velocity is small and its direction is
/// mostly differentiated noise. At most `max_points` samples are used, evenly strided.
/// Returns `(P, gamma)`.
pub fn estimate_pqlf(
    prepared: &PreparedDemonstrations,
    max_points: usize,
    min_distance: f64,
) -> Result<(DMatrix<f64>, f64), LpvDsError> {
    let d = prepared.dim;
    let norm = |r: ndarray::ArrayView1<f64>| r.dot(&r).sqrt();
    let mut samples: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for demo in &prepared.demos {
        let initial = if demo.position.nrows() > 0 {
            norm(demo.position.row(0))
        } else {
            0.0
        };
        for (x, v) in demo.position.rows().into_iter().zip(demo.velocity.rows()) {
            let (xn, vn) = (norm(x), norm(v));
            if xn > min_distance * initial && xn > 0.0 && vn > 0.0 {
                samples.push((
                    x.iter().map(|a| a / xn).collect(),
                    v.iter().map(|a| a / vn).collect(),
                ));
            }
        }
    }
    if samples.is_empty() {
        return Err(LpvDsError::Solver {
            stage: "P estimation",
            status: "no sample away from the target with a non-zero velocity".into(),
        });
    }
    let stride = samples.len().div_ceil(max_points.max(1));
    let chosen: Vec<&(Vec<f64>, Vec<f64>)> = samples.iter().step_by(stride).collect();
    let mut prog = ConicProgram::new();
    let pv = prog.add_variables(svec_len(d));
    let gamma = prog.add_variable();
    let slacks = prog.add_variables(chosen.len());
    prog.minimise(gamma, -1.0);
    let weight = 1.0 / (PQLF_NU * chosen.len() as f64);
    let mut margins = Vec::with_capacity(chosen.len());
    for (s, (u, w)) in slacks.clone().zip(&chosen) {
        prog.minimise(s, weight);
        // s - gamma - u^T P w >= 0
        let mut e = Affine::var(s, 1.0);
        e.add_term(gamma, -1.0);
        for a in 0..d {
            for b in a..d {
                let (ua, ub, wa, wb) = (u[a], u[b], w[a], w[b]);
                let coeff = if a == b { ua * wa } else { ua * wb + ub * wa };
                e.add_term(pv.start + svec_index(a, b), -coeff);
            }
        }
        margins.push(e);
    }
    prog.add_nonnegatives(margins);
    prog.add_nonnegatives(slacks.map(|s| Affine::var(s, 1.0)).collect());
    let p = symmetric_affine(d, pv.start);
    add_p_normalisation(&mut prog, &p, d, 1e-3 / d as f64);
    let sol = prog.solve().map_err(|f| LpvDsError::Solver {
        stage: "P estimation",
        status: f.0,
    })?;
    Ok((symmetric_from(&sol.x, d, pv.start), sol.x[gamma]))
}

/// Fallback initial P of the alternation: the maximum-margin P of the critically damped
/// `[[0, I], [-w^2 I, -2 w I]]` with `w = sqrt(rms(xddot) / rms(x))`, for which a
/// stable `A_k` (that system itself) exists.
fn reference_p(
    x: ArrayView2<f64>,
    acc: ArrayView2<f64>,
    d: usize,
    floor: f64,
) -> Result<DMatrix<f64>, LpvDsError> {
    let rms =
        |a: ArrayView2<f64>| (a.iter().map(|v| v * v).sum::<f64>() / a.len().max(1) as f64).sqrt();
    let ratio = rms(acc) / rms(x);
    let w = if ratio.is_finite() && ratio > 0.0 {
        ratio.sqrt().clamp(1e-3, 1e3)
    } else {
        1.0
    };
    let mut a = DMatrix::zeros(2 * d, 2 * d);
    for i in 0..d {
        a[(i, d + i)] = 1.0;
        a[(d + i, i)] = -w * w;
        a[(d + i, d + i)] = -2.0 * w;
    }
    Ok(max_margin_p(&[a], floor)?.0)
}
