//! The SVM learners behind the common interface ([`crate::learn`]): CPSP and the exact
//! SVM fit [`Labelled`] data; [`RbfSvmParams`] is what cross-validation needs of either
//! (replace C and sigma, fit a model).

use ndarray::{ArrayView1, ArrayView2};

use super::{fit_with_progress, CpspParams, CpspReport, ExactParams, SparseRbfModel, SvmError};
use crate::learn::{Checked, Fit, Params, Progress};

/// Labelled training data: features (`n x d`) and labels in {-1, +1} (+1 boundary).
#[derive(Debug, Clone, Copy)]
pub struct Labelled<'a> {
    pub x: ArrayView2<'a, f64>,
    pub y: ArrayView1<'a, f64>,
}

impl<'a> Labelled<'a> {
    pub fn new(x: ArrayView2<'a, f64>, y: ArrayView1<'a, f64>) -> Self {
        Labelled { x, y }
    }
}

/// A CPSP fit: the model and how the solver got there.
#[derive(Debug, Clone)]
pub struct CpspFit {
    pub model: SparseRbfModel,
    pub report: CpspReport,
}

impl Fit<Labelled<'_>> for Checked<CpspParams> {
    type Model = CpspFit;
    type Error = SvmError;

    fn fit(&self, data: &Labelled<'_>, progress: &mut dyn Progress) -> Result<CpspFit, SvmError> {
        let fitted = fit_with_progress(self, data.x, data.y, |info| {
            progress.message(&format!(
                "iteration {} basis {} violation {:.2e} objective {:.4e} swept {} elapsed {:.1} s",
                info.iteration,
                info.basis_size,
                info.max_violation,
                info.primal_objective,
                info.active_points,
                info.elapsed.as_secs_f64()
            ));
        });
        progress.finish();
        let (model, report) = fitted?;
        Ok(CpspFit { model, report })
    }
}

impl Fit<Labelled<'_>> for Checked<ExactParams> {
    type Model = SparseRbfModel;
    type Error = SvmError;

    fn fit(
        &self,
        data: &Labelled<'_>,
        progress: &mut dyn Progress,
    ) -> Result<SparseRbfModel, SvmError> {
        progress.message(&format!("SMO on {} points", data.x.nrows()));
        let model = ExactParams::fit(self, data.x, data.y);
        progress.finish();
        model
    }
}

/// An RBF SVM learner whose C and sigma cross-validation may replace.
pub trait RbfSvmParams: Params<Error = SvmError> + Sync {
    /// The same learner with another C and sigma.
    fn with_c_sigma(&self, c: f64, sigma: f64) -> Self;
    fn c(&self) -> f64;
    fn sigma(&self) -> f64;
    /// The same learner with at most `k` basis vectors (a no-op for a learner without a
    /// budget): cross-validation on a subsample scales the budget with the points.
    fn with_budget(&self, k: usize) -> Self;
    /// Checks, fits and keeps the model alone.
    fn fit_model(
        &self,
        data: &Labelled<'_>,
        progress: &mut dyn Progress,
    ) -> Result<SparseRbfModel, SvmError>;
}

impl From<CpspFit> for SparseRbfModel {
    fn from(fit: CpspFit) -> Self {
        fit.model
    }
}

/// Both learners hold C and sigma as fields and fit a model (or a fit holding one).
macro_rules! rbf_svm_params {
    ($($learner:ty),*) => {$(
        impl RbfSvmParams for $learner {
            fn with_c_sigma(&self, c: f64, sigma: f64) -> Self {
                Self {
                    c,
                    sigma,
                    ..self.clone()
                }
            }

            fn c(&self) -> f64 {
                self.c
            }

            fn sigma(&self) -> f64 {
                self.sigma
            }

            fn with_budget(&self, k: usize) -> Self {
                self.budget_capped(k)
            }

            fn fit_model(
                &self,
                data: &Labelled<'_>,
                progress: &mut dyn Progress,
            ) -> Result<SparseRbfModel, SvmError> {
                Ok(self.check()?.fit(data, progress)?.into())
            }
        }
    )*};
}

rbf_svm_params!(CpspParams, ExactParams);
