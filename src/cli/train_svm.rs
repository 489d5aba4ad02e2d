//! `tandem train svm`: the self-collision boundary from an SCA dataset. CPSP with a hard
//! basis budget by default, the exact SVM with `--method exact`; `--cv` selects C and
//! sigma by stratified k-fold CV (lowest FPR at a TPR floor by default) and then trains
//! on all the data. The CV table and the training report go into the model's metadata.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use tandem::dataset::ScaDataset;
use tandem::model::{Model, ModelFile, RbfBoundary};
use tandem::svm::cv::{cross_validate, parse_grid, CvParams, Selection, TrainMethod};
use tandem::svm::{fit_with_progress, sigma_from_gamma, CpspParams, ExactParams};

use super::{table, GlobalArgs, Outcome};

/// The width of the published 540 k-point CPSP model (paper 001).
const DEFAULT_SIGMA: f64 = 0.733;

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct SvmArgs {
    /// Training dataset directories (`tandem sample sca`, `dataset split`/`subsample`)
    /// of one arm pair; several are used together (e.g. grid pairs and `--random` ones).
    #[arg(required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Output model file (.tndm).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Subtract X from the learned Gamma (the bias becomes b - X), a safety margin that
    /// goes with the model into every export: a pair is called free only X above the
    /// SVM's decision surface, and a controller holding Gamma >= 2 (paper 001 eq. 17d)
    /// holds the learned Gamma at 2 + X. `tandem run` uses 1 (measured: BENCHMARKS.md).
    #[arg(
        long,
        value_name = "X",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub gamma_offset: f64,
    #[arg(long, value_enum, default_value_t = MethodArg::Cpsp)]
    pub method: MethodArg,
    /// Basis budget of CPSP (the paper: 3000).
    #[arg(long, default_value_t = 3000)]
    pub kmax: usize,
    /// libsvm-style C (default: the published optimum on the default setup's data).
    #[arg(long, default_value_t = 223.0)]
    pub c: f64,
    /// RBF width sigma, gamma = 1 / (2 sigma^2) (default: the published 0.733).
    #[arg(long, value_name = "SIGMA", conflicts_with = "gamma")]
    pub sigma: Option<f64>,
    /// RBF parameter gamma of exp(-gamma ||x - x'||^2), libsvm's and SVM-perf's `-g`:
    /// the alternative to --sigma (sigma = 1 / sqrt(2 gamma)). Not --gamma-offset.
    #[arg(long, value_name = "G", allow_negative_numbers = true)]
    pub gamma: Option<f64>,
    /// Cutting-plane tolerance (mean hinge loss).
    #[arg(long, default_value_t = 1e-3)]
    pub epsilon: f64,
    /// Iteration limit of CPSP.
    #[arg(long, default_value_t = 100_000)]
    pub max_iter: usize,
    /// Learn a bias b (SVM-perf's `--b 0` has none).
    #[arg(long)]
    pub bias: bool,
    /// Plain CPSP iterations (cut at each working-set solution, as SVM-perf does) instead of
    /// the default OCAS-style line search and cutting point; for reproducing earlier models.
    #[arg(long)]
    pub no_line_search: bool,
    /// Memory for the cached kernel rows K(B, X), e.g. 8G or 512M.
    #[arg(long, default_value = "8G")]
    pub memory: String,
    /// Cross-validate over --c-grid x --sigma-grid with this many stratified folds.
    #[arg(long, value_name = "FOLDS")]
    pub cv: Option<usize>,
    /// C values: a list (1,10,100) or A:B:N log-spaced.
    #[arg(long, default_value = "1:10000:5")]
    pub c_grid: String,
    /// sigma values: a list or A:B:N log-spaced.
    #[arg(long, default_value = "0.2:2:5")]
    pub sigma_grid: String,
    /// How CV picks: fpr-at-tpr:T (lowest FPR with TPR >= T), accuracy or f1.
    #[arg(long, default_value = "fpr-at-tpr:0.97")]
    pub select: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long)]
    pub force: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum MethodArg {
    Cpsp,
    Exact,
}

fn parse_bytes(text: &str) -> Result<usize> {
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
            anyhow::anyhow!("--memory: expected a size like 8G, 512M or bytes, got `{text}`")
        })?;
    Ok((v * mult as f64) as usize)
}

pub fn run(args: SvmArgs, global: &GlobalArgs) -> Result<Outcome> {
    let t0 = Instant::now();
    ModelFile::check_output(&args.output, args.force)?;
    if !args.gamma_offset.is_finite() {
        anyhow::bail!(
            "--gamma-offset: expected a finite number, got {}",
            args.gamma_offset
        );
    }
    let sigma = match (args.sigma, args.gamma) {
        (_, Some(g)) => sigma_from_gamma(g).map_err(|e| anyhow::anyhow!("--gamma: {e}"))?,
        (Some(s), None) => s,
        (None, None) => DEFAULT_SIGMA,
    };
    let quiet = global.quiet || args.json;
    let sets = args
        .data
        .iter()
        .map(|d| ScaDataset::open(d))
        .collect::<Result<Vec<_>, _>>()?;
    let (x, y) = ScaDataset::load_xy_union(&sets)?;
    let method = match args.method {
        MethodArg::Cpsp => TrainMethod::Cpsp(
            CpspParams::new(args.kmax, args.c, sigma)
                .epsilon(args.epsilon)
                .max_iterations(args.max_iter)
                .seed(args.seed)
                .cache_bytes(parse_bytes(&args.memory)?)
                .bias(args.bias)
                .line_search(!args.no_line_search),
        ),
        MethodArg::Exact => TrainMethod::Exact(ExactParams::new(args.c, sigma)),
    };
    let cv_table = match args.cv {
        None => None,
        Some(folds) => {
            let cv = CvParams {
                folds,
                c_grid: parse_grid(&args.c_grid).map_err(|e| anyhow::anyhow!("--c-grid: {e}"))?,
                sigma_grid: parse_grid(&args.sigma_grid)
                    .map_err(|e| anyhow::anyhow!("--sigma-grid: {e}"))?,
                selection: args
                    .select
                    .parse::<Selection>()
                    .map_err(|e| anyhow::anyhow!("--select: {e}"))?,
                seed: args.seed,
            };
            if !quiet {
                eprintln!(
                    "cross-validating {} settings x {folds} folds on {} points",
                    cv.c_grid.len() * cv.sigma_grid.len(),
                    x.nrows()
                );
            }
            Some(cross_validate(x.view(), y.view(), &method, &cv).context("cross-validation")?)
        }
    };
    let method = match &cv_table {
        Some(t) => method.with(t.rows[t.best].c, t.rows[t.best].sigma),
        None => method,
    };
    if let Some(t) = &cv_table {
        if !quiet {
            let rows: Vec<Vec<String>> = t
                .rows
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    vec![
                        format!("{}{:.4}", if i == t.best { "* " } else { "  " }, r.c),
                        format!("{:.4}", r.sigma),
                        format!("{:.4}%", 100.0 * r.fpr),
                        format!("{:.4}%", 100.0 * r.tpr),
                        format!("{:.4}%", 100.0 * r.acc),
                        format!("{:.4}", r.f1),
                        format!("{:.0}", r.mean_basis),
                    ]
                })
                .collect();
            out!(
                "{}",
                table(&["C", "sigma", "FPR", "TPR", "ACC", "F1", "basis"], &rows)
            );
            if !t.floor_met {
                eprintln!("warning: no setting met the TPR floor; chose the highest TPR");
            }
        }
    }

    let bar = (!quiet).then(|| {
        let b = indicatif::ProgressBar::new_spinner();
        b.enable_steady_tick(std::time::Duration::from_millis(200));
        b
    });
    let (model, report) = match &method {
        TrainMethod::Cpsp(p) => {
            let (m, r) = fit_with_progress(p, x.view(), y.view(), |info| {
                if let Some(b) = &bar {
                    b.set_message(format!(
                        "iteration {} basis {} violation {:.2e} objective {:.4e} elapsed {:.1} s",
                        info.iteration,
                        info.basis_size,
                        info.max_violation,
                        info.primal_objective,
                        info.elapsed.as_secs_f64()
                    ));
                }
            })
            .context("training")?;
            (m, Some(r))
        }
        TrainMethod::Exact(p) => (p.fit(x.view(), y.view()).context("training")?, None),
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let boundary = RbfBoundary::try_from(&model)
        .and_then(|b| b.with_gamma_offset(args.gamma_offset))
        .context("converting the model")?;

    let reproducible = std::env::var_os("SOURCE_DATE_EPOCH").is_some();
    let mut meta = super::train::meta_now();
    meta.training_seconds = if reproducible {
        0.0
    } else {
        t0.elapsed().as_secs_f64()
    };
    meta.dataset_hash = format!("sha256:{}", ScaDataset::union_identity_hash(&sets)?);
    let data: Vec<String> = args.data.iter().map(|d| d.display().to_string()).collect();
    let mut meta = meta
        .with_param("data", data.join(", "))
        .with_param("n_points", x.nrows())
        .with_param("method", format!("{:?}", args.method).to_lowercase())
        .with_param("c", method.c())
        .with_param("sigma", method.sigma())
        .with_param("kmax", args.kmax)
        .with_param("epsilon", args.epsilon)
        .with_param("bias", args.bias)
        .with_param("gamma_offset", args.gamma_offset)
        .with_param("line_search", !args.no_line_search)
        .with_param("seed", args.seed)
        .with_param("setup", &sets[0].meta.setup_name)
        .with_param("setup_sha256", &sets[0].meta.setup.sha256);
    if let Some(r) = &report {
        meta = meta
            .with_param("iterations", r.iterations)
            .with_param("converged", r.converged)
            .with_param("final_violation", r.final_violation)
            .with_param("primal_objective", r.primal_objective);
    }
    if let Some(t) = &cv_table {
        meta = meta.with_param("cv", serde_json::to_string(t)?);
    }
    ModelFile::new(meta, Model::Boundary(boundary)).save(&args.output, args.force)?;

    let summary = serde_json::json!({
        "path": args.output,
        "n_points": x.nrows(),
        "c": method.c(),
        "sigma": method.sigma(),
        "gamma_offset": args.gamma_offset,
        "n_basis": model.n_basis(),
        "iterations": report.as_ref().map(|r| r.iterations),
        "converged": report.as_ref().map(|r| r.converged),
        "final_violation": report.as_ref().map(|r| r.final_violation),
        "seconds": t0.elapsed().as_secs_f64(),
        "cv": cv_table,
    });
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !global.quiet {
        outln!(
            "{}: {} basis vectors, C {}, sigma {}, {} points{} in {:.1} s",
            args.output.display(),
            model.n_basis(),
            method.c(),
            method.sigma(),
            x.nrows(),
            report
                .as_ref()
                .map(|r| format!(
                    ", {} iterations, violation {:.2e}{}",
                    r.iterations,
                    r.final_violation,
                    if r.converged { "" } else { " (not converged)" }
                ))
                .unwrap_or_default(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(Outcome::Success)
}
