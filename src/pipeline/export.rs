//! The export job: a native model written in a consumer's format (the authors' C++
//! runtimes' SVMGrad text and readMatrix files, lpvDS YAML, or JSON of any kind).

use std::path::{Path, PathBuf};

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use super::{CommandLine, Context, PipelineError, Progress};
use crate::dataset::write_file_atomic;
use crate::model::{
    export_lpvds_matrices, export_workspace_gmm, lpvds_model_yaml, write_svmgrad, LpvDsModel,
    Model, ModelFile, ModelKind, ModelMeta,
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
        }
    }

    /// Whether the format fits the model is known once the model is read.
    pub fn check(&self) -> Result<(), PipelineError> {
        Ok(())
    }

    /// Writes the export; gives the kind of model exported.
    pub fn run(&self, _progress: &mut dyn Progress) -> Result<ModelKind, PipelineError> {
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
            (ExportFormat::Svmgrad, Model::Boundary(b)) => write_svmgrad(out, b, force)?,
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
        Ok(file.kind())
    }

    pub fn command(&self) -> CommandLine {
        CommandLine::new(&["export"])
            .path(&self.model)
            .opt("--format", self.format.name())
            .opt_path("-o", &self.output)
            .flag("--force", self.force)
    }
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
