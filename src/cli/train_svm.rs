//! `tandem train svm`: the self-collision boundary from an SCA dataset. CPSP with a hard
//! basis budget by default, the exact SVM with `--method exact`; `--cv` selects C and
//! sigma by stratified k-fold CV (lowest FPR at a TPR floor by default) and then trains
//! on all the data (`--cv-task` / `--cv-rows`: the grid's tasks apart, for a job array).
//! The CV table and the training report go into the model's metadata.

use std::path::PathBuf;

use anyhow::Result;
use tandem::pipeline::train::DEFAULT_SIGMA;
use tandem::pipeline::{
    BoundaryMethod, CvSpec, CvTaskJob, TrainBoundaryJob, TrainBoundaryOutput, TuneSpec,
};
use tandem::svm::sigma_from_gamma;

use super::{GlobalArgs, Outcome, Progress};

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
    /// Solver: cpsp (cutting planes, basis budget) or exact (every support vector).
    #[arg(long, default_value = "cpsp")]
    pub method: BoundaryMethod,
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
    /// Sweep every training point every iteration instead of leaving out the points that
    /// stay well outside the margin (shrinking; the gap is checked on every point either way).
    #[arg(long)]
    pub no_shrinking: bool,
    /// Basis vectors added per iteration (pre-images of the new plane's residual, each
    /// after the previous ones were projected out); the budget fills in k_max / this many
    /// iterations.
    #[arg(long, default_value_t = tandem::pipeline::train::DEFAULT_BASIS_PER_ITERATION)]
    pub basis_per_iteration: usize,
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
    /// C and sigma by successive halving (5 x 5 settings, sigma in units of the median
    /// feature distance, offset applied): the lowest FPR whose TPR is at least T.
    #[arg(long, value_name = "T", conflicts_with = "cv")]
    pub tune: Option<f64>,
    /// Pairs of the last halving round, and the folds of every round.
    #[arg(long, value_name = "N", default_value_t = 30_000)]
    pub tune_points: usize,
    #[arg(long, value_name = "FOLDS", default_value_t = 5)]
    pub tune_folds: usize,
    /// Run only CV task K (1-based: setting (K-1)/FOLDS, fold (K-1)%FOLDS) and write its
    /// row file to -o, for a job array; `--cv-rows` assembles the rows.
    #[arg(long, value_name = "K", requires = "cv", conflicts_with = "cv_rows")]
    pub cv_task: Option<usize>,
    /// Take the CV table from the row files of DIR (`--cv-task`), then train.
    #[arg(long, value_name = "DIR", requires = "cv")]
    pub cv_rows: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long)]
    pub force: bool,
    /// Take this boundary model instead of training when it is the same fit (same data
    /// hash, parameters and stage-outputs version); otherwise train, saying why.
    #[arg(long, value_name = "MODEL")]
    pub reuse_fit: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: SvmArgs, global: &GlobalArgs) -> Result<Outcome> {
    let sigma = match (args.sigma, args.gamma) {
        (_, Some(g)) => sigma_from_gamma(g).map_err(|e| anyhow::anyhow!("--gamma: {e}"))?,
        (Some(s), None) => s,
        (None, None) => DEFAULT_SIGMA,
    };
    let job = TrainBoundaryJob {
        data: args.data,
        output: args.output,
        method: args.method,
        kmax: args.kmax,
        c: args.c,
        sigma,
        gamma_offset: args.gamma_offset,
        epsilon: args.epsilon,
        max_iter: args.max_iter,
        bias: args.bias,
        line_search: !args.no_line_search,
        shrinking: !args.no_shrinking,
        basis_per_iteration: args.basis_per_iteration,
        memory: args.memory,
        cv: args.cv.map(|folds| CvSpec {
            folds,
            c_grid: args.c_grid,
            sigma_grid: args.sigma_grid,
            select: args.select,
        }),
        tune: args.tune.map(|tpr_floor| TuneSpec {
            tpr_floor,
            max_points: args.tune_points,
            folds: args.tune_folds,
        }),
        cv_rows: args.cv_rows,
        seed: args.seed,
        force: args.force,
        reuse_fit: args.reuse_fit,
    };
    if let Some(task) = args.cv_task {
        let task = CvTaskJob { train: job, task };
        let row = task.run(&mut Progress::new(global.quiet || args.json))?;
        if args.json || !global.quiet {
            outln!("{}", serde_json::to_string(&row)?);
        }
        return Ok(Outcome::Success);
    }
    let out = job.run(&mut Progress::new(global.quiet || args.json))?;
    print_boundary(&out, args.json, global.quiet)?;
    Ok(Outcome::Success)
}

/// The CV table (when there was one) and one summary line, or JSON.
pub fn print_boundary(out: &TrainBoundaryOutput, json: bool, quiet: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string_pretty(out)?);
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    match (&out.reused_fit, &out.not_reused) {
        (Some(p), _) => outln!("reused the fit of {} (the same fit)", p.display()),
        (None, Some(why)) => outln!("{why}; retraining"),
        (None, None) => {}
    }
    if let Some(t) = &out.cv {
        out!("{}", tandem::report::text::cv_table(t));
        if !t.floor_met {
            eprintln!("warning: no setting met the TPR floor; chose the highest TPR");
        }
    }
    if let Some(t) = &out.tune {
        out!("{}", tandem::report::tuning::tune_table(t));
        if !t.floor_met {
            eprintln!("warning: no setting met the TPR floor; chose the highest TPR");
        }
    }
    outln!(
        "{}: {} basis vectors, C {}, sigma {}, {} points{} in {:.1} s",
        out.path.display(),
        out.n_basis,
        out.c,
        out.sigma,
        out.n_points,
        match (out.iterations, out.final_violation, out.converged) {
            (Some(i), Some(v), Some(c)) => format!(
                ", {i} iterations, violation {v:.2e}{}",
                if c { "" } else { " (not converged)" }
            ),
            _ => String::new(),
        },
        out.seconds
    );
    if let Some(p) = &out.profile {
        out!("{p}");
    }
    Ok(())
}
