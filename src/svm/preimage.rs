//! The RBF pre-image search of CPSP (step 4 of the iteration, see `cpsp`): a plane's
//! residual `g - P_B g` as an expansion over its members and the basis, the fixed-point
//! iteration towards its pre-image from seeded candidate violators, and the growth of the
//! basis by it. The sums run on the runtime's vectorised kernel expansion in fixed chunks
//! added in order, so a pre-image does not depend on the thread count.

use std::time::Instant;

use rayon::prelude::*;

use super::cpsp::{Plane, Times};
use super::kernel::{backward_solve, dot, set_bits, Basis, Problem};
use super::params::{BasisMethod, CpspParams};
use crate::model::boundary::RbfBoundary;
use crate::model::BasisPrecision;
use crate::util::hash::SplitMix64;

/// Terms per parallel task in the pre-image sums (fixed, for determinism).
pub(super) const PREIMAGE_CHUNK: usize = 1024;
/// Terms per blocked kernel expansion (and parallel task) of the vectorised pre-image sums.
pub(super) const BLOCKED_CHUNK: usize = 4096;
/// Seeded candidate starting points scored per pre-image.
pub(super) const PREIMAGE_CANDIDATES: usize = 8;
pub(super) const PREIMAGE_MAX_STEPS: usize = 20;
/// Fixed-point iteration stops when a step is shorter than this fraction of sigma.
pub(super) const PREIMAGE_STEP_TOL: f64 = 1e-4;

/// The residual r = g - P_B g of a plane, as an expansion over its members and the basis.
pub(super) struct Residual<'p, 'x> {
    pub(super) members: Vec<usize>,
    /// Coefficient of phi(x_i) is y_i / n.
    pub(super) inv_n: f64,
    /// Coefficients of phi(b_j) (negated projection beta).
    pub(super) basis_coefficients: Vec<f64>,
    pub(super) problem: &'p Problem<'x>,
    /// The same expansion in fixed chunks of blocked kernel expansions (the runtime's
    /// vectorised f64 evaluator): the members' chunks (shared by every pre-image of the plane)
    /// and the basis part's; `None` sums term by term ([`Self::evaluate_scalar`]).
    pub(super) blocked: Option<(&'p [RbfBoundary], Vec<RbfBoundary>)>,
}

/// Arithmetic of the pre-image sums: f32 lanes (the runtime's `F32` path, within its tested
/// error bound) evaluate twice the terms per instruction of f64 and took the pre-image search
/// of the 190 k default set from 70 to 15 s with the same FPR/TPR (BENCHMARKS.md); a pre-image
/// is a search for a good direction, not a value anything downstream depends on exactly.
pub(super) const PREIMAGE_PRECISION: BasisPrecision = BasisPrecision::F32;

/// The plane members' part of a residual in blocked chunks of [`BLOCKED_CHUNK`] terms; built once
/// per plane (its coefficients y_i / n never change while the basis grows towards it).
pub(super) fn member_blocks(
    problem: &Problem,
    members: &[usize],
    inv_n: f64,
    sigma: f64,
    precision: BasisPrecision,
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
            RbfBoundary::new(problem.d, sigma, 0.0, points, weights)
                .and_then(|b| b.with_precision(precision))
                .ok()
        })
        .collect()
}

/// The basis part of a residual (coefficients `-beta`), in chunks as [`member_blocks`].
pub(super) fn basis_blocks(
    problem: &Problem,
    basis: &Basis,
    coefficients: &[f64],
    sigma: f64,
    precision: BasisPrecision,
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
            .and_then(|b| b.with_precision(precision))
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
    pub(super) fn evaluate(
        &self,
        basis: &Basis,
        z: &[f64],
        numerator: bool,
        sigma: f64,
    ) -> (f64, Vec<f64>) {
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
    pub(super) fn evaluate_scalar(
        &self,
        basis: &Basis,
        z: &[f64],
        numerator: bool,
    ) -> (f64, Vec<f64>) {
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
/// independent enough to add. `problem` holds the points the sweeps cover (the plane members
/// shrinking left out enter through [`Plane::outside`]).
pub(super) fn grow_basis(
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
    let inv_n = total as f64 * problem.inv_n / keep as f64;
    let t = Instant::now();
    let blocked_members = if params.blocked_preimage {
        member_blocks(problem, &members, inv_n, params.sigma, PREIMAGE_PRECISION)
    } else {
        None
    };
    times.preimage += t.elapsed();
    let mut added = 0;
    let first_new = basis.len();
    while added < wanted && basis.len() < params.k_max {
        let t = Instant::now();
        let beta = backward_solve(&basis.chol, &planes[plane_index].whitened);
        let basis_coefficients: Vec<f64> = beta.iter().map(|b| -b).collect();
        let blocked = blocked_members.as_deref().and_then(|m| {
            Some((
                m,
                basis_blocks(
                    problem,
                    basis,
                    &basis_coefficients,
                    params.sigma,
                    PREIMAGE_PRECISION,
                )?,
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
        let grew = add_preimage(
            params,
            problem,
            basis,
            &mut planes[plane_index],
            &residual,
            rng,
            times,
        );
        members = residual.members;
        if !grew {
            break;
        }
        added += 1;
    }
    let t = Instant::now();
    extend_other_planes(problem, basis, planes, plane_index, first_new);
    times.basis_row += t.elapsed();
    added
}

/// Extends every plane but `target` by its whitened coordinates along the basis vectors from
/// `first_new` on. Only the target's are needed while the basis grows towards it (its next
/// pre-image); the others' products with the new rows are then summed in one pass over the
/// training set for all of them, rather than in one pass per new vector, with the same sums
/// in the same order as [`Basis::push`] would have done (the same bits).
fn extend_other_planes(
    problem: &Problem,
    basis: &Basis,
    planes: &mut [Plane],
    target: usize,
    first_new: usize,
) {
    let rows = first_new..basis.len();
    if rows.is_empty() {
        return;
    }
    let others: Vec<usize> = (0..planes.len()).filter(|&p| p != target).collect();
    let bits: Vec<&[u64]> = others.iter().map(|&p| planes[p].bits.as_slice()).collect();
    let mut products = basis.plane_products(problem, rows.clone(), &bits);
    // Members left out by shrinking: their own kernel rows, one task per plane that has any.
    products
        .par_iter_mut()
        .zip(&others)
        .filter(|(_, &p)| !planes[p].outside.is_empty())
        .for_each(|(row_products, &p)| {
            for (r, v) in row_products.iter_mut().zip(rows.clone()) {
                *r += planes[p].outside.product(basis, v);
            }
        });
    for (&p, row_products) in others.iter().zip(products) {
        let plane = &mut planes[p];
        for (v, r_new) in rows.clone().zip(row_products) {
            extend_whitened(plane, &basis.chol[v], r_new);
        }
    }
}

/// Appends a plane's whitened coordinate along the basis vector whose Cholesky row is `l`
/// (k + 1 entries), from the plane's product `r_new` with that vector: the new entry of
/// L^{-1} r, given the plane's first k entries.
fn extend_whitened(plane: &mut Plane, l: &[f64], r_new: f64) {
    let k = l.len() - 1;
    let u_new = (r_new - dot(&l[..k], &plane.whitened)) / l[k];
    plane.whitened.push(u_new);
}

/// Adds one basis vector for `residual` (of plane `target`) and extends the target's whitened
/// coordinates; false if no candidate was independent enough. The other planes are extended
/// afterwards ([`extend_other_planes`]).
pub(super) fn add_preimage(
    params: &CpspParams,
    problem: &Problem,
    basis: &mut Basis,
    target: &mut Plane,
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
        if let Some((l, products)) = basis.push(problem, &z, &[target.bits.as_slice()]) {
            let mut product = products[0];
            if !target.outside.is_empty() {
                product += target.outside.product(basis, basis.len() - 1);
            }
            extend_whitened(target, &l, product);
            added = true;
            break;
        }
    }
    times.basis_row += t.elapsed();
    added
}
