//! `tandem eval` (any model kind on its kind of data: a boundary on an SCA dataset, a
//! workspace GMM on a workspace dataset, an LPV-DS on demonstrations; metrics, CI gates,
//! markdown and SVG reports) and `tandem report compare` (boundaries).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::dataset::{check_destination, load_points, Owned, ScaDataset};
use tandem::lpvds::load_demonstrations;
use tandem::model::{LpvDsModel, Model, ModelFile, WorkspaceModel};
use tandem::report::workspace::{
    DEFAULT_MIN_REACHABLE_ABOVE, DEFAULT_MIN_UNREACHABLE_BELOW, DEFAULT_PROBES,
    DEFAULT_PROBE_MARGIN,
};
use tandem::report::{
    self, plots, BoundaryEvaluation, DataKind, Gates, LpvEvalOptions, LpvGates, ProbeParams,
    Section, Verdict, WorkspaceGates,
};

use super::{write_text, GlobalArgs, Outcome, Progress};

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
    /// Write the metrics as JSON to FILE, or to stdout without FILE.
    /// LPV-DS: do not fail when a reproduction stalls short of the target (by default
    /// every reproduction must converge).
    #[arg(long, help_heading = "LPV-DS")]
    pub no_convergence_gate: bool,
    /// Boundary: evaluate even when the dataset was sampled on another setup than the
    /// model was trained on (compared by the setup file's sha256).
    #[arg(long, help_heading = "Boundary")]
    pub allow_other_setup: bool,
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

fn check_fraction(flag: &str, v: Option<f64>) -> Result<()> {
    if let Some(x) = v {
        anyhow::ensure!(
            (0.0..=1.0).contains(&x),
            "{flag}: expected a fraction in [0, 1], got {x}"
        );
    }
    Ok(())
}

fn check_positive(flag: &str, v: Option<f64>) -> Result<()> {
    if let Some(x) = v {
        anyhow::ensure!(
            x.is_finite() && x >= 0.0,
            "{flag}: expected a finite value >= 0, got {x}"
        );
    }
    Ok(())
}

/// The flags of each kind; one given for another kind's model is a usage error.
fn kind_flags(args: &EvalArgs) -> [(ModelKindFlags, Vec<&'static str>); 3] {
    let mut b = Vec::new();
    let mut w = Vec::new();
    let mut l = Vec::new();
    let add = |set: &mut Vec<&'static str>, on: bool, name| {
        if on {
            set.push(name);
        }
    };
    add(&mut b, args.max_fpr.is_some(), "--max-fpr");
    add(&mut b, args.min_tpr.is_some(), "--min-tpr");
    add(
        &mut w,
        args.min_reachable_above.is_some(),
        "--min-reachable-above",
    );
    add(
        &mut w,
        args.min_unreachable_below.is_some(),
        "--min-unreachable-below",
    );
    add(&mut w, args.probes.is_some(), "--probes");
    add(&mut w, args.probe_margin.is_some(), "--probe-margin");
    add(&mut w, args.seed.is_some(), "--seed");
    add(&mut l, args.max_rmse.is_some(), "--max-rmse");
    add(&mut l, args.max_final_error.is_some(), "--max-final-error");
    add(&mut l, args.no_convergence_gate, "--no-convergence-gate");
    add(&mut b, args.allow_other_setup, "--allow-other-setup");
    [
        (ModelKindFlags::Boundary, b),
        (ModelKindFlags::Workspace, w),
        (ModelKindFlags::LpvDs, l),
    ]
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ModelKindFlags {
    Boundary,
    Workspace,
    LpvDs,
}

impl ModelKindFlags {
    fn of(m: &Model) -> Self {
        match m {
            Model::Boundary(_) => ModelKindFlags::Boundary,
            Model::WorkspaceGmm(_) => ModelKindFlags::Workspace,
            Model::LpvDs(_) => ModelKindFlags::LpvDs,
        }
    }

    fn models(self) -> &'static str {
        match self {
            ModelKindFlags::Boundary => "boundary models",
            ModelKindFlags::Workspace => "workspace GMMs",
            ModelKindFlags::LpvDs => "LPV-DS models",
        }
    }

    fn data(self) -> &'static str {
        match self {
            ModelKindFlags::Boundary => "an SCA dataset (tandem sample sca)",
            ModelKindFlags::Workspace => "a workspace dataset (tandem sample workspace)",
            ModelKindFlags::LpvDs => "a directory of demonstration CSV files",
        }
    }
}

/// Refuses a dataset of another setup than the boundary's (unless `allow`), and one
/// without both labels, on which FPR or TPR is undefined.
pub fn check_boundary_data(
    file: &ModelFile,
    model: &Path,
    ds: &ScaDataset,
    allow_other_setup: bool,
) -> Result<()> {
    super::check_model_setup(
        file,
        model,
        &ds.meta.setup.sha256,
        &format!(
            "dataset {} (setup {})",
            ds.dir.display(),
            ds.meta.setup_name
        ),
        allow_other_setup,
    )?;
    let kept = &ds.meta.counts.kept;
    for (count, what, rate) in [
        (kept.collided, "collided (-1)", "FPR"),
        (kept.boundary, "boundary (+1)", "TPR"),
    ] {
        if count == 0 {
            anyhow::bail!(
                "{}: has no {what} pairs ({} rows), so its {rate} is undefined; evaluate on a dataset with both labels",
                ds.dir.display(),
                ds.meta.rows
            );
        }
    }
    Ok(())
}

/// Loads a boundary model and evaluates it with a progress bar.
fn evaluate(
    model: &Path,
    data: &Path,
    allow_other_setup: bool,
    quiet: bool,
) -> Result<BoundaryEvaluation> {
    let file = ModelFile::load(model)?;
    let ds = ScaDataset::open(data)?;
    check_boundary_data(&file, model, &ds, allow_other_setup)?;
    let boundary = &super::into_boundary(file, model)?;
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
    check_fraction("--min-reachable-above", args.min_reachable_above)?;
    check_fraction("--min-unreachable-below", args.min_unreachable_below)?;
    check_positive("--probe-margin", args.probe_margin)?;
    check_positive("--max-rmse", args.max_rmse)?;
    check_positive("--max-final-error", args.max_final_error)?;
    // The plots' names depend on the model kind and are checked as they are written.
    super::check_report_outputs(
        [&args.json, &args.markdown],
        args.plots.as_deref(),
        &[],
        args.force,
    )?;
    let file = ModelFile::load(&args.model)?;
    let kind = ModelKindFlags::of(&file.model);
    for (k, flags) in kind_flags(&args) {
        if k != kind && !flags.is_empty() {
            anyhow::bail!(
                "{}: apply to {}, not to {} ({})",
                flags.join(", "),
                k.models(),
                args.model.display(),
                file.kind()
            );
        }
    }
    let data_kind = report::detect_data(&args.data)?;
    let expected = match kind {
        ModelKindFlags::Boundary => data_kind == DataKind::Sca,
        ModelKindFlags::Workspace => data_kind == DataKind::Workspace,
        ModelKindFlags::LpvDs => data_kind == DataKind::Demonstrations,
    };
    if !expected {
        let why = if data_kind == DataKind::Npy && kind == ModelKindFlags::Workspace {
            " (a bare NPY file has no robot, tool or z cut to place unreachable probes)"
        } else {
            ""
        };
        anyhow::bail!(
            "{}: is {}; the {} model {} is evaluated on {}{why}",
            args.data.display(),
            data_kind.describe(),
            file.kind(),
            args.model.display(),
            kind.data()
        );
    }
    match &file.model {
        Model::Boundary(_) => run_boundary(&args, global),
        Model::WorkspaceGmm(ws) => run_workspace(&args, global, &file, ws),
        Model::LpvDs(ds) => run_lpvds(&args, global, &file, ds),
    }
}

/// Writes the JSON, the markdown (the section under `###`) and the plots the flags ask
/// for, prints the failed gates, and gives the outcome. Every file is written in full
/// under a temporary name before any is renamed into place, so a failed write (a full
/// disk) leaves no report that claims a verdict.
fn finish(
    args: &EvalArgs,
    json: serde_json::Value,
    section: &Section,
    verdict: &Verdict,
) -> Result<Outcome> {
    let mut files: Vec<(PathBuf, String)> = Vec::new();
    let mut json_text = None;
    if let Some(p) = &args.json {
        let text = serde_json::to_string_pretty(&json)? + "\n";
        if p.as_path() == Path::new("-") {
            json_text = Some(text);
        } else {
            files.push((p.clone(), text));
        }
    }
    if let Some(p) = &args.markdown {
        // Plots are linked relative to the markdown file, so the links work wherever
        // the report is viewed.
        let from = p.parent().unwrap_or(Path::new(""));
        let link = |name: &str| {
            args.plots
                .as_ref()
                .map(|dir| tandem::report::section::relative_link(from, &dir.join(name)))
        };
        files.push((p.clone(), section.to_markdown_linked(3, &link)));
    }
    if let Some(dir) = &args.plots {
        for (name, svg) in &section.plots {
            files.push((dir.join(name), svg.clone()));
        }
    }
    super::write_texts_together(&files, args.force)?;
    if let Some(text) = json_text {
        out!("{text}");
    }
    if verdict.passed {
        Ok(Outcome::Success)
    } else {
        for f in &verdict.failures {
            eprintln!("gate failed: {f}");
        }
        Ok(Outcome::GateFailed)
    }
}

fn with_verdict(
    mut v: serde_json::Value,
    verdict: &Verdict,
    gates: serde_json::Value,
) -> serde_json::Value {
    v["gates"] = gates;
    v["passed"] = serde_json::json!(verdict.passed);
    v["failures"] = serde_json::json!(verdict.failures);
    v
}

fn run_boundary(args: &EvalArgs, global: &GlobalArgs) -> Result<Outcome> {
    let to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let e = evaluate(
        &args.model,
        &args.data,
        args.allow_other_setup,
        global.quiet || to_stdout,
    )?;
    let gates = Gates {
        max_fpr: args.max_fpr,
        min_tpr: args.min_tpr,
    };
    let verdict = gates.check(&e);
    let section = report::boundary_section(&args.model, &args.data, &e, &gates)?;
    if !global.quiet && !to_stdout {
        let c = &e.confusion;
        outln!(
            "FPR {:.4}%  TPR {:.4}%  ACC {:.4}%  F1 {:.4}  N_sv {}  ({} pairs: TP {} FN {} FP {} TN {}; {:.0} pairs/s)",
            100.0 * e.fpr, 100.0 * e.tpr, 100.0 * e.acc, e.f1, e.n_sv, e.rows, c.tp, c.fn_, c.fp, c.tn, e.throughput
        );
        if verdict.passed && (gates.max_fpr.is_some() || gates.min_tpr.is_some()) {
            outln!("gates passed");
        }
    }
    finish(args, metrics_json(&e, &verdict, &gates), &section, &verdict)
}

fn run_workspace(
    args: &EvalArgs,
    global: &GlobalArgs,
    file: &ModelFile,
    ws: &WorkspaceModel,
) -> Result<Outcome> {
    let to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let loaded = load_points(&args.data)?;
    let meta = loaded
        .meta
        .as_ref()
        .expect("a workspace dataset has meta.json");
    if let Some(arm) = file.meta.param("arm") {
        anyhow::ensure!(
            arm == meta.arm,
            "{}: is of arm `{}`, the model {} was trained for arm `{arm}`",
            args.data.display(),
            meta.arm,
            args.model.display()
        );
    }
    let probes = ProbeParams {
        count: args.probes.unwrap_or(DEFAULT_PROBES),
        seed: args.seed.unwrap_or(0),
        margin: args.probe_margin.unwrap_or(DEFAULT_PROBE_MARGIN),
    };
    let e =
        report::evaluate_workspace_dataset(ws, loaded.points.view(), meta, &probes, &args.data)?;
    let gates = WorkspaceGates {
        min_reachable_above: Some(
            args.min_reachable_above
                .unwrap_or(DEFAULT_MIN_REACHABLE_ABOVE),
        ),
        min_unreachable_below: Some(
            args.min_unreachable_below
                .unwrap_or(DEFAULT_MIN_UNREACHABLE_BELOW),
        ),
    };
    let verdict = gates.check(&e);
    let section = report::workspace_section(&args.model, &args.data, &e, &gates)?;
    if !global.quiet && !to_stdout {
        let kinds: Vec<String> = e
            .probes_by_kind
            .iter()
            .map(|g| format!("{} {:.4}%", g.kind.describe(), 100.0 * g.share.fraction))
            .collect();
        outln!(
            "reachable above delta {:.4}% ({} of {})  unreachable probes below {:.4}% ({} of {}: {})  K {}  delta {:.4e}  reach {:.4} m",
            100.0 * e.reachable_above.fraction,
            e.reachable_above.expected_side,
            e.reachable_above.count,
            100.0 * e.unreachable_below.fraction,
            e.unreachable_below.expected_side,
            e.unreachable_below.count,
            kinds.join(", "),
            e.n_components,
            e.threshold,
            e.reach.radius
        );
        if verdict.passed {
            outln!("gates passed");
        }
    }
    let mut json = with_verdict(
        serde_json::to_value(&e)?,
        &verdict,
        serde_json::to_value(gates)?,
    );
    json["kind"] = serde_json::json!("workspace");
    finish(args, json, &section, &verdict)
}

fn run_lpvds(
    args: &EvalArgs,
    global: &GlobalArgs,
    file: &ModelFile,
    ds: &LpvDsModel,
) -> Result<Outcome> {
    let to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let demos = load_demonstrations(&args.data)
        .with_context(|| format!("reading demonstrations {}", args.data.display()))?;
    // The fit's integration step when it recorded one, so eval reproduces what fit saw.
    let dt = file.meta.param("dt").and_then(|v| v.parse::<f64>().ok());
    let opts = LpvEvalOptions {
        dt,
        ..LpvEvalOptions::default()
    };
    let e = report::evaluate_lpvds(ds, &demos, &opts, &args.data)?;
    let gates = LpvGates {
        max_rmse: args.max_rmse,
        max_final_error: args.max_final_error,
        require_certificate: true,
        require_convergence: !args.no_convergence_gate,
    };
    let verdict = gates.check(&e);
    let section = report::lpvds_section(&args.model, &args.data, ds, &e, &gates)?;
    if !global.quiet && !to_stdout {
        let cert = e.certificate.as_ref().map_or("none".to_string(), |c| {
            format!(
                "{:.4e} ({})",
                c.certificate,
                if c.certificate < 0.0 {
                    "certified"
                } else {
                    "NOT certified"
                }
            )
        });
        outln!(
            "RMSE {:.4e}  e_dot {:.4e}  DTW {:.4e}  final distance max {:.4e}  converged {} of {}  certificate {cert}  (order {}, K {}, {} demonstrations)",
            e.rmse,
            e.e_dot,
            e.dtw_mean,
            e.final_error_max,
            e.converged,
            e.reproductions.len(),
            e.order,
            e.n_components,
            e.n_demonstrations
        );
        if verdict.passed {
            outln!("gates passed");
        }
    }
    let mut json = with_verdict(
        serde_json::to_value(&e)?,
        &verdict,
        serde_json::to_value(gates)?,
    );
    json["kind"] = serde_json::json!("lpvds");
    finish(args, json, &section, &verdict)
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
        evals.push((name, evaluate(m, &data, false, global.quiet || json)?));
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
