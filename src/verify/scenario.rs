//! Scenarios: start configurations and end-effector targets. The paper's Fig. 14 case
//! and seeded random ones whose unconstrained motion collides — checked by running the
//! same controller without the Gamma constraint. Generation depends on the setup, the
//! parameters and the seed only (never on a boundary), so `--no-gamma` and every model
//! see the same scenarios.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::boundary::PairBoundary;
use super::controller::Controller;
use super::params::{GammaMode, VerifyParams};
use super::sim::{simulate, surface_distance, RunMetrics};
use super::VerifyError;
use crate::kinematics::{Arm, ArmState, Setup};
use crate::sca::axis_span;

/// Where a scenario comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioKind {
    Fig14,
    Random,
    /// From a `--targets` file (`targets`): start and targets as given.
    Targets,
}

/// A start configuration and a target per arm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    pub name: String,
    pub kind: ScenarioKind,
    /// Stacked joint angles of every arm (setup order), rad.
    pub start: Vec<f64>,
    /// End-effector target of every arm, world frame, m.
    pub targets: Vec<[f64; 3]>,
    /// Random draws it took to find a colliding scenario (1 for Fig. 14).
    pub draws: usize,
    /// Draws that passed the pre-filters and were simulated unconstrained at 500 Hz.
    pub simulated: usize,
    /// The configuration whose end effectors are the targets, when there is one: every
    /// inter-arm sphere pair at least `goal_clearance` apart there, so the targets are
    /// reachable without collision.
    pub goal: Option<Vec<f64>>,
}

/// The paper's Fig. 14 targets: both end effectors to (0, -0.6, 0.55) m in the world
/// frame (the base of the arm at the origin), the point half-way between the bases of
/// the default setup, so the straight-line motions must collide.
pub const FIG14_TARGET: [f64; 3] = [0.0, -0.6, 0.55];

/// Start configurations of the Fig. 14 case, deg. The paper shows them only in a
/// picture: here both arms bend forward in their x-z plane, end effectors 0.75 m in
/// front of their bases (x > 0) and 1.3 m apart, inside the SCA grid's span and the
/// end-effector filters of the default setup.
pub const FIG14_START_DEG: [[f64; 7]; 2] = [
    [0.0, -40.0, 0.0, 70.0, 0.0, 0.0, 0.0],
    [0.0, -40.0, 0.0, 70.0, 0.0, 0.0, 0.0],
];

/// Start configuration of every arm in the Fig. 14 case of three or more arms, deg: the
/// upper arm tilted 20 deg back, the elbow at 90 deg, so the end effector is 0.39 m in
/// front of the base at 0.69 m height. For arms facing a common centre (tri-iiwa.toml:
/// bases 0.751 m from it) the end effectors start 0.62 m apart and the spheres 0.18 m
/// apart surface to surface.
pub const FIG14_RING_START_DEG: [f64; 7] = [0.0, 20.0, 0.0, 90.0, 0.0, 0.0, 0.0];

/// The Fig. 14 case of a setup of 7-joint arms. Two arms: the paper's (both end effectors
/// to [`FIG14_TARGET`] from [`FIG14_START_DEG`]). Three or more: the same idea for a
/// shared cell, every end effector to one point, the centroid of the bases at the Fig. 14
/// target's height, from [`FIG14_RING_START_DEG`]; the targets coincide, so the arms
/// cannot all reach them and every pair's boundary is needed at once.
pub fn fig14(setup: &Setup) -> Result<Scenario, VerifyError> {
    if setup.arms.len() < 2 || setup.arms.iter().any(|a| a.arm.dof() != 7) {
        return Err(VerifyError::Params(format!(
            "fig14: needs a setup of two or more 7-joint arms, {} has {} arms",
            setup.name,
            setup.arms.len()
        )));
    }
    let (start, targets): (Vec<f64>, Vec<[f64; 3]>) = if setup.arms.len() == 2 {
        (
            FIG14_START_DEG
                .iter()
                .flatten()
                .map(|d| d.to_radians())
                .collect(),
            vec![FIG14_TARGET; 2],
        )
    } else {
        let n = setup.arms.len() as f64;
        let mut centre = [0.0, 0.0, FIG14_TARGET[2]];
        for arm in &setup.arms {
            let base = arm.arm.base.translation.vector;
            centre[0] += base.x / n;
            centre[1] += base.y / n;
        }
        (
            setup
                .arms
                .iter()
                .flat_map(|_| FIG14_RING_START_DEG.map(f64::to_radians))
                .collect(),
            vec![centre; setup.arms.len()],
        )
    };
    Ok(Scenario {
        name: "fig14".into(),
        kind: ScenarioKind::Fig14,
        start,
        targets,
        draws: 1,
        simulated: 1,
        goal: None,
    })
}

/// Per-joint intervals random configurations are drawn from: the joint's SCA grid span
/// (the region the boundary was trained on) within the conservative limits.
fn spans<B: PairBoundary>(setup: &Setup, ctrl: &Controller<B>) -> Vec<(f64, f64)> {
    let (lower, upper) = ctrl.limits();
    let mut out = Vec::with_capacity(lower.len());
    for arm in &setup.arms {
        for axis in &arm.grid {
            let k = out.len();
            let (lo, hi) = axis_span(axis);
            out.push((lo.max(lower[k]), hi.min(upper[k]).max(lo.max(lower[k]))));
        }
    }
    out
}

/// Kinematic states for drawing configurations without running the controller.
struct Drawer<'a> {
    setup: &'a Setup,
    arms: Vec<Arm>,
    offsets: Vec<usize>,
    spans: Vec<(f64, f64)>,
    states: Vec<ArmState>,
}

impl<'a> Drawer<'a> {
    fn new<B: PairBoundary>(setup: &'a Setup, ctrl: &Controller<B>) -> Self {
        let arms: Vec<Arm> = setup.arms.iter().map(|a| a.arm.clone()).collect();
        let mut offsets = Vec::with_capacity(arms.len());
        let mut n = 0;
        for a in &arms {
            offsets.push(n);
            n += a.dof();
        }
        Drawer {
            spans: spans(setup, ctrl),
            states: arms.iter().map(|a| a.new_state()).collect(),
            arms,
            offsets,
            setup,
        }
    }

    /// A stacked configuration whose end effectors all pass the setup's filters and
    /// whose spheres keep `clearance` (surface distance) between arms; `None` after
    /// 1000 tries. The states keep its kinematics.
    fn draw(&mut self, clearance: f64, rng: &mut ChaCha8Rng, q: &mut [f64]) -> Option<()> {
        'draw: for _ in 0..1000 {
            for (v, (lo, hi)) in q.iter_mut().zip(&self.spans) {
                *v = if lo < hi {
                    rng.random_range(*lo..=*hi)
                } else {
                    *lo
                };
            }
            for (k, arm) in self.arms.iter().enumerate() {
                let off = self.offsets[k];
                arm.forward(&q[off..off + arm.dof()], &mut self.states[k]);
                if !self.setup.arms[k].accepts(&self.states[k].end_effector()) {
                    continue 'draw;
                }
            }
            if surface_distance(&self.arms, &self.setup.pairs, &self.states) >= clearance {
                return Some(());
            }
        }
        None
    }

    fn end_effectors(&self) -> Vec<Vector3<f64>> {
        self.states
            .iter()
            .map(|s| s.end_effector().coords)
            .collect()
    }

    fn points(&self) -> Vec<Vec<Vector3<f64>>> {
        self.states
            .iter()
            .map(|s| s.points.iter().map(|p| p.coords).collect())
            .collect()
    }
}

/// The cheap pre-filter of random draws: would an end effector, moving along the path
/// the DS prescribes (straight, saturated), come within `ENCOUNTER` of the other arm's
/// end effector at the same time, or of one of its spheres at its start or goal pose?
/// Only draws that pass are simulated; the simulation decides.
fn encounter(
    pairs: &[(usize, usize)],
    start_ee: &[Vector3<f64>],
    targets: &[Vector3<f64>],
    spheres: [&[Vec<Vector3<f64>>]; 2],
    params: &VerifyParams,
) -> bool {
    // Centre distance: two 0.1 m spheres plus 0.1 m.
    const ENCOUNTER: f64 = 0.3;
    let step = 0.01;
    let mut x: Vec<Vector3<f64>> = start_ee.to_vec();
    let mut t = 0.0;
    while t <= params.duration {
        for &(i, j) in pairs {
            if (x[i] - x[j]).norm() < ENCOUNTER {
                return true;
            }
            for (a, b) in [(i, j), (j, i)] {
                for pose in spheres {
                    if pose[b].iter().any(|c| (x[a] - c).norm() < ENCOUNTER) {
                        return true;
                    }
                }
            }
        }
        let mut moving = false;
        for (xk, tk) in x.iter_mut().zip(targets) {
            let mut v = (tk - *xk) * params.ds_gain;
            let speed = v.norm();
            if speed > params.max_speed {
                v *= params.max_speed / speed;
            }
            moving |= speed > 1e-4;
            *xk += v * step;
        }
        if !moving {
            break;
        }
        t += step;
    }
    false
}

/// A random scenario with index `index`: stream `index` of ChaCha8 seeded with `seed`.
/// Draws a start and a goal configuration (end effectors inside the filters, spheres
/// apart), takes the goal's end effectors as targets, and keeps the draw when the
/// unconstrained run collides. Returns the scenario and that unconstrained run.
pub fn random_scenario<B: PairBoundary>(
    setup: &Setup,
    ctrl: &mut Controller<B>,
    params: &VerifyParams,
    index: usize,
) -> Result<(Scenario, RunMetrics), VerifyError> {
    let mode = ctrl.mode();
    ctrl.set_mode(GammaMode::Off);
    let result = draw_scenario(setup, ctrl, params, index);
    ctrl.set_mode(mode);
    result
}

/// The coarse pre-check of a draw runs at this multiple of the control period...
const COARSE_FACTOR: f64 = 10.0;
/// ...and passes a draw to the fine run when it comes this close to contact, m.
const COARSE_MARGIN: f64 = 0.05;

fn draw_scenario<B: PairBoundary>(
    setup: &Setup,
    ctrl: &mut Controller<B>,
    params: &VerifyParams,
    index: usize,
) -> Result<(Scenario, RunMetrics), VerifyError> {
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    rng.set_stream(index as u64);
    let mut drawer = Drawer::new(setup, ctrl);
    let dof = ctrl.dof();
    let (mut start, mut goal) = (vec![0.0; dof], vec![0.0; dof]);
    let no_config = |what: &str, clearance: f64| {
        VerifyError::Generation(format!(
            "random scenario {index}: no {what} configuration with every end effector inside \
             the setup's filters and {clearance} m between the arms' spheres in 1000 draws"
        ))
    };
    let mut simulated = 0;
    let coarse = VerifyParams {
        dt: params.dt * COARSE_FACTOR,
        ..*params
    };
    for draw in 1..=params.max_draws {
        drawer
            .draw(params.start_clearance, &mut rng, &mut start)
            .ok_or_else(|| no_config("start", params.start_clearance))?;
        let (start_ee, start_points) = (drawer.end_effectors(), drawer.points());
        drawer
            .draw(params.goal_clearance, &mut rng, &mut goal)
            .ok_or_else(|| no_config("goal", params.goal_clearance))?;
        let (targets, goal_points) = (drawer.end_effectors(), drawer.points());
        if !encounter(
            &setup.pairs,
            &start_ee,
            &targets,
            [&start_points, &goal_points],
            params,
        ) {
            continue;
        }
        let targets: Vec<[f64; 3]> = targets.iter().map(|t| [t.x, t.y, t.z]).collect();
        // A coarse run (10 x the period) first: it costs a tenth, and only a draw that
        // comes within COARSE_MARGIN of contact can collide in the fine run.
        if simulate(ctrl, &start, &targets, &coarse, false, None)?.min_distance >= COARSE_MARGIN {
            continue;
        }
        simulated += 1;
        let run = simulate(ctrl, &start, &targets, params, false, None)?;
        if run.collided {
            let scenario = Scenario {
                name: format!("random-{index:04}"),
                kind: ScenarioKind::Random,
                start,
                targets,
                draws: draw,
                simulated,
                goal: Some(goal),
            };
            return Ok((scenario, run));
        }
    }
    Err(VerifyError::Generation(format!(
        "random scenario {index}: no draw in {} made the unconstrained motion collide",
        params.max_draws
    )))
}
