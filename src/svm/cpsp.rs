//! Cutting-Plane Subspace Pursuit (Joachims & Yu 2009) for the RBF kernel, by default with the
//! OCAS line search and cutting point (Franc & Sonnenburg 2009).
//!
//! Each iteration:
//! 1. evaluates f = K(X, B) w (+ b) on the training set for the working-set solution w. With
//!    `line_search` (the default) it moves the best point so far, w_best, to the exact minimiser
//!    of the primal on the ray from w_best through w (f is linear in w, so f at w_best is kept
//!    and the line is a convex piecewise quadratic), and cuts at w_cut = (1 - mu) w_best + mu w;
//!    without it, w_cut = w as in SVM-perf;
//! 2. stops when the gap is at most epsilon: with the line search (P(w_best) - dual) / C1, which
//!    bounds w_best's distance to the optimum within span(B); without it the most violated
//!    constraint's violation at w (mean hinge loss minus the working set's slack), SVM-perf's test;
//! 3. adds the plane of the most violated 1-slack constraint at w_cut, c_i = [y_i f_i < 1],
//!    g = (1/n) sum_i c_i y_i phi(x_i) with offset delta = (1/n) sum_i c_i, stored by its products
//!    r = K_B,X c_y with the basis (a second read of K(B, X) with the line search, fused into the
//!    first without); its projection onto span(B) is beta = K_BB^{-1} r, kept as u = L^{-1} r
//!    (L L^T = K_BB) so that <g_t, g_s>_B = u_t . u_s;
//! 4. while |B| < k_max, adds the RBF pre-image of the new plane's residual g - P_B g (fixed-point
//!    iteration z <- sum_i a_i K(x_i, z) x_i / sum_i a_i K(x_i, z), started from the best of a few
//!    seeded candidate violators) and extends every plane's u by one entry, which is exactly the
//!    re-projection of all planes onto the grown basis (least squares in the RKHS via Cholesky);
//!    w_best stays in the old span, so its whitened coordinates just gain a zero;
//! 5. solves the reduced dual QP over the working set (exact, warm-started active set,
//!    [`super::qp`]) and drops planes inactive for `drop_inactive_after` iterations.
//!
//! The answer is w_best with the line search, the last working-set solution without. The line
//! search costs a second pass over K(B, X) per iteration but cuts near the best point, where the
//! planes describe the objective well: on the 30 deg SCA data it took 6x fewer iterations and
//! reached a lower primal (BENCHMARKS.md).
//!
//! Because w lies in span(B), <w, P_B g> = <w, g>: the QP over projected planes is the exact
//! 1-slack problem restricted to span(B), so the primal objective reported is the true one.
//!
//! Filling: when the violation drops below epsilon before the basis is full, iterations continue
//! (the current most violated plane supplies the residual to pre-image) because SVM-perf fills its
//! budget and more basis vectors can only enlarge the span; filling stops at k_max, when no new
//! independent basis vector is found, or after `fill_patience` iterations without a 1e-4 relative
//! primal improvement.

use std::time::{Duration, Instant};

use ndarray::{Array1, ArrayView1, ArrayView2};
use rayon::prelude::*;

use super::kernel::{backward_solve, dot, forward_solve, set_bits, Basis, Problem, CHUNK_COLS};
use super::params::{BasisMethod, CpspParams};
use super::qp::solve_reporting_fallback;
use super::{validate_training_set, SparseRbfModel, SvmError};
use crate::model::boundary::RbfBoundary;
use crate::util::hash::SplitMix64;

/// Terms per parallel task in the pre-image sums (fixed, for determinism).
const PREIMAGE_CHUNK: usize = 1024;
/// Terms per blocked kernel expansion (and parallel task) of the vectorised pre-image sums.
const BLOCKED_CHUNK: usize = 4096;
/// Seeded candidate starting points scored per pre-image.
const PREIMAGE_CANDIDATES: usize = 8;
const PREIMAGE_MAX_STEPS: usize = 20;
/// Fixed-point iteration stops when a step is shorter than this fraction of sigma.
const PREIMAGE_STEP_TOL: f64 = 1e-4;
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
}

/// A cutting plane of the working set.
struct Plane {
    bits: Vec<u64>,
    hash: u64,
    /// delta_t = (1/n) sum_i c_i.
    offset: f64,
    /// (1/n) sum_i c_i y_i: the plane's component along the constant bias feature.
    bias_component: f64,
    /// L^{-1} K_B,X c_y: whitened coordinates of the plane's projection onto span(B).
    whitened: Vec<f64>,
    last_active: usize,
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
    let cache_rows =
        ((params.cache_bytes - block_bytes) / (n * std::mem::size_of::<f32>())).min(params.k_max);

    let problem = Problem::new(x, y, params.gamma());
    let mut basis = Basis::new(&problem, cache_rows);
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
            basis.push(&problem, &z, &[]);
        }
        times.basis_row += t.elapsed();
    }

    let mut iteration = 0usize;
    let mut max_working_set_size = 0usize;
    let mut qp_fallbacks = 0usize;
    let mut best_fill_primal = f64::INFINITY;
    let mut converged_at = None;
    let mut fill_stall = 0usize;
    let words = n.div_ceil(64);
    let inv_n = 1.0 / n as f64;
    // With `line_search`: the best point so far (whitened w, bias, f on the training set) and
    // the last line-search step.
    let mut best = BestPoint::default();
    let mut last_step = 0.0;
    let (violation, primal, converged) = loop {
        iteration += 1;
        // 1. The point to cut at, f there on the full training set, and (plain CPSP, where the
        // cut is the working-set solution itself) the products of its plane with the basis, all
        // in one pass over K(B, X).
        weights.resize(basis.len(), 0.0);
        let t = Instant::now();
        let (f, mut products) = if params.line_search {
            let f_ws = basis.values(&problem, &weights, bias);
            times.kernel += t.elapsed();
            let t = Instant::now();
            best.whitened.resize(basis.len(), 0.0);
            if iteration == 1 {
                best.f = f_ws.clone();
                best.bias = bias;
            } else {
                last_step = line_search(&best, &whitened_w, bias, &f_ws, &problem.y, params.c);
                best.advance(last_step, &whitened_w, bias, &f_ws);
            }
            let mu = params.cutting_point;
            let f_cut: Vec<f64> = best
                .f
                .iter()
                .zip(&f_ws)
                .map(|(b, w)| (1.0 - mu) * b + mu * w)
                .collect();
            times.line_search += t.elapsed();
            (f_cut, None)
        } else {
            let pass = basis.pass(&problem, &weights, bias);
            times.kernel += t.elapsed();
            (pass.f, Some(pass.products))
        };
        let mut bits = vec![0u64; words];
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
                break (violation, primal, true);
            }
        }
        if iteration >= params.max_iterations {
            break (violation, primal, filling);
        }

        // 2. Add the plane (unless the working set already holds it).
        let hash = hash_bits(&bits);
        let existing = planes.iter().position(|p| p.hash == hash && p.bits == bits);
        let plane_index = match existing {
            Some(index) => index,
            None => {
                let products = match products.take() {
                    Some(p) => p,
                    None => {
                        let t = Instant::now();
                        let p = basis.plane_products(&problem, &bits);
                        times.kernel += t.elapsed();
                        p
                    }
                };
                planes.push(Plane {
                    whitened: forward_solve(&basis.chol, &products),
                    bits,
                    hash,
                    offset: count as f64 * inv_n,
                    bias_component: signed * inv_n,
                    last_active: iteration,
                });
                alpha.push(0.0);
                planes.len() - 1
            }
        };

        // 3. Grow the basis towards the plane's residual.
        let mut grew = false;
        if basis.len() < params.k_max && count > 0 {
            grew = grow_basis(
                params,
                &problem,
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
            break (violation, primal, filling);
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
        while gram_rows.len() < m {
            let a = gram_rows.len();
            let row: Vec<f64> = planes
                .iter()
                .map(|p| {
                    let mut g = dot(&planes[a].whitened, &p.whitened);
                    if params.bias {
                        g += planes[a].bias_component * p.bias_component;
                    }
                    g
                })
                .collect();
            for (b, r) in gram_rows.iter_mut().enumerate() {
                r.push(row[b]);
            }
            gram_rows.push(row);
        }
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
    };
    Ok((model, report))
}

/// Wall time per part of an iteration (see [`CpspReport`]).
#[derive(Default)]
struct Times {
    kernel: Duration,
    line_search: Duration,
    preimage: Duration,
    basis_row: Duration,
    qp: Duration,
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

fn hash_bits(bits: &[u64]) -> u64 {
    bits.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &w| {
        (h ^ w).wrapping_mul(0x0000_0100_0000_01b3).rotate_left(5)
    })
}

/// The residual r = g - P_B g of a plane, as an expansion over its members and the basis.
struct Residual<'p, 'x> {
    members: Vec<usize>,
    /// Coefficient of phi(x_i) is y_i / n.
    inv_n: f64,
    /// Coefficients of phi(b_j) (negated projection beta).
    basis_coefficients: Vec<f64>,
    problem: &'p Problem<'x>,
    /// The same expansion in fixed chunks of blocked kernel expansions (the runtime's
    /// vectorised f64 evaluator): the members' chunks (shared by every pre-image of the plane)
    /// and the basis part's; `None` sums term by term ([`Self::evaluate_scalar`]).
    blocked: Option<(&'p [RbfBoundary], Vec<RbfBoundary>)>,
}

/// The plane members' part of a residual in blocked chunks of [`BLOCKED_CHUNK`] terms; built once
/// per plane (its coefficients y_i / n never change while the basis grows towards it).
fn member_blocks(
    problem: &Problem,
    members: &[usize],
    inv_n: f64,
    sigma: f64,
) -> Option<Vec<RbfBoundary>> {
    members
        .chunks(BLOCKED_CHUNK)
        .map(|chunk| {
            let mut points = Vec::with_capacity(chunk.len() * problem.d);
            let weights: Vec<f64> = chunk
                .iter()
                .map(|&i| {
                    points.extend_from_slice(problem.row(i));
                    inv_n * problem.y[i]
                })
                .collect();
            RbfBoundary::new(problem.d, sigma, 0.0, points, weights).ok()
        })
        .collect()
}

/// The basis part of a residual (coefficients `-beta`), in chunks as [`member_blocks`].
fn basis_blocks(
    problem: &Problem,
    basis: &Basis,
    coefficients: &[f64],
    sigma: f64,
) -> Option<Vec<RbfBoundary>> {
    let d = problem.d;
    (0..coefficients.len())
        .step_by(BLOCKED_CHUNK)
        .map(|s| {
            let e = (s + BLOCKED_CHUNK).min(coefficients.len());
            RbfBoundary::new(
                d,
                sigma,
                0.0,
                basis.points[s * d..e * d].to_vec(),
                coefficients[s..e].to_vec(),
            )
            .ok()
        })
        .collect()
}

impl Residual<'_, '_> {
    /// r(z) = <r, phi(z)> and, if asked, the fixed-point numerator sum_i a_i K(c_i, z) c_i.
    ///
    /// With the blocked chunks: r(z) and its gradient per chunk (in parallel, summed in chunk
    /// order, so thread-count free), and the numerator from the gradient: for the RBF kernel
    /// grad r(z) = sum_i a_i K(c_i, z) (c_i - z) / sigma^2, so the numerator is
    /// r(z) z + sigma^2 grad r(z).
    fn evaluate(&self, basis: &Basis, z: &[f64], numerator: bool, sigma: f64) -> (f64, Vec<f64>) {
        let Some((members, basis_part)) = &self.blocked else {
            return self.evaluate_scalar(basis, z, numerator);
        };
        let d = self.problem.d;
        let blocks: Vec<&RbfBoundary> = members.iter().chain(basis_part).collect();
        let parts: Vec<(f64, Vec<f64>)> = blocks
            .par_iter()
            .map(|block| {
                if numerator {
                    let mut grad = vec![0.0; d];
                    let value = block.gamma_gradient(z, &mut grad).unwrap_or(f64::NAN);
                    (value, grad)
                } else {
                    (block.gamma(z).unwrap_or(f64::NAN), Vec::new())
                }
            })
            .collect();
        let mut value = 0.0;
        let mut grad = vec![0.0; if numerator { d } else { 0 }];
        for (v, part) in parts {
            value += v;
            for (g, p) in grad.iter_mut().zip(part) {
                *g += p;
            }
        }
        let s2 = sigma * sigma;
        let num = grad
            .iter()
            .zip(z)
            .map(|(g, zj)| value * zj + s2 * g)
            .collect();
        (value, num)
    }

    /// [`Self::evaluate`] term by term in f64 (the reference the blocked path is tested against,
    /// and the fallback when an expansion cannot be blocked).
    fn evaluate_scalar(&self, basis: &Basis, z: &[f64], numerator: bool) -> (f64, Vec<f64>) {
        let problem = self.problem;
        let d = problem.d;
        // Fixed tasks (member chunks, then basis chunks) summed in order: thread-count free.
        let member_tasks = self.members.len().div_ceil(PREIMAGE_CHUNK);
        let basis_tasks = self.basis_coefficients.len().div_ceil(PREIMAGE_CHUNK);
        let parts: Vec<(f64, Vec<f64>)> = (0..member_tasks + basis_tasks)
            .into_par_iter()
            .map(|task| {
                let mut value = 0.0;
                let mut num = if numerator { vec![0.0; d] } else { Vec::new() };
                let mut term = |a: f64, point: &[f64]| {
                    value += a;
                    if numerator {
                        for (nj, xj) in num.iter_mut().zip(point) {
                            *nj += a * xj;
                        }
                    }
                };
                if task < member_tasks {
                    let s = task * PREIMAGE_CHUNK;
                    let e = (s + PREIMAGE_CHUNK).min(self.members.len());
                    for &i in &self.members[s..e] {
                        let xi = problem.row(i);
                        let a = self.inv_n * problem.y[i] * problem.exact_kernel(xi, z);
                        term(a, xi);
                    }
                } else {
                    let s = (task - member_tasks) * PREIMAGE_CHUNK;
                    let e = (s + PREIMAGE_CHUNK).min(self.basis_coefficients.len());
                    for j in s..e {
                        let bj = basis.point(j, d);
                        term(self.basis_coefficients[j] * problem.exact_kernel(bj, z), bj);
                    }
                }
                (value, num)
            })
            .collect();
        let mut value = 0.0;
        let mut num = vec![0.0; if numerator { d } else { 0 }];
        for (v, part) in parts {
            value += v;
            for (nj, pj) in num.iter_mut().zip(part) {
                *nj += pj;
            }
        }
        (value, num)
    }
}

/// Adds up to `basis_per_iteration` basis vectors for plane `plane_index`'s residual, re-projecting the plane
/// after each so the next pre-image targets what the previous ones left; returns how many were
/// independent enough to add.
fn grow_basis(
    params: &CpspParams,
    problem: &Problem,
    basis: &mut Basis,
    planes: &mut [Plane],
    plane_index: usize,
    rng: &mut SplitMix64,
    times: &mut Times,
) -> usize {
    // The loop below also stops at k_max.
    let wanted = params.basis_per_iteration.max(1);
    // The pre-image only needs the residual's shape near its peaks: a seeded subsample of the
    // plane's members (rescaled to the full sum) costs O(preimage_members) per step, not O(n).
    let mut members: Vec<usize> = set_bits(&planes[plane_index].bits, 0, problem.n).collect();
    let total = members.len();
    if total == 0 {
        return 0;
    }
    let keep = params.preimage_members.clamp(1, total);
    if keep < total {
        for i in 0..keep {
            let j = i + rng.below(total - i);
            members.swap(i, j);
        }
        members.truncate(keep);
        members.sort_unstable();
    }
    let inv_n = total as f64 / (keep as f64 * problem.n as f64);
    let t = Instant::now();
    let blocked_members = if params.blocked_preimage {
        member_blocks(problem, &members, inv_n, params.sigma)
    } else {
        None
    };
    times.preimage += t.elapsed();
    let mut added = 0;
    while added < wanted && basis.len() < params.k_max {
        let t = Instant::now();
        let beta = backward_solve(&basis.chol, &planes[plane_index].whitened);
        let basis_coefficients: Vec<f64> = beta.iter().map(|b| -b).collect();
        let blocked = blocked_members.as_deref().and_then(|m| {
            Some((
                m,
                basis_blocks(problem, basis, &basis_coefficients, params.sigma)?,
            ))
        });
        let residual = Residual {
            members: std::mem::take(&mut members),
            inv_n,
            basis_coefficients,
            problem,
            blocked,
        };
        times.preimage += t.elapsed();
        let grew = add_preimage(params, problem, basis, planes, &residual, rng, times);
        members = residual.members;
        if !grew {
            break;
        }
        added += 1;
    }
    added
}

/// Adds one basis vector for `residual`; false if none was independent enough.
fn add_preimage(
    params: &CpspParams,
    problem: &Problem,
    basis: &mut Basis,
    planes: &mut [Plane],
    residual: &Residual,
    rng: &mut SplitMix64,
    times: &mut Times,
) -> bool {
    let t = Instant::now();
    let d = problem.d;
    // Seeded candidates among the plane's members, best |r(x)| first.
    let mut candidates: Vec<(f64, usize)> = (0..PREIMAGE_CANDIDATES.min(residual.members.len()))
        .map(|_| residual.members[rng.below(residual.members.len())])
        .map(|i| {
            let xi = problem.row(i);
            (residual.evaluate(basis, xi, false, params.sigma).0.abs(), i)
        })
        .collect();
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    candidates.dedup_by_key(|c| c.1);

    let mut proposals: Vec<Vec<f64>> = Vec::new();
    if params.basis_method == BasisMethod::FixedPointPreimage {
        if let Some(&(score, start)) = candidates.first() {
            let mut z: Vec<f64> = problem.row(start).to_vec();
            let mut best = (score, z.clone());
            for _ in 0..PREIMAGE_MAX_STEPS {
                let (value, num) = residual.evaluate(basis, &z, true, params.sigma);
                if value.abs() > best.0 {
                    best = (value.abs(), z.clone());
                }
                if value.abs() < 1e-300 {
                    break;
                }
                let next: Vec<f64> = num.iter().map(|v| v / value).collect();
                if next.iter().any(|v| !v.is_finite()) {
                    break;
                }
                let step2: f64 = next.iter().zip(&z).map(|(a, b)| (a - b) * (a - b)).sum();
                z = next;
                if step2 < (PREIMAGE_STEP_TOL * params.sigma).powi(2) {
                    let (value, _) = residual.evaluate(basis, &z, false, params.sigma);
                    if value.abs() > best.0 {
                        best = (value.abs(), z.clone());
                    }
                    break;
                }
            }
            proposals.push(best.1);
        }
    }
    proposals.extend(candidates.iter().map(|&(_, i)| problem.row(i).to_vec()));
    times.preimage += t.elapsed();

    let t = Instant::now();
    let mut added = false;
    for z in proposals {
        debug_assert_eq!(z.len(), d);
        let plane_bits: Vec<&[u64]> = planes.iter().map(|p| p.bits.as_slice()).collect();
        if let Some((l, products)) = basis.push(problem, &z, &plane_bits) {
            let k = l.len() - 1;
            let diag = l[k];
            for (plane, r_new) in planes.iter_mut().zip(products) {
                let u_new = (r_new - dot(&l[..k], &plane.whitened)) / diag;
                plane.whitened.push(u_new);
            }
            added = true;
            break;
        }
    }
    times.basis_row += t.elapsed();
    added
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let member_part = member_blocks(&problem, &members, inv_n, sigma).unwrap();
        let basis_part = basis_blocks(&problem, &basis, &coefficients, sigma).unwrap();
        let blocked = Residual {
            members: members.clone(),
            inv_n,
            basis_coefficients: coefficients.clone(),
            problem: &problem,
            blocked: Some((&member_part, basis_part)),
        };
        let scalar = Residual {
            members,
            inv_n,
            basis_coefficients: coefficients,
            problem: &problem,
            blocked: None,
        };
        for i in [0, 5, 77, 4000, 14999] {
            let mut z = problem.row(i).to_vec();
            z[1] += 0.05;
            let (v1, n1) = blocked.evaluate(&basis, &z, true, sigma);
            let (v2, n2) = scalar.evaluate(&basis, &z, true, sigma);
            let (v3, n3) = blocked.evaluate(&basis, &z, false, sigma);
            assert!(n3.is_empty());
            assert_eq!(v1, v3);
            let scale = v2.abs().max(1e-3);
            assert!((v1 - v2).abs() <= 1e-10 * scale, "point {i}: {v1} vs {v2}");
            assert_eq!(n1.len(), d);
            for (a, b) in n1.iter().zip(&n2) {
                assert!((a - b).abs() <= 1e-10 * scale, "point {i}: {a} vs {b}");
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
