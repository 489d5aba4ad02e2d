//! C and sigma of a boundary training: as given, chosen by k-fold CV over two grids
//! (`--cv`), or chosen by successive halving on the data's own scale (`--tune`, the
//! default of `tandem run` for a setup that publishes no values).

use ndarray::{ArrayView1, ArrayView2};
use serde::{Deserialize, Serialize};

use super::train::BoundaryMethod;
use super::{Context, PipelineError, Progress, TrainBoundaryJob};
use crate::dataset::ScaDataset;
use crate::svm::cv::{cross_validate, parse_grid, CvParams, CvTable, Selection};
use crate::svm::tune::{tune, TuneParams, TuneTable};
use crate::svm::{CpspParams, ExactParams};

/// C and sigma chosen by stratified k-fold CV over two grids.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CvSpec {
    pub folds: usize,
    /// C values: a list (`1,10,100`) or `A:B:N` log-spaced.
    pub c_grid: String,
    /// sigma values: a list or `A:B:N` log-spaced.
    pub sigma_grid: String,
    /// `fpr-at-tpr:T`, `accuracy` or `f1`.
    pub select: String,
}

/// C and sigma chosen by successive halving ([`crate::svm::tune`]): the lowest CV FPR
/// among the settings whose TPR, with the job's Gamma offset applied, meets the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneSpec {
    pub tpr_floor: f64,
    /// Points of the last halving round (a subsample of the training set when larger).
    pub max_points: usize,
    /// Folds of every round.
    #[serde(default = "default_tune_folds")]
    pub folds: usize,
}

fn default_tune_folds() -> usize {
    5
}

impl TuneSpec {
    /// The halving's parameters for a job with this budget, offset and seed.
    pub fn params(&self, k_max: usize, gamma_offset: f64, seed: u64) -> TuneParams {
        TuneParams {
            seed,
            folds: self.folds,
            ..TuneParams::new(self.tpr_floor, gamma_offset, self.max_points, k_max)
        }
    }
}

/// The CV of a job: its grids and selection, its seed, and its Gamma offset (folds are
/// scored as the exported model decides).
pub(super) fn cv_params(job: &TrainBoundaryJob, spec: &CvSpec) -> Result<CvParams, PipelineError> {
    Ok(CvParams {
        folds: spec.folds,
        c_grid: parse_grid(&spec.c_grid)
            .map_err(|e| PipelineError::invalid(format!("--c-grid: {e}")))?,
        sigma_grid: parse_grid(&spec.sigma_grid)
            .map_err(|e| PipelineError::invalid(format!("--sigma-grid: {e}")))?,
        selection: spec
            .select
            .parse::<Selection>()
            .map_err(|e| PipelineError::invalid(format!("--select: {e}")))?,
        seed: job.seed,
        gamma_offset: job.gamma_offset,
    })
}

/// The C and sigma a training uses, and the table that chose them (if any).
pub(super) struct ChosenCSigma {
    pub c: f64,
    pub sigma: f64,
    pub cv: Option<CvTable>,
    pub tune: Option<TuneTable>,
}

impl TrainBoundaryJob {
    /// C and sigma as given, or chosen by `--cv` or `--tune` on `x`, `y`.
    pub(super) fn choose_c_sigma(
        &self,
        sets: &[ScaDataset],
        x: ArrayView2<f64>,
        y: ArrayView1<f64>,
        cpsp: &CpspParams,
        exact: &ExactParams,
        progress: &mut dyn Progress,
    ) -> Result<ChosenCSigma, PipelineError> {
        if let Some(spec) = &self.tune {
            let params = spec.params(self.kmax, self.gamma_offset, self.seed);
            progress.message(&format!(
                "tuning C and sigma: {} x {} settings, {} folds, halving over {} rounds up to {} points",
                params.c_grid.len(),
                params.sigma_factors.len(),
                params.folds,
                params.rounds,
                params.max_points.min(x.nrows()),
            ));
            let table = match self.method {
                BoundaryMethod::Cpsp => tune(x, y, cpsp, &params, progress),
                BoundaryMethod::Exact => tune(x, y, exact, &params, progress),
            }
            .map_err(PipelineError::from)
            .context("tuning C and sigma")?;
            return Ok(ChosenCSigma {
                c: table.c,
                sigma: table.sigma,
                cv: None,
                tune: Some(table),
            });
        }
        let Some(spec) = &self.cv else {
            return Ok(ChosenCSigma {
                c: self.c,
                sigma: self.sigma,
                cv: None,
                tune: None,
            });
        };
        let cv = cv_params(self, spec)?;
        progress.message(&format!(
            "cross-validating {} settings x {} folds on {} points",
            cv.c_grid.len() * cv.sigma_grid.len(),
            cv.folds,
            x.nrows()
        ));
        let table = match (&self.cv_rows, self.method) {
            (Some(dir), _) => {
                let key = super::cv_grid::task_key(self, sets, x.nrows(), &cv)?;
                super::cv_grid::assemble_rows(dir, &key, &cv)
            }
            (None, BoundaryMethod::Cpsp) => cross_validate(x, y, cpsp, &cv).map_err(Into::into),
            (None, BoundaryMethod::Exact) => cross_validate(x, y, exact, &cv).map_err(Into::into),
        }
        .context("cross-validation")?;
        Ok(ChosenCSigma {
            c: table.rows[table.best].c,
            sigma: table.rows[table.best].sigma,
            cv: Some(table),
            tune: None,
        })
    }
}
