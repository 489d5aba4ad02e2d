//! `tandem train gmm`: fit workspace GMMs over a range of K, keep the BIC (or AIC)
//! minimiser, threshold it at the 1% density quantile and save a `.tndm` model.
//!
//! The selection table is stored in the model's metadata (`params`, key `selection`, a
//! JSON array of rows) and printed (or emitted with `--json`). With the environment
//! variable `SOURCE_DATE_EPOCH` set, the creation time is taken from it and the
//! training time recorded as 0, so that equal inputs give byte-identical files.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::dataset::{load_points, LoadedPoints};
use tandem::gmm::{Criterion, GmmParams};
use tandem::model::{fit_workspace_model, Model, ModelFile, ModelKind, ModelMeta};

use super::{table, GlobalArgs, Outcome, Progress};

#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// Workspace GMM from a workspace dataset (`tandem sample workspace`) or an n x 3
    /// NPY file of base-frame positions.
    Gmm(GmmArgs),
    /// Self-collision boundary: a sparse RBF SVM (CPSP, hard basis budget) or the exact
    /// SVM on an SCA dataset, optionally with cross-validated C and sigma.
    Svm(super::train_svm::SvmArgs),
}

#[derive(Debug, clap::Args)]
pub struct GmmArgs {
    /// Workspace dataset directory or NPY file (n x d, f32 or f64).
    pub data: PathBuf,
    /// Output model file (.tndm).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Range of component counts LO..HI (inclusive), or one K.
    #[arg(long, value_name = "LO..HI", default_value = "1..20")]
    pub k: String,
    /// Criterion that picks K.
    #[arg(long, value_enum, default_value_t = SelectArg::Bic)]
    pub select: SelectArg,
    /// Independent restarts per K (the reference pipeline: 5).
    #[arg(long, value_name = "R", default_value_t = 5)]
    pub restarts: usize,
    /// Added to every covariance diagonal (m^2; the reference pipeline: 1e-3).
    #[arg(long, value_name = "R", default_value_t = 1e-3)]
    pub reg: f64,
    /// Convergence tolerance on the mean log-likelihood (nats per point).
    #[arg(long, value_name = "T", default_value_t = tandem::gmm::params::DEFAULT_TOL)]
    pub tol: f64,
    /// Maximum EM iterations per restart.
    #[arg(long, value_name = "M", default_value_t = tandem::gmm::params::DEFAULT_MAX_ITER)]
    pub max_iter: usize,
    /// Seed of the k-means++ seeding.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Start EM from these centres (K x d NPY, f32 or f64) instead of k-means++ and
    /// Lloyd, for a comparison with another implementation from the same start
    /// (`scripts/bench-gmm-sklearn.py --same-init`). Needs one K, the file's rows.
    #[arg(long, value_name = "FILE")]
    pub init_centres: Option<PathBuf>,
    /// Take the fit of this workspace model instead of fitting, when it was fitted on
    /// points with the same SHA-256 and with the same parameters (K range, criterion,
    /// restarts, reg, tol, max iterations, seed, quantile, initial centres): the fit is
    /// deterministic, so it would come out bit for bit the same. Otherwise fits as
    /// usual, saying why. `tandem run` passes the first arm's model for the others.
    #[arg(long, value_name = "MODEL")]
    pub reuse_fit: Option<PathBuf>,
    /// Density quantile of the training points taken as the threshold delta.
    #[arg(long, value_name = "Q", default_value_t = tandem::model::DEFAULT_THRESHOLD_QUANTILE)]
    pub quantile: f64,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Print the result (selection table, threshold) as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SelectArg {
    Bic,
    Aic,
}

/// Parses `LO..HI`, `LO..=HI` or `K`.
pub fn parse_k_range(text: &str) -> Result<std::ops::RangeInclusive<usize>> {
    let bad =
        || anyhow::anyhow!("--k: expected LO..HI with 1 <= LO <= HI (e.g. 1..20), got `{text}`");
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

/// Model metadata stamped now, or at `SOURCE_DATE_EPOCH` when set (reproducible files).
pub fn meta_now() -> ModelMeta {
    let mut meta = ModelMeta::now();
    if let Some(t) = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok())
    {
        meta.created_unix_seconds = t;
    }
    meta
}

pub fn run(cmd: TrainCommand, global: &GlobalArgs) -> Result<Outcome> {
    let args = match cmd {
        TrainCommand::Gmm(a) => a,
        TrainCommand::Svm(a) => return super::train_svm::run(a, global),
    };
    let t0 = Instant::now();
    let k_range = parse_k_range(&args.k)?;
    ModelFile::check_output(&args.output, args.force)?;
    let loaded =
        load_points(&args.data).with_context(|| format!("reading {}", args.data.display()))?;
    let criterion = match args.select {
        SelectArg::Bic => Criterion::Bic,
        SelectArg::Aic => Criterion::Aic,
    };
    let mut init_sha = None;
    let mut base = GmmParams::new(*k_range.start())
        .reg(args.reg)
        .tol(args.tol)
        .max_iter(args.max_iter)
        .n_restarts(args.restarts)
        .seed(args.seed);
    if let Some(path) = &args.init_centres {
        let c = load_points(path).with_context(|| format!("reading {}", path.display()))?;
        let (rows, dim) = c.points.dim();
        if k_range.start() != k_range.end() || *k_range.start() != rows {
            anyhow::bail!(
                "--init-centres: {} holds {rows} centres; expected --k {rows} (one K)",
                path.display()
            );
        }
        if dim != loaded.points.ncols() {
            anyhow::bail!(
                "--init-centres: {} has {dim} columns; expected {} (the data's)",
                path.display(),
                loaded.points.ncols()
            );
        }
        base = base.initial_centres(c.points.iter().copied().collect());
        init_sha = Some(format!("sha256:{}", c.sha256));
    }
    let crit = match criterion {
        Criterion::Bic => "bic",
        Criterion::Aic => "aic",
    };
    // The parameters that decide the fit, as the model records them.
    let mut fit_params: Vec<(&str, String)> = vec![
        ("k_range", format!("{}..{}", k_range.start(), k_range.end())),
        ("criterion", crit.into()),
        ("restarts", base.effective_restarts().to_string()),
        ("reg", args.reg.to_string()),
        ("tol", args.tol.to_string()),
        ("max_iter", args.max_iter.to_string()),
        ("seed", args.seed.to_string()),
        ("threshold_quantile", args.quantile.to_string()),
    ];
    if let Some(sha) = &init_sha {
        fit_params.push(("init_centres", sha.clone()));
    }
    let dataset_hash = format!("sha256:{}", loaded.sha256);
    if let Some(path) = &args.reuse_fit {
        let earlier = ModelFile::load_kind(path, ModelKind::WorkspaceGmm)
            .with_context(|| format!("--reuse-fit {}", path.display()))?;
        let same = earlier
            .meta
            .same_fit(&dataset_hash, &fit_params)
            .and_then(|()| match (earlier.meta.param("init_centres"), &init_sha) {
                (Some(c), None) => Err(format!("it started from initial centres {c}")),
                _ => Ok(()),
            });
        match same {
            Ok(()) => {
                return reuse_fit(&args, global, t0, &loaded, earlier, &fit_params, path);
            }
            Err(why) => {
                if !global.quiet && !args.json {
                    outln!("not reusing the fit of {}: {why}", path.display());
                }
            }
        }
    }
    let mut bar = Progress::new(global.quiet || args.json, "K fitted");
    let mut k_seconds: Vec<f64> = Vec::new();
    let mut last = Instant::now();
    let fit = fit_workspace_model(
        loaded.points.view(),
        &base,
        k_range.clone(),
        criterion,
        args.quantile,
        &mut |d, t| {
            if d > 0 {
                k_seconds.push(last.elapsed().as_secs_f64());
            }
            last = Instant::now();
            bar.update(d as u64, t as u64);
        },
    )
    .with_context(|| format!("fitting {}", args.data.display()))?;
    bar.finish();
    let sel = &fit.selection;
    let best_k = sel.best_n_components();
    let meta = gmm_meta(
        &args,
        &loaded,
        &fit_params,
        &FitOutcome {
            selected_k: best_k.to_string(),
            threshold_pdf: fit.threshold.pdf.to_string(),
            threshold_log_pdf: fit.threshold.log_density.to_string(),
            selection: serde_json::to_string(&sel.rows)?,
        },
        t0,
    );
    let file = ModelFile::new(meta, Model::WorkspaceGmm(fit.model.clone()));
    file.save(&args.output, args.force)?;

    if args.json {
        let rows: Vec<_> = sel
            .rows
            .iter()
            .zip(&k_seconds)
            .map(|(r, s)| {
                let mut v = serde_json::to_value(r).expect("serialisable row");
                v["seconds"] = serde_json::json!(s);
                v
            })
            .collect();
        let v = serde_json::json!({
            "path": args.output,
            "n_points": loaded.points.nrows(),
            "criterion": crit,
            "selected_k": best_k,
            "threshold": fit.threshold,
            "rows": rows,
            "seconds": t0.elapsed().as_secs_f64(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        let rows: Vec<Vec<String>> = sel
            .rows
            .iter()
            .zip(&k_seconds)
            .enumerate()
            .map(|(i, (r, s))| {
                vec![
                    format!(
                        "{}{}",
                        r.n_components,
                        if i == sel.best_index { " *" } else { "" }
                    ),
                    format!("{:.6}", r.mean_log_likelihood),
                    format!("{:.2}", r.bic),
                    format!("{:.2}", r.aic),
                    r.iterations.to_string(),
                    if r.converged { "yes" } else { "no" }.into(),
                    format!("{s:.2}"),
                ]
            })
            .collect();
        out!(
            "{}",
            table(
                &["K", "mean log-lik", "BIC", "AIC", "iters", "converged", "s"],
                &rows
            )
        );
        outln!(
            "{} points: K = {best_k} by {}, threshold delta = {:e} (log {:.6}, {} of {} points at or above) in {:.2} s -> {}",
            loaded.points.nrows(),
            crit.to_uppercase(),
            fit.threshold.pdf,
            fit.threshold.log_density,
            fit.threshold.n_at_or_above,
            fit.threshold.n_points,
            t0.elapsed().as_secs_f64(),
            args.output.display()
        );
    }
    Ok(Outcome::Success)
}

/// What a fit chose, in the form the model metadata records it.
struct FitOutcome {
    selected_k: String,
    threshold_pdf: String,
    threshold_log_pdf: String,
    selection: String,
}

/// A workspace model's metadata: this data, the fit parameters (`fit_params`, in their
/// order), what the fit chose, and the dataset's setup, arm and frame when it is a
/// tandem dataset. With `SOURCE_DATE_EPOCH` set the training time is recorded as 0.
fn gmm_meta(
    args: &GmmArgs,
    loaded: &LoadedPoints,
    fit_params: &[(&str, String)],
    outcome: &FitOutcome,
    t0: Instant,
) -> ModelMeta {
    let param = |key: &str| {
        fit_params
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v.as_str())
    };
    let mut meta = meta_now();
    meta.training_seconds = if std::env::var_os("SOURCE_DATE_EPOCH").is_some() {
        0.0
    } else {
        t0.elapsed().as_secs_f64()
    };
    meta.dataset_hash = format!("sha256:{}", loaded.sha256);
    let fixed = |key| param(key).expect("a fit parameter");
    let mut meta = meta
        .with_param("data", args.data.display())
        .with_param("n_points", loaded.points.nrows())
        .with_param("k_range", fixed("k_range"))
        .with_param("criterion", fixed("criterion"))
        .with_param("selected_k", &outcome.selected_k);
    for key in [
        "restarts",
        "reg",
        "tol",
        "max_iter",
        "seed",
        "threshold_quantile",
    ] {
        meta = meta.with_param(key, fixed(key));
    }
    meta = meta
        .with_param("threshold_pdf", &outcome.threshold_pdf)
        .with_param("threshold_log_pdf", &outcome.threshold_log_pdf)
        .with_param("selection", &outcome.selection);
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

/// Writes `earlier`'s mixture, selection and threshold as this data's model: the
/// parameters that decide the fit are equal and the points bit-identical, so a refit
/// would give the same mixture. The metadata names this data and records the reuse.
fn reuse_fit(
    args: &GmmArgs,
    global: &GlobalArgs,
    t0: Instant,
    loaded: &LoadedPoints,
    earlier: ModelFile,
    fit_params: &[(&str, String)],
    path: &std::path::Path,
) -> Result<Outcome> {
    let copied = |key: &str| {
        earlier
            .meta
            .param(key)
            .map(str::to_owned)
            .with_context(|| format!("--reuse-fit {}: it records no {key}", path.display()))
    };
    let file_sha = tandem::dataset::sca::sha256_hex(
        &std::fs::read(path).with_context(|| format!("--reuse-fit {}", path.display()))?,
    );
    let outcome = FitOutcome {
        selected_k: copied("selected_k")?,
        threshold_pdf: copied("threshold_pdf")?,
        threshold_log_pdf: copied("threshold_log_pdf")?,
        selection: copied("selection")?,
    };
    let meta = gmm_meta(args, loaded, fit_params, &outcome, t0).with_param(
        "reused_fit",
        format!("{} (sha256:{file_sha})", path.display()),
    );
    let selected_k = outcome.selected_k;
    ModelFile::new(meta, earlier.model).save(&args.output, args.force)?;
    if args.json {
        let v = serde_json::json!({
            "path": args.output,
            "n_points": loaded.points.nrows(),
            "selected_k": selected_k.parse::<usize>().ok(),
            "reused_fit": path,
            "seconds": t0.elapsed().as_secs_f64(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        outln!(
            "{} points: reused the fit of {} (same points and parameters): K = {selected_k} -> {}",
            loaded.points.nrows(),
            path.display(),
            args.output.display()
        );
    }
    Ok(Outcome::Success)
}
