//! The closed loop: a perfect low-level tracker integrates the controller's joint
//! velocities (`q += dt qdot`) at 500 Hz, and every cycle's configuration is measured —
//! the smallest surface distance between two inter-arm spheres, Gamma, the end-effector
//! errors, the controller's cycle time.

use std::time::Instant;

use serde::Serialize;

use super::mesh::{MeshJudge, MeshRunMetrics};

use super::boundary::PairBoundary;
use super::controller::Controller;
use super::params::{GammaMode, VerifyParams};
use super::VerifyError;
use crate::kinematics::{Arm, ArmState};

/// Distance and Gamma over one run, sampled every `trace_every` cycles.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trace {
    /// Simulated time, s.
    pub t: Vec<f64>,
    /// Smallest inter-arm sphere surface distance at each sample, m (negative: overlap).
    pub distance: Vec<f64>,
    /// Smallest Gamma over the arm pairs at each sample (NaN when not evaluated).
    pub gamma: Vec<f64>,
}

/// Time of the controller step (FK, Jacobians, Gamma and gradient, QP) over a run: wall
/// time, and the thread's CPU time where the platform has it (Linux), which waiting
/// for a core on a loaded machine does not inflate. Not part of the deterministic
/// results.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CycleTimes {
    pub cycles: u64,
    pub total_seconds: f64,
    pub max_seconds: f64,
    pub cpu_seconds: Option<f64>,
}

impl CycleTimes {
    pub fn mean_seconds(&self) -> f64 {
        self.total_seconds / self.cycles.max(1) as f64
    }

    pub fn mean_cpu_seconds(&self) -> Option<f64> {
        self.cpu_seconds.map(|c| c / self.cycles.max(1) as f64)
    }

    pub fn merge(&mut self, other: &CycleTimes) {
        self.cpu_seconds = match (self.cycles, self.cpu_seconds, other.cpu_seconds) {
            (0, _, c) => c,
            (_, Some(a), Some(b)) => Some(a + b),
            _ => None,
        };
        self.cycles += other.cycles;
        self.total_seconds += other.total_seconds;
        self.max_seconds = self.max_seconds.max(other.max_seconds);
    }
}

/// CPU time of the calling thread, s (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`), where
/// available.
pub fn thread_cpu_seconds() -> Option<f64> {
    #[cfg(all(target_os = "linux", target_pointer_width = "64"))]
    {
        #[repr(C)]
        struct Timespec {
            tv_sec: i64,
            tv_nsec: i64,
        }
        extern "C" {
            fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
        }
        const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
        let mut ts = Timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
        let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        (rc == 0).then_some(ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64)
    }
    #[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
    None
}

/// What one run measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Smallest surface distance between two spheres of different arms, m.
    pub min_distance: f64,
    pub min_distance_time: f64,
    /// Smallest Gamma over pairs and cycles (`None` when Gamma was not evaluated).
    pub min_gamma: Option<f64>,
    pub min_gamma_time: Option<f64>,
    /// Some sphere pair overlapped (centre distance below the sum of radii).
    pub collided: bool,
    pub first_contact_time: Option<f64>,
    /// The arm pair (index into the setup's pairs) whose spheres overlapped first.
    pub first_contact_pair: Option<usize>,
    /// Distance of each end effector from its target at the end, m.
    pub final_errors: Vec<f64>,
    /// Surface distance at the end, m.
    pub final_distance: f64,
    /// Every end effector ended within the reach tolerance.
    pub reached: bool,
    /// Cycles run (the run stops early once the arms have settled).
    pub cycles: usize,
    pub simulated_seconds: f64,
    /// Cycles in which a Gamma row needed its slack, and the largest slack.
    pub slack_cycles: usize,
    pub max_slack: f64,
    pub max_qp_iterations: usize,
    /// The collision geometry's closest approach (`--truth mesh`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<MeshRunMetrics>,
    #[serde(skip)]
    pub trace: Trace,
    pub cycle_times: CycleTimes,
}

impl RunMetrics {
    /// The largest final end-effector error.
    pub fn max_final_error(&self) -> f64 {
        self.final_errors.iter().fold(0.0, |m, &e| m.max(e))
    }
}

/// Smallest surface distance between spheres of different arms over the controller's
/// arm pairs, at its last step's kinematic states.
pub fn min_surface_distance<B: PairBoundary>(ctrl: &Controller<B>) -> f64 {
    surface_distance(ctrl.arms(), ctrl.pairs(), ctrl.states())
}

/// Smallest surface distance (centre distance minus both radii) between spheres of
/// different arms over `pairs`, at the given kinematic states (negative: overlap).
pub fn surface_distance(arms: &[Arm], pairs: &[(usize, usize)], states: &[ArmState]) -> f64 {
    closest_pair(arms, pairs, states).1
}

/// The index into `pairs` of the pair whose spheres come closest, and that surface
/// distance (the first pair on ties; `(0, inf)` without pairs).
pub fn closest_pair(arms: &[Arm], pairs: &[(usize, usize)], states: &[ArmState]) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let (pi, pj) = (arms[i].robot.points(), arms[j].robot.points());
        for (ca, a) in states[i].points.iter().zip(pi) {
            for (cb, b) in states[j].points.iter().zip(pj) {
                let d = (ca - cb).norm() - a.radius - b.radius;
                if d < best.1 {
                    best = (k, d);
                }
            }
        }
    }
    best
}

/// Runs the loop from the stacked configuration `start` towards `targets` (one per arm,
/// world frame) for at most `params.duration`, or until every joint has been still for
/// `params.settle_time`. With `mesh`, every cycle is also judged by the arms' collision
/// geometry.
pub fn simulate<B: PairBoundary>(
    ctrl: &mut Controller<B>,
    start: &[f64],
    targets: &[[f64; 3]],
    params: &VerifyParams,
    record_trace: bool,
    mesh: Option<&MeshJudge>,
) -> Result<RunMetrics, VerifyError> {
    let mut watch = mesh.map(MeshJudge::watch);
    let dof = ctrl.dof();
    let mut q = start.to_vec();
    let mut qdot = vec![0.0; dof];
    let max_cycles = params.max_cycles();
    let settle_cycles = (params.settle_time / params.dt).ceil() as usize;
    let evaluates_gamma = ctrl.mode() != GammaMode::Off;
    let mut m = RunMetrics {
        min_distance: f64::INFINITY,
        min_distance_time: 0.0,
        min_gamma: None,
        min_gamma_time: None,
        collided: false,
        first_contact_time: None,
        first_contact_pair: None,
        final_errors: Vec::new(),
        final_distance: f64::NAN,
        reached: false,
        cycles: 0,
        simulated_seconds: 0.0,
        slack_cycles: 0,
        max_slack: 0.0,
        max_qp_iterations: 0,
        mesh: None,
        trace: Trace::default(),
        cycle_times: CycleTimes::default(),
    };
    let mut still = 0;
    for k in 0..=max_cycles {
        let t = k as f64 * params.dt;
        let (started, cpu) = (Instant::now(), thread_cpu_seconds());
        let info = ctrl.step(&q, targets, &mut qdot)?;
        let spent = started.elapsed().as_secs_f64();
        m.cycle_times.cpu_seconds = match (k, cpu, thread_cpu_seconds()) {
            (0, Some(a), Some(b)) => Some(b - a),
            (_, Some(a), Some(b)) => m.cycle_times.cpu_seconds.map(|c| c + (b - a)),
            _ => None,
        };
        m.cycle_times.cycles += 1;
        m.cycle_times.total_seconds += spent;
        m.cycle_times.max_seconds = m.cycle_times.max_seconds.max(spent);
        m.cycles += 1;
        m.max_qp_iterations = m.max_qp_iterations.max(info.qp.iterations);
        if info.max_slack > 1e-9 {
            m.slack_cycles += 1;
            m.max_slack = m.max_slack.max(info.max_slack);
        }
        let (pair, d) = closest_pair(ctrl.arms(), ctrl.pairs(), ctrl.states());
        if d < m.min_distance {
            m.min_distance = d;
            m.min_distance_time = t;
        }
        if d < 0.0 && !m.collided {
            m.collided = true;
            m.first_contact_time = Some(t);
            m.first_contact_pair = Some(pair);
        }
        if let Some(w) = &mut watch {
            let (arms, pairs, states) = (ctrl.arms(), ctrl.pairs(), ctrl.states());
            w.observe(t, states, |k| surface_distance(arms, &pairs[k..=k], states));
        }
        let gamma = if evaluates_gamma {
            let g = ctrl.gamma().iter().fold(f64::INFINITY, |a, &b| a.min(b));
            if m.min_gamma.is_none_or(|old| g < old) {
                m.min_gamma = Some(g);
                m.min_gamma_time = Some(t);
            }
            g
        } else {
            f64::NAN
        };
        let speed = qdot.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        still = if speed < params.settle_speed {
            still + 1
        } else {
            0
        };
        let last = k == max_cycles || still >= settle_cycles.max(1);
        if record_trace && (k % params.trace_every == 0 || last) {
            m.trace.t.push(t);
            m.trace.distance.push(d);
            m.trace.gamma.push(gamma);
        }
        if last {
            m.simulated_seconds = t;
            m.final_distance = d;
            break;
        }
        for (qi, vi) in q.iter_mut().zip(&qdot) {
            *qi += params.dt * vi;
        }
    }
    m.final_errors = (0..ctrl.arms().len())
        .map(|k| {
            let x = ctrl.end_effector(k);
            let t = targets[k];
            ((x.x - t[0]).powi(2) + (x.y - t[1]).powi(2) + (x.z - t[2]).powi(2)).sqrt()
        })
        .collect();
    m.reached = m.final_errors.iter().all(|&e| e <= params.reach_tolerance);
    m.mesh = watch.map(|w| w.metrics);
    Ok(m)
}
