//! The evaluation job: any model kind on its kind of data (a boundary on an SCA dataset,
//! a workspace GMM on a workspace dataset, an LPV-DS on demonstrations), its metrics
//! against gates, and the report files (JSON, a markdown section, SVG plots).
//!
//! Also the checks every consumer of a boundary makes before using it: that it was
//! trained on the setup it is used with, and that a dataset has both labels.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{invalid, write_texts_together, CommandLine, Context, PipelineError, Progress};
use crate::dataset::{check_destination, load_points, Owned, ScaDataset};
use crate::lpvds::load_demonstrations;
use crate::model::{LpvDsModel, Model, ModelFile, RbfBoundary, WorkspaceModel};
use crate::report::workspace::{
    DEFAULT_MIN_REACHABLE_ABOVE, DEFAULT_MIN_UNREACHABLE_BELOW, DEFAULT_PROBES,
    DEFAULT_PROBE_MARGIN,
};
use crate::report::{
    self, BoundaryEvaluation, DataKind, Gates, LpvEvalOptions, LpvEvaluation, LpvGates,
    ProbeParams, Section, Verdict, WorkspaceEvaluation, WorkspaceGates,
};
use crate::svm::tune::TuneTable;

/// `tandem eval`. The gate options of one model kind given for another kind's model
/// are refused.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EvaluateJob {
    pub model: PathBuf,
    pub data: PathBuf,
    pub boundary: BoundaryEvalOptions,
    pub workspace: WorkspaceEvalOptions,
    pub ds: DsEvalOptions,
    /// The metrics as JSON (`-`: returned in [`EvaluateOutput::stdout_json`]).
    pub json: Option<PathBuf>,
    /// The markdown section (heading level 3), plots linked relative to it.
    pub markdown: Option<PathBuf>,
    /// The SVG plots' directory.
    pub plots: Option<PathBuf>,
    pub force: bool,
}

/// Gates and options of a boundary's evaluation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundaryEvalOptions {
    pub max_fpr: Option<f64>,
    pub min_tpr: Option<f64>,
    /// Evaluate on a dataset of another setup than the model was trained on.
    pub allow_other_setup: bool,
}

/// Gates and probes of a workspace GMM's evaluation (`None`: the defaults).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorkspaceEvalOptions {
    pub min_reachable_above: Option<f64>,
    pub min_unreachable_below: Option<f64>,
    pub probes: Option<usize>,
    pub probe_margin: Option<f64>,
    pub seed: Option<u64>,
}

/// Gates of an LPV-DS's evaluation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DsEvalOptions {
    pub max_rmse: Option<f64>,
    pub max_final_error: Option<f64>,
    /// Do not fail when a reproduction stalls short of the target.
    pub no_convergence_gate: bool,
}

/// An evaluation of one of the three model kinds.
#[derive(Debug, Clone)]
pub enum Evaluation {
    Boundary(BoundaryEvaluation),
    Workspace(WorkspaceEvaluation),
    Ds(LpvEvaluation),
}

/// What an evaluation found and wrote.
#[derive(Debug, Clone)]
pub struct EvaluateOutput {
    pub evaluation: Evaluation,
    pub verdict: Verdict,
    /// Gates were set (a boundary may be evaluated without any).
    pub gated: bool,
    /// The metrics' JSON when `json` was `-` (for the caller to print).
    pub stdout_json: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum KindOfModel {
    Boundary,
    Workspace,
    Ds,
}

impl KindOfModel {
    fn of(m: &Model) -> Self {
        match m {
            Model::Boundary(_) => KindOfModel::Boundary,
            Model::WorkspaceGmm(_) => KindOfModel::Workspace,
            Model::LpvDs(_) => KindOfModel::Ds,
        }
    }

    fn models(self) -> &'static str {
        match self {
            KindOfModel::Boundary => "boundary models",
            KindOfModel::Workspace => "workspace GMMs",
            KindOfModel::Ds => "LPV-DS models",
        }
    }

    fn data(self) -> &'static str {
        match self {
            KindOfModel::Boundary => "an SCA dataset (tandem sample sca)",
            KindOfModel::Workspace => "a workspace dataset (tandem sample workspace)",
            KindOfModel::Ds => "a directory of demonstration CSV files",
        }
    }
}

fn check_fraction(flag: &str, v: Option<f64>) -> Result<(), PipelineError> {
    match v {
        Some(x) if !(0.0..=1.0).contains(&x) => {
            invalid!("{flag}: expected a fraction in [0, 1], got {x}")
        }
        _ => Ok(()),
    }
}

fn check_positive(flag: &str, v: Option<f64>) -> Result<(), PipelineError> {
    match v {
        Some(x) if !(x.is_finite() && x >= 0.0) => {
            invalid!("{flag}: expected a finite value >= 0, got {x}")
        }
        _ => Ok(()),
    }
}

impl EvaluateJob {
    /// `model` on `data` with no gates and no report files.
    pub fn new(model: impl Into<PathBuf>, data: impl Into<PathBuf>) -> Self {
        EvaluateJob {
            model: model.into(),
            data: data.into(),
            ..EvaluateJob::default()
        }
    }

    /// The same job writing report section `name` under `dir`: `NAME.md`, `NAME.json`
    /// and the plots in `NAME/` (what `tandem run` stitches into its report).
    pub fn with_section(mut self, dir: &Path, name: &str) -> Self {
        let [md, js, plots] = section_files(dir, name);
        self.markdown = Some(md);
        self.json = Some(js);
        self.plots = Some(plots);
        self
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        check_fraction("--max-fpr", self.boundary.max_fpr)?;
        check_fraction("--min-tpr", self.boundary.min_tpr)?;
        check_fraction("--min-reachable-above", self.workspace.min_reachable_above)?;
        check_fraction(
            "--min-unreachable-below",
            self.workspace.min_unreachable_below,
        )?;
        check_positive("--probe-margin", self.workspace.probe_margin)?;
        check_positive("--max-rmse", self.ds.max_rmse)?;
        check_positive("--max-final-error", self.ds.max_final_error)?;
        Ok(())
    }

    /// The flags of each kind that are set.
    fn kind_flags(&self) -> [(KindOfModel, Vec<&'static str>); 3] {
        let (b, w, d) = (&self.boundary, &self.workspace, &self.ds);
        let on = |pairs: &[(bool, &'static str)]| {
            pairs
                .iter()
                .filter(|(set, _)| *set)
                .map(|(_, n)| *n)
                .collect::<Vec<_>>()
        };
        [
            (
                KindOfModel::Boundary,
                on(&[
                    (b.max_fpr.is_some(), "--max-fpr"),
                    (b.min_tpr.is_some(), "--min-tpr"),
                    (b.allow_other_setup, "--allow-other-setup"),
                ]),
            ),
            (
                KindOfModel::Workspace,
                on(&[
                    (w.min_reachable_above.is_some(), "--min-reachable-above"),
                    (w.min_unreachable_below.is_some(), "--min-unreachable-below"),
                    (w.probes.is_some(), "--probes"),
                    (w.probe_margin.is_some(), "--probe-margin"),
                    (w.seed.is_some(), "--seed"),
                ]),
            ),
            (
                KindOfModel::Ds,
                on(&[
                    (d.max_rmse.is_some(), "--max-rmse"),
                    (d.max_final_error.is_some(), "--max-final-error"),
                    (d.no_convergence_gate, "--no-convergence-gate"),
                ]),
            ),
        ]
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<EvaluateOutput, PipelineError> {
        self.check()?;
        // The plots' names depend on the model kind and are checked as they are written.
        check_report_outputs(
            [&self.json, &self.markdown],
            self.plots.as_deref(),
            &[],
            self.force,
        )?;
        let file = ModelFile::load(&self.model)?;
        let kind = KindOfModel::of(&file.model);
        for (k, flags) in self.kind_flags() {
            if k != kind && !flags.is_empty() {
                invalid!(
                    "{}: apply to {}, not to {} ({})",
                    flags.join(", "),
                    k.models(),
                    self.model.display(),
                    file.kind()
                );
            }
        }
        let data_kind = report::detect_data(&self.data)?;
        let expected = match kind {
            KindOfModel::Boundary => data_kind == DataKind::Sca,
            KindOfModel::Workspace => data_kind == DataKind::Workspace,
            KindOfModel::Ds => data_kind == DataKind::Demonstrations,
        };
        if !expected {
            let why = if data_kind == DataKind::Npy && kind == KindOfModel::Workspace {
                " (a bare NPY file has no robot, tool or z cut to place unreachable probes)"
            } else {
                ""
            };
            invalid!(
                "{}: is {}; the {} model {} is evaluated on {}{why}",
                self.data.display(),
                data_kind.describe(),
                file.kind(),
                self.model.display(),
                kind.data()
            );
        }
        let (evaluation, json, section, verdict) = match &file.model {
            Model::Boundary(_) => self.boundary(file, progress)?,
            Model::WorkspaceGmm(ws) => self.workspace(&file, ws)?,
            Model::LpvDs(ds) => self.ds(&file, ds)?,
        };
        let stdout_json = self.write(json, &section)?;
        let gated = match evaluation {
            Evaluation::Boundary(_) => {
                self.boundary.max_fpr.is_some() || self.boundary.min_tpr.is_some()
            }
            // Workspace and DS evaluations always have gates (defaults, certificate).
            _ => true,
        };
        Ok(EvaluateOutput {
            evaluation,
            verdict,
            gated,
            stdout_json,
        })
    }

    /// Writes the JSON, the markdown and the plots asked for; every file is written in
    /// full under a temporary name before any is renamed into place, so a failed write
    /// (a full disk) leaves no report that claims a verdict.
    fn write(
        &self,
        json: serde_json::Value,
        section: &Section,
    ) -> Result<Option<String>, PipelineError> {
        let mut files: Vec<(PathBuf, String)> = Vec::new();
        let mut json_text = None;
        if let Some(p) = &self.json {
            let text = serde_json::to_string_pretty(&json)? + "\n";
            if p.as_path() == Path::new("-") {
                json_text = Some(text);
            } else {
                files.push((p.clone(), text));
            }
        }
        if let Some(p) = &self.markdown {
            // Plots are linked relative to the markdown file, so the links work wherever
            // the report is viewed.
            let from = p.parent().unwrap_or(Path::new(""));
            let link = |name: &str| {
                self.plots
                    .as_ref()
                    .map(|dir| report::section::relative_link(from, &dir.join(name)))
            };
            files.push((p.clone(), section.to_markdown_linked(3, &link)));
        }
        if let Some(dir) = &self.plots {
            for (name, svg) in &section.plots {
                files.push((dir.join(name), svg.clone()));
            }
        }
        write_texts_together(&files, self.force)?;
        Ok(json_text)
    }

    fn boundary(
        &self,
        file: ModelFile,
        progress: &mut dyn Progress,
    ) -> Result<(Evaluation, serde_json::Value, Section, Verdict), PipelineError> {
        // The search that chose C and sigma, when the model was tuned.
        let tune = file
            .meta
            .param("tune")
            .and_then(|t| serde_json::from_str::<TuneTable>(t).ok());
        let e = evaluate_loaded_boundary(
            file,
            &self.model,
            &self.data,
            self.boundary.allow_other_setup,
            progress,
        )?;
        let gates = Gates {
            max_fpr: self.boundary.max_fpr,
            min_tpr: self.boundary.min_tpr,
        };
        let verdict = gates.check(&e);
        let mut section = report::boundary_section(&self.model, &self.data, &e, &gates)?;
        if let Some(t) = &tune {
            section = report::with_tuning(section, t);
        }
        let json = boundary_metrics_json(&e, &verdict, &gates);
        Ok((Evaluation::Boundary(e), json, section, verdict))
    }

    fn workspace(
        &self,
        file: &ModelFile,
        ws: &WorkspaceModel,
    ) -> Result<(Evaluation, serde_json::Value, Section, Verdict), PipelineError> {
        let loaded = load_points(&self.data)?;
        let Some(meta) = loaded.meta.as_ref() else {
            invalid!(
                "{}: expected a workspace dataset directory",
                self.data.display()
            );
        };
        if let Some(arm) = file.meta.param("arm") {
            if arm != meta.arm {
                invalid!(
                    "{}: is of arm `{}`, the model {} was trained for arm `{arm}`",
                    self.data.display(),
                    meta.arm,
                    self.model.display()
                );
            }
        }
        let o = &self.workspace;
        let probes = ProbeParams {
            count: o.probes.unwrap_or(DEFAULT_PROBES),
            seed: o.seed.unwrap_or(0),
            margin: o.probe_margin.unwrap_or(DEFAULT_PROBE_MARGIN),
        };
        let e = report::evaluate_workspace_dataset(
            ws,
            loaded.points.view(),
            meta,
            &probes,
            &self.data,
        )?;
        let gates = WorkspaceGates {
            min_reachable_above: Some(o.min_reachable_above.unwrap_or(DEFAULT_MIN_REACHABLE_ABOVE)),
            min_unreachable_below: Some(
                o.min_unreachable_below
                    .unwrap_or(DEFAULT_MIN_UNREACHABLE_BELOW),
            ),
        };
        let verdict = gates.check(&e);
        let section = report::workspace_section(&self.model, &self.data, &e, &gates)?;
        let mut json = with_verdict(
            serde_json::to_value(&e)?,
            &verdict,
            serde_json::to_value(gates)?,
        );
        json["kind"] = serde_json::json!("workspace");
        Ok((Evaluation::Workspace(e), json, section, verdict))
    }

    fn ds(
        &self,
        file: &ModelFile,
        ds: &LpvDsModel,
    ) -> Result<(Evaluation, serde_json::Value, Section, Verdict), PipelineError> {
        let demos = load_demonstrations(&self.data)
            .with_context(|| format!("reading demonstrations {}", self.data.display()))?;
        // The fit's integration step when it recorded one, so eval reproduces what fit saw.
        let dt = file.meta.param("dt").and_then(|v| v.parse::<f64>().ok());
        let opts = LpvEvalOptions {
            dt,
            ..LpvEvalOptions::default()
        };
        let e = report::evaluate_lpvds(ds, &demos, &opts, &self.data)?;
        let gates = LpvGates {
            max_rmse: self.ds.max_rmse,
            max_final_error: self.ds.max_final_error,
            require_certificate: true,
            require_convergence: !self.ds.no_convergence_gate,
        };
        let verdict = gates.check(&e);
        let section = report::lpvds_section(&self.model, &self.data, ds, &e, &gates)?;
        let mut json = with_verdict(
            serde_json::to_value(&e)?,
            &verdict,
            serde_json::to_value(gates)?,
        );
        json["kind"] = serde_json::json!("lpvds");
        Ok((Evaluation::Ds(e), json, section, verdict))
    }

    pub fn command(&self) -> CommandLine {
        let (b, w, d) = (&self.boundary, &self.workspace, &self.ds);
        CommandLine::new(&["eval"])
            .path(&self.model)
            .path(&self.data)
            .opt_some("--max-fpr", b.max_fpr)
            .opt_some("--min-tpr", b.min_tpr)
            .flag("--allow-other-setup", b.allow_other_setup)
            .opt_some("--seed", w.seed)
            .opt_some("--min-reachable-above", w.min_reachable_above)
            .opt_some("--min-unreachable-below", w.min_unreachable_below)
            .opt_some("--probes", w.probes)
            .opt_some("--probe-margin", w.probe_margin)
            .opt_some("--max-rmse", d.max_rmse)
            .opt_some("--max-final-error", d.max_final_error)
            .flag("--no-convergence-gate", d.no_convergence_gate)
            .opt_path_some("--markdown", self.markdown.as_deref())
            .opt_path_some("--json", self.json.as_deref())
            .opt_path_some("--plots", self.plots.as_deref())
            .flag("--force", self.force)
    }
}

/// The files of report section `name` under `dir`: its markdown, its JSON metrics, its
/// plot directory.
pub fn section_files(dir: &Path, name: &str) -> [PathBuf; 3] {
    [
        dir.join(format!("{name}.md")),
        dir.join(format!("{name}.json")),
        dir.join(name),
    ]
}

/// A boundary's metrics, gates and verdict as `tandem eval --json` writes them.
pub fn boundary_metrics_json(
    e: &BoundaryEvaluation,
    verdict: &Verdict,
    gates: &Gates,
) -> serde_json::Value {
    serde_json::json!({
        "fpr": e.fpr, "tpr": e.tpr, "acc": e.acc, "f1": e.f1, "n_sv": e.n_sv,
        "confusion": e.confusion, "rows": e.rows, "seconds": e.seconds,
        "throughput": e.throughput, "truth": e.truth, "gates": gates,
        "passed": verdict.passed, "failures": verdict.failures,
    })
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

/// Loads a boundary and evaluates it on an SCA dataset (of its setup, with both labels).
pub fn evaluate_boundary_file(
    model: &Path,
    data: &Path,
    allow_other_setup: bool,
    progress: &mut dyn Progress,
) -> Result<BoundaryEvaluation, PipelineError> {
    evaluate_loaded_boundary(
        ModelFile::load(model)?,
        model,
        data,
        allow_other_setup,
        progress,
    )
}

/// [`evaluate_boundary_file`] of a model file already read from `model`.
fn evaluate_loaded_boundary(
    file: ModelFile,
    model: &Path,
    data: &Path,
    allow_other_setup: bool,
    progress: &mut dyn Progress,
) -> Result<BoundaryEvaluation, PipelineError> {
    let ds = ScaDataset::open(data)?;
    check_boundary_data(&file, model, &ds, allow_other_setup)?;
    let boundary = into_boundary(file, model)?;
    progress.start("pairs");
    let e = report::evaluate_boundary(&boundary, &ds, &mut |d, t| progress.update(d, t));
    progress.finish();
    Ok(e?)
}

/// Refuses a dataset of another setup than the boundary's (unless `allow_other_setup`),
/// and one without both labels, on which FPR or TPR is undefined.
pub fn check_boundary_data(
    file: &ModelFile,
    model: &Path,
    ds: &ScaDataset,
    allow_other_setup: bool,
) -> Result<(), PipelineError> {
    check_model_setup(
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
            invalid!(
                "{}: has no {what} pairs ({} rows), so its {rate} is undefined; evaluate on a dataset with both labels",
                ds.dir.display(),
                ds.meta.rows
            );
        }
    }
    Ok(())
}

/// Refuses a model trained on another setup than the one it is used with (compared by
/// the setup file's sha256 the model recorded) unless `allow_other_setup`. `used_with`
/// names that setup or dataset in the message.
pub fn check_model_setup(
    file: &ModelFile,
    model: &Path,
    setup_sha: &str,
    used_with: &str,
    allow_other_setup: bool,
) -> Result<(), PipelineError> {
    let short = |sha: &str| sha[..sha.len().min(12)].to_string();
    match file.meta.param("setup_sha256") {
        Some(trained) if trained != setup_sha && !allow_other_setup => invalid!(
            "{}: trained on a setup with sha256 {}, but {used_with} has sha256 {}; pass --allow-other-setup to use it there anyway",
            model.display(),
            short(trained),
            short(setup_sha)
        ),
        _ => Ok(()),
    }
}

/// The boundary in a model file, or an error naming the kind it holds instead.
pub fn into_boundary(file: ModelFile, model: &Path) -> Result<RbfBoundary, PipelineError> {
    match file.model {
        Model::Boundary(b) => Ok(b),
        _ => invalid!(
            "{}: is a {} model, expected a boundary",
            model.display(),
            file.kind()
        ),
    }
}

/// Refuses, before any work, report outputs that exist (without `force`) or are not
/// what tandem writes there: the JSON / markdown files (`-` is stdout) and the plots
/// directory with the `plot_files` it will hold (those known in advance).
pub fn check_report_outputs(
    files: [&Option<PathBuf>; 2],
    plots: Option<&Path>,
    plot_files: &[&str],
    force: bool,
) -> Result<(), PipelineError> {
    for p in files.into_iter().flatten() {
        if p.as_path() != Path::new("-") {
            check_destination(p, force, Owned::File)?;
        }
    }
    if let Some(dir) = plots {
        if dir.exists() && !dir.is_dir() {
            invalid!(
                "{}: --plots: exists and is not a directory; expected a directory for the SVG plots",
                dir.display()
            );
        }
        for name in plot_files {
            check_destination(&dir.join(name), force, Owned::File)?;
        }
    }
    Ok(())
}
