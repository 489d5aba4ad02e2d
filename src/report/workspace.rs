//! Workspace-GMM evaluation: the share of held-out reachable points the model accepts
//! (pdf >= delta) and the share of **unreachable probe points** it rejects, with gates.
//!
//! Probes are known to be unreachable from the kinematic chain and the dataset's filter
//! alone, not from the model:
//! - *beyond the reach*: farther than the arm's maximum reach from its shoulder. The
//!   shoulder is the last frame origin that lies on the axis of every joint before it
//!   at q = 0; by the product of exponentials it then stays put for every q. The reach
//!   bound is the sum of the link translation lengths after it (plus prismatic travel
//!   and the tool), an upper bound by the triangle inequality (exact for the iiwa:
//!   0.926 m from (0, 0, 0.34), the arm stretched out). These probes are also kept above
//!   the z cut, so the two kinds test different tails of the mixture.
//! - *below the z cut*: within the reach but below the dataset's `min_z` (the table the
//!   workspace sampler cuts away), so outside the modelled workspace by definition.
//!
//! Both kinds keep a `margin` (m) from their boundary: the workspace's own boundary
//! points are the 1% the threshold is allowed to reject, so a probe right at it says
//! nothing. Probes are drawn from ChaCha8 seeded with `seed`, sequentially (the same
//! seed gives the same probes at any thread count).

use std::path::Path;
use std::time::Instant;

use nalgebra::{IsometryMatrix3, Point3, Vector3};
use ndarray::ArrayView2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::section::{Section, Verdict};
use super::{plots, PlotError, ReportError};
use crate::dataset::WorkspaceMeta;
use crate::kinematics::chain::ChainState;
use crate::kinematics::{JointKind, Robot};
use crate::model::WorkspaceModel;

/// Default `--min-reachable-above`: delta is the 1% quantile of the training points'
/// pdf, so 99% of the training points lie above it; one point of slack for held-out
/// points between the training grid's nodes (measured on the default left-arm model,
/// K = 20: 99.00% of its 9-values-per-joint training grid, 98.50% of the 8-value grid,
/// 98.45% of the 10-value grid, 98.26% of 200,000 random configurations; docs/GUIDE.md).
pub const DEFAULT_MIN_REACHABLE_ABOVE: f64 = 0.98;
/// Default `--min-unreachable-below`: the consumer treats accepted points as
/// reachable, so at most 1% of the unreachable probes may be accepted.
pub const DEFAULT_MIN_UNREACHABLE_BELOW: f64 = 0.99;
/// Default probe count.
pub const DEFAULT_PROBES: usize = 10_000;
/// Default distance (m) of the probes from the reach sphere and the z cut: one
/// collision-sphere radius of the reference layout. On the default left-arm model the
/// probes below the threshold are 95.4% at margin 0, 99.6% at 0.05 m, 100% at 0.1 m:
/// within a few cm of the boundary the mixture's tails are still above delta.
pub const DEFAULT_PROBE_MARGIN: f64 = 0.1;
/// Thickness (m) of the shell beyond the reach the beyond-reach probes fill.
pub const PROBE_SHELL: f64 = 0.3;

/// A ball that contains every end-effector position of an arm (its base frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReachBound {
    /// The fixed point the reach is measured from (base frame).
    pub center: [f64; 3],
    /// The frame whose origin `center` is (0 = the base).
    pub center_frame: usize,
    /// Upper bound on the end effector's distance from `center` (m).
    pub radius: f64,
}

/// The reach bound of `robot` with an extra tool of `tool_length` m along the end
/// effector's z axis (as the workspace sampler applies it).
pub fn reach_bound(robot: &Robot, tool_length: f64) -> ReachBound {
    let chain = robot.chain();
    let dof = chain.dof();
    let mut state = ChainState::new(dof);
    chain.forward(&IsometryMatrix3::identity(), &vec![0.0; dof], &mut state);
    let origin = |i: usize| Point3::from(state.frames[i].translation.vector);
    let scale = 1.0
        + chain
            .joints()
            .iter()
            .map(|j| j.pre.translation.vector.norm() + j.post.translation.vector.norm())
            .sum::<f64>();
    let on_axis = |p: &Point3<f64>, i: usize| {
        let a: Vector3<f64> = state.joint_axes[i].normalize();
        let r = p - state.joint_origins[i];
        (r - a * a.dot(&r)).norm() <= 1e-9 * scale
    };
    let mut center_frame = 0;
    for j in 1..=dof {
        let fixed =
            (0..j).all(|i| chain.joints()[i].kind == JointKind::Revolute && on_axis(&origin(j), i));
        if fixed {
            center_frame = j;
        }
    }
    let travel = |j: &crate::kinematics::ChainJoint| match j.kind {
        JointKind::Revolute => 0.0,
        JointKind::Prismatic => j.limits.lower.abs().max(j.limits.upper.abs()),
    };
    let radius = chain.joints()[center_frame..]
        .iter()
        .map(|j| j.pre.translation.vector.norm() + j.post.translation.vector.norm() + travel(j))
        .sum::<f64>()
        + chain.tool().translation.vector.norm()
        + tool_length.abs();
    let c = origin(center_frame);
    ReachBound {
        center: [c.x, c.y, c.z],
        center_frame,
        radius,
    }
}

/// Where a probe was drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeKind {
    /// Farther than the reach bound plus the margin (and above the z cut).
    BeyondReach,
    /// Within the reach, below the z cut minus the margin.
    BelowFloor,
}

impl ProbeKind {
    pub fn describe(self) -> &'static str {
        match self {
            ProbeKind::BeyondReach => "beyond the reach",
            ProbeKind::BelowFloor => "below the z cut",
        }
    }
}

/// How probes are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProbeParams {
    /// Number of probes (split evenly between the kinds that exist).
    pub count: usize,
    pub seed: u64,
    /// Distance (m) from the reach sphere and from the z cut.
    pub margin: f64,
}

impl Default for ProbeParams {
    fn default() -> Self {
        ProbeParams {
            count: DEFAULT_PROBES,
            seed: 0,
            margin: DEFAULT_PROBE_MARGIN,
        }
    }
}

/// A random unit vector (rejection from the cube, so no extra distribution crate).
fn unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

/// Unreachable probe points for an arm with reach `bound` whose workspace is cut at
/// base-frame `min_z` (`None`: no cut, only beyond-reach probes). Errors on a count of
/// 0 or a margin that is negative or not finite.
pub fn unreachable_probes(
    bound: &ReachBound,
    min_z: Option<f64>,
    params: &ProbeParams,
) -> Result<Vec<([f64; 3], ProbeKind)>, ReportError> {
    if params.count == 0 {
        return Err(ReportError::Usage("--probes: expected at least 1".into()));
    }
    if !(params.margin.is_finite() && params.margin >= 0.0) {
        return Err(ReportError::Usage(format!(
            "--probe-margin: expected a finite distance >= 0 (m), got {}",
            params.margin
        )));
    }
    let c = Vector3::from(bound.center);
    let r = bound.radius;
    let m = params.margin;
    // The floor region: the reach ball below z_top, if there is any of it.
    let floor_top = min_z.map(|z| z - m).filter(|&top| top > c.z - r);
    // Beyond-reach probes above the cut: the shell must reach above it.
    let shell_out = r + m + PROBE_SHELL;
    let beyond_ok = min_z.is_none_or(|z| c.z + shell_out > z);
    let n_floor = match (floor_top, beyond_ok) {
        (Some(_), true) => params.count / 2,
        (Some(_), false) => params.count,
        (None, _) => 0,
    };
    let n_beyond = params.count - n_floor;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut out = Vec::with_capacity(params.count);
    let mut attempts = 0usize;
    while out.len() < n_beyond {
        attempts += 1;
        if attempts > 1000 * params.count.max(1000) {
            return Err(ReportError::Usage(
                "probes: cannot place beyond-reach probes above the z cut".into(),
            ));
        }
        let u: f64 = rng.random();
        let p = c + unit(&mut rng) * (r + m + u * PROBE_SHELL);
        if min_z.is_none_or(|z| p.z > z) {
            out.push(([p.x, p.y, p.z], ProbeKind::BeyondReach));
        }
    }
    if let Some(top) = floor_top {
        // Uniform in the ball below `top`: the height by rejection against the slice
        // area r^2 - (z - c_z)^2, then uniform in that disc.
        let lo = c.z - r;
        let top = top.min(c.z + r);
        let slice = |z: f64| (r * r - (z - c.z) * (z - c.z)).max(0.0);
        let max_slice = if top >= c.z { r * r } else { slice(top) };
        while out.len() < n_beyond + n_floor {
            let z = lo + rng.random::<f64>() * (top - lo);
            if rng.random::<f64>() * max_slice > slice(z) {
                continue;
            }
            let rho = slice(z).sqrt() * rng.random::<f64>().sqrt();
            let phi = rng.random::<f64>() * std::f64::consts::TAU;
            out.push((
                [c.x + rho * phi.cos(), c.y + rho * phi.sin(), z],
                ProbeKind::BelowFloor,
            ));
        }
    }
    Ok(out)
}

/// Counts of one group of points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Share {
    pub count: usize,
    /// Points on the expected side of the threshold (above for reachable points, below
    /// for probes).
    pub expected_side: usize,
    /// `expected_side / count` (NaN for no points).
    pub fraction: f64,
}

impl Share {
    fn new(count: usize, expected_side: usize) -> Self {
        Share {
            count,
            expected_side,
            fraction: expected_side as f64 / count as f64,
        }
    }
}

/// The probes of one kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProbeGroup {
    pub kind: ProbeKind,
    #[serde(flatten)]
    pub share: Share,
}

/// Metrics of a workspace model on held-out reachable points and unreachable probes.
#[derive(Debug, Clone, Serialize)]
pub struct WorkspaceEvaluation {
    pub n_components: usize,
    /// delta (linear pdf) and its log.
    pub threshold: f64,
    pub threshold_log_pdf: f64,
    /// Held-out reachable points with pdf >= delta.
    pub reachable_above: Share,
    /// Unreachable probes with pdf < delta, all kinds.
    pub unreachable_below: Share,
    /// The same per probe kind (the kinds that have probes).
    pub probes_by_kind: Vec<ProbeGroup>,
    pub reach: ReachBound,
    pub min_z: Option<f64>,
    pub probe_params: ProbeParams,
    pub seconds: f64,
    /// log pdf of the reachable points and of the probes, ascending (for plots).
    #[serde(skip)]
    pub log_pdf: [Vec<f64>; 2],
}

/// Evaluates `model` on reachable `points` (n x 3, base frame) and on probes drawn for
/// `robot` (with the dataset's `tool_length` and `min_z`). A reachable point outside
/// the reach bound means the points and the robot disagree, and is an error.
pub fn evaluate_workspace(
    model: &WorkspaceModel,
    points: ArrayView2<f64>,
    robot: &Robot,
    tool_length: f64,
    min_z: Option<f64>,
    probes: &ProbeParams,
    data: &Path,
) -> Result<WorkspaceEvaluation, ReportError> {
    let mismatch = |message: String| ReportError::Mismatch {
        path: data.to_path_buf(),
        message,
    };
    if model.dim() != 3 || points.ncols() != 3 {
        return Err(mismatch(format!(
            "the model is over {} coordinates and the points have {}: expected 3-D positions",
            model.dim(),
            points.ncols()
        )));
    }
    if points.nrows() == 0 {
        return Err(mismatch("no reachable points to evaluate".into()));
    }
    let start = Instant::now();
    let bound = reach_bound(robot, tool_length);
    let c = Vector3::from(bound.center);
    // Positions within rounding of the stretched arm are fine; beyond it is a mismatch.
    let slack = 1e-9 * (1.0 + bound.radius);
    if let Some((i, d)) = points
        .rows()
        .into_iter()
        .map(|p| (Vector3::new(p[0], p[1], p[2]) - c).norm())
        .enumerate()
        .find(|(_, d)| *d > bound.radius + slack)
    {
        return Err(mismatch(format!(
            "point {i} is {d:.4} m from the shoulder, beyond the reach bound {:.4} m of robot `{}`: the points are not of this robot",
            bound.radius, robot.name
        )));
    }
    let probe_points = unreachable_probes(&bound, min_z, probes)?;
    let eval = |x: &[f64]| -> Result<(f64, bool), ReportError> {
        let lp = model
            .log_pdf(x)
            .map_err(|e| mismatch(format!("point {x:?}: {e}")))?;
        // `is_feasible` compares the linear pdf: use the same test as the runtime.
        Ok((lp, lp.exp() >= model.threshold()))
    };
    let reach: Vec<(f64, bool)> = (0..points.nrows())
        .into_par_iter()
        .map(|i| eval(&[points[[i, 0]], points[[i, 1]], points[[i, 2]]]))
        .collect::<Result<_, _>>()?;
    let probe: Vec<(f64, bool)> = probe_points
        .par_iter()
        .map(|(p, _)| eval(p))
        .collect::<Result<_, _>>()?;
    let above = reach.iter().filter(|r| r.1).count();
    let below = probe.iter().filter(|r| !r.1).count();
    let mut by_kind = Vec::new();
    for kind in [ProbeKind::BeyondReach, ProbeKind::BelowFloor] {
        let (n, b) = probe_points
            .iter()
            .zip(&probe)
            .filter(|((_, k), _)| *k == kind)
            .fold((0, 0), |(n, b), (_, r)| (n + 1, b + !r.1 as usize));
        if n > 0 {
            by_kind.push(ProbeGroup {
                kind,
                share: Share::new(n, b),
            });
        }
    }
    let sorted = |v: &[(f64, bool)]| {
        let mut s: Vec<f64> = v.iter().map(|r| r.0).collect();
        s.sort_unstable_by(f64::total_cmp);
        s
    };
    Ok(WorkspaceEvaluation {
        n_components: model.gmm().n_components(),
        threshold: model.threshold(),
        threshold_log_pdf: model.threshold().ln(),
        reachable_above: Share::new(reach.len(), above),
        unreachable_below: Share::new(probe.len(), below),
        probes_by_kind: by_kind,
        reach: bound,
        min_z,
        probe_params: *probes,
        seconds: start.elapsed().as_secs_f64(),
        log_pdf: [sorted(&reach), sorted(&probe)],
    })
}

/// [`evaluate_workspace`] on a workspace dataset: its robot, tool and z cut come from
/// its `meta.json`.
pub fn evaluate_workspace_dataset(
    model: &WorkspaceModel,
    points: ArrayView2<f64>,
    meta: &WorkspaceMeta,
    probes: &ProbeParams,
    data: &Path,
) -> Result<WorkspaceEvaluation, ReportError> {
    // The robot file as the setup names it, relative to the setup: a URDF robot reads
    // its URDF (and its spheres sidecar) beside it.
    let robot_path = Path::new(&meta.setup.path)
        .parent()
        .map(|d| d.join(&meta.robot.path))
        .unwrap_or_else(|| Path::new(&meta.robot.path).to_path_buf());
    let robot =
        Robot::from_toml_str(&meta.robot.text, &robot_path).map_err(|e| ReportError::Mismatch {
            path: data.join("meta.json"),
            message: format!("robot: {e}"),
        })?;
    evaluate_workspace(
        model,
        points,
        &robot,
        meta.params.tool_length,
        meta.params.min_z,
        probes,
        data,
    )
}

/// Gates on the two errors of a workspace model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WorkspaceGates {
    pub min_reachable_above: Option<f64>,
    pub min_unreachable_below: Option<f64>,
}

impl Default for WorkspaceGates {
    /// The recommended gates ([`DEFAULT_MIN_REACHABLE_ABOVE`],
    /// [`DEFAULT_MIN_UNREACHABLE_BELOW`]).
    fn default() -> Self {
        WorkspaceGates {
            min_reachable_above: Some(DEFAULT_MIN_REACHABLE_ABOVE),
            min_unreachable_below: Some(DEFAULT_MIN_UNREACHABLE_BELOW),
        }
    }
}

impl WorkspaceGates {
    pub fn check(&self, e: &WorkspaceEvaluation) -> Verdict {
        let failures = [
            Verdict::rate_below(
                "reachable points above the threshold",
                e.reachable_above.fraction,
                self.min_reachable_above,
            ),
            Verdict::rate_below(
                "unreachable probes below the threshold",
                e.unreachable_below.fraction,
                self.min_unreachable_below,
            ),
        ];
        Verdict::from_failures(failures.into_iter().flatten().collect())
    }
}

fn share_cell(s: &Share) -> String {
    format!(
        "{:.4}% ({} of {})",
        100.0 * s.fraction,
        s.expected_side,
        s.count
    )
}

fn gate_cell(g: Option<f64>) -> String {
    g.map(|x| format!(">= {:.4}%", 100.0 * x))
        .unwrap_or_else(|| "-".into())
}

/// The workspace section: a table of the shares (per probe kind too), K, delta and the
/// reach bound, the verdict, and the log-pdf histogram `workspace-log-pdf.svg`.
pub fn workspace_section(
    model: &Path,
    data: &Path,
    e: &WorkspaceEvaluation,
    gates: &WorkspaceGates,
) -> Result<Section, PlotError> {
    let mut s = String::from("| metric | value | gate |\n|---|---|---|\n");
    s.push_str(&format!(
        "| held-out reachable points above the threshold | {} | {} |\n",
        share_cell(&e.reachable_above),
        gate_cell(gates.min_reachable_above)
    ));
    s.push_str(&format!(
        "| unreachable probes below the threshold | {} | {} |\n",
        share_cell(&e.unreachable_below),
        gate_cell(gates.min_unreachable_below)
    ));
    let c = e.reach.center;
    let m = e.probe_params.margin;
    for ProbeGroup { kind, share } in &e.probes_by_kind {
        let region = match kind {
            ProbeKind::BeyondReach => format!(
                "{:.3} to {:.3} m from the shoulder",
                e.reach.radius + m,
                e.reach.radius + m + PROBE_SHELL
            ),
            ProbeKind::BelowFloor => format!("z < {:.3} m", e.min_z.unwrap_or(f64::NAN) - m),
        };
        s.push_str(&format!(
            "| - {} ({region}) | {} | - |\n",
            kind.describe(),
            share_cell(share)
        ));
    }
    s.push_str(&format!("| components K | {} | - |\n", e.n_components));
    s.push_str(&format!(
        "| threshold delta | {:.4e} (log {:.4}) | - |\n",
        e.threshold, e.threshold_log_pdf
    ));
    s.push_str(&format!(
        "| reach bound | {:.4} m from ({:.4}, {:.4}, {:.4}) | - |\n",
        e.reach.radius, c[0], c[1], c[2]
    ));
    s.push_str(&format!(
        "| probes | {} (seed {}, margin {} m) | - |\n",
        e.probe_params.count, e.probe_params.seed, m
    ));
    let name = model
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let plot = plots::log_pdf_histogram(e, &format!("log pdf: {name}"))?;
    Ok(Section::new(
        format!(
            "Workspace GMM `{}` on `{}`",
            model.display(),
            data.display()
        ),
        gates.check(e),
        s,
    )
    .with_plot("workspace-log-pdf.svg", plot))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iiwa7() -> Robot {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        Robot::from_file(&root.join("kinematics/iiwa7.toml")).unwrap()
    }

    #[test]
    fn iiwa_reach_is_the_stretched_arm_from_the_shoulder() {
        let b = reach_bound(&iiwa7(), 0.0);
        assert_eq!(b.center_frame, 2);
        for (c, e) in b.center.iter().zip([0.0, 0.0, 0.34]) {
            assert!((c - e).abs() < 1e-12, "{:?}", b.center);
        }
        // d3 + d5 + d7 = 0.4 + 0.4 + 0.126, reached at q = 0.
        assert!((b.radius - 0.926).abs() < 1e-12, "{}", b.radius);
        assert!((reach_bound(&iiwa7(), 0.2).radius - 1.126).abs() < 1e-12);
    }

    #[test]
    fn reach_bound_holds_at_random_configurations() {
        let robot = iiwa7();
        let b = reach_bound(&robot, 0.05);
        let c = Vector3::from(b.center);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut state = ChainState::new(robot.dof());
        let mut max: f64 = 0.0;
        for _ in 0..2000 {
            let q: Vec<f64> = robot
                .joints()
                .iter()
                .map(|j| rng.random_range(j.limits.lower..=j.limits.upper))
                .collect();
            robot
                .chain()
                .forward(&IsometryMatrix3::identity(), &q, &mut state);
            let ee = state.end_effector * Point3::new(0.0, 0.0, 0.05);
            max = max.max((ee.coords - c).norm());
        }
        assert!(max <= b.radius + 1e-12, "{max} > {}", b.radius);
        assert!(max > 0.8 * b.radius, "the bound is loose: {max}");
    }

    #[test]
    fn probes_are_where_they_should_be_and_seeded() {
        let b = ReachBound {
            center: [0.1, -0.2, 0.34],
            center_frame: 2,
            radius: 0.9,
        };
        let params = ProbeParams {
            count: 2001,
            seed: 3,
            margin: 0.1,
        };
        let probes = unreachable_probes(&b, Some(0.17), &params).unwrap();
        assert_eq!(probes.len(), 2001);
        let c = Vector3::from(b.center);
        let (mut beyond, mut floor) = (0, 0);
        for (p, k) in &probes {
            let d = (Vector3::from(*p) - c).norm();
            match k {
                ProbeKind::BeyondReach => {
                    beyond += 1;
                    assert!((1.0 - 1e-12..=1.0 + PROBE_SHELL + 1e-12).contains(&d) && p[2] > 0.17);
                }
                ProbeKind::BelowFloor => {
                    floor += 1;
                    assert!(d <= 0.9 + 1e-12 && p[2] < 0.07);
                }
            }
        }
        assert_eq!((beyond, floor), (1001, 1000));
        assert_eq!(unreachable_probes(&b, Some(0.17), &params).unwrap(), probes);
        let other = ProbeParams { seed: 4, ..params };
        assert_ne!(unreachable_probes(&b, Some(0.17), &other).unwrap(), probes);
        // No cut: only beyond-reach probes; a cut below the ball: the same.
        for z in [None, Some(-0.7)] {
            let p = unreachable_probes(&b, z, &params).unwrap();
            assert!(p.iter().all(|(_, k)| *k == ProbeKind::BeyondReach));
        }
        assert!(unreachable_probes(&b, None, &ProbeParams { count: 0, ..params }).is_err());
    }
}
