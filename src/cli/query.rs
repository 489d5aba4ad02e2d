//! `tandem query workspace`: densities and feasibility of a point under workspace GMMs.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::model::joint_feasibility;

use super::{parse_list, GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum QueryCommand {
    /// Per-arm density and feasibility of a world point, and the joint feasibility
    /// (product of densities against the product of thresholds).
    Workspace(WorkspaceArgs),
}

#[derive(Debug, clap::Args)]
pub struct WorkspaceArgs {
    /// Workspace GMM model files (.tndm), one per arm.
    #[arg(required = true, num_args = 1..)]
    pub models: Vec<PathBuf>,
    /// The point x,y,z (world frame).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub point: String,
    /// Base position x,y,z of each model's arm, in model order (default: the origin for
    /// all); the point is evaluated at point - base.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub base: Vec<String>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

fn xyz(flag: &str, text: &str) -> Result<[f64; 3]> {
    let v = parse_list(flag, text)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| anyhow::anyhow!("{flag}: expected 3 numbers x,y,z, got {}", v.len()))
}

pub fn run(cmd: QueryCommand, global: &GlobalArgs) -> Result<Outcome> {
    let QueryCommand::Workspace(args) = cmd;
    let point = xyz("--point", &args.point)?;
    let bases: Vec<[f64; 3]> = if args.base.is_empty() {
        vec![[0.0; 3]; args.models.len()]
    } else if args.base.len() == args.models.len() {
        args.base
            .iter()
            .map(|b| xyz("--base", b))
            .collect::<Result<_>>()?
    } else {
        anyhow::bail!(
            "--base: expected one per model ({}), got {}",
            args.models.len(),
            args.base.len()
        );
    };
    let models = args
        .models
        .iter()
        .map(|p| super::workspace::load_workspace(p))
        .collect::<Result<Vec<_>>>()?;
    let local: Vec<[f64; 3]> = bases
        .iter()
        .map(|b| [point[0] - b[0], point[1] - b[1], point[2] - b[2]])
        .collect();
    let mut arms = Vec::new();
    for ((path, m), x) in args.models.iter().zip(&models).zip(&local) {
        let log_pdf = m
            .log_pdf(x)
            .with_context(|| format!("evaluating {}", path.display()))?;
        arms.push(serde_json::json!({
            "model": path,
            "position": x,
            "pdf": log_pdf.exp(),
            "log_pdf": log_pdf,
            "threshold": m.threshold(),
            "feasible": log_pdf.exp() >= m.threshold(),
        }));
    }
    let pairs: Vec<_> = models
        .iter()
        .zip(&local)
        .map(|(m, x)| (m, &x[..]))
        .collect();
    let joint = joint_feasibility(&pairs).context("joint feasibility")?;
    if args.json {
        let v = serde_json::json!({
            "point": point,
            "arms": arms,
            "joint": {
                "log_pdf_product": joint.log_pdf_product,
                "log_threshold_product": joint.log_threshold_product,
                "feasible": joint.feasible,
            },
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        for a in &arms {
            outln!(
                "{}: at ({:.6}, {:.6}, {:.6}) pdf {:e} (log {:.6}), threshold {:e}: {}",
                a["model"].as_str().unwrap_or("?"),
                a["position"][0].as_f64().unwrap_or(f64::NAN),
                a["position"][1].as_f64().unwrap_or(f64::NAN),
                a["position"][2].as_f64().unwrap_or(f64::NAN),
                a["pdf"].as_f64().unwrap_or(f64::NAN),
                a["log_pdf"].as_f64().unwrap_or(f64::NAN),
                a["threshold"].as_f64().unwrap_or(f64::NAN),
                if a["feasible"].as_bool() == Some(true) {
                    "feasible"
                } else {
                    "infeasible"
                }
            );
        }
        outln!(
            "joint: log product of pdfs {:.6} vs log product of thresholds {:.6}: {}",
            joint.log_pdf_product,
            joint.log_threshold_product,
            if joint.feasible {
                "feasible"
            } else {
                "infeasible"
            }
        );
    }
    Ok(Outcome::Success)
}
