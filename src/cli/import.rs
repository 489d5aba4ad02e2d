//! `tandem import svmgrad`: read a model from a consumer's format into a native file.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::model::{read_svmgrad, Model, ModelFile, ModelMeta};

use super::{GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// An SVMGrad model file (the boundary Gamma) into a native boundary model.
    Svmgrad(SvmgradArgs),
}

#[derive(Debug, clap::Args)]
pub struct SvmgradArgs {
    /// SVMGrad model file.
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
    ModelFile::check_output(&args.output, args.force)?;
    let b = read_svmgrad(&args.file, None)?;
    let (dim, count) = (b.dim(), b.basis_count());
    let meta = ModelMeta::now().with_param("imported_from", args.file.display());
    ModelFile::new(meta, Model::Boundary(b))
        .save(&args.output, args.force)
        .context("saving the model")?;
    if !global.quiet {
        outln!(
            "boundary D = {dim}, {count} basis vectors: {} -> {}",
            args.file.display(),
            args.output.display()
        );
    }
    Ok(Outcome::Success)
}
