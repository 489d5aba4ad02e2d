//! `tandem eval` and `tandem report compare`: boundary metrics on a dataset, CI gates,
//! markdown and SVG reports.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::dataset::ScaDataset;
use tandem::model::{Model, ModelFile};
use tandem::report::{self, plots, BoundaryEvaluation, Gates};

use super::{write_text, GlobalArgs, Outcome, Progress};

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Boundary model (.tndm).
    pub model: PathBuf,
    /// SCA dataset directory.
    pub data: PathBuf,
    /// Fail (exit 1) when FPR, the rate of collided pairs called free, exceeds X (a fraction).
    #[arg(long, value_name = "X")]
    pub max_fpr: Option<f64>,
    /// Fail (exit 1) when TPR is below Y (a fraction).
    #[arg(long, value_name = "Y")]
    pub min_tpr: Option<f64>,
    /// Write the metrics as JSON to FILE, or to stdout without FILE.
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Write a markdown report (for a CI job summary).
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// Write SVG plots into DIR (Gamma histogram, threshold sweep).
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

fn check_fraction(flag: &str, v: Option<f64>) -> Result<()> {
    if let Some(x) = v {
        anyhow::ensure!(
            (0.0..=1.0).contains(&x),
            "{flag}: expected a fraction in [0, 1], got {x}"
        );
    }
    Ok(())
}

/// Loads a boundary model and evaluates it with a progress bar.
fn evaluate(model: &Path, data: &Path, quiet: bool) -> Result<BoundaryEvaluation> {
    let file = ModelFile::load(model)?;
    let Model::Boundary(boundary) = &file.model else {
        anyhow::bail!(
            "{}: is a {:?} model, expected a boundary",
            model.display(),
            file.kind()
        );
    };
    let ds = ScaDataset::open(data)?;
    let mut bar = Progress::new(quiet, "pairs");
    let e = report::evaluate_boundary(boundary, &ds, &mut |d, t| bar.update(d, t))?;
    bar.finish();
    Ok(e)
}

fn metrics_json(
    e: &BoundaryEvaluation,
    verdict: &report::GateVerdict,
    gates: &Gates,
) -> serde_json::Value {
    serde_json::json!({
        "fpr": e.fpr, "tpr": e.tpr, "acc": e.acc, "f1": e.f1, "n_sv": e.n_sv,
        "confusion": e.confusion, "rows": e.rows, "seconds": e.seconds,
        "throughput": e.throughput, "gates": gates, "passed": verdict.passed,
        "failures": verdict.failures,
    })
}

pub fn run(args: EvalArgs, global: &GlobalArgs) -> Result<Outcome> {
    check_fraction("--max-fpr", args.max_fpr)?;
    check_fraction("--min-tpr", args.min_tpr)?;
    let to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let e = evaluate(&args.model, &args.data, global.quiet || to_stdout)?;
    let gates = Gates {
        max_fpr: args.max_fpr,
        min_tpr: args.min_tpr,
    };
    let verdict = gates.check(&e);
    if let Some(p) = &args.json {
        let text = serde_json::to_string_pretty(&metrics_json(&e, &verdict, &gates))? + "\n";
        if to_stdout {
            print!("{text}");
        } else {
            write_text(p, &text, args.force)?;
        }
    }
    if let Some(p) = &args.markdown {
        write_text(
            p,
            &report::markdown(&args.model, &args.data, &e, &gates),
            args.force,
        )?;
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        let name = args
            .model
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        write_text(
            &dir.join("gamma-histogram.svg"),
            &plots::gamma_histogram(&e, &format!("Gamma per class: {name}"))?,
            args.force,
        )?;
        write_text(
            &dir.join("threshold-sweep.svg"),
            &plots::threshold_sweep(&e, &format!("FPR / TPR vs threshold: {name}"))?,
            args.force,
        )?;
    }
    if !global.quiet && !to_stdout {
        let c = &e.confusion;
        println!(
            "FPR {:.4}%  TPR {:.4}%  ACC {:.4}%  F1 {:.4}  N_sv {}  ({} pairs: TP {} FN {} FP {} TN {}; {:.0} pairs/s)",
            100.0 * e.fpr, 100.0 * e.tpr, 100.0 * e.acc, e.f1, e.n_sv, e.rows, c.tp, c.fn_, c.fp, c.tn, e.throughput
        );
    }
    if verdict.passed {
        if !global.quiet && (gates.max_fpr.is_some() || gates.min_tpr.is_some()) && !to_stdout {
            println!("gates passed");
        }
        Ok(Outcome::Success)
    } else {
        for f in &verdict.failures {
            eprintln!("gate failed: {f}");
        }
        Ok(Outcome::GateFailed)
    }
}

pub fn run_report(cmd: ReportCommand, global: &GlobalArgs) -> Result<Outcome> {
    let ReportCommand::Compare {
        models,
        data,
        output,
        json,
        force,
    } = cmd;
    let mut evals = Vec::new();
    for m in &models {
        let name = m
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        evals.push((name, evaluate(m, &data, global.quiet || json)?));
    }
    let refs: Vec<(String, &BoundaryEvaluation)> =
        evals.iter().map(|(n, e)| (n.clone(), e)).collect();
    let title = format!("boundaries on {}", data.display());
    write_text(&output, &plots::compare(&refs, &title)?, force)?;
    if json {
        let none = Gates::default();
        let v: Vec<_> = evals
            .iter()
            .map(|(n, e)| {
                let mut j = metrics_json(e, &none.check(e), &none);
                j["model"] = serde_json::json!(n);
                j
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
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
        print!(
            "{}",
            super::table(&["model", "ACC", "F1", "FPR", "TPR", "N_sv"], &rows)
        );
        println!("chart: {}", output.display());
    }
    Ok(Outcome::Success)
}
