//! `tandem robot show|fk|spheres`: inspect a robot description, evaluate its kinematics,
//! fit its collision spheres.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Subcommand;
use nalgebra::IsometryMatrix3;
use tandem::kinematics::{Arm, JointKind, Robot};
use tandem::pipeline::FitSpheresJob;
use tandem::report::text::{fk_json, fk_text, robot_description, robot_json, spheres_text};

use super::{parse_list, GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Joints, limits, tool and collision points as tables.
    Show {
        /// Robot description (TOML).
        file: PathBuf,
        /// Print a JSON object instead of tables.
        #[arg(long)]
        json: bool,
        /// Draw the arm at --q (default: zeros) into this SVG file: its spheres over the
        /// collision-mesh outlines, front and side views (URDF robots).
        #[arg(long, value_name = "FILE")]
        svg: Option<PathBuf>,
        /// Joint values for --svg, comma-separated (rad, or deg with --deg).
        #[arg(long, allow_hyphen_values = true, value_name = "Q1,Q2,...")]
        q: Option<String>,
        /// Read revolute joint values in degrees.
        #[arg(long)]
        deg: bool,
        /// Where `package://` meshes are looked for (repeatable), before ROS_PACKAGE_PATH.
        #[arg(long, value_name = "DIR")]
        package_path: Vec<PathBuf>,
        /// Replace an existing SVG file.
        #[arg(long)]
        force: bool,
    },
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
    /// Fit collision spheres to the URDF's collision geometry and write them to the
    /// sidecar the robot file names (`spheres = "..."`).
    Spheres {
        /// Robot description (TOML with [urdf]).
        file: PathBuf,
        /// Spheres for the whole arm (at least one per link with geometry).
        #[arg(long)]
        budget: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where `package://NAME/...` meshes are looked for (repeatable), before
        /// ROS_PACKAGE_PATH; the URDF's own tree is looked at first.
        #[arg(long, value_name = "DIR")]
        package_path: Vec<PathBuf>,
        /// Replace an existing sidecar.
        #[arg(long)]
        force: bool,
        /// Print the spheres and the per-link checks as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cmd: RobotCommand, global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        RobotCommand::Show {
            file,
            json,
            svg: Some(svg),
            q,
            deg,
            package_path,
            force,
        } => {
            let robot = load(&file)?;
            let q = match q {
                Some(text) => parse_joints("--q", &text, &robot, deg)?,
                None => vec![0.0; robot.dof()],
            };
            let svg_text = tandem::pipeline::spheres::robot_svg(&file, robot, &q, &package_path)?;
            tandem::dataset::write_file_atomic(&svg, svg_text.as_bytes(), force)
                .with_context(|| format!("--svg {}", svg.display()))?;
            if !global.quiet && !json {
                outln!("wrote {}", svg.display());
            }
            Ok(Outcome::Success)
        }
        RobotCommand::Show { file, json, .. } => show(&file, json),
        RobotCommand::Fk { file, q, deg, json } => fk(&file, &q, deg, json),
        RobotCommand::Spheres {
            file,
            budget,
            seed,
            package_path,
            force,
            json,
        } => {
            let job = FitSpheresJob {
                robot: file,
                budget,
                seed,
                package_paths: package_path,
                force,
            };
            let written = job.run(&mut super::Progress::new(global.quiet || json))?;
            if json {
                outln!("{}", serde_json::to_string_pretty(&written)?);
            } else if !global.quiet {
                out!("{}", spheres_text(&written));
            }
            Ok(Outcome::Success)
        }
    }
}

fn load(file: &Path) -> Result<Robot> {
    Ok(Robot::from_file(file)?)
}

fn show(file: &Path, as_json: bool) -> Result<Outcome> {
    let robot = load(file)?;
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&robot_json(&robot))?);
        return Ok(Outcome::Success);
    }
    out!("{}", robot_description(&robot));
    Ok(Outcome::Success)
}

/// Joint values from `--q` text (revolute joints in degrees with `deg`), in SI units.
pub fn parse_joints(
    flag: &str,
    text: &str,
    robot: &tandem::kinematics::Robot,
    deg: bool,
) -> Result<Vec<f64>> {
    let mut q = parse_list(flag, text)?;
    if deg {
        for (v, j) in q.iter_mut().zip(robot.joints()) {
            if j.kind == JointKind::Revolute {
                *v = v.to_radians();
            }
        }
    }
    Ok(q)
}

fn fk(file: &Path, q_text: &str, deg: bool, as_json: bool) -> Result<Outcome> {
    let robot = load(file)?;
    let q = parse_joints("--q", q_text, &robot, deg)?;
    let arm = Arm::new(
        robot.name.clone(),
        Arc::new(robot),
        IsometryMatrix3::identity(),
    );
    let mut state = arm.new_state();
    arm.forward_checked(&q, &mut state)
        .with_context(|| format!("--q ({})", file.display()))?;
    let robot = &arm.robot;
    if as_json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&fk_json(robot, &q, &state))?
        );
        return Ok(Outcome::Success);
    }
    out!("{}", fk_text(robot, &state));
    Ok(Outcome::Success)
}
