//! Workspace datasets: end-effector positions of one arm, **in that arm's base frame**,
//! over a joint grid (docs/REFERENCE-FACTS.md), as the training data of a workspace GMM.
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
//! middle of its range, end point excluded. Any other joint that never moves the point
//! (the wrist joints of an arm whose end effector is its wrist centre) is fixed the same
//! way: a grid over it would repeat every point, and the repeats would weigh as evidence
//! in the GMM's model selection while costing fitting time.
//! The reference pipeline is the default: 9 values per joint over q1..q6, q7 = 0, and
//! only positions with base-frame z > 0.17 kept. With [`RandomDraws`] the same joint
//! spans are drawn uniformly instead: an off-grid set, which shares no point with any
//! grid, for a held-out evaluation. Enumeration and draws run in parallel over fixed
//! chunks concatenated in order (draw chunk `c` from ChaCha8 stream `c`), so the output
//! is byte-identical for any thread count.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{IsometryMatrix3, Point3};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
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
    /// Instead of the grid, draw this many configurations uniformly over the same
    /// joint spans (`values_per_joint` is then unused).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomDraws>,
}

/// Configurations drawn uniformly within the workspace grid's joint spans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomDraws {
    pub count: u64,
    pub seed: u64,
}

impl Default for WorkspaceGridParams {
    fn default() -> Self {
        WorkspaceGridParams {
            values_per_joint: DEFAULT_VALUES_PER_JOINT,
            min_z: Some(DEFAULT_MIN_Z),
            tool_length: 0.0,
            keep_joints: false,
            random: None,
        }
    }
}

impl WorkspaceGridParams {
    fn check(&self) -> Result<(), DatasetError> {
        let usage = |m: String| Err(DatasetError::Usage(m));
        if self.values_per_joint < 1 {
            return usage("values per joint: expected at least 1, got 0".into());
        }
        if self.random.is_some_and(|r| r.count == 0) {
            return usage("random configurations: expected at least 1, got 0".into());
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
    /// The values of every joint on the grid (rad or m); for random draws, each joint's
    /// span (its two ends, or its one value when fixed).
    pub grid: Vec<Vec<f64>>,
    /// Grid configurations visited (kept + rejected).
    pub configurations: u64,
}

/// How one joint of the workspace set is sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
enum JointSpan {
    /// One value: the last joint, and joints that never move the point.
    Fixed(f64),
    /// The joint's limits, both ends included.
    Range(f64, f64),
    /// One turn from this start, its end excluded (a revolute joint of over a turn).
    Turn(f64),
}

impl JointSpan {
    fn values(self, m: usize) -> Vec<f64> {
        match self {
            JointSpan::Fixed(v) => vec![v],
            JointSpan::Range(lo, hi) if m == 1 => vec![0.5 * (lo + hi)],
            JointSpan::Range(lo, hi) => (0..m)
                .map(|k| lo + (hi - lo) * k as f64 / (m - 1) as f64)
                .collect(),
            JointSpan::Turn(start) if m == 1 => vec![start + std::f64::consts::PI],
            JointSpan::Turn(start) => (0..m)
                .map(|k| start + std::f64::consts::TAU * k as f64 / m as f64)
                .collect(),
        }
    }

    /// The span's ends (one value when fixed), as a random set's metadata records it.
    fn bounds(self) -> Vec<f64> {
        match self {
            JointSpan::Fixed(v) => vec![v],
            JointSpan::Range(lo, hi) => vec![lo, hi],
            JointSpan::Turn(start) => vec![start, start + std::f64::consts::TAU],
        }
    }

    fn draw(self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            JointSpan::Fixed(v) => v,
            JointSpan::Range(lo, hi) if lo < hi => rng.random_range(lo..=hi),
            JointSpan::Range(lo, _) => lo,
            JointSpan::Turn(start) => start + rng.random_range(0.0..std::f64::consts::TAU),
        }
    }
}

/// Tolerance (m) below which moving a joint counts as not moving the point.
const MOTIONLESS: f64 = 1e-9;

/// The spans of every joint of `arm` (base frame: the base pose does not matter): see
/// the module documentation. A joint "never moves the point" when setting it to either
/// end or the middle of its span leaves the point within [`MOTIONLESS`] in 32 fixed
/// random configurations: its axis passes through the point.
fn joint_spans(arm: &Arm, tool: &Point3<f64>) -> Vec<JointSpan> {
    let joints = arm.robot.joints();
    let n = joints.len();
    // Limits in order, and the one value of a fixed joint: 0 clamped into them.
    let limits = |j: usize| {
        let (lo, hi) = (joints[j].limits.lower, joints[j].limits.upper);
        (lo.min(hi), hi.max(lo))
    };
    let rest = |j: usize| {
        let (lo, hi) = limits(j);
        JointSpan::Fixed(0f64.clamp(lo, hi))
    };
    let mut spans: Vec<JointSpan> = joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let (lo, hi) = limits(j);
            if j + 1 == n {
                rest(j)
            } else if joint.kind == crate::kinematics::JointKind::Revolute
                && hi - lo > std::f64::consts::TAU
            {
                // More than a turn (the UR5's +-360 deg): one turn about the middle
                // of the range holds every pose, without the duplicate end point.
                JointSpan::Turn(0.5 * (lo + hi) - std::f64::consts::PI)
            } else {
                JointSpan::Range(lo, hi)
            }
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let draws: Vec<Vec<f64>> = (0..32)
        .map(|_| spans.iter().map(|s| s.draw(&mut rng)).collect())
        .collect();
    let mut state = arm.new_state();
    let mut position = |q: &[f64]| {
        arm.forward(q, &mut state);
        state.chain.end_effector * tool
    };
    for j in 0..n.saturating_sub(1) {
        let probes = match spans[j] {
            JointSpan::Fixed(_) => continue,
            JointSpan::Range(lo, hi) => [lo, 0.5 * (lo + hi), hi],
            JointSpan::Turn(s) => [s, s + 2.0, s + 4.0],
        };
        let still = draws.iter().all(|d| {
            let mut q = d.clone();
            let p0 = position(&q);
            probes.iter().all(|&v| {
                q[j] = v;
                (position(&q) - p0).norm() < MOTIONLESS
            })
        });
        if still {
            spans[j] = rest(j);
        }
    }
    spans
}

/// The arm with its base at the origin and no filters: positions in the base frame.
fn base_frame_arm(src: &SetupArm) -> SetupArm {
    let mut local: SetupArm = src.clone();
    local.arm = Arm::new(
        src.arm.name.clone(),
        src.arm.robot.clone(),
        IsometryMatrix3::identity(),
    );
    local.filters.clear();
    local
}

/// How many joints move the end-effector point of `arm` (a tool of `tool_length` m
/// included): the workspace grid's axes with more than one value.
pub fn moving_joints(arm: &SetupArm, tool_length: f64) -> usize {
    let tool = Point3::new(0.0, 0.0, tool_length);
    joint_spans(&base_frame_arm(arm).arm, &tool)
        .iter()
        .filter(|s| !matches!(s, JointSpan::Fixed(_)))
        .count()
}

/// The workspace grid of `arm`: see the module documentation.
pub fn workspace_grid(
    arm: &SetupArm,
    params: &WorkspaceGridParams,
) -> Result<JointGrid, DatasetError> {
    params.check()?;
    let tool = Point3::new(0.0, 0.0, params.tool_length);
    grid_of(
        &joint_spans(&base_frame_arm(arm).arm, &tool),
        params.values_per_joint,
    )
}

/// The grid of `m` values over every span (one value for a fixed joint).
fn grid_of(spans: &[JointSpan], m: usize) -> Result<JointGrid, DatasetError> {
    JointGrid::from_axes(spans.iter().map(|s| s.values(m)).collect())
        .map_err(|e| DatasetError::Usage(e.to_string()))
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

/// Samples the workspace of arm `arm` (0-based) of `setup` in memory: the grid, or
/// `params.random`'s draws. `progress(done, total)` is called with configuration counts.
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
    params.check()?;
    let local = base_frame_arm(src);
    let tool = Point3::new(0.0, 0.0, params.tool_length);
    let spans = joint_spans(&local.arm, &tool);
    let grid = grid_of(&spans, params.values_per_joint)?;
    let walker = ArmGrid {
        arm: &local,
        grid: grid.clone(),
    };
    let total = params.random.map_or(grid.len(), |r| r.count);
    let dof = grid.dof();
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
                let mut keep = |qs: &[f64], x: Point3<f64>| {
                    if params.min_z.is_none_or(|z| x.z > z) {
                        p.extend_from_slice(&[x.x, x.y, x.z]);
                        if params.keep_joints {
                            q.extend_from_slice(qs);
                        }
                    }
                };
                match params.random {
                    None => walker.walk(c * CHUNK..end, |_, qs, state| {
                        keep(qs, state.chain.end_effector * tool)
                    }),
                    Some(r) => {
                        let mut rng = ChaCha8Rng::seed_from_u64(r.seed);
                        rng.set_stream(c);
                        let mut state = local.arm.new_state();
                        let mut qs = vec![0.0; dof];
                        for _ in c * CHUNK..end {
                            for (v, s) in qs.iter_mut().zip(&spans) {
                                *v = s.draw(&mut rng);
                            }
                            local.arm.forward(&qs, &mut state);
                            keep(&qs, state.chain.end_effector * tool);
                        }
                    }
                }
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
        grid: match params.random {
            None => grid.axes().to_vec(),
            Some(_) => spans.iter().map(|s| s.bounds()).collect(),
        },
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
    /// Values of every joint on the grid (rad for revolute, m for prismatic joints); for
    /// random draws (`params.random`), each joint's span: its two ends, or its one value.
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

impl WorkspaceMeta {
    /// How the configurations were chosen: "9x9x9x9x9x9x1 values per joint", or "random,
    /// seed 13".
    pub fn sampling(&self) -> String {
        match self.params.random {
            Some(r) => format!("random, seed {}", r.seed),
            None => {
                let values: Vec<String> = self.grid.iter().map(|a| a.len().to_string()).collect();
                format!("{} values per joint", values.join("x"))
            }
        }
    }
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
