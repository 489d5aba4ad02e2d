//! `tandem run`: the main job. It validates the setup, prints its kinematic summary and
//! samples the SCA dataset (30 deg grid by default); later stages extend it.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tandem::dataset::grid_dataset_is_current;
use tandem::kinematics::Setup;
use tandem::sca::{grid_summary, GridSampleParams, PairingMode, Subsample};

use super::{GlobalArgs, Outcome};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Setup description (default: the embedded kinematics/dual-iiwa.toml).
    #[arg(long)]
    setup: Option<PathBuf>,
    /// Output directory of the run.
    #[arg(long, default_value = "tandem-run")]
    out: PathBuf,
    /// Grid step of the SCA dataset (degrees).
    #[arg(long, default_value_t = 30.0, value_name = "DEG")]
    step: f64,
    /// Redo stages whose outputs are already current.
    #[arg(long)]
    force: bool,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RunArgs, global: &GlobalArgs) -> Result<Outcome> {
    let setup = match &args.setup {
        Some(p) => Setup::from_file(p)?,
        None => Setup::embedded_default().context("embedded default setup")?,
    };
    let quiet = global.quiet || args.json;
    let summary = grid_summary(&setup, Some(args.step.to_radians())).context("grid")?;
    super::setup::print_summary(&setup, &summary, false, quiet)?;

    let params = GridSampleParams {
        step: Some(args.step.to_radians()),
        mode: PairingMode::Pruned,
        keep_joints: false,
        shard: None,
        subsample: Subsample::All,
        seed: 0,
    };
    let sca_dir = args
        .out
        .join("datasets")
        .join(format!("sca-{}deg", args.step));
    let sampled = if !args.force && grid_dataset_is_current(&setup, &params, &sca_dir) {
        if !quiet {
            println!("\nsca dataset: {} is current, skipped", sca_dir.display());
        }
        false
    } else {
        if !quiet {
            println!("\nsampling the SCA dataset ({} deg grid)", args.step);
        }
        let written = super::sample::sample_grid(&setup, &params, &sca_dir, true, quiet)?;
        super::sample::print_written(&written, false, quiet)?;
        true
    };
    if args.json {
        let out = serde_json::json!({
            "setup": setup.name,
            "arms": summary.arms,
            "pairs": summary.pairs,
            "sca_dataset": sca_dir,
            "sca_sampled": sampled,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(Outcome::Success)
}
