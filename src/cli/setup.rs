//! `tandem setup check`: validate a multi-arm setup and print its grid sizes;
//! `tandem setup show`: every arm placed and posed, as text, JSON or SVG.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::kinematics::Setup;
use tandem::pipeline::setup_view;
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
    /// Every arm at its base pose and --q (default zeros): base pose and world sphere
    /// centres per arm, or with --svg a drawing (top, front and side views).
    Show(ShowArgs),
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct ShowArgs {
    setup: PathBuf,
    /// One arm's joint values, comma-separated (rad, deg with --deg); repeat per arm.
    #[arg(long, value_name = "ARM=Q1,Q2,...", allow_hyphen_values = true)]
    q: Vec<String>,
    #[arg(long)]
    deg: bool,
    /// Print a JSON object instead of tables.
    #[arg(long, conflicts_with = "svg")]
    json: bool,
    /// Draw the arms into FILE: spheres over the collision-mesh outlines of URDF arms.
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Where `package://` meshes are looked for after the URDF's tree (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    package_paths: Vec<PathBuf>,
    /// Replace an existing SVG.
    #[arg(long)]
    force: bool,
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
        SetupCommand::Show(a) => {
            let s = Setup::from_file(&a.setup)?;
            let qs = setup_view::parse_arm_joints(&s, &a.q, a.deg)?;
            if let Some(svg) = &a.svg {
                setup_view::write_setup_svg(&s, &qs, &a.package_paths, svg, a.force)?;
                if !global.quiet {
                    outln!("wrote {}", svg.display());
                }
            } else {
                let view = setup_view::setup_view(&s, &qs)?;
                match a.json {
                    true => outln!("{}", serde_json::to_string_pretty(&view)?),
                    false => out!("{}", view.text()),
                }
            }
            Ok(Outcome::Success)
        }
    }
}

/// Prints a setup's grid summary as tables or JSON (shared with `tandem run`).
pub fn print_summary(setup: &Setup, summary: &GridSummary, json: bool, quiet: bool) -> Result<()> {
    if json {
        let out = tandem::report::text::setup_summary_json(setup, summary);
        outln!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    out!("{}", tandem::report::text::setup_summary(setup, summary));
    Ok(())
}
