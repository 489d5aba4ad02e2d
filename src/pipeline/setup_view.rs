//! `tandem setup show`: every arm of a setup at its base pose and a configuration (zeros
//! unless given), as text or JSON (base pose, world positions of the sphere centres) or
//! as an SVG (spheres over the collision-mesh outlines of URDF arms, top, front and side
//! views, arm names, a scale bar) — to see a cell before sampling it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::args::{parse_joints, ArgError};
use crate::dataset::OutputError;
use crate::kinematics::collision::{CollisionError, CollisionModel, PackagePaths};
use crate::kinematics::robot::ChainSource;
use crate::kinematics::{KinematicsError, Setup};
use crate::report::robot_svg::{
    arm_views, link_vertices, ArmDrawing, DrawOptions, FRONT, SIDE, TOP,
};

/// Why a setup cannot be shown. One line each.
#[derive(Debug, thiserror::Error)]
pub enum SetupViewError {
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error(transparent)]
    Collision(#[from] CollisionError),
    #[error(transparent)]
    Arg(#[from] ArgError),
    #[error("{}: {source}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: OutputError,
    },
}

/// One collision sphere in the world frame.
#[derive(Debug, Clone, Serialize)]
pub struct SphereView {
    pub name: String,
    /// Centre, world frame, m.
    pub centre: [f64; 3],
    /// m.
    pub radius: f64,
}

/// One arm placed and posed.
#[derive(Debug, Clone, Serialize)]
pub struct ArmView {
    pub name: String,
    pub robot: String,
    /// Base position (m) and roll-pitch-yaw (rad) in the world frame.
    pub base_xyz: [f64; 3],
    pub base_rpy: [f64; 3],
    /// The configuration shown (rad; m for prismatic joints).
    pub q: Vec<f64>,
    pub end_effector: [f64; 3],
    pub spheres: Vec<SphereView>,
}

/// The whole setup at one configuration of every arm.
#[derive(Debug, Clone, Serialize)]
pub struct SetupView {
    pub setup: String,
    pub arms: Vec<ArmView>,
}

/// Every arm's joint values from `--q ARM=Q1,Q2,...` texts (revolute joints in degrees
/// with `deg`), in setup order; arms not named stay at zero.
pub fn parse_arm_joints(
    setup: &Setup,
    texts: &[String],
    deg: bool,
) -> Result<Vec<Vec<f64>>, ArgError> {
    let mut qs: Vec<Option<Vec<f64>>> = vec![None; setup.arms.len()];
    let names = || {
        let n: Vec<&str> = setup.arms.iter().map(|a| a.arm.name.as_str()).collect();
        n.join(", ")
    };
    for text in texts {
        let Some((name, values)) = text.split_once('=') else {
            return Err(ArgError::new(format!(
                "--q `{text}`: expected ARM=Q1,Q2,... with ARM one of {}",
                names()
            )));
        };
        let name = name.trim();
        let Some(k) = setup.arm_index(name) else {
            return Err(ArgError::new(format!(
                "--q {name}: no such arm in {} (arms: {})",
                setup.name,
                names()
            )));
        };
        if qs[k].is_some() {
            return Err(ArgError::new(format!("--q {name}: given twice")));
        }
        let robot = &setup.arms[k].arm.robot;
        let q = parse_joints(&format!("--q {name}"), values, robot, deg)?;
        if q.len() != robot.dof() {
            return Err(ArgError::new(format!(
                "--q {name}: expected {} joint values ({}), got {}",
                robot.dof(),
                robot.name,
                q.len()
            )));
        }
        qs[k] = Some(q);
    }
    Ok(qs
        .into_iter()
        .zip(&setup.arms)
        .map(|(q, a)| q.unwrap_or_else(|| vec![0.0; a.arm.dof()]))
        .collect())
}

/// Forward kinematics of every arm of `setup` at `qs` (one vector per arm, setup order).
pub fn setup_view(setup: &Setup, qs: &[Vec<f64>]) -> Result<SetupView, KinematicsError> {
    let mut arms = Vec::with_capacity(setup.arms.len());
    for (a, q) in setup.arms.iter().zip(qs) {
        let arm = &a.arm;
        let mut state = arm.new_state();
        arm.forward_checked(q, &mut state)?;
        let t = arm.base.translation.vector;
        let (roll, pitch, yaw) = arm.base.rotation.euler_angles();
        let ee = state.end_effector();
        arms.push(ArmView {
            name: arm.name.clone(),
            robot: arm.robot.name.clone(),
            base_xyz: [t.x, t.y, t.z],
            base_rpy: [roll, pitch, yaw],
            q: q.clone(),
            end_effector: [ee.x, ee.y, ee.z],
            spheres: arm
                .robot
                .points()
                .iter()
                .zip(&state.points)
                .map(|(p, c)| SphereView {
                    name: p.name.clone(),
                    centre: [c.x, c.y, c.z],
                    radius: p.radius,
                })
                .collect(),
        });
    }
    Ok(SetupView {
        setup: setup.name.clone(),
        arms,
    })
}

impl SetupView {
    /// Per arm: robot, base pose, configuration, then a table of sphere centres.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let list = |v: &[f64], f: &dyn Fn(f64) -> f64| {
            v.iter()
                .map(|x| format!("{:.6}", f(*x)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(s, "setup {} (world frame, m)", self.setup);
        for a in &self.arms {
            let _ = writeln!(s, "\narm {} ({})", a.name, a.robot);
            let _ = writeln!(
                s,
                "  base xyz ({}) m, rpy ({}) deg",
                list(&a.base_xyz, &|x| x),
                list(&a.base_rpy, &f64::to_degrees)
            );
            let _ = writeln!(s, "  q ({}) rad", list(&a.q, &|x| x));
            let _ = writeln!(s, "  end effector ({})", list(&a.end_effector, &|x| x));
            let rows: Vec<Vec<String>> = a
                .spheres
                .iter()
                .map(|p| {
                    let mut r = vec![p.name.clone()];
                    r.extend(p.centre.iter().map(|v| format!("{v:.6}")));
                    r.push(format!("{:.3}", p.radius));
                    r
                })
                .collect();
            let table = crate::report::text::table(&["sphere", "x", "y", "z", "radius"], &rows);
            for line in table.lines() {
                let _ = writeln!(s, "  {line}");
            }
        }
        s
    }
}

/// Writes the SVG of `setup` at `qs` to `svg` (atomically; `force` replaces).
pub fn write_setup_svg(
    setup: &Setup,
    qs: &[Vec<f64>],
    package_paths: &[PathBuf],
    svg: &Path,
    force: bool,
) -> Result<(), SetupViewError> {
    let text = setup_svg(setup, qs, package_paths)?;
    crate::dataset::output::write_file_atomic(svg, text.as_bytes(), force).map_err(|source| {
        SetupViewError::Output {
            path: svg.to_path_buf(),
            source,
        }
    })
}

/// Pixels per metre of the setup drawing: a cell is a few metres across.
const SETUP_SCALE: f64 = 200.0;

/// The SVG of `tandem setup show --svg`: one group per arm in each of the top, front and
/// side views; URDF arms with their collision-mesh outlines under the spheres.
pub fn setup_svg(
    setup: &Setup,
    qs: &[Vec<f64>],
    package_paths: &[PathBuf],
) -> Result<String, SetupViewError> {
    let packages = PackagePaths::with_ros_package_path(package_paths.to_vec());
    let mut drawings = Vec::with_capacity(setup.arms.len());
    for (a, q) in setup.arms.iter().zip(qs) {
        let arm = &a.arm;
        let mut state = arm.new_state();
        arm.forward_checked(q, &mut state)?;
        // DH arms have no meshes: their spheres are all there is to draw.
        let links = match arm.robot.source {
            ChainSource::Urdf { .. } => {
                let dir = setup.path.parent().unwrap_or(Path::new(""));
                let model = CollisionModel::load(&dir.join(&a.robot_file), &packages)?;
                link_vertices(&model, &state)
            }
            _ => Vec::new(),
        };
        let base = arm.base.translation.vector;
        drawings.push(ArmDrawing {
            name: arm.name.clone(),
            links,
            centres: state.points.clone(),
            radii: arm.robot.points().iter().map(|p| p.radius).collect(),
            label_at: Some(base.into()),
        });
    }
    let options = DrawOptions {
        scale: SETUP_SCALE,
        scale_bar: true,
    };
    let title = format!("{}: {} arms", setup.name, setup.arms.len());
    Ok(arm_views(&drawings, &[TOP, FRONT, SIDE], &title, options))
}
