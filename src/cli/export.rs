//! `tandem export`: write a native model in a consumer's format (REFERENCE.md §4).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use ndarray::Array2;
use tandem::model::{
    export_lpvds_matrices, export_workspace_gmm, lpvds_model_yaml, write_svmgrad, LpvDsModel,
    Model, ModelFile, ModelMeta,
};

use super::model::meta_json;
use super::{write_text, GlobalArgs, Outcome};

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// Native model file (`.tndm`).
    pub model: PathBuf,
    /// Target format: svmgrad (boundaries), multiarm-ds (readMatrix directory: workspace
    /// GMMs and LPV-DS), lpvds-yaml (first-order LPV-DS), json (any kind).
    #[arg(long, value_enum)]
    pub format: Format,
    /// Output file (directory for multiarm-ds).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Svmgrad,
    MultiarmDs,
    LpvdsYaml,
    Json,
}

impl Format {
    fn name(self) -> &'static str {
        match self {
            Format::Svmgrad => "svmgrad",
            Format::MultiarmDs => "multiarm-ds",
            Format::LpvdsYaml => "lpvds-yaml",
            Format::Json => "json",
        }
    }
}

pub fn run(args: ExportArgs, global: &GlobalArgs) -> Result<Outcome> {
    let file = ModelFile::load(&args.model)?;
    let (out, force) = (args.output.as_path(), args.force);
    let doesnt_fit = |fits: &str| {
        anyhow::anyhow!(
            "{}: format {} does not fit a {} model ({fits})",
            args.model.display(),
            args.format.name(),
            file.kind()
        )
    };
    match (args.format, &file.model) {
        (Format::Svmgrad, Model::Boundary(b)) => write_svmgrad(out, b, force)?,
        (Format::Svmgrad, _) => return Err(doesnt_fit("svmgrad is for boundaries")),
        (Format::MultiarmDs, Model::WorkspaceGmm(w)) => export_workspace_gmm(out, w, force)?,
        (Format::MultiarmDs, Model::LpvDs(m)) => export_lpvds_matrices(out, m, force)
            .with_context(|| format!("exporting {}", args.model.display()))?,
        (Format::MultiarmDs, _) => {
            return Err(doesnt_fit(
                "multiarm-ds is for workspace GMMs and LPV-DS; use svmgrad",
            ))
        }
        (Format::LpvdsYaml, Model::LpvDs(m)) => {
            let text = lpvds_yaml(&args.model, m, &file.meta)?;
            write_text(out, &text, force)?;
        }
        (Format::LpvdsYaml, _) => return Err(doesnt_fit("lpvds-yaml is for LPV-DS")),
        (Format::Json, _) => {
            let v = serde_json::json!({
                "kind": file.kind().name(),
                "meta": meta_json(&file.meta),
                "model": model_json(&file.model),
            });
            write_text(out, &(serde_json::to_string_pretty(&v)? + "\n"), force)?;
        }
    }
    if !global.quiet {
        outln!(
            "{} {} -> {} ({})",
            file.kind(),
            args.model.display(),
            out.display(),
            args.format.name()
        );
    }
    Ok(Outcome::Success)
}

/// ds-opt YAML with the fit's demonstration starts (`x0_all`) and `dt` from the metadata.
fn lpvds_yaml(path: &Path, m: &LpvDsModel, meta: &ModelMeta) -> Result<String> {
    let starts: Vec<Vec<f64>> = match meta.param("x0_all") {
        Some(t) => serde_json::from_str(t)
            .with_context(|| format!("{}: metadata x0_all", path.display()))?,
        None => Vec::new(),
    };
    let d = m.dim();
    if starts.iter().any(|s| s.len() != d) {
        anyhow::bail!(
            "{}: metadata x0_all: expected points of {d} values",
            path.display()
        );
    }
    let x0 = Array2::from_shape_fn((d, starts.len()), |(i, j)| starts[j][i]);
    let dt = match meta.param("dt") {
        Some(t) => t
            .parse::<f64>()
            .with_context(|| format!("{}: metadata dt `{t}`", path.display()))?,
        None => 0.0,
    };
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "lpvds".into());
    lpvds_model_yaml(&name, m, x0.view(), dt)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// The model's parameters as JSON.
fn model_json(model: &Model) -> serde_json::Value {
    let gmm_json = |g: &tandem::gmm::Gmm| {
        serde_json::json!({
            "dim": g.dim(),
            "weights": g.weights(),
            "means": tandem::gmm::means_view(g).outer_iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
            "covariances": tandem::gmm::covariances_view(g).outer_iter()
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
