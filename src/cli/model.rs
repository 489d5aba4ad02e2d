//! `tandem model info`: what a native model file holds.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::model::ModelFile;

use super::{GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Kind, dimension, counts, key numbers and metadata of a model file.
    Info(InfoArgs),
}

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// Native model file (`.tndm`).
    pub model: PathBuf,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: ModelCommand, _global: &GlobalArgs) -> Result<Outcome> {
    let ModelCommand::Info(args) = cmd;
    let file = ModelFile::load(&args.model)?;
    let info = file.info();
    if args.json {
        let details: serde_json::Map<_, _> = info
            .details
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone())))
            .collect();
        let v = serde_json::json!({
            "path": args.model,
            "kind": info.kind.name(),
            "dim": info.dim,
            "count": info.count,
            "count_name": info.count_name,
            "details": details,
            "meta": tandem::pipeline::export::meta_json(&info.meta),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        out!("{info}");
    }
    Ok(Outcome::Success)
}
