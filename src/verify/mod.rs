//! Closed-loop verification of a self-collision boundary (`tandem verify sca`): both
//! arms are simulated at 500 Hz under the QP of paper 001 eq. (17) (docs/CONCEPTS.md)
//! with a perfect low-level tracker, on scenarios whose unconstrained motion collides,
//! and every cycle is measured against the true sphere geometry.
//!
//! # Gamma and eq. (17d)
//!
//! The paper's Gamma *is* tandem's Gamma: eq. (24) defines it as the SVM decision value
//! `sum_n alpha_n y_n k(f(q), f(q_n)) + b`, exactly what [`crate::model::RbfBoundary`]
//! evaluates, and the authors' QP (QP_IK_solver, `params.b = lambda log(Gamma - 1)` with
//! `Gamma = calculateGamma(f(q))` of SVMGrad) feeds that value to the constraint without
//! an offset. The sign convention is the same (`sgn Gamma` is the class, > 0 free). What
//! differs is only which level is called the boundary: eq. (16) and Fig. 4 put it at
//! `Gamma = 1`, the SVM margin of the +1 class — where the dataset's "boundary" pairs
//! (closest centres 0.30–0.33 m) sit — not at the decision surface `Gamma = 0`. So the
//! row is used as written, `-dGamma/dq . qdot <= lambda log(Gamma - 1)`, i.e.
//! `dGamma/dt >= -lambda log(Gamma - 1)`. That is a control-barrier condition on
//! `h = Gamma - 2` (`dh/dt >= -lambda log(1 + h)`, class-K in h): with continuous time
//! Gamma never falls below 2 once above it, and between 1 and 2 the row demands that
//! Gamma grow ("when it is less than 2 the robots are moved away", Fig. 14's text). The
//! paper's own reading therefore carries a safety margin of two SVM margins over the
//! decision surface; [`VerifyParams::barrier`] (default 1, the paper) moves the
//! singular level, e.g. `barrier = 0` reads eq. (16) as `Gamma_paper = Gamma + 1` and
//! holds Gamma >= 1 only. Below `barrier + gamma_floor` the logarithm is held at
//! `log(gamma_floor)` (the paper's "large negative number"; the authors used
//! `log(0.2)` below 1.2). `lambda` (`gamma_gain`, default 10 as in QP_IK_solver) sets
//! how fast Gamma may fall far from the boundary: with the paper's `lambda = 1` an arm
//! would need seconds to come within reach of another.
//!
//! The gradient is the true `dGamma/dq` (not normalised per arm as the authors' code
//! did), so the row is the first-order change of Gamma and the barrier argument holds
//! in Gamma's own units.
//!
//! # The QP
//!
//! Variables: every arm's joint velocities, stacked in setup order, plus one slack per
//! arm pair. Objective:
//! `1/2 w |qdot|^2 + 1/2 rho sum_arms |J_a qdot_a - xi_dot_a|^2 + sum_p (kappa s_p + 1/2 s_p^2)`
//! (`joint_weight` w = 1, `tracking_weight` rho = 1e3, `slack_weight` kappa = 1e4):
//! tracking is soft — the paper gives the kinematic and collision rows "a higher
//! penalty" than tracking (17b) — which keeps the QP feasible when the arms are blocked
//! and, with `w / rho = 1e-3`, acts as damped least squares near singularities. The
//! Gamma row `dGamma/dq . qdot + s >= -lambda log(Gamma - 1)`, `s >= 0` carries an exact
//! (linear) penalty: the slack is 0 whenever the row can be met inside the velocity
//! bounds (its multiplier, the tracking cost it blocks, stays far below kappa), and when
//! it cannot, the QP pushes Gamma up as fast as the joints allow instead of failing;
//! the unit quadratic term only keeps the Hessian positive definite. Joint bounds are
//! eq. (18): `max(mu (q- - q), -qdot_max) <= qdot <= min(mu (q+ - q), qdot_max)` with
//! the robot's limits shrunk by `limit_margin` (5 deg) as the conservative `q-, q+`,
//! `mu = limit_gain = 10/s` (`mu dt <= 1` is checked: the limit is then never crossed
//! in discrete time), and the robot file's velocity limits. Desired end-effector
//! velocities come from a linear DS per arm, `xi_dot = -A (x - x*)`, `A = 2 I /s`,
//! saturated at 0.5 m/s: straight lines towards the targets. Position only: the
//! orientation is left to the redundancy. Solved every cycle by [`qp::DenseQp`]
//! (Goldfarb–Idnani), tested against Clarabel.
//!
//! # Scenarios, runs, verdict
//!
//! - Fig. 14: targets (0, -0.6, 0.55) m for both arms ([`scenario::FIG14_TARGET`]),
//!   from fixed start poses; the targets coincide, so they cannot both be reached. On
//!   three or more arms every end effector goes to the centroid of the bases at the same
//!   height ([`scenario::fig14`]), all arms at once.
//! - `N` random scenarios, each from its own ChaCha8 stream of the seed: a start and a
//!   goal configuration drawn within the SCA grid's joint spans (the region the boundary
//!   was trained on) inside the conservative limits, end effectors inside the setup's
//!   filters, arms at least `start_clearance` (0.25 m) / `goal_clearance` (0.2 m) apart
//!   surface to surface; targets are the goal's end effectors. A draw is kept only when
//!   the same controller without the Gamma row makes two spheres overlap.
//! - A scenario's targets are *reachable without collision* when they are the end
//!   effectors of a configuration with `goal_clearance` between the arms: every random
//!   scenario, not Fig. 14. The controller need not end in that configuration (its
//!   redundancy resolution picks its own), so "reached" is measured, not implied.
//! - Each scenario then runs with the constraint ([`GammaMode::Constrain`]), or with
//!   Gamma only monitored for `--no-gamma` ([`GammaMode::Monitor`]), for at most 10 s,
//!   stopping once every joint has been still (< 1e-3 rad/s) for 0.2 s.
//! - A scenario **fails** when, at any cycle, two spheres of different arms overlap
//!   (centre distance below the sum of radii). Targets are reached when every end
//!   effector ends within 1 cm.
//!
//! Random draws are cheap to reject and rarely collide (about one in a thousand), so
//! two pre-filters run before the 500 Hz check: the DS paths of the end effectors must
//! come within 0.3 m of each other or of the other arm's spheres, and a run at ten
//! times the period must come within 5 cm of contact. The 500 Hz run decides.
//!
//! Scenarios run in parallel (rayon); each is sequential and seeded by its index, so
//! results do not depend on the thread count. Cycle times of [`Controller::step`] (FK,
//! Jacobians, Gamma and gradient, QP; wall and thread CPU time) are the only
//! non-deterministic output.

pub mod boundary;
pub mod controller;
pub mod mesh;
pub mod params;
pub mod qp;
pub mod scenario;
pub mod sim;
pub mod targets;

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

pub use boundary::{DistanceBoundary, PairBoundary};
pub use controller::{Controller, CycleInfo};
pub use params::{GammaMode, VerifyParams};
pub use qp::{DenseQp, QpError, QpStats};
pub use scenario::{fig14, random_scenario, Scenario, ScenarioKind, FIG14_START_DEG, FIG14_TARGET};
pub use sim::{
    min_surface_distance, simulate, surface_distance, thread_cpu_seconds, CycleTimes, RunMetrics,
    Trace,
};
pub use targets::{parse_targets, read_targets};

use crate::kinematics::Setup;
use crate::model::ValidationError;
use crate::sca::Truth;
pub use mesh::{MeshJudge, MeshRunMetrics};

/// Everything that can go wrong in a verification run. One line each.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// Parameters or inputs that do not fit together (names the field).
    #[error("{0}")]
    Params(String),
    /// A boundary rejected its input.
    #[error("boundary: {0}")]
    Boundary(#[from] ValidationError),
    #[error(transparent)]
    Qp(#[from] QpError),
    /// Scenario generation found no suitable draw.
    #[error("{0}")]
    Generation(String),
    /// A `--targets` file that does not read or follow its format (line 0: the file).
    #[error("{}{}: {message}", path.display(), if *line > 0 { format!(":{line}") } else { String::new() })]
    TargetsFile {
        path: std::path::PathBuf,
        line: usize,
        message: String,
    },
}

/// One scenario's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    pub scenario: Scenario,
    /// The same scenario without the Gamma row (how the scenario was chosen).
    pub unconstrained: RunMetrics,
    /// The targets are reachable without collision: they are the end effectors of a
    /// configuration with `goal_clearance` between the arms (every random scenario; not
    /// Fig. 14, whose targets coincide).
    pub reachable: bool,
    /// The verified run (with the constraint, or monitored only for `--no-gamma`).
    pub run: RunMetrics,
    /// Two spheres overlapped in the verified run (under mesh truth: the collision
    /// geometry came within the safety distance).
    pub failed: bool,
}

impl ScenarioResult {
    /// The arm pair (index into the setup's pairs) that made the run fail.
    pub fn failed_pair(&self) -> Option<usize> {
        match &self.run.mesh {
            Some(m) => m.contact.then_some(m.pair),
            None => self.run.first_contact_pair,
        }
    }
}

/// The verdict over all scenarios.
#[derive(Debug, Clone, Serialize)]
pub struct VerifySummary {
    pub gamma_constraint: bool,
    /// What failure means: spheres overlapping, or the collision geometry within the
    /// safety distance.
    pub truth: Truth,
    /// Under mesh truth: the smallest collision-geometry distance of any scenario (m),
    /// and which.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_min_distance: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_worst: Option<String>,
    /// Cases left out, with the reason (a Fig. 14 case that does not apply to the setup).
    pub excluded: Vec<String>,
    pub scenarios: usize,
    pub failures: usize,
    pub failed: Vec<String>,
    /// Failed scenarios by the arm pair whose spheres overlapped first, in the setup's
    /// pair order (`first-second`, count).
    pub failures_by_pair: Vec<(String, usize)>,
    /// Scenarios whose unconstrained motion collided (all of them, by construction).
    pub unconstrained_collisions: usize,
    pub reachable: usize,
    /// Reachable scenarios whose targets were reached.
    pub reached: usize,
    /// All scenarios whose targets were reached.
    pub reached_total: usize,
    /// Smallest surface distance of any scenario, and which.
    pub min_distance: f64,
    pub worst: String,
    pub min_gamma: Option<f64>,
    /// Scenarios in which a Gamma row needed its slack.
    pub slack_scenarios: usize,
    pub cycles: u64,
    pub mean_cycle_seconds: f64,
    pub max_cycle_seconds: f64,
    /// Mean thread CPU time of a cycle, where the platform measures it.
    pub mean_cycle_cpu_seconds: Option<f64>,
    /// Wall time of the whole run, generation included.
    pub wall_seconds: f64,
}

/// A whole verification run.
#[derive(Debug, Clone, Serialize)]
pub struct VerifyRun {
    pub params: VerifyParams,
    pub summary: VerifySummary,
    pub results: Vec<ScenarioResult>,
}

impl VerifyRun {
    /// Indices of the scenarios by increasing minimum distance (worst first), ties by
    /// minimum Gamma then index.
    pub fn worst(&self, k: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.results.len()).collect();
        order.sort_by(|&a, &b| {
            let (ra, rb) = (&self.results[a].run, &self.results[b].run);
            ra.min_distance
                .total_cmp(&rb.min_distance)
                .then(
                    ra.min_gamma
                        .unwrap_or(f64::INFINITY)
                        .total_cmp(&rb.min_gamma.unwrap_or(f64::INFINITY)),
                )
                .then(a.cmp(&b))
        });
        order.truncate(k);
        order
    }

    /// The rows a report shows: the `worst` scenarios, then every scenario of one's own
    /// (`--targets`) not among them, so that each is reported by name.
    pub fn shown(&self, worst: &[usize]) -> Vec<usize> {
        let mut rows = worst.to_vec();
        rows.extend((0..self.results.len()).filter(|k| {
            self.results[*k].scenario.kind == ScenarioKind::Targets && !worst.contains(k)
        }));
        rows
    }

    /// Scenarios of each kind: Fig. 14, one's own, random.
    pub fn kind_counts(&self) -> [usize; 3] {
        let count = |kind| {
            self.results
                .iter()
                .filter(|r| r.scenario.kind == kind)
                .count()
        };
        [
            count(ScenarioKind::Fig14),
            count(ScenarioKind::Targets),
            count(ScenarioKind::Random),
        ]
    }
}

/// Runs the Fig. 14 case (when `params.fig14`), the scenarios of one's own `given`
/// (a `--targets` file's) and `params.scenarios` random scenarios on `setup`, with
/// `boundaries[k]` for `setup.pairs[k]`. With `mesh`, a scenario fails when the arms'
/// collision geometry comes within the safety distance (not when spheres overlap).
/// `progress(done, total)` counts scenarios and may be called from several threads.
pub fn verify_sca<B>(
    setup: &Setup,
    boundaries: &[B],
    params: &VerifyParams,
    given: &[Scenario],
    mesh: Option<&MeshJudge>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<VerifyRun, VerifyError>
where
    B: PairBoundary + Clone + Send + Sync,
{
    let started = Instant::now();
    params.check_with(given.len())?;
    let template = Controller::new(setup, boundaries.to_vec(), params)?;
    // The fixed cases first (Fig. 14, then the file's), each run as it stands.
    let mut fixed: Vec<Scenario> = Vec::with_capacity(given.len() + 1);
    if params.fig14 {
        fixed.push(fig14(setup)?);
    }
    fixed.extend(given.iter().cloned());
    let total = params.scenarios + fixed.len();
    let done = AtomicU64::new(0);
    progress(0, total as u64);
    let results: Vec<Result<ScenarioResult, VerifyError>> = (0..total)
        .into_par_iter()
        .map_init(
            || template.clone(),
            |ctrl, item| {
                let (scenario, unconstrained) = match fixed.get(item) {
                    Some(f) => {
                        ctrl.set_mode(GammaMode::Off);
                        let run = simulate(ctrl, &f.start, &f.targets, params, false, None);
                        (f.clone(), run?)
                    }
                    None => random_scenario(setup, ctrl, params, item - fixed.len())?,
                };
                ctrl.set_mode(params.mode());
                let run = simulate(ctrl, &scenario.start, &scenario.targets, params, true, mesh)?;
                let reachable = scenario.goal.is_some();
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                progress(n, total as u64);
                // Under mesh truth the meshes decide; spheres may overlap where the
                // geometry they stand for does not.
                let failed = match &run.mesh {
                    Some(m) => m.contact,
                    None => run.collided,
                };
                Ok(ScenarioResult {
                    failed,
                    scenario,
                    unconstrained,
                    reachable,
                    run,
                })
            },
        )
        .collect();
    let results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    // The Fig. 14 start and targets are the default placement's: on another cell whose
    // arms do not collide when driven there unconstrained, the case tests nothing, and
    // counting it would pad the scenarios (random ones are drawn to collide).
    let mut excluded = Vec::new();
    let results: Vec<ScenarioResult> = results
        .into_iter()
        .filter(|r| {
            let applies = r.scenario.kind != ScenarioKind::Fig14 || r.unconstrained.collided;
            if !applies {
                excluded.push(format!(
                    "{}: its unconstrained motion does not collide on {} (the case belongs to the default placement); left out",
                    r.scenario.name, setup.name
                ));
            }
            applies
        })
        .collect();
    let mut times = CycleTimes::default();
    for r in &results {
        times.merge(&r.run.cycle_times);
    }
    let worst = results
        .iter()
        .min_by(|a, b| a.run.min_distance.total_cmp(&b.run.min_distance));
    let mesh_worst = results
        .iter()
        .filter_map(|r| {
            r.run
                .mesh
                .as_ref()
                .map(|m| (m.min_distance, &r.scenario.name))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let summary = VerifySummary {
        gamma_constraint: params.gamma_constraint,
        truth: if mesh.is_some() {
            Truth::Mesh
        } else {
            Truth::Spheres
        },
        mesh_min_distance: mesh_worst.map(|w| w.0),
        mesh_worst: mesh_worst.map(|w| w.1.clone()),
        scenarios: results.len(),
        failures: results.iter().filter(|r| r.failed).count(),
        failed: results
            .iter()
            .filter(|r| r.failed)
            .map(|r| r.scenario.name.clone())
            .collect(),
        failures_by_pair: setup
            .pairs
            .iter()
            .enumerate()
            .map(|(k, &(i, j))| {
                let name = format!("{}-{}", setup.arms[i].arm.name, setup.arms[j].arm.name);
                let count = results
                    .iter()
                    .filter(|r| r.failed && r.failed_pair() == Some(k))
                    .count();
                (name, count)
            })
            .collect(),
        unconstrained_collisions: results.iter().filter(|r| r.unconstrained.collided).count(),
        reachable: results.iter().filter(|r| r.reachable).count(),
        reached: results
            .iter()
            .filter(|r| r.reachable && r.run.reached)
            .count(),
        reached_total: results.iter().filter(|r| r.run.reached).count(),
        min_distance: worst.map_or(f64::INFINITY, |r| r.run.min_distance),
        worst: worst.map(|r| r.scenario.name.clone()).unwrap_or_default(),
        min_gamma: results
            .iter()
            .filter_map(|r| r.run.min_gamma)
            .reduce(f64::min),
        slack_scenarios: results.iter().filter(|r| r.run.slack_cycles > 0).count(),
        cycles: times.cycles,
        mean_cycle_seconds: times.mean_seconds(),
        max_cycle_seconds: times.max_seconds,
        mean_cycle_cpu_seconds: times.mean_cpu_seconds(),
        wall_seconds: started.elapsed().as_secs_f64(),
        excluded,
    };
    Ok(VerifyRun {
        params: *params,
        summary,
        results,
    })
}
