//! Cutting-Plane Subspace Pursuit (Joachims & Yu 2009) for the RBF kernel, by default with the
//! OCAS line search and cutting point (Franc & Sonnenburg 2009).
//!
//! Each iteration:
//! 1. evaluates f = K(X, B) w (+ b) on the training set for the working-set solution w. With
//!    `line_search` (the default) it moves the best point so far, w_best, to the exact minimiser
//!    of the primal on the ray from w_best through w (f is linear in w, so f at w_best is kept
//!    and the line is a convex piecewise quadratic), and cuts at w_cut = (1 - mu) w_best + mu w
//!    with the w_best of before the move (OCAS takes the moved one; the one before is known
//!    while f at w is being computed, so the cut costs no second pass); without it, w_cut = w as
//!    in SVM-perf;
//! 2. stops when the gap is at most epsilon: with the line search (P(w_best) - dual) / C1, which
//!    bounds w_best's distance to the optimum within span(B); without it the most violated
//!    constraint's violation at w (mean hinge loss minus the working set's slack), SVM-perf's test;
//! 3. adds the plane of the most violated 1-slack constraint at w_cut, c_i = [y_i f_i < 1],
//!    g = (1/n) sum_i c_i y_i phi(x_i) with offset delta = (1/n) sum_i c_i, stored by its products
//!    r = K_B,X c_y with the basis (in the same read of K(B, X) as f: c_i needs only f_i and
//!    w_best's f_i); its projection onto span(B) is beta = K_BB^{-1} r, kept as u = L^{-1} r
//!    (L L^T = K_BB) so that <g_t, g_s>_B = u_t . u_s;
//! 4. while |B| < k_max, adds the RBF pre-image of the new plane's residual g - P_B g (fixed-point
//!    iteration z <- sum_i a_i K(x_i, z) x_i / sum_i a_i K(x_i, z), started from the best of a few
//!    seeded candidate violators) and extends every plane's u by one entry, which is exactly the
//!    re-projection of all planes onto the grown basis (least squares in the RKHS via Cholesky);
//!    w_best stays in the old span, so its whitened coordinates just gain a zero;
//! 5. solves the reduced dual QP over the working set (exact, warm-started active set,
//!    [`super::qp`]) and drops planes inactive for `drop_inactive_after` iterations;
//! 6. with `shrinking` (the default, with the line search), leaves the points that stayed well
//!    outside the margin out of the next sweeps ([`super::shrink`]); every stop first checks
//!    the gap on every training point and puts back the left-out points that came near the
//!    margin if it is above epsilon.
//!
//! The answer is w_best with the line search, the last working-set solution without. The line
//! search cuts near the best point, where the planes describe the objective well: on the 30 deg
//! SCA data it took 6x fewer iterations and reached a lower primal (BENCHMARKS.md).
//!
//! Because w lies in span(B), <w, P_B g> = <w, g>: the QP over projected planes is the exact
//! 1-slack problem restricted to span(B), so the primal objective reported is the true one.
//!
//! Filling: when the violation drops below epsilon before the basis is full, iterations continue
//! (the current most violated plane supplies the residual to pre-image) because SVM-perf fills its
//! budget and more basis vectors can only enlarge the span (`fill_basis_per_iteration` at a time,
//! more than before convergence: each iteration costs a pass over K(B, X) and the plane barely
//! moves any more); filling stops at k_max, when no new
//! independent basis vector is found, or after `fill_patience` iterations without a 1e-4 relative
//! primal improvement.

use std::time::{Duration, Instant};

use ndarray::{Array1, ArrayView1, ArrayView2};
use serde::Serialize;

use super::kernel::{backward_solve, cut_between, dot, forward_solve, Basis, Problem, CHUNK_COLS};
use super::params::{BasisMethod, CpspParams};
use super::preimage::grow_basis;
use super::qp::solve_reporting_fallback;
use super::shrink::{ActiveSet, Outside, SHRINK_MARGIN};
use super::{validate_training_set, SparseRbfModel, SvmError};
use crate::util::hash::SplitMix64;

/// A plane counts as active while alpha_t > ACTIVE_TOL * C1.
const ACTIVE_TOL: f64 = 1e-7;
/// Relative primal improvement that resets the fill-patience counter.
const FILL_REL_IMPROVEMENT: f64 = 1e-4;

/// What the progress callback sees once per iteration (before the iteration's new plane is added).
#[derive(Debug, Clone, PartialEq)]
pub struct IterationInfo {
    pub iteration: usize,
    pub basis_size: usize,
    /// Converged when <= epsilon. With the line search (P(w_best) - dual) / C1; without it the
    /// mean hinge loss minus the working set's slack at the working-set solution.
    pub max_violation: f64,
    /// 1/2 ||w||^2 (+ 1/2 b^2 with bias) + C sum_i hinge_i, on the full training set, at the
    /// best point (line search) or the working-set solution.
    pub primal_objective: f64,
    /// Dual objective of the last working-set QP (a lower bound within span(B)).
    pub dual_objective: f64,
    pub working_set_size: usize,
    /// Fraction of training points with y f < 1 (the current plane's size).
    pub margin_violator_fraction: f64,
    /// True once the violation is below epsilon and only basis vectors are being added.
    pub filling: bool,
    /// Training points this iteration's sweep covered (fewer than n once shrinking left
    /// some out).
    pub active_points: usize,
    pub elapsed: Duration,
}

/// Summary of a CPSP run.
#[derive(Debug, Clone, PartialEq)]
pub struct CpspReport {
    pub iterations: usize,
    pub final_violation: f64,
    pub primal_objective: f64,
    pub dual_objective: f64,
    pub training_time: Duration,
    /// Violation <= epsilon when training stopped (false: hit max_iterations or stalled).
    pub converged: bool,
    /// The first iteration whose violation was <= epsilon (from there on the iterations only
    /// fill the basis budget), if any.
    pub converged_at: Option<usize>,
    pub basis_size: usize,
    /// Basis rows whose K(b, X) stayed in the cache (the rest were recomputed each pass).
    pub cached_basis_rows: usize,
    /// Largest working set the QP saw (its cost grows with the cube of this).
    pub max_working_set_size: usize,
    /// Sweeps over K(B, X): f on the training set and the new planes' products with the basis.
    pub kernel_time: Duration,
    /// The exact line search and the best point's update (with `line_search`).
    pub line_search_time: Duration,
    /// Pre-image search: candidate scoring and the fixed-point iterations (the residual sums).
    pub preimage_time: Duration,
    /// Appending basis vectors: K(z, B) and the Cholesky row, the new row K(z, X) and its
    /// products with every working-set plane.
    pub basis_row_time: Duration,
    pub qp_time: Duration,
    /// Working-set QPs the active-set solver gave up on, left to Clarabel.
    pub qp_fallbacks: usize,
    /// Shrinking: points left out of the sweeps when training stopped (checked at the answer).
    pub left_out_points: usize,
    /// Shrinking: times the sweeps were narrowed to the points near the margin.
    pub compactions: usize,
    /// Shrinking: times left-out points near the margin were put back because a stop's check
    /// found the gap on the whole set above epsilon.
    pub restores: usize,
}

/// A cutting plane of the working set.
pub(super) struct Plane {
    pub(super) bits: Vec<u64>,
    pub(super) hash: u64,
    /// delta_t = (1/n) sum_i c_i.
    pub(super) offset: f64,
    /// (1/n) sum_i c_i y_i: the plane's component along the constant bias feature.
    pub(super) bias_component: f64,
    /// L^{-1} K_B,X c_y: whitened coordinates of the plane's projection onto span(B).
    pub(super) whitened: Vec<f64>,
    pub(super) last_active: usize,
    /// Members that shrinking left out after the plane was cut; `bits` covers the active
    /// points only.
    pub(super) outside: Outside,
}

/// Fits with no progress reporting.
pub fn fit(
    params: &CpspParams,
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
) -> Result<(SparseRbfModel, CpspReport), SvmError> {
    fit_with_progress(params, x, y, |_| {})
}

/// Fits and calls `progress` once per iteration (e.g. to drive a progress bar).
pub fn fit_with_progress(
    params: &CpspParams,
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
    mut progress: impl FnMut(&IterationInfo),
) -> Result<(SparseRbfModel, CpspReport), SvmError> {
    let start = Instant::now();
    params.validate()?;
    validate_training_set(x, y)?;
    let (n, d) = x.dim();
    if params.k_max > n {
        return Err(SvmError::BasisBudgetExceedsPoints {
            k_max: params.k_max,
            n,
        });
    }
    let block_bytes = params.k_max * CHUNK_COLS.min(n) * std::mem::size_of::<f32>();
    if params.cache_bytes < block_bytes {
        return Err(SvmError::CacheBudgetTooSmall {
            budget: params.cache_bytes,
            needed: block_bytes,
        });
    }
    // Cached rows of K(B, X) that fit the budget for `points` columns.
    let capacity = |points: usize| {
        ((params.cache_bytes - block_bytes) / (points.max(1) * std::mem::size_of::<f32>()))
            .min(params.k_max)
    };

    let full = Problem::new(x, y, params.gamma()).into_owned();
    let mut basis = Basis::new(&full, capacity(n));
    let mut active = ActiveSet::new(n, params.shrinking && params.line_search);
    let c1 = params.c * n as f64;
    let mut rng = SplitMix64::new(params.seed);
    let mut planes: Vec<Plane> = Vec::new();
    let mut alpha: Vec<f64> = Vec::new();
    // Gram matrix of the working set's planes, valid for the first `gram_basis` basis vectors.
    let mut gram_rows: Vec<Vec<f64>> = Vec::new();
    let mut gram_basis = 0usize;
    let mut whitened_w: Vec<f64> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    let mut bias = 0.0;
    let mut dual = 0.0;
    let mut times = Times::default();

    if params.basis_method == BasisMethod::TrainingPoints && params.k_max == n {
        // Exact mode: the basis spans every training point (up to numerical dependence).
        let t = Instant::now();
        for i in 0..n {
            let z: Vec<f64> = x.row(i).to_vec();
            basis.push(&full, &z, &[]);
        }
        times.basis_row += t.elapsed();
    }

    let mut iteration = 0usize;
    let mut max_working_set_size = 0usize;
    let mut qp_fallbacks = 0usize;
    let mut best_fill_primal = f64::INFINITY;
    let mut converged_at = None;
    let mut fill_stall = 0usize;
    let inv_n = 1.0 / n as f64;
    // With `line_search`: the best point so far (whitened w, bias, f on the training set) and
    // the last line-search step.
    let mut best = BestPoint::default();
    let mut last_step = 0.0;
    // Every stop goes through `settle`: with points left out by shrinking, the true primal
    // and gap on the whole training set (and maybe points put back, iterating on).
    macro_rules! settle_at_stop {
        ($violation:expr, $primal:expr, $may_resume:expr) => {{
            let t = Instant::now();
            let settled = settle(
                &mut active,
                &full,
                &mut basis,
                &mut planes,
                &mut best,
                ($violation, $primal, dual),
                params,
                capacity,
                $may_resume,
            );
            times.kernel += t.elapsed();
            settled
        }};
    }
    let (violation, primal, converged) = loop {
        iteration += 1;
        // The points the sweeps cover (all of them unless shrinking left some out).
        let problem = active.problem(&full);
        // 1. f at the working-set solution on the full training set, the point to cut at and the
        // products of its plane with the basis, all in one pass over K(B, X).
        weights.resize(basis.len(), 0.0);
        let t = Instant::now();
        let (f, products) = if params.line_search {
            // One pass: f at the working-set solution and the plane cut between the previous best
            // point and it (the first iteration's best point is the working-set solution).
            let mu = params.cutting_point;
            let first = iteration == 1;
            let pass = if first {
                basis.pass(problem, &weights, bias)
            } else {
                basis.pass_between(problem, &weights, bias, &best.f, mu)
            };
            times.kernel += t.elapsed();
            let t = Instant::now();
            let f_ws = pass.f;
            let f_cut: Vec<f64> = if first {
                f_ws.clone()
            } else {
                best.f
                    .iter()
                    .zip(&f_ws)
                    .map(|(&b, &w)| cut_between(b, w, mu))
                    .collect()
            };
            best.whitened.resize(basis.len(), 0.0);
            if first {
                best.f = f_ws;
                best.bias = bias;
            } else {
                last_step = line_search(&best, &whitened_w, bias, &f_ws, &problem.y, params.c);
                best.advance(last_step, &whitened_w, bias, &f_ws);
                active.observe(&full, &f_ws, &best.f);
            }
            times.line_search += t.elapsed();
            (f_cut, pass.products)
        } else {
            let pass = basis.pass(problem, &weights, bias);
            times.kernel += t.elapsed();
            (pass.f, pass.products)
        };
        let problem = active.problem(&full);
        let mut bits = vec![0u64; problem.n.div_ceil(64)];
        let (mut hinge_sum, mut count, mut signed) = (0.0, 0usize, 0.0);
        for (i, (&fi, &yi)) in f.iter().zip(&problem.y).enumerate() {
            let margin = yi * fi;
            if margin < 1.0 {
                bits[i / 64] |= 1 << (i % 64);
                hinge_sum += 1.0 - margin;
                count += 1;
                signed += yi;
            }
        }
        let (violation, primal) = if params.line_search {
            // The cutting-plane model's minimum (the dual) bounds the optimum within span(B)
            // from below, so the best point is within C1 epsilon of it when this is <= epsilon.
            let primal = best.primal(&problem.y, params.c);
            ((primal - dual) / c1, primal)
        } else {
            let hinge = hinge_sum * inv_n;
            let working_slack = planes
                .iter()
                .map(|p| p.offset - dot(&p.whitened, &whitened_w) - p.bias_component * bias)
                .fold(0.0f64, f64::max);
            let primal = 0.5 * (dot(&whitened_w, &whitened_w) + bias * bias) + c1 * hinge;
            (hinge - working_slack, primal)
        };
        let filling = violation <= params.epsilon;
        if filling && converged_at.is_none() {
            converged_at = Some(iteration);
        }
        progress(&IterationInfo {
            iteration,
            basis_size: basis.len(),
            max_violation: violation,
            primal_objective: primal,
            dual_objective: dual,
            working_set_size: planes.len(),
            margin_violator_fraction: count as f64 * inv_n,
            filling,
            active_points: problem.n,
            elapsed: start.elapsed(),
        });
        if filling {
            if primal < best_fill_primal * (1.0 - FILL_REL_IMPROVEMENT) {
                best_fill_primal = primal;
                fill_stall = 0;
            } else {
                fill_stall += 1;
            }
            let patience_over = params.fill_patience.is_some_and(|p| fill_stall >= p);
            if !params.fill_basis || basis.len() >= params.k_max || patience_over || count == 0 {
                let settled = settle_at_stop!(violation, primal, true);
                match settled {
                    Some((violation, primal)) => {
                        break (violation, primal, violation <= params.epsilon)
                    }
                    None => continue,
                }
            }
        }
        if iteration >= params.max_iterations {
            let settled = settle_at_stop!(violation, primal, false);
            let (violation, primal) = settled.unwrap_or((violation, primal));
            break (violation, primal, violation <= params.epsilon);
        }

        // 2. Add the plane (unless the working set already holds it).
        let hash = hash_bits(&bits);
        let existing = planes
            .iter()
            .position(|p| p.hash == hash && p.bits == bits && p.outside.is_empty());
        let plane_index = match existing {
            Some(index) => index,
            None => {
                planes.push(Plane {
                    whitened: forward_solve(&basis.chol, &products),
                    bits,
                    hash,
                    offset: count as f64 * inv_n,
                    bias_component: signed * inv_n,
                    last_active: iteration,
                    outside: Outside::default(),
                });
                alpha.push(0.0);
                planes.len() - 1
            }
        };

        // 3. Grow the basis towards the plane's residual.
        let mut grew = false;
        if basis.len() < params.k_max && count > 0 {
            // Filling: larger steps (see `fill_basis_per_iteration`).
            let fill_params;
            let grow_params = if filling {
                fill_params = CpspParams {
                    basis_per_iteration: params.fill_basis_per_iteration,
                    ..params.clone()
                };
                &fill_params
            } else {
                params
            };
            grew = grow_basis(
                grow_params,
                problem,
                &mut basis,
                &mut planes,
                plane_index,
                &mut rng,
                &mut times,
            ) > 0;
        }
        // Neither a new plane nor a new basis vector (nor, with the line search, a move of the
        // best point): nothing can change any more.
        let stalled = existing.is_some() && (!params.line_search || last_step == 0.0);
        if !grew && (stalled || filling) {
            let settled = settle_at_stop!(violation, primal, true);
            match settled {
                Some((violation, primal)) => {
                    break (violation, primal, violation <= params.epsilon)
                }
                None => continue,
            }
        }

        // 4. Re-solve the working-set QP.
        let t = Instant::now();
        let m = planes.len();
        max_working_set_size = max_working_set_size.max(m);
        // The Gram matrix is kept across iterations: new planes get a fresh row, and basis
        // vectors added since the last solve only add their whitened coordinates' products
        // (rebuilding it cost m^2 k per iteration, as much as the QP).
        let grown = basis.len() > gram_basis;
        for a in 0..gram_rows.len() {
            for b in a..gram_rows.len() {
                if grown {
                    let extra = dot(
                        &planes[a].whitened[gram_basis..],
                        &planes[b].whitened[gram_basis..],
                    );
                    gram_rows[a][b] += extra;
                    if a != b {
                        gram_rows[b][a] += extra;
                    }
                }
            }
        }
        gram_basis = basis.len();
        add_gram_rows(&mut gram_rows, &planes, params.bias);
        let gram: Vec<f64> = gram_rows.concat();
        let offsets: Vec<f64> = planes.iter().map(|p| p.offset).collect();
        let (solution, fell_back) = solve_reporting_fallback(&gram, &offsets, c1, &alpha)?;
        alpha = solution;
        qp_fallbacks += usize::from(fell_back);
        times.qp += t.elapsed();
        let mut quad = 0.0;
        for a in 0..m {
            quad += alpha[a] * dot(&gram[a * m..(a + 1) * m], &alpha);
        }
        dual = dot(&alpha, &offsets) - 0.5 * quad;

        // 5. Drop planes that stayed inactive, then rebuild w from the rest.
        for (plane, &a) in planes.iter_mut().zip(&alpha) {
            if a > ACTIVE_TOL * c1 {
                plane.last_active = iteration;
            }
        }
        let keep: Vec<bool> = planes
            .iter()
            .map(|p| iteration - p.last_active <= params.drop_inactive_after)
            .collect();
        if keep.iter().any(|k| !k) {
            let mut index = 0;
            planes.retain(|_| {
                index += 1;
                keep[index - 1]
            });
            let mut index = 0;
            alpha.retain(|_| {
                index += 1;
                keep[index - 1]
            });
            let mut index = 0;
            gram_rows.retain(|_| {
                index += 1;
                keep[index - 1]
            });
            for row in &mut gram_rows {
                let mut index = 0;
                row.retain(|_| {
                    index += 1;
                    keep[index - 1]
                });
            }
        }
        whitened_w = vec![0.0; basis.len()];
        bias = 0.0;
        for (plane, &a) in planes.iter().zip(&alpha) {
            for (w, u) in whitened_w.iter_mut().zip(&plane.whitened) {
                *w += a * u;
            }
            if params.bias {
                bias += a * plane.bias_component;
            }
        }
        weights = backward_solve(&basis.chol, &whitened_w);

        // 6. Leave out the points that stayed well outside the margin (see `shrink`).
        let t = Instant::now();
        active.maybe_shrink(&full, &mut basis, &mut planes, &mut best.f);
        times.kernel += t.elapsed();
    };

    if params.line_search {
        // The best point, not the last working-set solution, is the answer.
        best.whitened.resize(basis.len(), 0.0);
        weights = backward_solve(&basis.chol, &best.whitened);
        bias = best.bias;
    }
    let model = SparseRbfModel::new(
        params.sigma,
        bias,
        basis.points_matrix(d),
        Array1::from(weights),
    )?;
    let report = CpspReport {
        iterations: iteration,
        final_violation: violation,
        primal_objective: primal,
        dual_objective: dual,
        training_time: start.elapsed(),
        converged,
        converged_at,
        basis_size: basis.len(),
        cached_basis_rows: basis.cached_rows,
        max_working_set_size,
        kernel_time: times.kernel,
        line_search_time: times.line_search,
        preimage_time: times.preimage,
        basis_row_time: times.basis_row,
        qp_time: times.qp,
        qp_fallbacks,
        left_out_points: active.left_out(&full),
        compactions: active.compactions,
        restores: active.restores,
    };
    Ok((model, report))
}

/// Extends the working set's Gram matrix (`rows`, one per plane, each as long as the plane
/// count) by the planes added since it was last complete, however many: a stop whose check
/// put points back resumes without a QP, so the next one may meet two new planes.
fn add_gram_rows(rows: &mut Vec<Vec<f64>>, planes: &[Plane], bias: bool) {
    let first = rows.len();
    let new: Vec<Vec<f64>> = planes[first..]
        .iter()
        .map(|a| {
            planes
                .iter()
                .map(|p| {
                    let mut g = dot(&a.whitened, &p.whitened);
                    if bias {
                        g += a.bias_component * p.bias_component;
                    }
                    g
                })
                .collect()
        })
        .collect();
    for (b, row) in rows.iter_mut().enumerate() {
        row.extend(new.iter().map(|r| r[b]));
    }
    rows.extend(new);
}

/// Wall time per part of an iteration (see [`CpspReport`]).
#[derive(Default)]
pub(super) struct Times {
    pub(super) kernel: Duration,
    pub(super) line_search: Duration,
    pub(super) preimage: Duration,
    pub(super) basis_row: Duration,
    pub(super) qp: Duration,
}

/// The best point of the OCAS-style iteration.
#[derive(Default)]
struct BestPoint {
    /// Whitened coordinates (zero-extended as the basis grows: w stays in the old span).
    whitened: Vec<f64>,
    bias: f64,
    /// f on the training set.
    f: Vec<f64>,
}

impl BestPoint {
    /// Moves to (1 - t) self + t (w, b, f).
    fn advance(&mut self, t: f64, whitened: &[f64], bias: f64, f: &[f64]) {
        for (a, b) in self.whitened.iter_mut().zip(whitened) {
            *a += t * (b - *a);
        }
        self.bias += t * (bias - self.bias);
        for (a, b) in self.f.iter_mut().zip(f) {
            *a += t * (b - *a);
        }
    }

    /// 1/2 ||w||^2 + 1/2 b^2 + C sum_i hinge_i (b is 0 without a bias).
    fn primal(&self, y: &[f64], c: f64) -> f64 {
        let hinge: f64 = self
            .f
            .iter()
            .zip(y)
            .map(|(f, y)| (1.0 - y * f).max(0.0))
            .sum();
        0.5 * (dot(&self.whitened, &self.whitened) + self.bias * self.bias) + c * hinge
    }
}

/// The exact minimiser t >= 0 of the primal along best + t (working-set solution - best).
///
/// The primal there is 1/2 q2 t^2 + q1 t + const + C sum_i max(0, a_i + t s_i), a convex
/// piecewise quadratic: walk its breakpoints in order until the slope changes sign.
fn line_search(best: &BestPoint, whitened: &[f64], bias: f64, f: &[f64], y: &[f64], c: f64) -> f64 {
    let db = bias - best.bias;
    let (mut q1, mut q2) = (best.bias * db, db * db);
    for (a, b) in best.whitened.iter().zip(whitened) {
        q1 += a * (b - a);
        q2 += (b - a) * (b - a);
    }
    let mut slope = q1;
    let mut events: Vec<(f64, f64)> = Vec::new();
    for ((&fb, &fw), &yi) in best.f.iter().zip(f).zip(y) {
        let a = 1.0 - yi * fb;
        let s = -yi * (fw - fb);
        if a > 0.0 || (a == 0.0 && s > 0.0) {
            slope += c * s;
        }
        // A term switches on (a < 0 < s) or off (s < 0 < a) at -a / s; either way the slope
        // grows by C |s| there.
        if (a < 0.0 && s > 0.0) || (a > 0.0 && s < 0.0) {
            events.push((-a / s, c * s.abs()));
        }
    }
    if slope >= 0.0 {
        return 0.0;
    }
    events.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut t = 0.0;
    for (at, jump) in events {
        let before = slope + q2 * (at - t);
        if before >= 0.0 {
            return t - slope / q2;
        }
        slope = before + jump;
        t = at;
        if slope >= 0.0 {
            return t;
        }
    }
    if q2 > 0.0 {
        t - slope / q2
    } else {
        t
    }
}

/// At a stop with points left out by shrinking: f at the best point on them, and the true
/// primal and gap over the whole training set in place of the tracked ones (`at`: violation,
/// primal, dual). Returns them; or, when the true gap is above epsilon and `may_resume`, puts
/// the left-out points with y f below the shrink margin back and returns `None` (the caller
/// iterates on). Without left-out points, `at`'s.
#[allow(clippy::too_many_arguments)]
fn settle(
    active: &mut ActiveSet,
    full: &Problem<'static>,
    basis: &mut Basis,
    planes: &mut [Plane],
    best: &mut BestPoint,
    at: (f64, f64, f64),
    params: &CpspParams,
    capacity: impl Fn(usize) -> usize,
    may_resume: bool,
) -> Option<(f64, f64)> {
    let (violation, primal, dual) = at;
    if active.left_out(full) == 0 {
        return Some((violation, primal));
    }
    let left_out = active.left_out_indices(full.n);
    best.whitened.resize(basis.len(), 0.0);
    let weights = backward_solve(&basis.chol, &best.whitened);
    let f = basis.expansion_values(&full.subset(&left_out), &weights, best.bias);
    let hinge: f64 = f
        .iter()
        .zip(&left_out)
        .map(|(&fi, &i)| (1.0 - full.y[i] * fi).max(0.0))
        .sum();
    let primal = primal + params.c * hinge;
    let violation = (primal - dual) / (params.c * full.n as f64);
    if violation > params.epsilon && may_resume {
        let back: Vec<(usize, f64)> = left_out
            .iter()
            .zip(&f)
            .filter(|(&i, &fi)| full.y[i] * fi < SHRINK_MARGIN)
            .map(|(&i, &fi)| (i, fi))
            .collect();
        if !back.is_empty() {
            active.put_back(full, basis, planes, &mut best.f, &back, capacity);
            return None;
        }
    }
    Some((violation, primal))
}

pub(super) fn hash_bits(bits: &[u64]) -> u64 {
    bits.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &w| {
        (h ^ w).wrapping_mul(0x0000_0100_0000_01b3).rotate_left(5)
    })
}

/// Wall seconds per part of CPSP's iterations ([`CpspReport`]'s split, serialisable).
#[derive(Debug, Clone, Serialize)]
pub struct CpspProfile {
    /// The first iteration within epsilon (the rest only filled the basis budget).
    pub converged_at: Option<usize>,
    pub training: f64,
    /// Sweeps over K(B, X) (f on the training set, plane products).
    pub kernel_passes: f64,
    pub line_search: f64,
    /// Pre-image search (candidate scores, fixed-point steps).
    pub preimage_search: f64,
    /// New basis rows: K(z, B), the Cholesky row, K(z, X) and its plane products.
    pub basis_rows: f64,
    pub qp: f64,
    /// Shrinking: points left out of the sweeps at the end, compactions, restores.
    pub left_out_points: usize,
    pub compactions: usize,
    pub restores: usize,
}

impl std::fmt::Display for CpspProfile {
    /// Where the training time went, and from which iteration it was within epsilon.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(at) = self.converged_at {
            writeln!(
                f,
                "within epsilon from iteration {at} (the rest filled the basis)"
            )?;
        }
        writeln!(
            f,
            "training {:.1} s: kernel passes {:.1} s, line search {:.1} s, pre-image search {:.1} s, \
             basis rows {:.1} s, QP {:.1} s",
            self.training,
            self.kernel_passes,
            self.line_search,
            self.preimage_search,
            self.basis_rows,
            self.qp
        )?;
        if self.compactions > 0 {
            writeln!(
                f,
                "shrinking: {} points left out of the sweeps at the end ({} compactions, points put \
                 back {} times; the gap was checked on every point)",
                self.left_out_points, self.compactions, self.restores
            )?;
        }
        Ok(())
    }
}

impl From<&CpspReport> for CpspProfile {
    fn from(r: &CpspReport) -> Self {
        Self {
            converged_at: r.converged_at,
            training: r.training_time.as_secs_f64(),
            kernel_passes: r.kernel_time.as_secs_f64(),
            line_search: r.line_search_time.as_secs_f64(),
            preimage_search: r.preimage_time.as_secs_f64(),
            basis_rows: r.basis_row_time.as_secs_f64(),
            qp: r.qp_time.as_secs_f64(),
            left_out_points: r.left_out_points,
            compactions: r.compactions,
            restores: r.restores,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::boundary::RbfBoundary;
    use crate::model::BasisPrecision;
    use crate::svm::preimage::{basis_blocks, member_blocks, Residual, BLOCKED_CHUNK};

    /// The blocked (vectorised) residual sums agree with the term-by-term reference: value and
    /// fixed-point numerator, with members spanning several blocked chunks and a basis.
    #[test]
    fn blocked_residual_matches_term_by_term_sums() {
        let (n, d, sigma) = (15000, 7, 0.9);
        let mut rng = SplitMix64::new(17);
        let mut uniform = || rng.below(1 << 30) as f64 / (1u64 << 30) as f64;
        let x = ndarray::Array2::from_shape_fn((n, d), |_| 2.0 * uniform() - 1.0);
        let y = ndarray::Array1::from_shape_fn(n, |i| if x[[i, 0]] > 0.1 { 1.0 } else { -1.0 });
        let gamma = 1.0 / (2.0 * sigma * sigma);
        let problem = Problem::new(x.view(), y.view(), gamma);
        let mut basis = Basis::new(&problem, 64);
        for i in (0..n).step_by(750) {
            basis.push(&problem, problem.row(i), &[]);
        }
        assert!(basis.len() > 10);
        let members: Vec<usize> = (0..n).filter(|i| i % 3 != 0).collect();
        assert!(members.len() > 2 * BLOCKED_CHUNK);
        let inv_n = 1.0 / n as f64;
        let coefficients: Vec<f64> = (0..basis.len()).map(|j| 0.01 * (j as f64 - 7.0)).collect();
        let scalar = Residual {
            members: members.clone(),
            inv_n,
            basis_coefficients: coefficients.clone(),
            problem: &problem,
            blocked: None,
        };
        for precision in [BasisPrecision::F64, BasisPrecision::F32] {
            let member_part = member_blocks(&problem, &members, inv_n, sigma, precision).unwrap();
            let basis_part =
                basis_blocks(&problem, &basis, &coefficients, sigma, precision).unwrap();
            let blocks: Vec<&RbfBoundary> = member_part.iter().chain(&basis_part).collect();
            let blocked = Residual {
                members: members.clone(),
                inv_n,
                basis_coefficients: coefficients.clone(),
                problem: &problem,
                blocked: Some((&member_part, basis_part.clone())),
            };
            for i in [0, 5, 77, 4000, 14999] {
                let mut z = problem.row(i).to_vec();
                z[1] += 0.05;
                let (v1, n1) = blocked.evaluate(&basis, &z, true, sigma);
                let (v2, n2) = scalar.evaluate(&basis, &z, true, sigma);
                let (v3, n3) = blocked.evaluate(&basis, &z, false, sigma);
                assert!(n3.is_empty());
                assert_eq!(v1, v3);
                assert_eq!(n1.len(), d);
                // f64: the reference's rounding; f32: the runtime's bound on each block's
                // value and gradient (numerator_j = value z_j + sigma^2 grad_j), plus that.
                let scale = 1e-10 * v2.abs().max(1e-3);
                let (mut value_bound, mut grad_bound) = (scale, vec![0.0; d]);
                if precision == BasisPrecision::F32 {
                    for block in &blocks {
                        let mut g = vec![0.0; d];
                        value_bound += block.f32_error_bound(&z, &mut g).unwrap();
                        grad_bound.iter_mut().zip(&g).for_each(|(a, b)| *a += b);
                    }
                }
                assert!((v1 - v2).abs() <= value_bound, "point {i}: {v1} vs {v2}");
                for j in 0..d {
                    let bound = scale + value_bound * z[j].abs() + sigma * sigma * grad_bound[j];
                    assert!(
                        (n1[j] - n2[j]).abs() <= bound,
                        "point {i}: {n1:?} vs {n2:?}"
                    );
                }
            }
        }
    }

    /// The Gram rows of planes added two at a time (a resumed stop skips one QP) are the
    /// rows of adding them one by one, and the direct products.
    #[test]
    fn gram_rows_take_several_new_planes_at_once() {
        let mut rng = SplitMix64::new(8);
        let mut uniform = || rng.below(1 << 30) as f64 / (1u64 << 30) as f64;
        let planes: Vec<Plane> = (0..6)
            .map(|_| Plane {
                bits: Vec::new(),
                hash: 0,
                offset: 0.0,
                bias_component: uniform() - 0.5,
                whitened: (0..4).map(|_| uniform() - 0.5).collect(),
                last_active: 0,
                outside: Outside::default(),
            })
            .collect();
        let (mut one, mut two) = (Vec::new(), Vec::new());
        for m in 1..=6 {
            add_gram_rows(&mut one, &planes[..m], true);
            if m % 2 == 0 {
                add_gram_rows(&mut two, &planes[..m], true);
            }
        }
        assert_eq!(one, two);
        for (a, row) in one.iter().enumerate() {
            assert_eq!(row.len(), 6);
            for (b, &g) in row.iter().enumerate() {
                let direct = dot(&planes[a].whitened, &planes[b].whitened)
                    + planes[a].bias_component * planes[b].bias_component;
                assert_eq!(g, direct);
            }
        }
    }

    /// The primal along the line, evaluated directly.
    fn along(best: &BestPoint, w: &[f64], b: f64, f: &[f64], y: &[f64], c: f64, t: f64) -> f64 {
        let mut point = BestPoint {
            whitened: best.whitened.clone(),
            bias: best.bias,
            f: best.f.clone(),
        };
        point.advance(t, w, b, f);
        point.primal(y, c)
    }

    /// The breakpoint walk returns the minimiser over t >= 0: no point of a fine grid (nor a
    /// small step either side) is lower, on seeded random lines with and without a bias.
    #[test]
    fn line_search_finds_the_minimum_along_the_line() {
        let mut rng = SplitMix64::new(3);
        let mut uniform = || rng.below(1 << 30) as f64 / (1u64 << 30) as f64;
        for case in 0..40 {
            let (n, k) = (50 + case * 7, 1 + case % 6);
            let y: Vec<f64> = (0..n)
                .map(|_| if uniform() < 0.5 { -1.0 } else { 1.0 })
                .collect();
            let scale = [0.1, 1.0, 5.0][case % 3];
            let best = BestPoint {
                whitened: (0..k).map(|_| scale * (uniform() - 0.5)).collect(),
                bias: if case % 2 == 0 { 0.0 } else { uniform() - 0.5 },
                f: (0..n).map(|_| 3.0 * (uniform() - 0.5)).collect(),
            };
            let w: Vec<f64> = (0..k).map(|_| scale * (uniform() - 0.5)).collect();
            let b = if case % 2 == 0 { 0.0 } else { uniform() - 0.5 };
            let f: Vec<f64> = (0..n).map(|_| 3.0 * (uniform() - 0.5)).collect();
            let c = [0.01, 0.3, 10.0][case % 3];
            let t = line_search(&best, &w, b, &f, &y, c);
            assert!(t >= 0.0 && t.is_finite(), "case {case}: t = {t}");
            let h = along(&best, &w, b, &f, &y, c, t);
            let tol = 1e-12 * h.abs().max(1.0);
            for i in 0..=400 {
                let s = i as f64 * 0.01;
                let hs = along(&best, &w, b, &f, &y, c, s);
                assert!(h <= hs + tol, "case {case}: h({t}) = {h} > h({s}) = {hs}");
            }
            for s in [t - 1e-6, t + 1e-6] {
                if s >= 0.0 {
                    assert!(h <= along(&best, &w, b, &f, &y, c, s) + tol, "case {case}");
                }
            }
        }
    }
}
