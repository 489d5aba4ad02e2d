//! `tandem fit lpvds`: fit a certified-stable LPV dynamical system to demonstrations and
//! save it as a native model file.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::pipeline::{DsConstraint, FitDsJob, FitDsOutput};

use super::{GlobalArgs, Outcome, Progress};

#[derive(Debug, Subcommand)]
pub enum FitCommand {
    /// LPV dynamical system (first order, or second-order SESODS) from a directory of
    /// demonstration CSV files.
    Lpvds(LpvdsArgs),
}

#[derive(Debug, clap::Args)]
pub struct LpvdsArgs {
    /// Directory of demonstration `*.csv` files.
    pub demos: PathBuf,
    /// Output model file (`.tndm`).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Order of the dynamical system.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub order: u8,
    /// Stability constraint (default: pqlf for order 1, alternating shared P for order 2).
    #[arg(long, value_enum)]
    pub constraint: Option<ConstraintArg>,
    /// The given P for `--constraint p` (readMatrix text: one row per line).
    #[arg(long, value_name = "FILE")]
    pub p_file: Option<PathBuf>,
    /// Number of scheduling components: `auto` (BIC over 1..=6) or K.
    #[arg(long, default_value = "auto", value_name = "auto|K")]
    pub k: String,
    /// Stability margin eps (default 1e-3 for order 1, 1e-4 for order 2).
    #[arg(long, value_name = "E")]
    pub eps: Option<f64>,
    /// Seed of the GMM initialisation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fit even when no negative certificate results (the model is then reported, not saved).
    #[arg(long)]
    pub allow_unstable: bool,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConstraintArg {
    /// `A_k + A_k^T < -eps I` (first order).
    O1,
    /// `A_k^T P + P A_k < -eps I` with P learned from the data (first order; default).
    Pqlf,
    /// `A_k^T P + P A_k < -eps I` with the P of `--p-file`.
    P,
    /// Shared P alternating with the A_k (second order).
    Alternating,
}

pub fn run(cmd: FitCommand, global: &GlobalArgs) -> Result<Outcome> {
    let FitCommand::Lpvds(args) = cmd;
    let job = FitDsJob {
        demos: args.demos.clone(),
        output: args.output.clone(),
        order: args.order,
        constraint: args.constraint.map(|c| match c {
            ConstraintArg::O1 => DsConstraint::O1,
            ConstraintArg::Pqlf => DsConstraint::Pqlf,
            ConstraintArg::P => DsConstraint::P,
            ConstraintArg::Alternating => DsConstraint::Alternating,
        }),
        p_file: args.p_file.clone(),
        k: args.k.clone(),
        eps: args.eps,
        seed: args.seed,
        allow_unstable: args.allow_unstable,
        force: args.force,
    };
    job.check()?;
    let out = job.run(&mut Progress::new(global.quiet || args.json))?;
    if args.json || !global.quiet {
        print_summary(&out, args.json)?;
    }
    print_not_saved(&out, args.json);
    Ok(if out.saved {
        Outcome::Success
    } else {
        Outcome::GateFailed
    })
}

/// The error line of a fit that found no stability certificate (and saved nothing).
pub fn print_not_saved(out: &FitDsOutput, json: bool) {
    if !out.saved && !json {
        eprintln!(
            "error: stability certificate {:.3e} is not negative: {} not written",
            out.fit.model.certificate(),
            out.path.display()
        );
    }
}

/// One summary line of a DS fit, or JSON.
pub fn print_summary(out: &FitDsOutput, json: bool) -> Result<()> {
    let (m, r, saved, seconds) = (&out.fit.model, &out.fit.report, out.saved, out.seconds);
    let metrics = r.metrics.as_ref();
    if json {
        outln!("{}", serde_json::to_string_pretty(&out.summary_json())?);
        return Ok(());
    }
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4e}"));
    outln!(
        "LPV-DS order {}, {:?}: K = {}, certificate {:.3e} ({}), eps {:.1e}, RMSE {}, e_dot {}, DTW {}, all converged: {}; {} demonstrations, {} samples in {:.2} s{}",
        m.order().as_usize(),
        m.constraint(),
        m.n_components(),
        m.certificate(),
        if m.certificate() < 0.0 { "certified" } else { "NOT certified" },
        m.eps(),
        fmt(metrics.map(|x| x.rmse)),
        fmt(metrics.map(|x| x.e_dot)),
        fmt(metrics.map(|x| x.dtw_mean)),
        metrics.map_or("-".to_string(), |x| x.all_converged.to_string()),
        r.n_demonstrations,
        r.n_samples,
        seconds,
        if saved {
            format!(" -> {}", out.path.display())
        } else {
            String::new()
        }
    );
    Ok(())
}
