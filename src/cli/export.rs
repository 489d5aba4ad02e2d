//! `tandem export`: write a native model in a consumer's format (docs/FORMATS.md).

use std::path::PathBuf;

use anyhow::Result;
use tandem::model::ModelKind;
use tandem::pipeline::{ExportFormat, ExportJob, Silent};

use super::{GlobalArgs, Outcome};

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

pub fn run(args: ExportArgs, global: &GlobalArgs) -> Result<Outcome> {
    let job = ExportJob {
        model: args.model,
        format: match args.format {
            Format::Svmgrad => ExportFormat::Svmgrad,
            Format::MultiarmDs => ExportFormat::MultiarmDs,
            Format::LpvdsYaml => ExportFormat::LpvdsYaml,
            Format::Json => ExportFormat::Json,
        },
        output: args.output,
        force: args.force,
    };
    let kind = job.run(&mut Silent)?;
    if !global.quiet {
        print_export(&job, kind)?;
    }
    Ok(Outcome::Success)
}

/// `KIND MODEL -> OUTPUT (FORMAT)`.
pub fn print_export(job: &ExportJob, kind: ModelKind) -> Result<()> {
    outln!(
        "{} {} -> {} ({})",
        kind,
        job.model.display(),
        job.output.display(),
        job.format.name()
    );
    Ok(())
}
