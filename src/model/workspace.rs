//! The workspace model at run time: a GMM over an arm's end-effector positions in its
//! base frame with the density threshold delta (REFERENCE.md §5), and the joint
//! feasibility of several arms (product of densities against product of thresholds);
//! and [`fit_workspace_model`], which fits, selects and thresholds one.

use std::ops::RangeInclusive;

use nalgebra::{IsometryMatrix3, Point3};
use ndarray::ArrayView2;

use crate::gmm::{
    select_components, threshold_quantile, Criterion, GaussianMixture, GmmError, GmmParams,
    Selection, SelectionRow, Threshold,
};

use super::error::ValidationError;
use super::text::check_finite;

/// A reachable-workspace density and its feasibility threshold (a linear pdf value).
///
/// ```
/// use ndarray::{arr1, arr2, arr3};
/// use tandem::gmm::GaussianMixture;
/// use tandem::model::WorkspaceModel;
/// let gmm = GaussianMixture::new(
///     arr1(&[1.0]).view(),
///     arr2(&[[0.0, 0.0, 0.5]]).view(),
///     arr3(&[[[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]]).view(),
/// )
/// .unwrap();
/// let ws = WorkspaceModel::new(gmm, 1e-2).unwrap();
/// assert!(ws.is_feasible(&[0.0, 0.0, 0.5]).unwrap());
/// assert!(!ws.is_feasible(&[1.0, 0.0, 0.5]).unwrap());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceModel {
    gmm: GaussianMixture,
    threshold: f64,
}

impl WorkspaceModel {
    /// `threshold` must be finite and > 0.
    pub fn new(gmm: GaussianMixture, threshold: f64) -> Result<Self, ValidationError> {
        if !(threshold.is_finite() && threshold > 0.0) {
            return Err(ValidationError::new(
                "threshold",
                format!("expected a finite density > 0, got {threshold}"),
            ));
        }
        Ok(WorkspaceModel { gmm, threshold })
    }

    pub fn gmm(&self) -> &GaussianMixture {
        &self.gmm
    }

    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    pub fn dim(&self) -> usize {
        self.gmm.dim()
    }

    fn check(&self, x: &[f64]) -> Result<(), ValidationError> {
        if x.len() != self.dim() {
            return Err(ValidationError::new(
                "x",
                format!("expected {} coordinates, got {}", self.dim(), x.len()),
            ));
        }
        check_finite("x", x)
    }

    /// Mixture density at `x` (in the robot's base frame).
    pub fn pdf(&self, x: &[f64]) -> Result<f64, ValidationError> {
        Ok(self.log_pdf(x)?.exp())
    }

    /// Log of the mixture density at `x` (base frame).
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64, ValidationError> {
        self.check(x)?;
        self.gmm
            .log_pdf(x)
            .map_err(|e| ValidationError::new("x", e.to_string()))
    }

    /// `pdf(x) - threshold`, the consumer's feasibility margin.
    pub fn margin(&self, x: &[f64]) -> Result<f64, ValidationError> {
        Ok(self.pdf(x)? - self.threshold)
    }

    /// `pdf(x) >= threshold`.
    pub fn is_feasible(&self, x: &[f64]) -> Result<bool, ValidationError> {
        Ok(self.pdf(x)? >= self.threshold)
    }

    /// A world-frame point expressed in the frame of the robot base at `base` (in the
    /// published setups the base is a pure translation, and this is `p - t`).
    pub fn to_base_frame(p_world: &Point3<f64>, base: &IsometryMatrix3<f64>) -> [f64; 3] {
        let p = base.inverse_transform_point(p_world);
        [p.x, p.y, p.z]
    }

    /// [`pdf`](Self::pdf) of a world-frame position of an arm whose base is at `base`
    /// (a 3-D model).
    pub fn pdf_world(
        &self,
        p_world: &Point3<f64>,
        base: &IsometryMatrix3<f64>,
    ) -> Result<f64, ValidationError> {
        self.pdf(&Self::to_base_frame(p_world, base))
    }

    /// [`is_feasible`](Self::is_feasible) of a world-frame position.
    pub fn is_feasible_world(
        &self,
        p_world: &Point3<f64>,
        base: &IsometryMatrix3<f64>,
    ) -> Result<bool, ValidationError> {
        Ok(self.pdf_world(p_world, base)? >= self.threshold)
    }
}

/// The joint feasibility of several arms (paper 000, eq. 2), in the log domain because
/// a product of small densities underflows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFeasibility {
    /// `sum_i ln pdf_i(x_i)`.
    pub log_pdf_product: f64,
    /// `sum_i ln delta_i`.
    pub log_threshold_product: f64,
    /// `prod_i pdf_i >= prod_i delta_i`.
    pub feasible: bool,
}

/// Joint feasibility of arms given as `(model, position in that arm's base frame)`.
///
/// ```
/// # use ndarray::{arr1, arr2, arr3};
/// # use tandem::gmm::GaussianMixture;
/// use tandem::model::{joint_feasibility, WorkspaceModel};
/// # let gmm = GaussianMixture::new(arr1(&[1.0]).view(), arr2(&[[0.0, 0.0, 0.5]]).view(),
/// #     arr3(&[[[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]]).view()).unwrap();
/// let ws = WorkspaceModel::new(gmm, 1e-2).unwrap();
/// let j = joint_feasibility(&[(&ws, &[0.0, 0.0, 0.5]), (&ws, &[0.0, 0.1, 0.5])]).unwrap();
/// assert!(j.feasible);
/// ```
pub fn joint_feasibility(
    arms: &[(&WorkspaceModel, &[f64])],
) -> Result<JointFeasibility, ValidationError> {
    let mut log_pdf_product = 0.0;
    let mut log_threshold_product = 0.0;
    for (i, (model, x)) in arms.iter().enumerate() {
        log_pdf_product += model
            .log_pdf(x)
            .map_err(|e| ValidationError::new(format!("arm {i}: {}", e.field), e.message))?;
        log_threshold_product += model.threshold.ln();
    }
    Ok(JointFeasibility {
        log_pdf_product,
        log_threshold_product,
        feasible: log_pdf_product >= log_threshold_product,
    })
}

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
/// training points' density (REFERENCE.md §5; use [`DEFAULT_THRESHOLD_QUANTILE`]).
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
