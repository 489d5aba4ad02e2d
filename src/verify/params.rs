//! Parameters of a verification run: the controller (DS, QP weights, joint limits,
//! the Gamma barrier), the simulation, and scenario generation. Public fields with
//! defaults documented in the module doc of [`crate::verify`]; [`VerifyParams::check`]
//! runs first in every entry point.

use serde::Serialize;

use super::VerifyError;

/// How the controller uses the boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GammaMode {
    /// One row per pair in the QP (eq. 17d).
    Constrain,
    /// Gamma is evaluated (for the traces) but not used: the `--no-gamma` run.
    Monitor,
    /// Gamma is not evaluated at all (scenario generation).
    Off,
}

/// Everything a verification run depends on besides the setup, the boundaries and the
/// seed. Lengths in m, angles in rad, times in s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerifyParams {
    /// Random scenarios (the Fig. 14 case comes on top when `fig14` is set).
    pub scenarios: usize,
    pub seed: u64,
    /// Include the paper's Fig. 14 case (two 7-joint arms, both targets at the same point).
    pub fig14: bool,
    /// Constrain by Gamma (`true`), or only monitor it (`false`, `--no-gamma`).
    pub gamma_constraint: bool,
    /// Control period (500 Hz).
    pub dt: f64,
    /// Longest simulated time per scenario.
    pub duration: f64,
    /// `A = gain * I` of the linear DS `xi_dot = -A (x - x*)`, 1/s.
    pub ds_gain: f64,
    /// Saturation of the DS velocity, m/s.
    pub max_speed: f64,
    /// `W = joint_weight * I` in `1/2 qdot^T W qdot`.
    pub joint_weight: f64,
    /// Weight of the soft tracking term `1/2 rho |J qdot - xi_dot|^2`.
    pub tracking_weight: f64,
    /// Linear (exact) penalty `kappa s` on the slack of each Gamma row: the slack stays 0
    /// whenever the row can be met, and keeps the QP feasible when it cannot.
    pub slack_weight: f64,
    /// `mu` of eq. (18): joint velocity bounds `mu (q_lim - q)` near the limits, 1/s.
    pub limit_gain: f64,
    /// The conservative position limits of eq. (18) are the robot's shrunk by this.
    pub limit_margin: f64,
    /// Fraction of each joint's velocity limit the controller may use.
    pub velocity_scale: f64,
    /// `lambda` in `dGamma/dq . qdot >= -lambda log(Gamma - barrier)`, 1/s.
    pub gamma_gain: f64,
    /// The Gamma value where the barrier's logarithm is singular (the paper: 1).
    pub barrier: f64,
    /// Below `barrier + gamma_floor` the logarithm is held at `log(gamma_floor)` (the
    /// paper's "large negative number").
    pub gamma_floor: f64,
    /// A target counts as reached when the end effector is within this distance.
    pub reach_tolerance: f64,
    /// A run stops early once every joint speed stayed below this for `settle_time`.
    pub settle_speed: f64,
    pub settle_time: f64,
    /// Record one trace sample every this many cycles (and the last cycle).
    pub trace_every: usize,
    /// Random scenarios start with every inter-arm sphere pair at least this far apart
    /// (surface to surface).
    pub start_clearance: f64,
    /// Random targets are end effectors of joint configurations with at least this
    /// clearance, so they are reachable without collision.
    pub goal_clearance: f64,
    /// Draws per random scenario before generation gives up.
    pub max_draws: usize,
}

impl Default for VerifyParams {
    fn default() -> Self {
        VerifyParams {
            scenarios: 200,
            seed: 0,
            fig14: true,
            gamma_constraint: true,
            dt: 0.002,
            duration: 10.0,
            ds_gain: 2.0,
            max_speed: 0.5,
            joint_weight: 1.0,
            tracking_weight: 1e3,
            slack_weight: 1e4,
            limit_gain: 10.0,
            limit_margin: 5f64.to_radians(),
            velocity_scale: 1.0,
            gamma_gain: 10.0,
            barrier: 1.0,
            gamma_floor: 0.2,
            reach_tolerance: 0.01,
            settle_speed: 1e-3,
            settle_time: 0.2,
            trace_every: 5,
            start_clearance: 0.25,
            goal_clearance: 0.2,
            max_draws: 100_000,
        }
    }
}

impl VerifyParams {
    /// Cycles of a run that lasts the whole `duration`.
    pub fn max_cycles(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }

    /// The mode of the verified run.
    pub fn mode(&self) -> GammaMode {
        if self.gamma_constraint {
            GammaMode::Constrain
        } else {
            GammaMode::Monitor
        }
    }

    /// Rejects values that make no sense, naming the field, and a run without any
    /// scenario.
    pub fn check(&self) -> Result<(), VerifyError> {
        self.check_with(0)
    }

    /// [`VerifyParams::check`] for a run that adds `given` scenarios of one's own (a
    /// `--targets` file's) to the Fig. 14 case and the random ones.
    pub fn check_with(&self, given: usize) -> Result<(), VerifyError> {
        self.check_values()?;
        if !self.fig14 && self.scenarios == 0 && given == 0 {
            return Err(VerifyError::Params(
                "scenarios: expected at least one scenario (random, the Fig. 14 case or --targets)"
                    .into(),
            ));
        }
        Ok(())
    }

    /// The values alone (what a controller needs), whatever the scenario counts.
    pub fn check_values(&self) -> Result<(), VerifyError> {
        let bad = |field: &str, expected: &str, v: f64| {
            Err(VerifyError::Params(format!(
                "{field}: expected {expected}, got {v}"
            )))
        };
        let positive = [
            ("dt", self.dt),
            ("duration", self.duration),
            ("ds_gain", self.ds_gain),
            ("max_speed", self.max_speed),
            ("joint_weight", self.joint_weight),
            ("tracking_weight", self.tracking_weight),
            ("slack_weight", self.slack_weight),
            ("limit_gain", self.limit_gain),
            ("velocity_scale", self.velocity_scale),
            ("gamma_gain", self.gamma_gain),
            ("gamma_floor", self.gamma_floor),
            ("reach_tolerance", self.reach_tolerance),
            ("settle_speed", self.settle_speed),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, "a finite number > 0", v);
            }
        }
        let non_negative = [
            ("limit_margin", self.limit_margin),
            ("settle_time", self.settle_time),
            ("start_clearance", self.start_clearance),
            ("goal_clearance", self.goal_clearance),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, "a finite number >= 0", v);
            }
        }
        if !self.barrier.is_finite() {
            return bad("barrier", "a finite number", self.barrier);
        }
        if self.velocity_scale > 1.0 {
            return bad("velocity_scale", "at most 1", self.velocity_scale);
        }
        // Eq. (18) in discrete time: q_{k+1} - q_lim = (q_k - q_lim)(1 - mu dt) never
        // crosses the limit when mu dt <= 1.
        if self.limit_gain * self.dt > 1.0 {
            return bad(
                "limit_gain",
                &format!("at most 1 / dt = {}", 1.0 / self.dt),
                self.limit_gain,
            );
        }
        if self.duration < self.dt {
            return bad("duration", "at least one cycle (dt)", self.duration);
        }
        if self.max_cycles() > 10_000_000 {
            return bad("duration", "at most 1e7 cycles", self.duration);
        }
        if self.trace_every == 0 {
            return Err(VerifyError::Params(
                "trace_every: expected at least 1".into(),
            ));
        }
        if self.max_draws == 0 {
            return Err(VerifyError::Params("max_draws: expected at least 1".into()));
        }
        Ok(())
    }
}
