//! `tandem run`: the main job. For now it validates the setup and prints its kinematic
//! summary; later stages (sampling, training, export, report) extend it.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tandem::kinematics::Setup;
use tandem::sca::grid_summary;

use super::{GlobalArgs, Outcome};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Setup description (default: the embedded kinematics/dual-iiwa.toml).
    #[arg(long)]
    setup: Option<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RunArgs, global: &GlobalArgs) -> Result<Outcome> {
    let setup = match &args.setup {
        Some(p) => Setup::from_file(p)?,
        None => Setup::embedded_default().context("embedded default setup")?,
    };
    let summary = grid_summary(&setup, None).context("grid")?;
    super::setup::print_summary(&setup, &summary, args.json, global.quiet)?;
    Ok(Outcome::Success)
}
