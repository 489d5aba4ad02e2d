//! `tandem robot spheres`: fit collision spheres to a URDF robot's collision geometry
//! and write them to the sidecar its robot file names (atomically; `--force` to replace);
//! and the drawing of `tandem robot show --svg` (spheres over the mesh outlines).

use std::path::PathBuf;
use std::time::Instant;

use crate::dataset::OutputError;
use crate::kinematics::collision::{CollisionError, CollisionModel, PackagePaths};
use crate::kinematics::spheres::{self, FitParams, SphereFit, SpheresError};
use crate::learn::Progress;

#[derive(Debug, Clone, serde::Serialize)]
pub struct FitSpheresJob {
    /// The robot file (TOML with `[urdf]` and `spheres = "SIDECAR"`).
    pub robot: PathBuf,
    pub budget: usize,
    pub seed: u64,
    /// Margin added to every fitted radius, m (`--pad`).
    pub pad: f64,
    /// `--package-path` directories (searched before `ROS_PACKAGE_PATH`).
    pub package_paths: Vec<PathBuf>,
    pub force: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum FitSpheresError {
    #[error(transparent)]
    Collision(#[from] CollisionError),
    #[error(transparent)]
    Spheres(#[from] SpheresError),
    #[error(transparent)]
    Arg(#[from] super::args::ArgError),
    #[error("{}: spheres: the robot file names no sidecar: add spheres = \"NAME.spheres.toml\" before [units]", .0.display())]
    NoSidecar(PathBuf),
    #[error("{}: {source}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: OutputError,
    },
}

/// What the job made.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpheresWritten {
    pub path: PathBuf,
    pub fit: SphereFit,
    /// Wall time of the fit itself (not of its checks), s.
    pub fit_seconds: f64,
    /// Wall time of the checks (cover and sampled volumes), s.
    pub check_seconds: f64,
}

impl FitSpheresJob {
    pub fn new(
        robot: PathBuf,
        budget: usize,
        seed: u64,
        package_paths: Vec<PathBuf>,
        force: bool,
    ) -> Self {
        FitSpheresJob {
            robot,
            budget,
            seed,
            pad: 0.0,
            package_paths,
            force,
        }
    }

    /// Spheres grown by `pad` m after the fit (a safety margin).
    pub fn pad(mut self, pad: f64) -> Self {
        self.pad = pad;
        self
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<SpheresWritten, FitSpheresError> {
        progress.message("reading collision geometry");
        let model = CollisionModel::load(
            &self.robot,
            &PackagePaths::with_ros_package_path(self.package_paths.clone()),
        )?;
        let path = model
            .source
            .spheres
            .clone()
            .ok_or_else(|| FitSpheresError::NoSidecar(self.robot.clone()))?;
        let params = FitParams::new(self.budget, self.seed).pad(self.pad);
        let t0 = Instant::now();
        let fit = spheres::fit(&model, &params, progress)?;
        let total = t0.elapsed().as_secs_f64();
        let check_seconds = fit.check_seconds;
        let text =
            spheres::sidecar_text(&fit, &model.source.chain.frame_names(), &self.to_string());
        crate::dataset::output::write_file_atomic(&path, text.as_bytes(), self.force).map_err(
            |source| FitSpheresError::Output {
                path: path.clone(),
                source,
            },
        )?;
        Ok(SpheresWritten {
            path,
            fit,
            fit_seconds: total - check_seconds,
            check_seconds,
        })
    }
}

impl std::fmt::Display for FitSpheresJob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "tandem robot spheres {} --budget {} --seed {}",
            self.robot.display(),
            self.budget,
            self.seed
        )?;
        if self.pad > 0.0 {
            write!(f, " --pad {}", self.pad)?;
        }
        for p in &self.package_paths {
            write!(f, " --package-path {}", p.display())?;
        }
        Ok(())
    }
}

/// `tandem robot show --svg`: the robot file's arm at `--q` text (zeros without one;
/// revolute joints in degrees with `deg`) drawn by [`robot_svg`] into `svg`
/// (atomically; an existing file only with `force`).
pub fn write_robot_svg(
    robot_file: &std::path::Path,
    q_text: Option<&str>,
    deg: bool,
    package_paths: &[PathBuf],
    svg: &std::path::Path,
    force: bool,
) -> Result<(), FitSpheresError> {
    let robot = crate::kinematics::Robot::from_file(robot_file)
        .map_err(|e| FitSpheresError::Collision(e.into()))?;
    let q = match q_text {
        Some(text) => super::args::parse_joints("--q", text, &robot, deg)?,
        None => vec![0.0; robot.dof()],
    };
    let text = robot_svg(robot_file, robot, &q, package_paths)?;
    crate::dataset::output::write_file_atomic(svg, text.as_bytes(), force).map_err(|source| {
        FitSpheresError::Output {
            path: svg.to_path_buf(),
            source,
        }
    })
}

/// The SVG of `tandem robot show --svg`: the robot file's arm at `q` (base at the
/// origin), its spheres over its collision-mesh outlines, front and side views.
pub fn robot_svg(
    robot_file: &std::path::Path,
    robot: crate::kinematics::Robot,
    q: &[f64],
    package_paths: &[PathBuf],
) -> Result<String, FitSpheresError> {
    let model = CollisionModel::load(
        robot_file,
        &PackagePaths::with_ros_package_path(package_paths.to_vec()),
    )?;
    let radii: Vec<f64> = robot.points().iter().map(|p| p.radius).collect();
    let title = format!(
        "{} at q = [{}] rad",
        robot.name,
        q.iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let arm = crate::kinematics::Arm::new(
        robot.name.clone(),
        std::sync::Arc::new(robot),
        nalgebra::IsometryMatrix3::identity(),
    );
    let mut state = arm.new_state();
    arm.forward_checked(q, &mut state)
        .map_err(|e| FitSpheresError::Collision(e.into()))?;
    Ok(crate::report::robot_svg::robot_views(
        &arm.name, &model, &state, &radii, &title,
    ))
}
