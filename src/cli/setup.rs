//! `tandem setup check`: validate a multi-arm setup and print its grid sizes.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::kinematics::Setup;
use tandem::sca::{grid_summary, GridSummary};

use super::{GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum SetupCommand {
    /// Validate a setup; print per-arm grid sizes before and after the end-effector
    /// filters and the pair count a brute-force labelling would face.
    Check {
        /// Setup description (TOML).
        setup: PathBuf,
        /// Replace the step of every revolute range axis (degrees).
        #[arg(long, value_name = "DEG")]
        step: Option<f64>,
        /// Print a JSON object instead of tables.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cmd: SetupCommand, global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        SetupCommand::Check { setup, step, json } => {
            let s = Setup::from_file(&setup)?;
            let summary = grid_summary(&s, step.map(f64::to_radians))
                .with_context(|| format!("{}", setup.display()))?;
            print_summary(&s, &summary, json, global.quiet)?;
            Ok(Outcome::Success)
        }
    }
}

/// Prints a setup's grid summary as tables or JSON (shared with `tandem run`).
pub fn print_summary(setup: &Setup, summary: &GridSummary, json: bool, quiet: bool) -> Result<()> {
    if json {
        let out = serde_json::json!({
            "setup": setup.name,
            "path": setup.path,
            "label_rule": setup.labels.rule,
            "boundary": setup.labels.boundary,
            "band": setup.labels.band,
            "arms": summary.arms,
            "pairs": summary.pairs,
        });
        outln!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    out!("{}", tandem::report::text::setup_summary(setup, summary));
    Ok(())
}
