//! Fitting a reachable-workspace model: a GMM for every K of a range, the BIC / AIC
//! minimiser, thresholded at a quantile of the training points' density (docs/CONCEPTS.md).
//! The result is the runtime crate's [`WorkspaceModel`], which a controller loads.

use std::ops::RangeInclusive;

use ndarray::ArrayView2;
use tandem_runtime::model::WorkspaceModel;

use super::{
    select_components, threshold_quantile, Criterion, GmmError, GmmParams, Selection, SelectionRow,
    Threshold,
};

/// The threshold quantile of the reference pipeline: delta is the 1% quantile of the
/// training points' density, so 99% of them lie at or above it.
pub const DEFAULT_THRESHOLD_QUANTILE: f64 = 0.01;

/// Result of [`fit_workspace_model`].
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceFit {
    /// The selected mixture with its threshold (linear pdf).
    pub model: WorkspaceModel,
    /// The model-selection table over K (with every fit).
    pub selection: Selection,
    /// The threshold, also as a log-density.
    pub threshold: Threshold,
}

/// Fits a GMM for every K in `k_range` (with `base`'s regulariser, tolerance, restarts,
/// seed), keeps the `criterion` minimiser, and thresholds it at the `quantile` of the
/// training points' density (docs/CONCEPTS.md; use [`DEFAULT_THRESHOLD_QUANTILE`]).
/// `progress(k_done, k_total)` is called before the first and after every K. The
/// result is the same as [`select_components`] over the whole range, and bit-identical
/// for any rayon thread count.
///
/// Errors: as [`select_components`] and [`threshold_quantile`], and a threshold whose
/// linear density underflows to 0 (data far too spread for a linear pdf).
pub fn fit_workspace_model(
    points: ArrayView2<f64>,
    base: &GmmParams,
    k_range: RangeInclusive<usize>,
    criterion: Criterion,
    quantile: f64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<WorkspaceFit, GmmError> {
    let (start, end) = (*k_range.start(), *k_range.end());
    if start == 0 || k_range.is_empty() {
        return Err(GmmError::InvalidRange { start, end });
    }
    // Validates the parameters and the data for the largest K before any fit.
    if !(quantile.is_finite() && (0.0..1.0).contains(&quantile)) {
        return Err(GmmError::InvalidParameter {
            name: "q",
            expected: "a quantile in [0, 1)",
            got: quantile.to_string(),
        });
    }
    base.clone().n_components(start).validate()?;
    if points.nrows() < end {
        return Err(GmmError::TooFewPoints {
            n_points: points.nrows(),
            n_components: end,
        });
    }
    let total = end - start + 1;
    progress(0, total);
    let mut selection: Option<Selection> = None;
    for (i, k) in k_range.enumerate() {
        let one = select_components(points, k..=k, base, criterion)?;
        selection = Some(match selection {
            None => one,
            Some(mut s) => {
                let score = |r: &SelectionRow| match criterion {
                    Criterion::Bic => r.bic,
                    Criterion::Aic => r.aic,
                };
                if score(&one.rows[0]) < score(&s.rows[s.best_index]) {
                    s.best_index = s.rows.len();
                }
                s.rows.extend(one.rows);
                s.fits.extend(one.fits);
                s
            }
        });
        progress(i + 1, total);
    }
    let selection = selection.expect("non-empty range");
    let gmm = selection.best_model().clone();
    let threshold = threshold_quantile(&gmm, points, quantile)?;
    let model = WorkspaceModel::new(gmm, threshold.pdf).map_err(|e| {
        GmmError::InvalidModel(format!(
            "threshold (log-density {}): {}",
            threshold.log_density, e.message
        ))
    })?;
    Ok(WorkspaceFit {
        model,
        selection,
        threshold,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn blobs() -> Array2<f64> {
        // Two deterministic clusters of 200 points each.
        Array2::from_shape_fn((400, 3), |(i, j)| {
            let c = if i < 200 { 0.0 } else { 1.0 };
            let t = (i * 7 + j * 13) as f64;
            c + 0.05 * (t * 0.37).sin() + 0.03 * (t * 1.91).cos()
        })
    }

    #[test]
    fn fit_matches_select_components_and_the_quantile() {
        let x = blobs();
        let base = GmmParams::new(1).seed(3).n_restarts(2).reg(1e-4);
        let mut calls = Vec::new();
        let fit = fit_workspace_model(x.view(), &base, 1..=3, Criterion::Bic, 0.01, &mut |d, t| {
            calls.push((d, t))
        })
        .unwrap();
        let sel = select_components(x.view(), 1..=3, &base, Criterion::Bic).unwrap();
        assert_eq!(fit.selection, sel);
        assert_eq!(calls, vec![(0, 3), (1, 3), (2, 3), (3, 3)]);
        let th = threshold_quantile(sel.best_model(), x.view(), 0.01).unwrap();
        assert_eq!(fit.threshold, th);
        assert_eq!(fit.model.threshold(), th.pdf);
        assert!(th.n_at_or_above >= 396);
    }

    #[test]
    fn fit_rejects_bad_ranges_before_fitting() {
        let x = blobs();
        let base = GmmParams::new(1);
        let mut p = |_, _| panic!("no fit expected");
        let (hi, lo) = (2, 3);
        assert!(matches!(
            fit_workspace_model(x.view(), &base, lo..=hi, Criterion::Bic, 0.01, &mut p),
            Err(GmmError::InvalidRange { .. })
        ));
        assert!(matches!(
            fit_workspace_model(
                x.slice(ndarray::s![..2, ..]),
                &base,
                1..=3,
                Criterion::Aic,
                0.01,
                &mut p
            ),
            Err(GmmError::TooFewPoints { .. })
        ));
        assert!(fit_workspace_model(x.view(), &base, 1..=1, Criterion::Bic, 1.0, &mut p).is_err());
    }
}
