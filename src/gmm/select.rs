//! Choosing K by an information criterion, and the workspace density threshold.

use std::ops::RangeInclusive;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

use super::em::{validate_data, FitReport};
use super::error::GmmError;
use super::model::GaussianMixture;
use super::params::GmmParams;

/// Information criterion minimised by [`select_components`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Criterion {
    /// Bayesian information criterion `-2 ln L + p ln n`: consistent, prefers fewer
    /// components; the workspace-model default.
    Bic,
    /// Akaike information criterion `-2 ln L + 2 p`: lighter penalty, more components.
    Aic,
}

/// One line of the model-selection table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelectionRow {
    /// Number of components K.
    pub n_components: usize,
    /// Mean training log-likelihood of the best restart.
    pub mean_log_likelihood: f64,
    /// BIC on the training data.
    pub bic: f64,
    /// AIC on the training data.
    pub aic: f64,
    /// Number of free parameters.
    pub n_parameters: usize,
    /// Whether the best restart converged.
    pub converged: bool,
    /// EM iterations of the best restart.
    pub iterations: usize,
}

/// Result of [`select_components`]: the table over K and every fit, with the winner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// The criterion that was minimised.
    pub criterion: Criterion,
    /// One row per K, in increasing K.
    pub rows: Vec<SelectionRow>,
    /// The fit of every K, in the order of `rows`.
    pub fits: Vec<FitReport>,
    /// Index into `rows` / `fits` of the winner (lowest criterion; ties: smallest K).
    pub best_index: usize,
}

impl Selection {
    /// K of the selected model.
    pub fn best_n_components(&self) -> usize {
        self.rows[self.best_index].n_components
    }

    /// The selected fit.
    pub fn best(&self) -> &FitReport {
        &self.fits[self.best_index]
    }

    /// The selected model.
    pub fn best_model(&self) -> &GaussianMixture {
        &self.fits[self.best_index].model
    }
}

/// Fits a mixture for every K in `k_range` (each with `base`'s restarts, tolerance,
/// regulariser and seed; `base.n_components` is ignored) and picks the one minimising
/// `criterion`. Every fit runs on the current rayon pool and is deterministic.
///
/// Errors: an empty or inverted range or one starting at 0; data with fewer points than
/// the largest K (checked before any fit); anything [`GmmParams::fit`] rejects.
pub fn select_components(
    data: ArrayView2<f64>,
    k_range: RangeInclusive<usize>,
    base: &GmmParams,
    criterion: Criterion,
) -> Result<Selection, GmmError> {
    let (start, end) = (*k_range.start(), *k_range.end());
    if start == 0 || k_range.is_empty() {
        return Err(GmmError::InvalidRange { start, end });
    }
    base.clone().n_components(start).validate()?;
    validate_data(&data, end)?;
    let n = data.nrows();
    let mut rows = Vec::with_capacity(end - start + 1);
    let mut fits = Vec::with_capacity(end - start + 1);
    let mut best_index = 0;
    let mut best_score = f64::INFINITY;
    for k in k_range {
        let report = base.clone().n_components(k).fit(data)?;
        let mean = report.mean_log_likelihood();
        let row = SelectionRow {
            n_components: k,
            mean_log_likelihood: mean,
            bic: report.model.bic_from_mean_log_likelihood(mean, n),
            aic: report.model.aic_from_mean_log_likelihood(mean, n),
            n_parameters: report.model.n_parameters(),
            converged: report.converged,
            iterations: report.iterations,
        };
        let score = match criterion {
            Criterion::Bic => row.bic,
            Criterion::Aic => row.aic,
        };
        if score < best_score {
            best_score = score;
            best_index = rows.len();
        }
        rows.push(row);
        fits.push(report);
    }
    Ok(Selection {
        criterion,
        rows,
        fits,
        best_index,
    })
}

/// The density level delta below which a point counts as outside the learned workspace.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Threshold {
    /// The requested quantile q.
    pub quantile: f64,
    /// delta as a log-density: authoritative, since the linear value can underflow.
    pub log_density: f64,
    /// delta as a linear density, `exp(log_density)` (0 if that underflows).
    pub pdf: f64,
    /// 0-based rank `floor(q n)` of the order statistic taken.
    pub rank: usize,
    /// Number of points the threshold was computed on.
    pub n_points: usize,
    /// Number of those points whose log-density is `>= log_density` (at least
    /// `n - floor(q n)`, i.e. a fraction `>= 1 - q`).
    pub n_at_or_above: usize,
}

/// Workspace threshold: the `(floor(q n) + 1)`-th smallest log-density of the `n` points
/// of `data` under `model` (0-based rank `floor(q n)` in ascending order).
///
/// At most `floor(q n)` points lie strictly below it, so at least a fraction `1 - q` of
/// them have `log_pdf >= delta` (equivalently `pdf >= exp(delta)`, exp being monotone),
/// and it is the largest order statistic with that guarantee. With `q = 0.01` this is
/// the 1% quantile of the reference pipeline. `q` must be in `[0, 1)`; `q = 0` gives the
/// minimum.
pub fn threshold_quantile(
    model: &GaussianMixture,
    data: ArrayView2<f64>,
    q: f64,
) -> Result<Threshold, GmmError> {
    if !(q.is_finite() && (0.0..1.0).contains(&q)) {
        return Err(GmmError::InvalidParameter {
            name: "q",
            expected: "a quantile in [0, 1)",
            got: q.to_string(),
        });
    }
    if data.nrows() == 0 {
        return Err(GmmError::EmptyData);
    }
    let scores = model.score_samples(data)?;
    let mut sorted = scores.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let rank = ((q * n as f64).floor() as usize).min(n - 1);
    let log_density = sorted[rank];
    let n_at_or_above = sorted.iter().filter(|s| **s >= log_density).count();
    Ok(Threshold {
        quantile: q,
        log_density,
        pdf: log_density.exp(),
        rank,
        n_points: n,
        n_at_or_above,
    })
}
