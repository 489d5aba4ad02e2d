//! Training jobs: the self-collision boundary (CPSP with a hard basis budget, or the
//! exact SVM, optionally with C and sigma chosen by cross-validation) and the workspace
//! GMM of one arm (EM over a range of K, the BIC or AIC minimiser, thresholded).
//!
//! Each writes one native model file whose metadata records the data (by hash), every
//! parameter that decides the fit and what the fit chose, so that a model says how to
//! make it again.

use std::ops::RangeInclusive;
use std::path::PathBuf;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::hyper::cv_params;
pub use super::hyper::{CvSpec, TuneSpec};
use super::meta::model_meta;
use super::reuse::same_fit;
use super::{invalid, CommandLine, Context, PipelineError, Progress};
use crate::dataset::{load_points, LoadedPoints, ScaDataset};
use crate::gmm::select::{SelectionRow, Threshold};
use crate::gmm::{Criterion, GmmParams};
use crate::learn::{Fit, Params};
use crate::model::{
    fit_workspace_model, svmgrad_arms, Model, ModelFile, ModelKind, ModelMeta, RbfBoundary,
    DEFAULT_THRESHOLD_QUANTILE,
};
use crate::svm::cv::CvTable;
use crate::svm::tune::TuneTable;
use crate::svm::{CpspParams, CpspProfile, ExactParams, Labelled, RbfSvmParams};

/// The width of the published 540 k-point CPSP model (paper 001).
pub const DEFAULT_SIGMA: f64 = 0.733;
/// The published optimum C on the default setup's data (paper 001).
pub const DEFAULT_C: f64 = 223.0;
/// The paper's basis budget.
pub const DEFAULT_KMAX: usize = 3000;
/// Basis vectors per CPSP iteration ([`crate::svm::CpspParams::basis_per_iteration`]).
pub const DEFAULT_BASIS_PER_ITERATION: usize = 8;

fn default_basis_per_iteration() -> usize {
    DEFAULT_BASIS_PER_ITERATION
}

/// The solver of a boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryMethod {
    /// Cutting planes with a hard basis budget (Joachims & Yu 2009).
    Cpsp,
    /// The exact SVM (linfa-svm's SMO): every support vector.
    Exact,
}

impl BoundaryMethod {
    pub fn name(self) -> &'static str {
        match self {
            BoundaryMethod::Cpsp => "cpsp",
            BoundaryMethod::Exact => "exact",
        }
    }
}

fn default_shrinking() -> bool {
    true
}

/// `tandem train svm`: a boundary model from SCA datasets of one arm pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainBoundaryJob {
    /// Datasets used together (grid pairs and off-grid pairs, say).
    pub data: Vec<PathBuf>,
    pub output: PathBuf,
    pub method: BoundaryMethod,
    pub kmax: usize,
    pub c: f64,
    pub sigma: f64,
    /// Subtracted from the learned Gamma (a safety margin carried by every export).
    pub gamma_offset: f64,
    pub epsilon: f64,
    pub max_iter: usize,
    pub bias: bool,
    pub line_search: bool,
    /// CPSP's shrinking: points that stay well outside the margin leave the sweeps, the gap
    /// is checked on every point before stopping.
    #[serde(default = "default_shrinking")]
    pub shrinking: bool,
    /// Basis vectors CPSP adds per iteration (pre-images of one plane's residual).
    #[serde(default = "default_basis_per_iteration")]
    pub basis_per_iteration: usize,
    /// Memory for the cached kernel rows, e.g. `8G` or `512M`.
    pub memory: String,
    pub cv: Option<CvSpec>,
    /// C and sigma chosen by successive halving on this data ([`TuneSpec`]); exclusive
    /// with `cv`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tune: Option<TuneSpec>,
    /// Take the CV table from the row files of this directory (one per task, written by
    /// [`super::CvTaskJob`]) instead of computing it.
    #[serde(default)]
    pub cv_rows: Option<PathBuf>,
    pub seed: u64,
    pub force: bool,
    /// Take this model's boundary when it is the same fit ([`super::reuse`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reuse_fit: Option<PathBuf>,
}

/// What a boundary training made (serialised as `tandem train svm --json` prints it).
#[derive(Debug, Clone, Serialize)]
pub struct TrainBoundaryOutput {
    pub path: PathBuf,
    pub n_points: usize,
    pub c: f64,
    pub sigma: f64,
    pub gamma_offset: f64,
    pub n_basis: usize,
    /// CPSP's iterations and convergence (none for the exact SVM).
    pub iterations: Option<usize>,
    pub converged: Option<bool>,
    pub final_violation: Option<f64>,
    pub seconds: f64,
    /// Where CPSP's training time went (wall seconds; none for the exact SVM).
    pub profile: Option<CpspProfile>,
    pub cv: Option<CvTable>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tune: Option<TuneTable>,
    /// The `--reuse-fit` model whose boundary was taken.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reused_fit: Option<PathBuf>,
    /// Why the `--reuse-fit` model was not taken (a sentence naming it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_reused: Option<String>,
}

impl TrainBoundaryJob {
    /// CPSP with the paper's budget, C and sigma on `data`.
    pub fn new(data: Vec<PathBuf>, output: impl Into<PathBuf>) -> Self {
        TrainBoundaryJob {
            data,
            output: output.into(),
            method: BoundaryMethod::Cpsp,
            kmax: DEFAULT_KMAX,
            c: DEFAULT_C,
            sigma: DEFAULT_SIGMA,
            gamma_offset: 0.0,
            epsilon: 1e-3,
            max_iter: 100_000,
            bias: false,
            line_search: true,
            shrinking: true,
            basis_per_iteration: DEFAULT_BASIS_PER_ITERATION,
            memory: "8G".into(),
            cv: None,
            tune: None,
            cv_rows: None,
            seed: 0,
            force: false,
            reuse_fit: None,
        }
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        if self.data.is_empty() {
            invalid!("train svm: expected at least one training dataset");
        }
        if !self.gamma_offset.is_finite() {
            invalid!(
                "--gamma-offset: expected a finite number, got {}",
                self.gamma_offset
            );
        }
        if self.basis_per_iteration == 0 {
            invalid!("--basis-per-iteration: expected at least 1");
        }
        parse_bytes(&self.memory)?;
        if let Some(cv) = &self.cv {
            cv_params(self, cv)?;
            if self.tune.is_some() {
                invalid!("train svm: give --cv or --tune, not both");
            }
        } else if self.cv_rows.is_some() {
            invalid!("--cv-rows: needs --cv FOLDS and the grids the tasks ran");
        }
        if let Some(t) = &self.tune {
            t.params(self.kmax, self.gamma_offset, self.seed)
                .check()
                .map_err(|e| PipelineError::invalid(format!("--tune: {e}")))?;
        }
        Ok(())
    }

    pub(super) fn cpsp(&self) -> Result<CpspParams, PipelineError> {
        Ok(CpspParams::new(self.kmax, self.c, self.sigma)
            .epsilon(self.epsilon)
            .max_iterations(self.max_iter)
            .seed(self.seed)
            .cache_bytes(parse_bytes(&self.memory)?)
            .bias(self.bias)
            .line_search(self.line_search)
            .shrinking(self.shrinking)
            .basis_per_iteration(self.basis_per_iteration))
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<TrainBoundaryOutput, PipelineError> {
        let t0 = Instant::now();
        ModelFile::check_output(&self.output, self.force)?;
        self.check()?;
        let sets = self
            .data
            .iter()
            .map(|d| ScaDataset::open(d))
            .collect::<Result<Vec<_>, _>>()?;
        let (x, y) = ScaDataset::load_xy_union(&sets)?;
        let dataset_hash = format!("sha256:{}", ScaDataset::union_identity_hash(&sets)?);
        let fit_params = self.fit_params();
        let mut not_reused = None;
        if let Some(path) = &self.reuse_fit {
            let kind = ModelKind::Boundary;
            match same_fit("--reuse-fit", path, kind, &dataset_hash, &fit_params, &[])? {
                Ok(same) => return self.reuse(t0, x.nrows(), same, path),
                Err(why) => not_reused = Some(why),
            }
        }
        let data = Labelled::new(x.view(), y.view());
        let cpsp = self.cpsp()?;
        let exact = ExactParams::new(self.c, self.sigma);
        let chosen = self.choose_c_sigma(&sets, x.view(), y.view(), &cpsp, &exact, progress)?;
        let (c, sigma) = (chosen.c, chosen.sigma);
        let (model, report) = match self.method {
            BoundaryMethod::Cpsp => {
                let fit = cpsp
                    .with_c_sigma(c, sigma)
                    .check()
                    .and_then(|p| p.fit(&data, progress))
                    .context("training")?;
                (fit.model, Some(fit.report))
            }
            BoundaryMethod::Exact => {
                let model = exact
                    .with_c_sigma(c, sigma)
                    .check()
                    .and_then(|p| p.fit(&data, progress))
                    .context("training")?;
                (model, None)
            }
        };
        let boundary = RbfBoundary::try_from(&model)
            .and_then(|b| b.with_gamma_offset(self.gamma_offset))
            .context("converting the model")?;

        let mut meta = model_meta(t0);
        meta.dataset_hash = dataset_hash;
        let mut meta = meta
            .with_param("data", self.data_names())
            .with_param("n_points", x.nrows())
            .with_param("method", self.method.name())
            .with_param("c", c)
            .with_param("sigma", sigma);
        // The fit parameters besides C and sigma (recorded as chosen), in their order.
        for (key, value) in &fit_params {
            if !matches!(*key, "method" | "c" | "sigma") {
                meta = meta.with_param(*key, value);
            }
        }
        let meta = meta
            .with_param("setup", &sets[0].meta.setup_name)
            .with_param("setup_sha256", &sets[0].meta.setup.sha256);
        // Which arm's spheres are which features: the SVMGrad export's sidecar says it.
        let m = &sets[0].meta;
        let spheres = |arm: &str| {
            let prefix = format!("{arm}.");
            m.feature_names
                .iter()
                .filter(|f| f.starts_with(&prefix))
                .count()
                / 3
        };
        let mut meta = meta
            .with_param(svmgrad_arms::ARMS_PARAM, m.arms.join(","))
            .with_param(
                svmgrad_arms::ARM_SPHERES_PARAM,
                format!("{},{}", spheres(&m.arms[0]), spheres(&m.arms[1])),
            );
        if let Some(r) = &report {
            meta = meta
                .with_param("iterations", r.iterations)
                .with_param("converged", r.converged)
                .with_param("final_violation", r.final_violation)
                .with_param("primal_objective", r.primal_objective);
        }
        if let Some(t) = &chosen.cv {
            meta = meta.with_param("cv", serde_json::to_string(t)?);
        }
        if let Some(t) = &chosen.tune {
            meta = meta.with_param("tune", serde_json::to_string(t)?);
        }
        ModelFile::new(meta, Model::Boundary(boundary)).save(&self.output, self.force)?;
        Ok(TrainBoundaryOutput {
            path: self.output.clone(),
            n_points: x.nrows(),
            c,
            sigma,
            gamma_offset: self.gamma_offset,
            n_basis: model.n_basis(),
            iterations: report.as_ref().map(|r| r.iterations),
            converged: report.as_ref().map(|r| r.converged),
            final_violation: report.as_ref().map(|r| r.final_violation),
            seconds: t0.elapsed().as_secs_f64(),
            profile: report.as_ref().map(CpspProfile::from),
            cv: chosen.cv,
            tune: chosen.tune,
            reused_fit: None,
            not_reused,
        })
    }

    /// The datasets as the metadata names them.
    pub(super) fn data_names(&self) -> String {
        let data: Vec<String> = self.data.iter().map(|d| d.display().to_string()).collect();
        data.join(", ")
    }

    /// The parameters that decide the fit, as the model records them: C and sigma as
    /// given, or the CV's folds, grids and selection that choose them.
    fn fit_params(&self) -> Vec<(&'static str, String)> {
        let mut p = vec![
            ("method", self.method.name().to_string()),
            ("kmax", self.kmax.to_string()),
            ("epsilon", self.epsilon.to_string()),
            ("bias", self.bias.to_string()),
            ("gamma_offset", self.gamma_offset.to_string()),
            ("line_search", self.line_search.to_string()),
            ("shrinking", self.shrinking.to_string()),
            ("seed", self.seed.to_string()),
            ("max_iter", self.max_iter.to_string()),
            ("basis_per_iteration", self.basis_per_iteration.to_string()),
        ];
        match (&self.cv, &self.tune) {
            (None, Some(t)) => p.extend([
                ("tune_tpr_floor", t.tpr_floor.to_string()),
                ("tune_points", t.max_points.to_string()),
                ("tune_folds", t.folds.to_string()),
            ]),
            (None, None) => {
                p.extend([("c", self.c.to_string()), ("sigma", self.sigma.to_string())])
            }
            (Some(cv), _) => p.extend([
                ("cv_folds", cv.folds.to_string()),
                ("c_grid", cv.c_grid.clone()),
                ("sigma_grid", cv.sigma_grid.clone()),
                ("select", cv.select.clone()),
            ]),
        }
        p.push(super::reuse::outputs_version());
        p
    }

    pub fn command(&self) -> CommandLine {
        let mut cmd = CommandLine::new(&["train", "svm"]);
        for d in &self.data {
            cmd = cmd.path(d);
        }
        let defaults = TrainBoundaryJob::new(Vec::new(), "");
        let differs = |a: f64, b: f64| (a != b).then_some(a);
        cmd = cmd
            .opt_some(
                "--method",
                (self.method != defaults.method).then_some(self.method.name()),
            )
            .opt("--kmax", self.kmax)
            .opt_some("--c", differs(self.c, defaults.c))
            .opt_some("--sigma", differs(self.sigma, defaults.sigma))
            .opt("--gamma-offset", self.gamma_offset)
            .opt_some("--epsilon", differs(self.epsilon, defaults.epsilon))
            .opt_some(
                "--max-iter",
                (self.max_iter != defaults.max_iter).then_some(self.max_iter),
            )
            .flag("--bias", self.bias)
            .flag("--no-line-search", !self.line_search)
            .flag("--no-shrinking", !self.shrinking)
            .opt_some(
                "--basis-per-iteration",
                (self.basis_per_iteration != defaults.basis_per_iteration)
                    .then_some(self.basis_per_iteration),
            )
            .opt_some(
                "--memory",
                (self.memory != defaults.memory).then_some(&self.memory),
            );
        if let Some(cv) = &self.cv {
            cmd = cmd
                .opt("--cv", cv.folds)
                .opt("--c-grid", &cv.c_grid)
                .opt("--sigma-grid", &cv.sigma_grid)
                .opt("--select", &cv.select)
                .opt_path_some("--cv-rows", self.cv_rows.as_deref());
        }
        if let Some(t) = &self.tune {
            cmd = cmd
                .opt("--tune", t.tpr_floor)
                .opt("--tune-points", t.max_points)
                .opt("--tune-folds", t.folds);
        }
        cmd.opt("--seed", self.seed)
            .opt_path("-o", &self.output)
            .flag("--force", self.force)
            .opt_path_some("--reuse-fit", self.reuse_fit.as_deref())
    }
}

/// `8G`, `512M`, `64K` or a byte count.
pub fn parse_bytes(text: &str) -> Result<usize, PipelineError> {
    let t = text.trim();
    let (num, mult) = match t.chars().last() {
        Some('G') | Some('g') => (&t[..t.len() - 1], 1usize << 30),
        Some('M') | Some('m') => (&t[..t.len() - 1], 1 << 20),
        Some('K') | Some('k') => (&t[..t.len() - 1], 1 << 10),
        _ => (t, 1),
    };
    let v: f64 = num
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite() && *v > 0.0)
        .ok_or_else(|| {
            PipelineError::invalid(format!(
                "--memory: expected a size like 8G, 512M or bytes, got `{text}`"
            ))
        })?;
    Ok((v * mult as f64) as usize)
}

/// Parses `LO..HI`, `LO..=HI` or `K` (component counts).
pub fn parse_k_range(text: &str) -> Result<RangeInclusive<usize>, PipelineError> {
    let bad = || {
        PipelineError::invalid(format!(
            "--k: expected LO..HI with 1 <= LO <= HI (e.g. 1..20), got `{text}`"
        ))
    };
    let num = |s: &str| s.trim().parse::<usize>().map_err(|_| bad());
    let (lo, hi) = match text.split_once("..") {
        Some((a, b)) => (num(a)?, num(b.strip_prefix('=').unwrap_or(b))?),
        None => {
            let k = num(text)?;
            (k, k)
        }
    };
    if lo == 0 || lo > hi {
        return Err(bad());
    }
    Ok(lo..=hi)
}

/// `tandem train gmm`: a workspace GMM from a workspace dataset or an `n x d` NPY file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainWorkspaceJob {
    pub data: PathBuf,
    pub output: PathBuf,
    /// Component counts tried: `LO..HI` or one `K`.
    pub k: String,
    pub criterion: Criterion,
    pub restarts: usize,
    pub reg: f64,
    pub tol: f64,
    pub max_iter: usize,
    pub seed: u64,
    /// Start EM from these centres (`K x d` NPY) instead of k-means++.
    pub init_centres: Option<PathBuf>,
    /// Take this model's fit when it was made from the same points and parameters.
    pub reuse_fit: Option<PathBuf>,
    pub quantile: f64,
    pub force: bool,
}

/// What a workspace fit made.
#[derive(Debug, Clone)]
pub struct TrainWorkspaceOutput {
    pub path: PathBuf,
    pub n_points: usize,
    pub criterion: Criterion,
    pub selected_k: usize,
    /// The fit, or why `--reuse-fit` was not taken, or the model whose fit was taken.
    pub fit: WorkspaceFitOutcome,
    pub seconds: f64,
}

/// How a workspace model came to be.
#[derive(Debug, Clone)]
pub enum WorkspaceFitOutcome {
    /// Fitted here: the selection table (with each K's seconds) and the threshold.
    Fitted {
        rows: Vec<SelectionRow>,
        best_index: usize,
        k_seconds: Vec<f64>,
        threshold: Threshold,
        /// Why the `--reuse-fit` model was not reused (a sentence naming it), when one
        /// was given.
        not_reused: Option<String>,
    },
    /// The fit of this model was taken (same points, same parameters).
    Reused(PathBuf),
}

impl TrainWorkspaceOutput {
    /// The fit as `tandem train gmm --json` prints it: the selection table with each
    /// K's seconds and the threshold, or the model whose fit was reused.
    pub fn summary_json(&self) -> serde_json::Value {
        match &self.fit {
            WorkspaceFitOutcome::Reused(path) => serde_json::json!({
                "path": self.path,
                "n_points": self.n_points,
                "selected_k": self.selected_k,
                "reused_fit": path,
                "seconds": self.seconds,
            }),
            WorkspaceFitOutcome::Fitted {
                rows,
                k_seconds,
                threshold,
                ..
            } => {
                let rows: Vec<_> = rows
                    .iter()
                    .zip(k_seconds)
                    .map(|(r, s)| {
                        let mut v = serde_json::to_value(r).unwrap_or_default();
                        v["seconds"] = serde_json::json!(s);
                        v
                    })
                    .collect();
                serde_json::json!({
                    "path": self.path,
                    "n_points": self.n_points,
                    "criterion": criterion_name(self.criterion),
                    "selected_k": self.selected_k,
                    "threshold": threshold,
                    "rows": rows,
                    "seconds": self.seconds,
                })
            }
        }
    }
}

/// `bic` or `aic`, as flags and metadata spell it.
pub fn criterion_name(c: Criterion) -> &'static str {
    match c {
        Criterion::Bic => "bic",
        Criterion::Aic => "aic",
    }
}

impl TrainWorkspaceJob {
    /// The reference pipeline's settings (K in 1..20 by BIC, 5 restarts, reg 1e-3).
    pub fn new(data: impl Into<PathBuf>, output: impl Into<PathBuf>) -> Self {
        TrainWorkspaceJob {
            data: data.into(),
            output: output.into(),
            k: "1..20".into(),
            criterion: Criterion::Bic,
            restarts: 5,
            reg: 1e-3,
            tol: crate::gmm::params::DEFAULT_TOL,
            max_iter: crate::gmm::params::DEFAULT_MAX_ITER,
            seed: 0,
            init_centres: None,
            reuse_fit: None,
            quantile: DEFAULT_THRESHOLD_QUANTILE,
            force: false,
        }
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        parse_k_range(&self.k)?;
        Ok(())
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<TrainWorkspaceOutput, PipelineError> {
        let t0 = Instant::now();
        let k_range = parse_k_range(&self.k)?;
        ModelFile::check_output(&self.output, self.force)?;
        let loaded =
            load_points(&self.data).with_context(|| format!("reading {}", self.data.display()))?;
        let mut init_sha = None;
        let mut base = GmmParams::new(*k_range.start())
            .reg(self.reg)
            .tol(self.tol)
            .max_iter(self.max_iter)
            .n_restarts(self.restarts)
            .seed(self.seed);
        if let Some(path) = &self.init_centres {
            let c = load_points(path).with_context(|| format!("reading {}", path.display()))?;
            let (rows, dim) = c.points.dim();
            if k_range.start() != k_range.end() || *k_range.start() != rows {
                invalid!(
                    "--init-centres: {} holds {rows} centres; expected --k {rows} (one K)",
                    path.display()
                );
            }
            if dim != loaded.points.ncols() {
                invalid!(
                    "--init-centres: {} has {dim} columns; expected {} (the data's)",
                    path.display(),
                    loaded.points.ncols()
                );
            }
            base = base.initial_centres(c.points.iter().copied().collect());
            init_sha = Some(format!("sha256:{}", c.sha256));
        }
        // The parameters that decide the fit, as the model records them.
        let mut fit_params: Vec<(&str, String)> = vec![
            ("k_range", format!("{}..{}", k_range.start(), k_range.end())),
            ("criterion", criterion_name(self.criterion).into()),
            ("restarts", base.effective_restarts().to_string()),
            ("reg", self.reg.to_string()),
            ("tol", self.tol.to_string()),
            ("max_iter", self.max_iter.to_string()),
            ("seed", self.seed.to_string()),
            ("threshold_quantile", self.quantile.to_string()),
        ];
        if let Some(sha) = &init_sha {
            fit_params.push(("init_centres", sha.clone()));
        }
        fit_params.push(super::reuse::outputs_version());
        let dataset_hash = format!("sha256:{}", loaded.sha256);
        let mut not_reused = None;
        if let Some(path) = &self.reuse_fit {
            let kind = ModelKind::WorkspaceGmm;
            let absent: &[&str] = if init_sha.is_none() {
                &["init_centres"]
            } else {
                &[]
            };
            match same_fit(
                "--reuse-fit",
                path,
                kind,
                &dataset_hash,
                &fit_params,
                absent,
            )? {
                Ok(same) => return self.reuse(t0, &loaded, same, &fit_params, path),
                Err(why) => not_reused = Some(why),
            }
        }
        progress.start("K fitted");
        let mut k_seconds: Vec<f64> = Vec::new();
        let mut last = Instant::now();
        let fit = fit_workspace_model(
            loaded.points.view(),
            &base,
            k_range.clone(),
            self.criterion,
            self.quantile,
            &mut |d, t| {
                if d > 0 {
                    k_seconds.push(last.elapsed().as_secs_f64());
                }
                last = Instant::now();
                progress.update(d as u64, t as u64);
            },
        )
        .with_context(|| format!("fitting {}", self.data.display()));
        progress.finish();
        let fit = fit?;
        let sel = &fit.selection;
        let selected_k = sel.best_n_components();
        let meta = self.meta(
            &loaded,
            &fit_params,
            &FitChoice {
                selected_k: selected_k.to_string(),
                threshold_pdf: fit.threshold.pdf.to_string(),
                threshold_log_pdf: fit.threshold.log_density.to_string(),
                selection: serde_json::to_string(&sel.rows)?,
            },
            t0,
        );
        ModelFile::new(meta, Model::WorkspaceGmm(fit.model.clone()))
            .save(&self.output, self.force)?;
        Ok(TrainWorkspaceOutput {
            path: self.output.clone(),
            n_points: loaded.points.nrows(),
            criterion: self.criterion,
            selected_k,
            fit: WorkspaceFitOutcome::Fitted {
                rows: sel.rows.clone(),
                best_index: sel.best_index,
                k_seconds,
                threshold: fit.threshold,
                not_reused,
            },
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// A workspace model's metadata: this data, the fit parameters (`fit_params`, in
    /// their order), what the fit chose, and the dataset's setup, arm and frame when it
    /// is a tandem dataset.
    pub(super) fn meta(
        &self,
        loaded: &LoadedPoints,
        fit_params: &[(&str, String)],
        choice: &FitChoice,
        t0: Instant,
    ) -> ModelMeta {
        let param = |key: &str| {
            fit_params
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| v.as_str())
        };
        let mut meta = model_meta(t0);
        meta.dataset_hash = format!("sha256:{}", loaded.sha256);
        let fixed = |key| param(key).expect("a fit parameter");
        let mut meta = meta
            .with_param("data", self.data.display())
            .with_param("n_points", loaded.points.nrows())
            .with_param("k_range", fixed("k_range"))
            .with_param("criterion", fixed("criterion"))
            .with_param("selected_k", &choice.selected_k);
        for key in [
            "restarts",
            "reg",
            "tol",
            "max_iter",
            "seed",
            "threshold_quantile",
            super::reuse::OUTPUTS_VERSION_KEY,
        ] {
            meta = meta.with_param(key, fixed(key));
        }
        meta = meta
            .with_param("threshold_pdf", &choice.threshold_pdf)
            .with_param("threshold_log_pdf", &choice.threshold_log_pdf)
            .with_param("selection", &choice.selection);
        if let Some(sha) = param("init_centres") {
            meta = meta.with_param("init_centres", sha);
        }
        if let Some(m) = &loaded.meta {
            meta = meta
                .with_param("setup", &m.setup_name)
                .with_param("setup_sha256", &m.setup.sha256)
                .with_param("arm", &m.arm)
                .with_param("frame", &m.frame);
        }
        meta
    }

    pub fn command(&self) -> CommandLine {
        let d = TrainWorkspaceJob::new("", "");
        CommandLine::new(&["train", "gmm"])
            .path(&self.data)
            .opt("--k", &self.k)
            .opt_some(
                "--select",
                (self.criterion != d.criterion).then_some(criterion_name(self.criterion)),
            )
            .opt("--restarts", self.restarts)
            .opt_some("--reg", (self.reg != d.reg).then_some(self.reg))
            .opt_some("--tol", (self.tol != d.tol).then_some(self.tol))
            .opt_some(
                "--max-iter",
                (self.max_iter != d.max_iter).then_some(self.max_iter),
            )
            .opt("--seed", self.seed)
            .opt_path_some("--init-centres", self.init_centres.as_deref())
            .opt_some(
                "--quantile",
                (self.quantile != d.quantile).then_some(self.quantile),
            )
            .opt_path("-o", &self.output)
            .flag("--force", self.force)
            .opt_path_some("--reuse-fit", self.reuse_fit.as_deref())
    }
}

/// What a fit chose, in the form the model metadata records it.
pub(super) struct FitChoice {
    pub selected_k: String,
    pub threshold_pdf: String,
    pub threshold_log_pdf: String,
    pub selection: String,
}
