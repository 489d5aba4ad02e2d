//! `tandem import svmgrad`: read a model from a consumer's format into a native file.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::pipeline::export::import_svmgrad;

use super::{GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// An SVMGrad model file (the boundary Gamma) into a native boundary model.
    Svmgrad(SvmgradArgs),
}

#[derive(Debug, clap::Args)]
pub struct SvmgradArgs {
    /// SVMGrad model file (its sidecar FILE.arms.toml, if present, names the arms).
    pub file: PathBuf,
    /// Output model file (`.tndm`).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

pub fn run(cmd: ImportCommand, global: &GlobalArgs) -> Result<Outcome> {
    let ImportCommand::Svmgrad(args) = cmd;
    let out = import_svmgrad(&args.file, &args.output, args.force)?;
    if !global.quiet {
        outln!("{}", out.summary_line(&args.file, &args.output));
    }
    Ok(Outcome::Success)
}
