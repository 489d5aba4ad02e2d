//! `tandem check svmgrad-data`: compare a boundary model with SVMGrad test data.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::model::{compare_with_test_data, read_svmgrad_test_data, ModelFile, ModelKind};

use super::{GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum CheckCommand {
    /// Largest Gamma and gradient differences between a boundary and SVMGrad test data.
    SvmgradData(SvmgradDataArgs),
}

#[derive(Debug, clap::Args)]
pub struct SvmgradDataArgs {
    /// Native boundary model (`.tndm`).
    pub model: PathBuf,
    /// SVMGrad test data file.
    pub data: PathBuf,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: CheckCommand, _global: &GlobalArgs) -> Result<Outcome> {
    let CheckCommand::SvmgradData(args) = cmd;
    let file = ModelFile::load_kind(&args.model, ModelKind::Boundary)?;
    let tandem::model::Model::Boundary(b) = &file.model else {
        unreachable!("load_kind checked the kind")
    };
    let data = read_svmgrad_test_data(&args.data)?;
    let c = compare_with_test_data(b, &data)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.data.display()))?;
    if args.json {
        let v = serde_json::json!({
            "samples": c.samples,
            "max_gamma_diff": c.max_gamma_diff,
            "worst_gamma_sample": c.worst_gamma_sample,
            "max_gradient_diff": c.max_gradient_diff,
            "worst_gradient_sample": c.worst_gradient_sample,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!(
            "{} samples: max |Gamma diff| {:.3e} (sample {}), max |gradient diff| {:.3e} (sample {})",
            c.samples,
            c.max_gamma_diff,
            c.worst_gamma_sample,
            c.max_gradient_diff,
            c.worst_gradient_sample
        );
    }
    Ok(Outcome::Success)
}
