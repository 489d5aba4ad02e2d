//! The export job: a native model written in a consumer's format (the authors' C++
//! runtimes' SVMGrad text and readMatrix files, lpvDS YAML, or JSON of any kind).

use std::path::{Path, PathBuf};

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use super::{invalid, write_texts_together, CommandLine, Context, PipelineError, Progress};
use crate::dataset::write_file_atomic;
use crate::kinematics::Setup;
use crate::model::{
    arms_sidecar_path, export_lpvds_matrices, export_workspace_gmm, format_svmgrad,
    lpvds_model_yaml, read_svmgrad, LpvDsModel, Model, ModelFile, ModelKind, ModelMeta,
    SvmgradArms,
};

/// A consumer's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExportFormat {
    /// SVMGrad's model text (boundaries).
    Svmgrad,
    /// A Multiarm_ds readMatrix directory (workspace GMMs and LPV-DS).
    MultiarmDs,
    /// ds-opt / lpvDS YAML (first-order LPV-DS).
    LpvdsYaml,
    /// Every parameter as JSON (any kind).
    Json,
}

impl ExportFormat {
    pub fn name(self) -> &'static str {
        match self {
            ExportFormat::Svmgrad => "svmgrad",
            ExportFormat::MultiarmDs => "multiarm-ds",
            ExportFormat::LpvdsYaml => "lpvds-yaml",
            ExportFormat::Json => "json",
        }
    }
}

/// `tandem export`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportJob {
    pub model: PathBuf,
    pub format: ExportFormat,
    /// A file, or a directory for `multiarm-ds`.
    pub output: PathBuf,
    pub force: bool,
    /// The setup the boundary was trained on, for the SVMGrad sidecar (`FILE.arms.toml`:
    /// which arm's spheres are which features); without it the model's own record is used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setup: Option<PathBuf>,
    /// The boundary's arm pair in the setup's pair order (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pair: Option<usize>,
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOutput {
    pub kind: ModelKind,
    /// The SVMGrad sidecar and its summary (`left (features 1..18), right (19..36)`).
    pub arms: Option<(PathBuf, String)>,
}

impl ExportJob {
    pub fn new(
        model: impl Into<PathBuf>,
        format: ExportFormat,
        output: impl Into<PathBuf>,
    ) -> Self {
        ExportJob {
            model: model.into(),
            format,
            output: output.into(),
            force: false,
            setup: None,
            pair: None,
        }
    }

    /// Whether the format fits the model is known once the model is read.
    pub fn check(&self) -> Result<(), PipelineError> {
        Ok(())
    }

    /// `KIND MODEL -> OUTPUT (FORMAT)`, and where the arms are recorded.
    pub fn summary_line(&self, out: &ExportOutput) -> String {
        let arms = match &out.arms {
            Some((path, summary)) => format!("; arms {summary} in {}", path.display()),
            None => String::new(),
        };
        let (model, output) = (self.model.display(), self.output.display());
        format!(
            "{} {model} -> {output} ({}{arms})",
            out.kind,
            self.format.name()
        )
    }

    /// Writes the export; gives the kind of model exported.
    pub fn run(&self, _progress: &mut dyn Progress) -> Result<ExportOutput, PipelineError> {
        let file = ModelFile::load(&self.model)?;
        let (out, force) = (self.output.as_path(), self.force);
        let doesnt_fit = |fits: &str| {
            PipelineError::invalid(format!(
                "{}: format {} does not fit a {} model ({fits})",
                self.model.display(),
                self.format.name(),
                file.kind()
            ))
        };
        match (self.format, &file.model) {
            (ExportFormat::Svmgrad, Model::Boundary(b)) => {
                let arms = self.svmgrad_arms(b.dim(), &file.meta)?;
                let mut files = vec![(out.to_path_buf(), format_svmgrad(b))];
                let sidecar = arms.map(|a| (arms_sidecar_path(out), a));
                if let Some((path, a)) = &sidecar {
                    files.push((path.clone(), a.to_toml()));
                }
                // Both or neither: a model without its sidecar could be read mirrored.
                write_texts_together(&files, force)?;
                let arms = sidecar.map(|(p, a)| (p, a.summary()));
                return Ok(ExportOutput {
                    kind: file.kind(),
                    arms,
                });
            }
            (ExportFormat::Svmgrad, _) => return Err(doesnt_fit("svmgrad is for boundaries")),
            (ExportFormat::MultiarmDs, Model::WorkspaceGmm(w)) => {
                export_workspace_gmm(out, w, force)?
            }
            (ExportFormat::MultiarmDs, Model::LpvDs(m)) => export_lpvds_matrices(out, m, force)
                .with_context(|| format!("exporting {}", self.model.display()))?,
            (ExportFormat::MultiarmDs, _) => {
                return Err(doesnt_fit(
                    "multiarm-ds is for workspace GMMs and LPV-DS; use svmgrad",
                ))
            }
            (ExportFormat::LpvdsYaml, Model::LpvDs(m)) => {
                let text = lpvds_yaml(&self.model, m, &file.meta)?;
                write_file_atomic(out, text.as_bytes(), force)?;
            }
            (ExportFormat::LpvdsYaml, _) => return Err(doesnt_fit("lpvds-yaml is for LPV-DS")),
            (ExportFormat::Json, _) => {
                let v = serde_json::json!({
                    "kind": file.kind().name(),
                    "meta": meta_json(&file.meta),
                    "model": model_json(&file.model),
                });
                let text = serde_json::to_string_pretty(&v)? + "\n";
                write_file_atomic(out, text.as_bytes(), force)?;
            }
        }
        Ok(ExportOutput {
            kind: file.kind(),
            arms: None,
        })
    }

    /// The sidecar of a boundary of dimension `dim`: from the setup when the job names
    /// one (checked to be the model's), else from the model's metadata, else none.
    fn svmgrad_arms(
        &self,
        dim: usize,
        meta: &ModelMeta,
    ) -> Result<Option<SvmgradArms>, PipelineError> {
        let name = self
            .output
            .file_name()
            .unwrap_or_default()
            .to_string_lossy();
        let Some(setup_path) = &self.setup else {
            let arms = SvmgradArms::from_meta(&name, dim, meta).transpose();
            return arms.map_err(|e| e.in_file(&self.model).into());
        };
        let setup = Setup::from_file(setup_path)?;
        let sha = crate::dataset::sca::sha256_hex(setup.text.as_bytes());
        if meta.param("setup_sha256").is_some_and(|m| m != sha) {
            invalid!(
                "{}: trained on another setup than {} (setup sha256 differs)",
                self.model.display(),
                setup_path.display()
            );
        }
        let arms = SvmgradArms::from_setup(&name, dim, &setup, self.pair.unwrap_or(0))
            .map_err(|e| e.in_file(setup_path))?;
        Ok(Some(arms))
    }

    pub fn command(&self) -> CommandLine {
        CommandLine::new(&["export"])
            .path(&self.model)
            .opt("--format", self.format.name())
            .opt_path("-o", &self.output)
            .opt_path_some("--setup", self.setup.as_deref())
            .opt_some("--pair", self.pair)
            .flag("--force", self.force)
    }
}

/// What `tandem import svmgrad` made.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOutput {
    pub dim: usize,
    pub basis_count: usize,
    /// The sidecar read next to the SVMGrad file, when there was one.
    pub arms: Option<SvmgradArms>,
}

impl ImportOutput {
    /// `boundary D = 36, 3000 basis vectors: IN -> OUT` and the arms when known.
    pub fn summary_line(&self, input: &Path, output: &Path) -> String {
        let arms = match &self.arms {
            Some(a) => format!(" (arms {} of {})", a.summary(), a.setup),
            None => String::new(),
        };
        format!(
            "boundary D = {}, {} basis vectors: {} -> {}{arms}",
            self.dim,
            self.basis_count,
            input.display(),
            output.display()
        )
    }
}

/// `tandem import svmgrad`: the SVMGrad file `input` as a native boundary at `output`;
/// its sidecar (`FILE.arms.toml`), when present, is checked against the model and
/// recorded in the metadata (setup, its sha256, the arms), so that `model info` shows
/// the pair and `verify sca` can check the setup.
pub fn import_svmgrad(
    input: &Path,
    output: &Path,
    force: bool,
) -> Result<ImportOutput, PipelineError> {
    ModelFile::check_output(output, force)?;
    let b = read_svmgrad(input, None)?;
    let arms = SvmgradArms::read_next_to(input, b.dim())?;
    let mut meta = ModelMeta::now().with_param("imported_from", input.display());
    for (key, value) in arms.iter().flat_map(SvmgradArms::meta_params) {
        meta = meta.with_param(key, value);
    }
    let (dim, basis_count) = (b.dim(), b.basis_count());
    ModelFile::new(meta, Model::Boundary(b))
        .save(output, force)
        .context("saving the model")?;
    Ok(ImportOutput {
        dim,
        basis_count,
        arms,
    })
}

/// ds-opt YAML with the fit's demonstration starts (`x0_all`) and `dt` from the metadata.
fn lpvds_yaml(path: &Path, m: &LpvDsModel, meta: &ModelMeta) -> Result<String, PipelineError> {
    let bad = |what: String| PipelineError::invalid(format!("{}: {what}", path.display()));
    let starts: Vec<Vec<f64>> = match meta.param("x0_all") {
        Some(t) => serde_json::from_str(t).map_err(|e| bad(format!("metadata x0_all: {e}")))?,
        None => Vec::new(),
    };
    let d = m.dim();
    if starts.iter().any(|s| s.len() != d) {
        return Err(bad(format!(
            "metadata x0_all: expected points of {d} values"
        )));
    }
    let x0 = Array2::from_shape_fn((d, starts.len()), |(i, j)| starts[j][i]);
    let dt = match meta.param("dt") {
        Some(t) => t
            .parse::<f64>()
            .map_err(|e| bad(format!("metadata dt `{t}`: {e}")))?,
        None => 0.0,
    };
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "lpvds".into());
    lpvds_model_yaml(&name, m, x0.view(), dt).map_err(|e| bad(e.to_string()))
}

/// The metadata envelope as JSON (`tandem model info --json`, the JSON export).
pub fn meta_json(m: &ModelMeta) -> serde_json::Value {
    serde_json::json!({
        "tool_version": m.tool_version,
        "created_unix_seconds": m.created_unix_seconds,
        "training_seconds": m.training_seconds,
        "dataset_hash": m.dataset_hash,
        "params": m.params.iter().map(|(k, v)| serde_json::json!([k, v])).collect::<Vec<_>>(),
    })
}

/// The model's parameters as JSON.
fn model_json(model: &Model) -> serde_json::Value {
    let gmm_json = |g: &crate::gmm::Gmm| {
        serde_json::json!({
            "dim": g.dim(),
            "weights": g.weights(),
            "means": crate::gmm::means_view(g).outer_iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
            "covariances": crate::gmm::covariances_view(g).outer_iter()
                .map(|c| c.outer_iter().map(|r| r.to_vec()).collect::<Vec<_>>())
                .collect::<Vec<_>>(),
        })
    };
    match model {
        Model::Boundary(b) => serde_json::json!({
            "dim": b.dim(),
            "sigma": b.sigma(),
            "bias": b.bias(),
            "weights": b.weights(),
            "basis": b.basis().chunks(b.dim()).collect::<Vec<_>>(),
        }),
        Model::WorkspaceGmm(w) => serde_json::json!({
            "gmm": gmm_json(w.gmm()),
            "threshold": w.threshold(),
        }),
        Model::LpvDs(m) => {
            let n = m.state_dim();
            serde_json::json!({
                "order": m.order(),
                "gmm": gmm_json(m.gmm()),
                "a": m.a_flat().chunks(n * n)
                    .map(|a| a.chunks(n).collect::<Vec<_>>())
                    .collect::<Vec<_>>(),
                "attractor": m.attractor(),
                "p": m.lyapunov().map(|l| l.p.chunks(n).collect::<Vec<_>>()),
                "eps": m.lyapunov().map(|l| l.eps),
                "certificate": m.certificate(),
            })
        }
    }
}
