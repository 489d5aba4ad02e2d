//! Expectation-maximisation with full covariances, seeded by k-means++ and Lloyd.
//!
//! # Determinism
//! Every pass over the data is split into fixed chunks of [`CHUNK_SIZE`] rows,
//! independent of the thread count. Each chunk is processed sequentially in row order by
//! one rayon task, the per-chunk results are collected into a `Vec` (which keeps chunk
//! order) and summed sequentially. Floating-point sums therefore happen in the same order
//! whatever the number of threads, and the same seed gives a bit-identical model.
//!
//! # Memory
//! The E-step never stores the n x K responsibility matrix: each chunk accumulates the
//! sufficient statistics (N_k, sum r x, sum r x x^T, log-likelihood) of its rows.
//!
//! # Numerics
//! Sufficient statistics are accumulated about the data's mean (a fixed shift), which
//! keeps `E[x x^T] - mu mu^T` from cancelling catastrophically on data far from the
//! origin. Densities are always evaluated in the original coordinates with the model's
//! own evaluation code, so the recorded log-likelihood equals
//! [`GaussianMixture::mean_log_likelihood`] on the training data to the bit.
//!
//! # Speed
//! 3-D data (workspace models) runs the E-step, Lloyd and the hard assignment in
//! `fast3`: all K components of a point on f64 vector lanes (AVX2 when the CPU has it),
//! with the bits of the generic per-point loops here, which every other dimension runs
//! and which the tests compare it with.

use linfa::traits::Fit;
use linfa::DatasetBase;
use ndarray::{ArrayBase, ArrayView2, Data, Ix2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod fast3;
mod kmeans;

use kmeans::{hard_assignment_stats, kmeans_plus_plus, lloyd};

use super::error::GmmError;
use super::model::{check_finite, copy_row, GaussianMixture};
use super::params::GmmParams;
use super::CHUNK_SIZE;
use tandem_runtime::gmm::linalg::log_sum_exp_scaled;

/// A component whose responsibility mass `N_k` falls below this (in points) is treated
/// as empty: its mean and covariance are kept from the previous iteration (so no 0/0
/// NaN appears) and its weight becomes `N_k / n`, tiny or zero. A zero-weight component
/// stays inert for the rest of the run; it still counts in `n_parameters`, so BIC/AIC
/// penalise fits that wasted a component.
pub const EMPTY_COMPONENT_MASS: f64 = 1e-8;

/// Result of [`GmmParams::fit`]: the best restart's model and how its run went.
///
/// Non-convergence within `max_iter` is not an error: check `converged`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The fitted mixture of the best restart.
    pub model: GaussianMixture,
    /// Whether the best restart stopped on `tol` rather than on `max_iter`.
    pub converged: bool,
    /// Number of EM iterations (M-steps) the best restart ran.
    pub iterations: usize,
    /// Mean log-likelihood of the training data for the best restart: entry 0 is the
    /// k-means initialisation, entry `i` the model after the `i`-th M-step. The last entry
    /// is the returned model's mean log-likelihood.
    pub log_likelihood_history: Vec<f64>,
    /// Index (0-based) of the restart that won.
    pub best_restart: usize,
    /// Final mean log-likelihood of every restart, in restart order.
    pub restart_log_likelihoods: Vec<f64>,
}

impl FitReport {
    /// Mean log-likelihood of the training data under the returned model.
    pub fn mean_log_likelihood(&self) -> f64 {
        self.log_likelihood_history
            .last()
            .copied()
            .unwrap_or(f64::NEG_INFINITY)
    }
}

/// Rejects data EM cannot work on: no rows, no columns, fewer rows than components,
/// non-finite values.
pub(crate) fn validate_data(data: &ArrayView2<f64>, n_components: usize) -> Result<(), GmmError> {
    if data.nrows() == 0 {
        return Err(GmmError::EmptyData);
    }
    if data.ncols() == 0 {
        return Err(GmmError::ZeroDimension);
    }
    if data.nrows() < n_components {
        return Err(GmmError::TooFewPoints {
            n_points: data.nrows(),
            n_components,
        });
    }
    check_finite(data)
}

impl GmmParams {
    /// Given initial centres must be `n_components x dim` ([`GmmParams::check`] has seen
    /// that they are whole rows of finite numbers; only the data tells `dim`).
    fn check_initial_centres(&self, dim: usize) -> Result<(), GmmError> {
        match &self.initial_centres {
            Some(c) if c.len() != self.n_components * dim => Err(GmmError::InvalidParameter {
                name: "initial_centres",
                expected: "n_components x dim numbers",
                got: format!(
                    "{} for {} components of dimension {dim}",
                    c.len(),
                    self.n_components
                ),
            }),
            _ => Ok(()),
        }
    }

    /// Fits the mixture to `data` (n x d, one point per row): `n_restarts` independent
    /// EM runs, keeping the one with the highest final mean log-likelihood (ties: the
    /// lowest restart index). From given initial centres every restart would start (and
    /// end) alike, so one EM runs ([`GmmParams::effective_restarts`]).
    ///
    /// Runs in the current rayon thread pool; the result is bit-identical for any number
    /// of threads.
    ///
    /// Note: the inherent method shadows `linfa::traits::Fit::fit` in method-call syntax;
    /// call the trait as `Fit::fit(&params, &dataset)`.
    pub fn fit(&self, data: ArrayView2<f64>) -> Result<FitReport, GmmError> {
        self.validate()?;
        validate_data(&data, self.n_components)?;
        self.check_initial_centres(data.ncols())?;
        let centre = column_means(&data);
        let mut best: Option<RunResult> = None;
        let restarts = self.effective_restarts();
        let mut restart_log_likelihoods = Vec::with_capacity(restarts);
        for restart in 0..restarts {
            let run = self.run_em(&data, &centre, restart)?;
            let ll = run.final_log_likelihood();
            restart_log_likelihoods.push(ll);
            let better = match &best {
                None => true,
                Some(b) => ll > b.final_log_likelihood(),
            };
            if better {
                best = Some(run);
            }
        }
        let best = best.ok_or(GmmError::InvalidParameter {
            name: "n_restarts",
            expected: "at least 1",
            got: "0".into(),
        })?;
        Ok(best.into_report(restart_log_likelihoods))
    }

    /// Runs only restart `restart` (0-based) of [`fit`](Self::fit), whatever
    /// `n_restarts` says: its seeding stream is the same as inside a multi-restart fit,
    /// so `fit` returns exactly the best of `fit_restart(0..n_restarts)`.
    pub fn fit_restart(
        &self,
        data: ArrayView2<f64>,
        restart: usize,
    ) -> Result<FitReport, GmmError> {
        self.validate()?;
        validate_data(&data, self.n_components)?;
        self.check_initial_centres(data.ncols())?;
        let centre = column_means(&data);
        let run = self.run_em(&data, &centre, restart)?;
        let ll = run.final_log_likelihood();
        let mut report = run.into_report(vec![ll]);
        report.best_restart = restart;
        Ok(report)
    }

    /// One EM run from the k-means seeding of restart `restart`.
    fn run_em(
        &self,
        data: &ArrayView2<f64>,
        centre: &[f64],
        restart: usize,
    ) -> Result<RunResult, GmmError> {
        let n = data.nrows() as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(restart as u64);

        let centres = match &self.initial_centres {
            Some(c) => c.clone(),
            None => {
                let seeded = kmeans_plus_plus(data, self.n_components, &mut rng);
                lloyd(data, seeded, self.n_components, self.lloyd_iters)
            }
        };
        let hard = hard_assignment_stats(data, &centres, self.n_components, centre);
        let fallback = init_fallback(&hard, &centres, self.reg);
        let mut model = m_step(&hard, centre, self.reg, &fallback)?;

        let mut stats = e_step(data, &model, centre);
        let mut ll = stats.log_likelihood / n;
        let mut history = vec![ll];
        let mut converged = false;
        let mut iterations = 0;
        while iterations < self.max_iter {
            let next = m_step(&stats, centre, self.reg, &model)?;
            let next_stats = e_step(data, &next, centre);
            let next_ll = next_stats.log_likelihood / n;
            iterations += 1;
            history.push(next_ll);
            model = next;
            stats = next_stats;
            if (next_ll - ll).abs() < self.tol {
                converged = true;
                break;
            }
            ll = next_ll;
        }
        Ok(RunResult {
            model,
            converged,
            iterations,
            history,
            restart,
        })
    }
}

/// linfa entry point: fits on the dataset's records (targets are ignored) and returns the
/// best restart's model. Use the inherent [`GmmParams::fit`] for the full [`FitReport`].
impl<D: Data<Elem = f64>, T> Fit<ArrayBase<D, Ix2>, T, GmmError> for GmmParams {
    type Object = GaussianMixture;

    fn fit(
        &self,
        dataset: &DatasetBase<ArrayBase<D, Ix2>, T>,
    ) -> Result<GaussianMixture, GmmError> {
        GmmParams::fit(self, dataset.records.view()).map(|report| report.model)
    }
}

struct RunResult {
    model: GaussianMixture,
    converged: bool,
    iterations: usize,
    history: Vec<f64>,
    restart: usize,
}

impl RunResult {
    fn final_log_likelihood(&self) -> f64 {
        self.history.last().copied().unwrap_or(f64::NEG_INFINITY)
    }

    fn into_report(self, restart_log_likelihoods: Vec<f64>) -> FitReport {
        FitReport {
            model: self.model,
            converged: self.converged,
            iterations: self.iterations,
            log_likelihood_history: self.history,
            best_restart: self.restart,
            restart_log_likelihoods,
        }
    }
}

/// Means and covariances used for components that receive no mass.
trait ComponentFallback {
    fn mean(&self, k: usize) -> &[f64];
    fn covariance(&self, k: usize) -> &[f64];
}

impl ComponentFallback for GaussianMixture {
    fn mean(&self, k: usize) -> &[f64] {
        let d = self.dim();
        &self.means_flat()[k * d..(k + 1) * d]
    }
    fn covariance(&self, k: usize) -> &[f64] {
        let dd = self.dim() * self.dim();
        &self.covariances_flat()[k * dd..(k + 1) * dd]
    }
}

/// Fallback for the initial M-step: an empty k-means cluster keeps its centre and gets
/// the whole data set's covariance.
struct InitFallback {
    dim: usize,
    centres: Vec<f64>,
    covariance: Vec<f64>,
}

impl ComponentFallback for InitFallback {
    fn mean(&self, k: usize) -> &[f64] {
        &self.centres[k * self.dim..(k + 1) * self.dim]
    }
    fn covariance(&self, _k: usize) -> &[f64] {
        &self.covariance
    }
}

fn init_fallback(stats: &SuffStats, centres: &[f64], reg: f64) -> InitFallback {
    let d = stats.dim;
    let mut total = SuffStats::zeros(1, d);
    for k in 0..stats.n_components {
        total.mass[0] += stats.mass[k];
        for i in 0..d {
            total.sum[i] += stats.sum[k * d + i];
        }
        for ij in 0..d * d {
            total.sum_sq[ij] += stats.sum_sq[k * d * d + ij];
        }
    }
    let mut covariance = vec![0.0; d * d];
    let mut shifted_mean = vec![0.0; d];
    covariance_from_stats(&total, 0, reg, &mut shifted_mean, &mut covariance);
    InitFallback {
        dim: d,
        centres: centres.to_vec(),
        covariance,
    }
}

/// Sufficient statistics of a (soft or hard) assignment, about the shift `centre`:
/// `mass[k] = sum_i r_ik`, `sum[k] = sum_i r_ik (x_i - c)`, `sum_sq[k] = sum_i r_ik
/// (x_i - c)(x_i - c)^T` (upper triangle, row-major d x d), and the log-likelihood.
#[derive(Debug, Clone)]
struct SuffStats {
    n_components: usize,
    dim: usize,
    mass: Vec<f64>,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    log_likelihood: f64,
}

impl SuffStats {
    fn zeros(n_components: usize, dim: usize) -> Self {
        SuffStats {
            n_components,
            dim,
            mass: vec![0.0; n_components],
            sum: vec![0.0; n_components * dim],
            sum_sq: vec![0.0; n_components * dim * dim],
            log_likelihood: 0.0,
        }
    }

    fn add_assign(&mut self, other: &SuffStats) {
        for (a, b) in self.mass.iter_mut().zip(&other.mass) {
            *a += b;
        }
        for (a, b) in self.sum.iter_mut().zip(&other.sum) {
            *a += b;
        }
        for (a, b) in self.sum_sq.iter_mut().zip(&other.sum_sq) {
            *a += b;
        }
        self.log_likelihood += other.log_likelihood;
    }

    /// Adds point `shifted` (already `x - c`) with weight `r` to component `k`.
    ///
    /// 2-D and 3-D (DS schedules, workspace models) run a copy unrolled at compile time,
    /// with the same operations in the same order as the generic loop.
    #[inline]
    fn accumulate(&mut self, k: usize, r: f64, shifted: &[f64]) {
        match self.dim {
            2 => self.accumulate_fixed::<2>(k, r, shifted),
            3 => self.accumulate_fixed::<3>(k, r, shifted),
            _ => self.accumulate_generic(k, r, shifted),
        }
    }

    #[inline(always)]
    fn accumulate_fixed<const D: usize>(&mut self, k: usize, r: f64, shifted: &[f64]) {
        self.mass[k] += r;
        let sum = &mut self.sum[k * D..(k + 1) * D];
        for i in 0..D {
            sum[i] += r * shifted[i];
        }
        let sum_sq = &mut self.sum_sq[k * D * D..(k + 1) * D * D];
        for i in 0..D {
            let rxi = r * shifted[i];
            for j in i..D {
                sum_sq[i * D + j] += rxi * shifted[j];
            }
        }
    }

    #[inline]
    fn accumulate_generic(&mut self, k: usize, r: f64, shifted: &[f64]) {
        let d = self.dim;
        self.mass[k] += r;
        let sum = &mut self.sum[k * d..(k + 1) * d];
        for (s, x) in sum.iter_mut().zip(shifted) {
            *s += r * x;
        }
        let sum_sq = &mut self.sum_sq[k * d * d..(k + 1) * d * d];
        for (i, xi) in shifted.iter().enumerate() {
            let rxi = r * xi;
            for (s, xj) in sum_sq[i * d + i..(i + 1) * d].iter_mut().zip(&shifted[i..]) {
                *s += rxi * xj;
            }
        }
    }
}

/// Runs `per_chunk` on every fixed chunk of rows in parallel and sums the results in
/// chunk order.
fn chunked_stats<F>(data: &ArrayView2<f64>, n_components: usize, per_chunk: F) -> SuffStats
where
    F: Fn(std::ops::Range<usize>, &mut SuffStats) + Sync,
{
    let n = data.nrows();
    let d = data.ncols();
    let n_chunks = n.div_ceil(CHUNK_SIZE);
    let chunks: Vec<SuffStats> = (0..n_chunks)
        .into_par_iter()
        .map(|c| {
            let mut stats = SuffStats::zeros(n_components, d);
            per_chunk(c * CHUNK_SIZE..((c + 1) * CHUNK_SIZE).min(n), &mut stats);
            stats
        })
        .collect();
    let mut total = SuffStats::zeros(n_components, d);
    for chunk in &chunks {
        total.add_assign(chunk);
    }
    total
}

/// E-step: responsibilities by log-sum-exp, folded straight into sufficient statistics.
fn e_step(data: &ArrayView2<f64>, model: &GaussianMixture, centre: &[f64]) -> SuffStats {
    if let (Some(packed), Ok(centre3)) = (model.as_runtime().packed3(), centre.try_into()) {
        return chunked_stats(data, model.n_components(), |rows, stats| {
            fast3::e_step_rows(data, rows, &packed, centre3, stats)
        });
    }
    e_step_generic(data, model, centre)
}

/// [`e_step`] in any dimension, one point and one component at a time.
fn e_step_generic(data: &ArrayView2<f64>, model: &GaussianMixture, centre: &[f64]) -> SuffStats {
    let k = model.n_components();
    let d = data.ncols();
    chunked_stats(data, k, |rows, stats| {
        let mut x = vec![0.0; d];
        let mut shifted = vec![0.0; d];
        let mut terms = vec![0.0; k];
        for row in rows {
            copy_row(data, row, &mut x);
            model.weighted_log_terms(&x, &mut terms);
            // The log-likelihood has the bits of the model's own `log_pdf`; the scaled
            // terms give the responsibilities without a second exponential each.
            let (log_pdf, scaled_sum) = log_sum_exp_scaled(&mut terms);
            stats.log_likelihood += log_pdf;
            if log_pdf == f64::NEG_INFINITY {
                // Every component's density underflowed: the point carries no
                // information about any of them.
                continue;
            }
            for ((s, xi), ci) in shifted.iter_mut().zip(&x).zip(centre) {
                *s = xi - ci;
            }
            for (c, e) in terms.iter().enumerate() {
                let r = e / scaled_sum;
                if r > 0.0 {
                    stats.accumulate(c, r, &shifted);
                }
            }
        }
    })
}

/// Mean (about the shift) and regularised covariance of component `k` from `stats`.
/// The raw variance is clamped at 0 before `reg` is added, so rounding cannot make a
/// diagonal entry negative. Returns `false` for an empty component.
fn covariance_from_stats(
    stats: &SuffStats,
    k: usize,
    reg: f64,
    shifted_mean: &mut [f64],
    covariance: &mut [f64],
) -> bool {
    let d = stats.dim;
    let mass = stats.mass[k];
    // Also catches a NaN mass.
    if mass.is_nan() || mass < EMPTY_COMPONENT_MASS {
        return false;
    }
    for (m, s) in shifted_mean.iter_mut().zip(&stats.sum[k * d..(k + 1) * d]) {
        *m = s / mass;
    }
    let sum_sq = &stats.sum_sq[k * d * d..(k + 1) * d * d];
    for i in 0..d {
        for j in i..d {
            let mut v = sum_sq[i * d + j] / mass - shifted_mean[i] * shifted_mean[j];
            if i == j {
                v = v.max(0.0) + reg;
            }
            covariance[i * d + j] = v;
            covariance[j * d + i] = v;
        }
    }
    true
}

/// M-step: weights, means and regularised covariances from sufficient statistics;
/// empty components take their parameters from `fallback`.
fn m_step(
    stats: &SuffStats,
    centre: &[f64],
    reg: f64,
    fallback: &dyn ComponentFallback,
) -> Result<GaussianMixture, GmmError> {
    let k = stats.n_components;
    let d = stats.dim;
    let total_mass: f64 = stats.mass.iter().sum();
    let mut weights = Vec::with_capacity(k);
    let mut means = vec![0.0; k * d];
    let mut covariances = vec![0.0; k * d * d];
    let mut shifted_mean = vec![0.0; d];
    for c in 0..k {
        let mean = &mut means[c * d..(c + 1) * d];
        let covariance = &mut covariances[c * d * d..(c + 1) * d * d];
        if covariance_from_stats(stats, c, reg, &mut shifted_mean, covariance) {
            for ((m, s), ci) in mean.iter_mut().zip(&shifted_mean).zip(centre) {
                *m = ci + s;
            }
        } else {
            mean.copy_from_slice(fallback.mean(c));
            covariance.copy_from_slice(fallback.covariance(c));
        }
        let w = stats.mass[c] / total_mass;
        weights.push(if w.is_finite() { w } else { 0.0 });
    }
    if total_mass.is_nan() || total_mass <= 0.0 {
        weights.fill(1.0 / k as f64);
    }
    GaussianMixture::with_caches(d, weights, means, covariances)
        .map_err(|component| GmmError::SingularCovariance { component, reg })
}

/// Mean of every column.
fn column_means(data: &ArrayView2<f64>) -> Vec<f64> {
    let n = data.nrows();
    let d = data.ncols();
    let n_chunks = n.div_ceil(CHUNK_SIZE);
    let chunk_sums: Vec<Vec<f64>> = (0..n_chunks)
        .into_par_iter()
        .map(|c| {
            let mut sum = vec![0.0; d];
            for row in c * CHUNK_SIZE..((c + 1) * CHUNK_SIZE).min(n) {
                for (s, v) in sum.iter_mut().zip(data.row(row)) {
                    *s += v;
                }
            }
            sum
        })
        .collect();
    let mut mean = vec![0.0; d];
    for sum in &chunk_sums {
        for (m, s) in mean.iter_mut().zip(sum) {
            *m += s;
        }
    }
    for m in &mut mean {
        *m /= n as f64;
    }
    mean
}

impl crate::learn::Fit<ArrayView2<'_, f64>> for crate::learn::Checked<GmmParams> {
    type Model = FitReport;
    type Error = GmmError;

    /// EM from the seeded starts; progress says which restart runs.
    fn fit(
        &self,
        data: &ArrayView2<'_, f64>,
        progress: &mut dyn crate::learn::Progress,
    ) -> Result<FitReport, GmmError> {
        progress.message(&format!(
            "EM, K = {}, {} restart(s) on {} points",
            self.n_components,
            self.effective_restarts(),
            data.nrows()
        ));
        let fit = GmmParams::fit(self, data.view());
        progress.finish();
        fit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unrolled 2-D / 3-D accumulation gives the generic loop's bits.
    #[test]
    fn unrolled_accumulation_matches_the_generic_loop() {
        for d in [2usize, 3] {
            let (mut fixed, mut generic) = (SuffStats::zeros(3, d), SuffStats::zeros(3, d));
            for p in 0..200 {
                let x: Vec<f64> = (0..d).map(|i| (p as f64 * 0.71 + i as f64).cos()).collect();
                let (k, r) = (p % 3, 0.5 + 0.4 * (p as f64).sin());
                fixed.accumulate(k, r, &x);
                generic.accumulate_generic(k, r, &x);
            }
            let bits = |s: &SuffStats| -> Vec<u64> {
                s.mass
                    .iter()
                    .chain(&s.sum)
                    .chain(&s.sum_sq)
                    .map(|v| v.to_bits())
                    .collect()
            };
            assert_eq!(bits(&fixed), bits(&generic), "d = {d}");
        }
    }
}
