//! `tandem robot show|fk`: inspect a robot description and evaluate its kinematics.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Subcommand;
use nalgebra::IsometryMatrix3;
use serde_json::json;
use tandem::kinematics::{robot::ChainSource, Arm, JointKind, PointPlacement, Robot};

use super::{fmt_point, parse_list, table, GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Joints, limits, tool and collision points as tables.
    Show {
        /// Robot description (TOML).
        file: PathBuf,
        /// Print a JSON object instead of tables.
        #[arg(long)]
        json: bool,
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
}

pub fn run(cmd: RobotCommand, _global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        RobotCommand::Show { file, json } => show(&file, json),
        RobotCommand::Fk { file, q, deg, json } => fk(&file, &q, deg, json),
    }
}

fn load(file: &Path) -> Result<Robot> {
    Ok(Robot::from_file(file)?)
}

fn placement_text(robot: &Robot, p: &PointPlacement) -> String {
    let frame = |i: usize, off: &nalgebra::Vector3<f64>| {
        let name = &robot.frame_names()[i];
        if off.norm() == 0.0 {
            format!("frame {name}")
        } else {
            format!("frame {name} + ({:.4}, {:.4}, {:.4})", off.x, off.y, off.z)
        }
    };
    match p {
        PointPlacement::At(a) => frame(a.frame, &a.offset),
        PointPlacement::Midpoint(a, b) => format!(
            "midpoint of {} and {}",
            frame(a.frame, &a.offset),
            frame(b.frame, &b.offset)
        ),
    }
}

fn show(file: &Path, as_json: bool) -> Result<Outcome> {
    let robot = load(file)?;
    let source = match &robot.source {
        ChainSource::Dh { convention } => format!("DH ({convention:?})").to_lowercase(),
        ChainSource::Urdf {
            file,
            base_link,
            tip_link,
        } => format!("URDF {} ({base_link} -> {tip_link})", file.display()),
    };
    let unit = |k: JointKind| match k {
        JointKind::Revolute => (180.0 / std::f64::consts::PI, "deg"),
        JointKind::Prismatic => (1.0, "m"),
    };
    if as_json {
        let joints: Vec<_> = robot
            .joints()
            .iter()
            .map(|j| {
                json!({
                    "name": j.name, "kind": j.kind,
                    "lower": j.limits.lower, "upper": j.limits.upper, "velocity": j.limits.velocity,
                })
            })
            .collect();
        let points: Vec<_> = robot
            .points()
            .iter()
            .map(|p| json!({"name": p.name, "at": placement_text(&robot, &p.placement), "radius": p.radius}))
            .collect();
        let tool = robot.chain().tool();
        let out = json!({
            "name": robot.name, "description": robot.description, "chain": source,
            "convention": {"name": robot.convention.name, "ros_urdf_signs": robot.convention.ros_urdf_signs},
            "joints": joints, "points": points,
            "tool": {"xyz": tool.translation.vector.as_slice(), "rotation": tool.rotation.matrix().as_slice()},
            "units": "SI (m, rad, rad/s)",
        });
        outln!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(Outcome::Success);
    }
    outln!("{}: {}", robot.name, robot.description);
    outln!("chain: {source}, {} joints", robot.dof());
    outln!(
        "joint signs vs ROS URDF ({}): {:?}",
        robot.convention.name,
        robot.convention.ros_urdf_signs
    );
    let rows: Vec<Vec<String>> = robot
        .joints()
        .iter()
        .map(|j| {
            let (s, u) = unit(j.kind);
            vec![
                j.name.clone(),
                format!("{:?}", j.kind).to_lowercase(),
                format!("{:.3} {u}", j.limits.lower * s),
                format!("{:.3} {u}", j.limits.upper * s),
                format!("{:.3} {u}/s", j.limits.velocity * s),
            ]
        })
        .collect();
    out!(
        "\n{}",
        table(&["joint", "kind", "lower", "upper", "velocity"], &rows)
    );
    let t = robot.chain().tool().translation.vector;
    outln!(
        "\ntool (from the last frame): ({:.4}, {:.4}, {:.4}) m",
        t.x,
        t.y,
        t.z
    );
    let rows: Vec<Vec<String>> = robot
        .points()
        .iter()
        .map(|p| {
            vec![
                p.name.clone(),
                placement_text(&robot, &p.placement),
                format!("{:.3} m", p.radius),
            ]
        })
        .collect();
    out!("\n{}", table(&["point", "at", "radius"], &rows));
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
    let origin = |f: &IsometryMatrix3<f64>| nalgebra::Point3::from(f.translation.vector);
    if as_json {
        let xyz = |p: nalgebra::Point3<f64>| [p.x, p.y, p.z];
        let out = json!({
            "robot": robot.name,
            "q": q,
            "end_effector": xyz(state.end_effector()),
            "points": state.points.iter().map(|p| xyz(*p)).collect::<Vec<_>>(),
            "point_names": robot.points().iter().map(|p| &p.name).collect::<Vec<_>>(),
            "frames": state.chain.frames.iter().map(|f| xyz(origin(f))).collect::<Vec<_>>(),
            "frame_names": robot.frame_names(),
        });
        outln!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(Outcome::Success);
    }
    let rows: Vec<Vec<String>> = state
        .chain
        .frames
        .iter()
        .zip(robot.frame_names())
        .map(|(f, n)| vec![n.clone(), fmt_point(&origin(f))])
        .collect();
    out!("{}", table(&["frame", "origin (m)"], &rows));
    let rows: Vec<Vec<String>> = state
        .points
        .iter()
        .zip(robot.points())
        .map(|(p, c)| vec![c.name.clone(), fmt_point(p)])
        .collect();
    out!("\n{}", table(&["point", "position (m)"], &rows));
    outln!("\nend effector: {}", fmt_point(&state.end_effector()));
    Ok(Outcome::Success)
}
