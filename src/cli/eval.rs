//! `tandem eval` (any model kind on its kind of data: a boundary on an SCA dataset, a
//! workspace GMM on a workspace dataset, an LPV-DS on demonstrations; metrics, CI gates,
//! markdown and SVG reports) and `tandem report compare` (boundaries).

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Subcommand;
use tandem::dataset::{check_destination, Owned};
use tandem::pipeline::eval::{
    boundary_metrics_json, evaluate_boundary_file, BoundaryEvalOptions, DsEvalOptions,
    WorkspaceEvalOptions,
};
use tandem::pipeline::{EvaluateJob, EvaluateOutput, Evaluation};
use tandem::report::{plots, text, BoundaryEvaluation, Gates};

use super::{GlobalArgs, Outcome, Progress};

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Model (.tndm): a boundary, a workspace GMM or an LPV-DS (the file says which).
    pub model: PathBuf,
    /// Its data: an SCA dataset (boundary), a workspace dataset directory (workspace
    /// GMM: held-out reachable points), a directory of demonstration CSVs (LPV-DS).
    pub data: PathBuf,
    /// Boundary: fail (exit 1) when FPR, the rate of collided pairs called free, exceeds X
    /// (a fraction).
    #[arg(long, value_name = "X", help_heading = "Boundary")]
    pub max_fpr: Option<f64>,
    /// Boundary: fail (exit 1) when TPR is below Y (a fraction).
    #[arg(long, value_name = "Y", help_heading = "Boundary")]
    pub min_tpr: Option<f64>,
    /// Workspace: fail when fewer than F of the held-out reachable points have
    /// pdf >= delta [default: 0.98; delta is the 1% quantile of the training pdf].
    #[arg(long, value_name = "F", help_heading = "Workspace GMM")]
    pub min_reachable_above: Option<f64>,
    /// Workspace: fail when fewer than F of the unreachable probes have pdf < delta
    /// [default: 0.99].
    #[arg(long, value_name = "F", help_heading = "Workspace GMM")]
    pub min_unreachable_below: Option<f64>,
    /// Workspace: number of unreachable probe points (beyond the arm's reach from its
    /// shoulder, and below the dataset's z cut) [default: 10000].
    #[arg(long, value_name = "N", help_heading = "Workspace GMM")]
    pub probes: Option<usize>,
    /// Workspace: distance (m) of the probes from the reach sphere and the z cut
    /// [default: 0.1].
    #[arg(long, value_name = "M", help_heading = "Workspace GMM")]
    pub probe_margin: Option<f64>,
    /// Workspace: seed of the probe points [default: 0].
    #[arg(long, value_name = "S", help_heading = "Workspace GMM")]
    pub seed: Option<u64>,
    /// LPV-DS: fail when the RMSE of the modelled derivative (velocity, or acceleration
    /// for order 2) exceeds X. A negative stability certificate is always required.
    #[arg(long, value_name = "X", help_heading = "LPV-DS")]
    pub max_rmse: Option<f64>,
    /// LPV-DS: fail when a reproduction ends farther than X from the target (the
    /// demonstrations' units).
    #[arg(long, value_name = "X", help_heading = "LPV-DS")]
    pub max_final_error: Option<f64>,
    /// LPV-DS: do not fail when a reproduction stalls short of the target (by default
    /// every reproduction must converge).
    #[arg(long, help_heading = "LPV-DS")]
    pub no_convergence_gate: bool,
    /// Boundary: evaluate even when the dataset was sampled on another setup than the
    /// model was trained on (compared by the setup file's sha256).
    #[arg(long, help_heading = "Boundary")]
    pub allow_other_setup: bool,
    /// Write the metrics as JSON to FILE, or to stdout without FILE.
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Write a markdown report (for a CI job summary).
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// Write SVG plots into DIR (boundary: Gamma histogram, threshold sweep; workspace
    /// GMM: log-pdf histogram; LPV-DS: demonstrations and reproductions).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Replace existing report files.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Subcommand)]
pub enum ReportCommand {
    /// Compare boundaries on one dataset (ACC, F1, 1-FPR, TPR, N_sv; the paper's Fig. 9).
    Compare {
        #[arg(required = true)]
        models: Vec<PathBuf>,
        #[arg(long)]
        data: PathBuf,
        /// The SVG chart to write.
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long)]
        json: bool,
        #[arg(long)]
        force: bool,
    },
}

pub fn run(args: EvalArgs, global: &GlobalArgs) -> Result<Outcome> {
    let job = EvaluateJob {
        model: args.model,
        data: args.data,
        boundary: BoundaryEvalOptions {
            max_fpr: args.max_fpr,
            min_tpr: args.min_tpr,
            allow_other_setup: args.allow_other_setup,
        },
        workspace: WorkspaceEvalOptions {
            min_reachable_above: args.min_reachable_above,
            min_unreachable_below: args.min_unreachable_below,
            probes: args.probes,
            probe_margin: args.probe_margin,
            seed: args.seed,
        },
        ds: DsEvalOptions {
            max_rmse: args.max_rmse,
            max_final_error: args.max_final_error,
            no_convergence_gate: args.no_convergence_gate,
        },
        json: args.json,
        markdown: args.markdown,
        plots: args.plots,
        force: args.force,
    };
    let to_stdout = job.json.as_deref() == Some(Path::new("-"));
    let out = job.run(&mut Progress::new(global.quiet || to_stdout))?;
    if !global.quiet && !to_stdout {
        print_evaluation_of(&out)?;
    }
    if let Some(text) = &out.stdout_json {
        out!("{text}");
    }
    if out.verdict.passed {
        Ok(Outcome::Success)
    } else {
        for f in &out.verdict.failures {
            eprintln!("gate failed: {f}");
        }
        Ok(Outcome::GateFailed)
    }
}

/// The metrics line of an evaluation, and `gates passed` when gates were set and held.
pub fn print_evaluation_of(out: &EvaluateOutput) -> Result<()> {
    let line = match &out.evaluation {
        Evaluation::Boundary(e) => text::boundary_line(e),
        Evaluation::Workspace(e) => text::workspace_line(e),
        Evaluation::Ds(e) => text::lpvds_line(e),
    };
    outln!("{line}");
    if out.verdict.passed && out.gated {
        outln!("gates passed");
    }
    Ok(())
}

pub fn run_report(cmd: ReportCommand, global: &GlobalArgs) -> Result<Outcome> {
    let ReportCommand::Compare {
        models,
        data,
        output,
        json,
        force,
    } = cmd;
    check_destination(&output, force, Owned::File)?;
    let mut evals = Vec::new();
    for m in &models {
        let name = m
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut bar = Progress::new(global.quiet || json);
        evals.push((name, evaluate_boundary_file(m, &data, false, &mut bar)?));
    }
    let refs: Vec<(String, &BoundaryEvaluation)> =
        evals.iter().map(|(n, e)| (n.clone(), e)).collect();
    let title = format!("boundaries on {}", data.display());
    tandem::dataset::write_file_atomic(&output, plots::compare(&refs, &title)?.as_bytes(), force)?;
    if json {
        let none = Gates::default();
        let v: Vec<_> = evals
            .iter()
            .map(|(n, e)| {
                let mut j = boundary_metrics_json(e, &none.check(e), &none);
                j["model"] = serde_json::json!(n);
                j
            })
            .collect();
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        let rows: Vec<Vec<String>> = evals
            .iter()
            .map(|(n, e)| {
                vec![
                    n.clone(),
                    format!("{:.4}%", 100.0 * e.acc),
                    format!("{:.4}", e.f1),
                    format!("{:.4}%", 100.0 * e.fpr),
                    format!("{:.4}%", 100.0 * e.tpr),
                    e.n_sv.to_string(),
                ]
            })
            .collect();
        out!(
            "{}",
            super::table(&["model", "ACC", "F1", "FPR", "TPR", "N_sv"], &rows)
        );
        outln!("chart: {}", output.display());
    }
    Ok(Outcome::Success)
}
