//! Workspace datasets: end-effector positions of one arm, **in that arm's base frame**,
//! over a joint grid (REFERENCE.md §5), as the training data of a workspace GMM.
//!
//! A dataset is a directory like an SCA dataset: `points.npy` (n x 3, **f64**: the GMM
//! is fitted in f64 and f32 positions would round at ~1e-7 m and shift the fitted
//! covariances and log-likelihoods by more than EM's tolerance), optionally
//! `joints.npy` (n x dof, f64) and `meta.json` ([`WorkspaceMeta`]: setup and robot text
//! with their sha256, arm, grid values, filter, counts). It is written atomically and
//! an existing output is refused unless `force`.
//!
//! The grid is the workspace's own, not the setup's SCA grid: `values_per_joint`
//! evenly spaced values over the full limits of every joint but the last, which is
//! fixed at 0 (clamped into its limits) since it does not move the flange position;
//! a revolute joint with more than a turn of range (the UR5) gets one turn about the
//! middle of its range, end point excluded.
//! The reference pipeline is the default: 9 values per joint over q1..q6, q7 = 0, and
//! only positions with base-frame z > 0.17 kept. Enumeration runs in parallel over
//! fixed chunks concatenated in grid order, so the output is byte-identical for any
//! thread count.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{IsometryMatrix3, Point3};
use ndarray::Array2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::npy::{Dtype, NpyReader, NpyWriter};
use super::sca::{sha256_hex, DatasetError, SourceFile};
use crate::kinematics::{Arm, Setup, SetupArm};
use crate::sca::{ArmGrid, JointGrid};

pub const FORMAT: &str = "tandem-workspace-dataset";
pub const FORMAT_VERSION: u32 = 1;
/// Reference pipeline: 9 values per joint.
pub const DEFAULT_VALUES_PER_JOINT: usize = 9;
/// Reference pipeline: keep base-frame z > 0.17 m.
pub const DEFAULT_MIN_Z: f64 = 0.17;

const POINTS: &str = "points.npy";
const JOINTS: &str = "joints.npy";
const META: &str = "meta.json";
/// Configurations per parallel work item (fixed: results never depend on threads).
const CHUNK: u64 = 4096;
/// Chunks per progress report.
const BATCH: u64 = 64;

/// How the workspace grid is built and filtered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceGridParams {
    /// Evenly spaced values over each joint's limits, for every joint but the last
    /// (>= 1; 1 gives the middle of the range).
    pub values_per_joint: usize,
    /// Keep only positions with base-frame z strictly above this (`None`: keep all).
    pub min_z: Option<f64>,
    /// Tool length (m) added along the z axis of the robot's end-effector frame (0: the
    /// robot file's end effector; the reference pipeline's tool adds 0.27 - d7).
    pub tool_length: f64,
    /// Also store the joint values of every kept point (`joints.npy`).
    pub keep_joints: bool,
}

impl Default for WorkspaceGridParams {
    fn default() -> Self {
        WorkspaceGridParams {
            values_per_joint: DEFAULT_VALUES_PER_JOINT,
            min_z: Some(DEFAULT_MIN_Z),
            tool_length: 0.0,
            keep_joints: false,
        }
    }
}

impl WorkspaceGridParams {
    fn check(&self) -> Result<(), DatasetError> {
        let usage = |m: String| Err(DatasetError::Usage(m));
        if self.values_per_joint < 1 {
            return usage("values per joint: expected at least 1, got 0".into());
        }
        if let Some(z) = self.min_z {
            if !z.is_finite() {
                return usage(format!("min z: expected a finite height, got {z}"));
            }
        }
        if !self.tool_length.is_finite() {
            return usage(format!(
                "tool length: expected a finite length, got {}",
                self.tool_length
            ));
        }
        Ok(())
    }
}

/// Sampled workspace points of one arm (base frame), in grid order.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspacePoints {
    pub arm: String,
    /// n x 3 end-effector positions in the arm's base frame.
    pub points: Array2<f64>,
    /// n x dof joint values, when `keep_joints`.
    pub joints: Option<Array2<f64>>,
    /// The values of every joint on the grid (rad or m).
    pub grid: Vec<Vec<f64>>,
    /// Grid configurations visited (kept + rejected).
    pub configurations: u64,
}

/// The workspace grid of `arm`: see the module documentation.
pub fn workspace_grid(
    arm: &SetupArm,
    params: &WorkspaceGridParams,
) -> Result<JointGrid, DatasetError> {
    params.check()?;
    let joints = arm.arm.robot.joints();
    let n = joints.len();
    let axes: Vec<Vec<f64>> = joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let (lo, hi) = (joint.limits.lower, joint.limits.upper);
            if j + 1 == n {
                vec![0f64.clamp(lo.min(hi), hi.max(lo))]
            } else if params.values_per_joint == 1 {
                vec![0.5 * (lo + hi)]
            } else if joint.kind == crate::kinematics::JointKind::Revolute
                && hi - lo > 2.0 * std::f64::consts::PI
            {
                // More than a turn (the UR5's +-360 deg): one turn about the middle
                // of the range holds every pose, without the duplicate end point.
                let m = params.values_per_joint;
                let start = 0.5 * (lo + hi) - std::f64::consts::PI;
                (0..m)
                    .map(|k| start + 2.0 * std::f64::consts::PI * k as f64 / m as f64)
                    .collect()
            } else {
                let m = params.values_per_joint;
                (0..m)
                    .map(|k| lo + (hi - lo) * k as f64 / (m - 1) as f64)
                    .collect()
            }
        })
        .collect();
    JointGrid::from_axes(axes).map_err(|e| DatasetError::Usage(e.to_string()))
}

/// Finds an arm by name or 0-based index.
pub fn find_arm(setup: &Setup, name_or_index: &str) -> Result<usize, DatasetError> {
    if let Some(i) = setup.arm_index(name_or_index) {
        return Ok(i);
    }
    if let Ok(i) = name_or_index.trim().parse::<usize>() {
        if i < setup.arms.len() {
            return Ok(i);
        }
    }
    let names: Vec<&str> = setup.arms.iter().map(|a| a.arm.name.as_str()).collect();
    Err(DatasetError::Usage(format!(
        "arm `{name_or_index}`: not in setup {} (arms: {}; or an index 0..{})",
        setup.name,
        names.join(", "),
        setup.arms.len()
    )))
}

/// Samples the workspace of arm `arm` (0-based) of `setup` in memory.
/// `progress(done, total)` is called with configuration counts.
pub fn sample_workspace(
    setup: &Setup,
    arm: usize,
    params: &WorkspaceGridParams,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<WorkspacePoints, DatasetError> {
    let src = setup.arms.get(arm).ok_or_else(|| {
        DatasetError::Usage(format!(
            "arm index {arm}: the setup has {} arms",
            setup.arms.len()
        ))
    })?;
    let grid = workspace_grid(src, params)?;
    // The same arm with its base at the origin: positions come out in the base frame.
    let mut local: SetupArm = src.clone();
    local.arm = Arm::new(
        src.arm.name.clone(),
        src.arm.robot.clone(),
        IsometryMatrix3::identity(),
    );
    local.filters.clear();
    let walker = ArmGrid {
        arm: &local,
        grid: grid.clone(),
    };
    let total = grid.len();
    let dof = grid.dof();
    let tool = Point3::new(0.0, 0.0, params.tool_length);
    let chunks = total.div_ceil(CHUNK);
    let mut points: Vec<f64> = Vec::new();
    let mut joints: Vec<f64> = Vec::new();
    let mut batch_start = 0;
    progress(0, total);
    while batch_start < chunks {
        let batch_end = (batch_start + BATCH).min(chunks);
        let parts: Vec<(Vec<f64>, Vec<f64>)> = (batch_start..batch_end)
            .into_par_iter()
            .map(|c| {
                let mut p = Vec::new();
                let mut q = Vec::new();
                let end = ((c + 1) * CHUNK).min(total);
                walker.walk(c * CHUNK..end, |_, qs, state| {
                    let x = state.chain.end_effector * tool;
                    if params.min_z.is_none_or(|z| x.z > z) {
                        p.extend_from_slice(&[x.x, x.y, x.z]);
                        if params.keep_joints {
                            q.extend_from_slice(qs);
                        }
                    }
                });
                (p, q)
            })
            .collect();
        for (p, q) in parts {
            points.extend(p);
            joints.extend(q);
        }
        batch_start = batch_end;
        progress((batch_end * CHUNK).min(total), total);
    }
    let n = points.len() / 3;
    let points = Array2::from_shape_vec((n, 3), points).expect("3 values per point");
    let joints = params
        .keep_joints
        .then(|| Array2::from_shape_vec((n, dof), joints).expect("dof values per point"));
    Ok(WorkspacePoints {
        arm: src.arm.name.clone(),
        points,
        joints,
        grid: grid.axes().to_vec(),
        configurations: total,
    })
}

/// `meta.json` of a workspace dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceMeta {
    pub format: String,
    pub format_version: u32,
    pub tool_version: String,
    pub setup_name: String,
    pub setup: SourceFile,
    pub robot: SourceFile,
    pub arm: String,
    pub arm_index: usize,
    /// Always `"base"`: positions are relative to the arm's base frame.
    pub frame: String,
    /// Element type of `points.npy` (`"f64"`).
    pub dtype: String,
    pub joint_names: Vec<String>,
    /// Values of every joint on the grid (rad for revolute, m for prismatic joints).
    pub grid: Vec<Vec<f64>>,
    pub params: WorkspaceGridParams,
    pub configurations: u64,
    /// Points kept (rows of `points.npy`).
    pub rows: u64,
    /// Configurations the z filter rejected.
    pub rejected: u64,
    /// sha256 of `points.npy`.
    pub points_sha256: String,
    pub has_joints: bool,
}

/// A written workspace dataset.
#[derive(Debug, Clone, Serialize)]
pub struct WrittenWorkspace {
    pub path: PathBuf,
    pub meta: WorkspaceMeta,
    pub seconds: f64,
}

fn f64_rows(path: &Path, data: &Array2<f64>) -> Result<(), DatasetError> {
    let mut w = NpyWriter::create(path, Dtype::F64, Some(data.ncols()))?;
    let mut buf = Vec::with_capacity(8 * data.ncols());
    for row in data.rows() {
        buf.clear();
        for v in row {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        w.push_raw(&buf)?;
    }
    w.finish()?;
    Ok(())
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Samples the workspace of arm `arm` and writes the dataset directory `dest`
/// atomically (refused if it exists, unless `force`).
pub fn sample_workspace_to_dir(
    setup: &Setup,
    arm: usize,
    params: &WorkspaceGridParams,
    dest: &Path,
    force: bool,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<WrittenWorkspace, DatasetError> {
    let t0 = Instant::now();
    super::output::check_destination(dest, force, super::output::DATASET)?;
    let ws = sample_workspace(setup, arm, params, progress)?;
    let out = super::output::create_dataset_dir(dest, force)?;
    let dir = out.path().to_path_buf();
    f64_rows(&dir.join(POINTS), &ws.points)?;
    if let Some(j) = &ws.joints {
        f64_rows(&dir.join(JOINTS), j)?;
    }
    let points_path = dir.join(POINTS);
    let bytes = std::fs::read(&points_path).map_err(io(&points_path))?;
    let src = &setup.arms[arm];
    let meta = WorkspaceMeta {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").into(),
        setup_name: setup.name.clone(),
        setup: SourceFile::new(&setup.path, &setup.text),
        robot: SourceFile::new(&src.robot_file, &src.robot_text),
        arm: ws.arm.clone(),
        arm_index: arm,
        frame: "base".into(),
        dtype: "f64".into(),
        joint_names: src
            .arm
            .robot
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect(),
        grid: ws.grid.clone(),
        params: params.clone(),
        configurations: ws.configurations,
        rows: ws.points.nrows() as u64,
        rejected: ws.configurations - ws.points.nrows() as u64,
        points_sha256: sha256_hex(&bytes),
        has_joints: ws.joints.is_some(),
    };
    let meta_path = dir.join(META);
    let text = serde_json::to_string_pretty(&meta).expect("serialisable meta") + "\n";
    std::fs::write(&meta_path, text).map_err(io(&meta_path))?;
    let path = out.commit()?;
    Ok(WrittenWorkspace {
        path,
        meta,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Training points loaded by [`load_points`].
#[derive(Debug, Clone)]
pub struct LoadedPoints {
    /// n x d points (f64).
    pub points: Array2<f64>,
    /// The dataset's metadata when `path` was a dataset directory.
    pub meta: Option<WorkspaceMeta>,
    /// sha256 of the NPY file read.
    pub sha256: String,
    pub npy_path: PathBuf,
}

/// Reads training points from a workspace dataset directory (its `points.npy`, checked
/// against `meta.json`) or from a bare 2-D f32 / f64 NPY file.
pub fn load_points(path: &Path) -> Result<LoadedPoints, DatasetError> {
    let (npy_path, meta) = if path.is_dir() {
        let meta_path = path.join(META);
        let text = std::fs::read_to_string(&meta_path).map_err(io(&meta_path))?;
        let meta: WorkspaceMeta =
            serde_json::from_str(&text).map_err(|e| DatasetError::Invalid {
                path: meta_path.clone(),
                message: format!("not a workspace dataset's meta.json: {e}"),
            })?;
        if meta.format != FORMAT {
            return Err(DatasetError::Invalid {
                path: meta_path,
                message: format!("format `{}`, expected `{FORMAT}`", meta.format),
            });
        }
        (path.join(POINTS), Some(meta))
    } else {
        (path.to_path_buf(), None)
    };
    let bytes = std::fs::read(&npy_path).map_err(io(&npy_path))?;
    let sha256 = sha256_hex(&bytes);
    let invalid = |message: String| DatasetError::Invalid {
        path: npy_path.clone(),
        message,
    };
    if let Some(m) = &meta {
        if m.points_sha256 != sha256 {
            return Err(invalid(format!(
                "sha256 {sha256} differs from meta.json's {}",
                m.points_sha256
            )));
        }
    }
    let mut r = NpyReader::open(&npy_path)?;
    let cols = r
        .cols
        .ok_or_else(|| invalid("expected a 2-D array (n x d), got 1-D".into()))?;
    if !matches!(r.dtype, Dtype::F32 | Dtype::F64) {
        return Err(invalid(format!(
            "expected f32 or f64 values, got {}",
            r.dtype.descr()
        )));
    }
    let rows = r.rows as usize;
    let values = r.read_all_f64()?;
    let points =
        Array2::from_shape_vec((rows, cols), values).map_err(|e| invalid(format!("shape: {e}")))?;
    Ok(LoadedPoints {
        points,
        meta,
        sha256,
        npy_path,
    })
}
