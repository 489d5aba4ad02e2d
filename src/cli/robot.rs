//! `tandem robot show|fk|spheres`: inspect a robot description, evaluate its kinematics,
//! fit its collision spheres.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::kinematics::Robot;
use tandem::pipeline::{spheres, FitSpheresJob};
use tandem::report::text::{fk_report, robot_show, spheres_output};

use super::{parse_joints, GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Joints, limits, tool and collision points as tables; with --svg, a drawing.
    Show(ShowArgs),
    /// Forward kinematics: frame origins, collision points and end effector at q.
    Fk {
        /// Robot description (TOML).
        file: PathBuf,
        /// Joint values, comma-separated (rad, or deg with --deg; m for prismatic joints).
        #[arg(long, allow_hyphen_values = true, value_name = "Q1,Q2,...")]
        q: String,
        /// Read revolute joint values in degrees.
        #[arg(long)]
        deg: bool,
        /// Print a JSON object (`end_effector`, `points`, `frames`).
        #[arg(long)]
        json: bool,
    },
    /// Fit collision spheres to the URDF's collision geometry, into the robot's sidecar.
    Spheres(SpheresArgs),
}

#[derive(Debug, clap::Args)]
pub struct ShowArgs {
    file: PathBuf,
    /// Print a JSON object instead of tables.
    #[arg(long)]
    json: bool,
    /// Draw the arm at --q (rad, deg with --deg; default 0) into FILE: spheres over
    /// the collision-mesh outlines, front and side views.
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    #[arg(long, allow_hyphen_values = true, value_name = "Q1,Q2,...")]
    q: Option<String>,
    #[arg(long)]
    deg: bool,
    /// Where `package://` meshes are looked for after the URDF's tree (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    package_paths: Vec<PathBuf>,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
}

#[derive(Debug, clap::Args)]
pub struct SpheresArgs {
    file: PathBuf,
    /// Spheres for the whole arm (at least one per link with geometry).
    #[arg(long)]
    budget: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Grow every fitted sphere by this margin (m): labels on the padded spheres call a
    /// pair collided this much before the fitted spheres touch.
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    pad: f64,
    /// Where `package://` meshes are looked for after the URDF's tree (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    package_paths: Vec<PathBuf>,
    /// Replace an existing sidecar.
    #[arg(long)]
    force: bool,
    /// Print the spheres and the per-link checks as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: RobotCommand, global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        RobotCommand::Show(a) => match &a.svg {
            None => {
                out!("{}", robot_show(&load(&a.file)?, a.json));
                Ok(Outcome::Success)
            }
            Some(svg) => {
                let (q, paths) = (a.q.as_deref(), &a.package_paths);
                spheres::write_robot_svg(&a.file, q, a.deg, paths, svg, a.force)?;
                if !global.quiet {
                    outln!("wrote {}", svg.display());
                }
                Ok(Outcome::Success)
            }
        },
        RobotCommand::Fk { file, q, deg, json } => fk(&file, &q, deg, json),
        RobotCommand::Spheres(a) => {
            let job =
                FitSpheresJob::new(a.file, a.budget, a.seed, a.package_paths, a.force).pad(a.pad);
            let written = job.run(&mut super::Progress::new(global.quiet || a.json))?;
            if a.json || !global.quiet {
                out!("{}", spheres_output(&written, a.json));
            }
            Ok(Outcome::Success)
        }
    }
}

fn load(file: &Path) -> Result<Robot> {
    Ok(Robot::from_file(file)?)
}

fn fk(file: &Path, q_text: &str, deg: bool, json: bool) -> Result<Outcome> {
    let robot = load(file)?;
    let q = parse_joints("--q", q_text, &robot, deg)?;
    let text = fk_report(robot, &q, json).with_context(|| format!("--q ({})", file.display()))?;
    out!("{text}");
    Ok(Outcome::Success)
}
