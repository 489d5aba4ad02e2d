//! `tandem train gmm`: fit workspace GMMs over a range of K, keep the BIC (or AIC)
//! minimiser, threshold it at the 1% density quantile and save a `.tndm` model.
//!
//! The selection table is stored in the model's metadata (`params`, key `selection`, a
//! JSON array of rows) and printed (or emitted with `--json`). With the environment
//! variable `SOURCE_DATE_EPOCH` set, the creation time is taken from it and the
//! training time recorded as 0, so that equal inputs give byte-identical files.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::gmm::Criterion;
use tandem::pipeline::train::criterion_name;
use tandem::pipeline::{TrainWorkspaceJob, TrainWorkspaceOutput, WorkspaceFitOutcome};

use super::{GlobalArgs, Outcome, Progress};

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
    /// Criterion that picks K: bic or aic.
    #[arg(long, value_name = "CRITERION", default_value = "bic")]
    pub select: Criterion,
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

pub fn run(cmd: TrainCommand, global: &GlobalArgs) -> Result<Outcome> {
    let args = match cmd {
        TrainCommand::Gmm(a) => a,
        TrainCommand::Svm(a) => return super::train_svm::run(a, global),
    };
    let job = TrainWorkspaceJob {
        data: args.data,
        output: args.output,
        k: args.k,
        criterion: args.select,
        restarts: args.restarts,
        reg: args.reg,
        tol: args.tol,
        max_iter: args.max_iter,
        seed: args.seed,
        init_centres: args.init_centres,
        reuse_fit: args.reuse_fit,
        quantile: args.quantile,
        force: args.force,
    };
    let out = job.run(&mut Progress::new(global.quiet || args.json))?;
    print_workspace_fit(&out, args.json, global.quiet)?;
    Ok(Outcome::Success)
}

/// The selection table and a summary line (or the reuse), or JSON.
pub fn print_workspace_fit(out: &TrainWorkspaceOutput, json: bool, quiet: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string_pretty(&out.summary_json())?);
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    let WorkspaceFitOutcome::Fitted {
        rows,
        best_index,
        k_seconds,
        threshold,
        not_reused,
    } = &out.fit
    else {
        if let WorkspaceFitOutcome::Reused(path) = &out.fit {
            outln!(
                "{} points: reused the fit of {} (same points and parameters): K = {} -> {}",
                out.n_points,
                path.display(),
                out.selected_k,
                out.path.display()
            );
        }
        return Ok(());
    };
    if let Some(why) = not_reused {
        outln!("{why}; retraining");
    }
    out!(
        "{}",
        tandem::report::text::selection_table(rows, *best_index, k_seconds)
    );
    outln!(
        "{} points: K = {} by {}, threshold delta = {:e} (log {:.6}, {} of {} points at or above) in {:.2} s -> {}",
        out.n_points,
        out.selected_k,
        criterion_name(out.criterion).to_uppercase(),
        threshold.pdf,
        threshold.log_density,
        threshold.n_at_or_above,
        threshold.n_points,
        out.seconds,
        out.path.display()
    );
    Ok(())
}
