//! `tandem export`: write a native model in a consumer's format (docs/FORMATS.md).

use std::path::PathBuf;

use anyhow::Result;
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
    /// svmgrad: the setup the boundary was trained on, for the sidecar FILE.arms.toml
    /// (which arm's spheres are which features); default: the model's own record.
    #[arg(long)]
    pub setup: Option<PathBuf>,
    /// svmgrad: the boundary's arm pair, 0-based in the setup's pair order.
    #[arg(long, requires = "setup")]
    pub pair: Option<usize>,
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
        setup: args.setup,
        pair: args.pair,
    };
    let out = job.run(&mut Silent)?;
    if !global.quiet {
        outln!("{}", job.summary_line(&out));
    }
    Ok(Outcome::Success)
}
