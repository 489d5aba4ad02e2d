//! The CV grid of `tandem train svm --cv` as independent tasks, for a job array: a
//! [`CvTaskJob`] (`--cv-task K -o ROW.json`) trains and scores one (setting, fold) and
//! writes its row file; [`assemble_rows`] (`--cv-rows DIR`) reads every row file of a
//! directory, checks that they are the whole grid of the same inputs, and pools them
//! into the table the in-process `--cv` computes ([`crate::svm::cv::assemble`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::hyper::cv_params;
use super::train::{BoundaryMethod, TrainBoundaryJob};
use super::{invalid, CommandLine, Context, PipelineError, Progress};
use crate::dataset::{check_destination, write_file_atomic, Owned, ScaDataset};
use crate::svm::cv::{assemble, prepare, run_task, CvParams, CvTable, FoldResult};
use crate::svm::ExactParams;

/// `format` of a row file.
pub const ROW_FORMAT: &str = "tandem-cv-task";

/// Everything a task's result depends on: rows of other keys are refused at assembly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CvTaskKey {
    /// `sha256:` of the training datasets' union (as the model records it).
    pub dataset_hash: String,
    pub n_points: usize,
    pub method: BoundaryMethod,
    pub kmax: usize,
    pub epsilon: f64,
    pub max_iter: usize,
    pub bias: bool,
    pub line_search: bool,
    /// CPSP's shrinking (rows written before it existed were trained without: `false`).
    #[serde(default)]
    pub shrinking: bool,
    pub basis_per_iteration: usize,
    pub seed: u64,
    pub folds: usize,
    pub c_grid: Vec<f64>,
    pub sigma_grid: Vec<f64>,
    /// Folds are scored with this offset subtracted (rows of another offset do not mix).
    #[serde(default)]
    pub gamma_offset: f64,
}

/// One task's row file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CvTaskRow {
    pub format: String,
    pub key: CvTaskKey,
    /// 1-based task number and the grid's task count.
    pub task: usize,
    pub tasks: usize,
    pub c: f64,
    pub sigma: f64,
    /// 1-based fold.
    pub fold: usize,
    pub result: FoldResult,
    pub seconds: f64,
}

/// The key of `job`'s CV grid on datasets `sets` (`n_points` rows together).
pub(super) fn task_key(
    job: &TrainBoundaryJob,
    sets: &[ScaDataset],
    n_points: usize,
    cv: &CvParams,
) -> Result<CvTaskKey, PipelineError> {
    Ok(CvTaskKey {
        dataset_hash: format!("sha256:{}", ScaDataset::union_identity_hash(sets)?),
        n_points,
        method: job.method,
        kmax: job.kmax,
        epsilon: job.epsilon,
        max_iter: job.max_iter,
        bias: job.bias,
        line_search: job.line_search,
        shrinking: job.shrinking,
        basis_per_iteration: job.basis_per_iteration,
        seed: job.seed,
        folds: cv.folds,
        c_grid: cv.c_grid.clone(),
        sigma_grid: cv.sigma_grid.clone(),
        gamma_offset: cv.gamma_offset,
    })
}

/// `tandem train svm --cv F ... --cv-task K -o ROW.json`: task K (1-based, setting
/// `(K-1) / F`, fold `(K-1) % F`) of the CV grid of `train`, written as a row file to
/// `train.output`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CvTaskJob {
    pub train: TrainBoundaryJob,
    pub task: usize,
}

impl CvTaskJob {
    fn params(&self) -> Result<CvParams, PipelineError> {
        let Some(spec) = &self.train.cv else {
            invalid!("--cv-task: needs --cv FOLDS and the grids");
        };
        if self.train.cv_rows.is_some() {
            invalid!("--cv-task and --cv-rows: give one of them");
        }
        let cv = cv_params(&self.train, spec)?;
        if self.task == 0 || self.task > cv.task_count() {
            invalid!(
                "--cv-task {}: the grid has tasks 1..={} ({} settings x {} folds)",
                self.task,
                cv.task_count(),
                cv.task_count() / cv.folds,
                cv.folds
            );
        }
        Ok(cv)
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        self.train.check()?;
        self.params().map(|_| ())
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<CvTaskRow, PipelineError> {
        let t0 = Instant::now();
        let cv = self.params()?;
        self.check()?;
        let out = &self.train.output;
        check_destination(out, self.train.force, Owned::File)?;
        let sets = self
            .train
            .data
            .iter()
            .map(|d| ScaDataset::open(d))
            .collect::<Result<Vec<_>, _>>()?;
        let (x, y) = ScaDataset::load_xy_union(&sets)?;
        let key = task_key(&self.train, &sets, x.nrows(), &cv)?;
        let k = self.task - 1;
        let (c, sigma) = cv.settings()[k / cv.folds];
        progress.message(&format!(
            "CV task {} of {}: C {c}, sigma {sigma}, fold {} of {} on {} points",
            self.task,
            cv.task_count(),
            k % cv.folds + 1,
            cv.folds,
            x.nrows()
        ));
        let fold_of = prepare(x.view(), y.view(), &cv).context("cross-validation")?;
        let result = match self.train.method {
            BoundaryMethod::Cpsp => {
                run_task(x.view(), y.view(), &self.train.cpsp()?, &cv, &fold_of, k)
            }
            BoundaryMethod::Exact => {
                let exact = ExactParams::new(self.train.c, self.train.sigma);
                run_task(x.view(), y.view(), &exact, &cv, &fold_of, k)
            }
        }
        .with_context(|| format!("CV task {}", self.task))?;
        let row = CvTaskRow {
            format: ROW_FORMAT.into(),
            key,
            task: self.task,
            tasks: cv.task_count(),
            c,
            sigma,
            fold: k % cv.folds + 1,
            result,
            seconds: t0.elapsed().as_secs_f64(),
        };
        let mut text = serde_json::to_string_pretty(&row)?;
        text.push('\n');
        write_file_atomic(out, text.as_bytes(), self.train.force)?;
        Ok(row)
    }

    pub fn command(&self) -> CommandLine {
        self.train.command().opt("--cv-task", self.task)
    }
}

/// The CV table of the row files in `dir` (every `*.json` not hidden), which must be tasks
/// 1..=N of the grid `cv` on the inputs `key`, each once.
pub fn assemble_rows(dir: &Path, key: &CvTaskKey, cv: &CvParams) -> Result<CvTable, PipelineError> {
    let entries = std::fs::read_dir(dir).map_err(PipelineError::io(dir))?;
    let mut files: Vec<PathBuf> = Vec::new();
    for e in entries {
        let p = e.map_err(PipelineError::io(dir))?.path();
        // Not the hidden `.NAME.tmp-PID` of a task still writing.
        let hidden = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if p.extension().is_some_and(|x| x == "json") && !hidden {
            files.push(p);
        }
    }
    files.sort();
    let n = cv.task_count();
    let settings = cv.settings();
    let mut by_task: BTreeMap<usize, (PathBuf, FoldResult)> = BTreeMap::new();
    for f in files {
        let text = std::fs::read_to_string(&f).map_err(PipelineError::io(&f))?;
        let row: CvTaskRow = serde_json::from_str(&text).map_err(|e| {
            PipelineError::invalid(format!("{}: not a CV row file: {e}", f.display()))
        })?;
        if row.format != ROW_FORMAT {
            invalid!(
                "{}: format: expected {ROW_FORMAT}, got {}",
                f.display(),
                row.format
            );
        }
        if &row.key != key {
            let field = first_difference(&row.key, key);
            invalid!(
                "{}: a CV task of other inputs than this training ({field} differs)",
                f.display()
            );
        }
        if row.tasks != n || row.task == 0 || row.task > n {
            invalid!(
                "{}: task {} of {}, expected 1..={n}",
                f.display(),
                row.task,
                row.tasks
            );
        }
        let (c, sigma) = settings[(row.task - 1) / cv.folds];
        if (row.c, row.sigma, row.fold) != (c, sigma, (row.task - 1) % cv.folds + 1) {
            invalid!(
                "{}: task {} is not C {c}, sigma {sigma}",
                f.display(),
                row.task
            );
        }
        if let Some((other, _)) = by_task.insert(row.task, (f.clone(), row.result)) {
            invalid!(
                "{}: task {} is also in {}",
                f.display(),
                row.task,
                other.display()
            );
        }
    }
    if let Some(missing) = (1..=n).find(|k| !by_task.contains_key(k)) {
        invalid!(
            "{}: no row file of CV task {missing} of {n} ({} found)",
            dir.display(),
            by_task.len()
        );
    }
    let results: Vec<FoldResult> = by_task.into_values().map(|(_, r)| r).collect();
    Ok(assemble(cv, &results))
}

/// The first field in which two keys differ.
fn first_difference(a: &CvTaskKey, b: &CvTaskKey) -> String {
    let (a, b) = (serde_json::to_value(a), serde_json::to_value(b));
    if let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (a, b) {
        if let Some((k, _)) = a.iter().find(|(k, v)| b.get(*k) != Some(v)) {
            return k.clone();
        }
    }
    "key".into()
}
