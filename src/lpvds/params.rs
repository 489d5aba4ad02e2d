//! Hyper-parameters of an LPV-DS fit, linfa style: public fields, chained setters and
//! [`LpvDsParams::check`], which every fitting entry point calls first.

use serde::{Deserialize, Serialize};

use super::error::LpvDsError;
use super::savgol::SavitzkyGolay;
use crate::gmm::GaussianMixture;

/// Order of the dynamical system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum Order {
    /// `x_dot = sum_k theta_k(x) A_k (x - x*)`.
    First,
    /// `z = [x - x*; x_dot]`, `z_dot = sum_k theta_k(z) A_k z` with
    /// `A_k = [[0, I], [A1_k, A2_k]]` (SESODS).
    Second,
}

impl Order {
    /// 1 or 2.
    pub fn as_usize(self) -> usize {
        match self {
            Order::First => 1,
            Order::Second => 2,
        }
    }
}

impl From<Order> for u8 {
    fn from(o: Order) -> u8 {
        o.as_usize() as u8
    }
}

impl TryFrom<u8> for Order {
    type Error = String;
    fn try_from(v: u8) -> Result<Self, String> {
        match v {
            1 => Ok(Order::First),
            2 => Ok(Order::Second),
            _ => Err(format!("order must be 1 or 2, got {v}")),
        }
    }
}

/// The stability constraint imposed on every `A_k`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Constraint {
    /// None: plain least squares. The certificate is then computed with the best common
    /// P (maximum-margin SDP); an unstable fit needs `allow_unstable`.
    Unconstrained,
    /// First order: `A_k + A_k^T <= -eps I` (P = I).
    O1,
    /// First order: `A_k^T P + P A_k <= -eps I` with P estimated first from the data
    /// (see [`crate::lpvds::fit::estimate_pqlf`]), then searched for the lowest velocity
    /// error (`pqlf_search_evals`, [`crate::lpvds::psearch`]).
    Pqlf,
    /// Second order: one shared P, estimated by alternating between the SDP in the
    /// `A_k` (P fixed) and the maximum-margin SDP in P (`A_k` fixed).
    Alternating,
    /// `A_k^T P + P A_k <= -eps I` with this symmetric positive definite P (rows;
    /// `d x d` for order 1, `2d x 2d` for order 2).
    GivenP(Vec<Vec<f64>>),
}

/// What a fitted model records of its constraint (without the given P, stored anyway).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ConstraintKind {
    Unconstrained,
    O1,
    Pqlf,
    Alternating,
    GivenP,
}

impl Constraint {
    /// The kind recorded in a model.
    pub fn kind(&self) -> ConstraintKind {
        match self {
            Constraint::Unconstrained => ConstraintKind::Unconstrained,
            Constraint::O1 => ConstraintKind::O1,
            Constraint::Pqlf => ConstraintKind::Pqlf,
            Constraint::Alternating => ConstraintKind::Alternating,
            Constraint::GivenP(_) => ConstraintKind::GivenP,
        }
    }
}

/// Number of scheduling components.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ComponentCount {
    /// The BIC minimiser over `min..=max`.
    Auto { min: usize, max: usize },
    /// Exactly K.
    Fixed(usize),
}

/// Default stability margin of first-order fits (ds-opt's value).
pub const DEFAULT_EPS_FIRST_ORDER: f64 = 1e-3;
/// Default stability margin of second-order fits (paper 000's value).
pub const DEFAULT_EPS_SECOND_ORDER: f64 = 1e-4;

/// Configuration of an LPV-DS fit. [`LpvDsParams::first_order`] and
/// [`LpvDsParams::second_order`] give the defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LpvDsParams {
    /// First or second order.
    pub order: Order,
    /// Stability constraint; must suit `order` (O1 / Pqlf: first; Alternating: second).
    pub constraint: Constraint,
    /// K by BIC over a range, or fixed. Ignored when `scheduling` is given.
    pub components: ComponentCount,
    /// A given scheduling GMM over `x - x*` (order 1) or `[x - x*; x_dot]` (order 2)
    /// instead of fitting one.
    pub scheduling: Option<GaussianMixture>,
    /// EM restarts per K.
    pub gmm_restarts: usize,
    /// First order: weight of the unit velocity directions in the scheduling GMM's data,
    /// relative to the positions' RMS spread (0: positions only). The GMM is fitted on
    /// `[x, w s v/|v|]` and marginalised to `x`, so its components follow the motion's
    /// local directions (see [`crate::lpvds::schedule`]). Ignored for order 2 (whose
    /// state holds the velocity already).
    pub direction_weight: f64,
    /// Covariance regulariser relative to the mean per-column variance of the GMM data
    /// (finite, >= 0): keeps components on thin trajectory tubes positive definite
    /// whatever the units.
    pub gmm_reg_relative: f64,
    /// Stability margin: `A_k^T P + P A_k <= -eps I` (finite, > 0).
    pub eps: f64,
    /// Seed of the GMM initialisation.
    pub seed: u64,
    /// Savitzky-Golay window (odd, samples).
    pub sg_window: usize,
    /// Savitzky-Golay polynomial order.
    pub sg_order: usize,
    /// The attractor in the files' coordinates; default: mean of the final positions.
    pub target: Option<Vec<f64>>,
    /// Keep a fit whose certificate is not negative instead of failing.
    pub allow_unstable: bool,
    /// Cap on P/A alternations (second order, `Alternating`).
    pub max_alternations: usize,
    /// Alternation stops when the objective improves by less than this fraction.
    pub alternation_tol: f64,
    /// Integrate the fitted DS from every demonstration's start and report metrics.
    pub reproduce: bool,
    /// Integration step (s); default: the median sample interval of the demonstrations.
    pub reproduction_dt: Option<f64>,
    /// A reproduction has converged once its distance to the target is below this
    /// fraction of its initial distance.
    pub convergence_tol: f64,
    /// Reproductions stop after this multiple of their demonstration's duration.
    pub time_limit_factor: f64,
    /// P estimation (Pqlf) uses at most this many samples, evenly strided.
    pub pqlf_max_points: usize,
    /// Pqlf, first order: Nelder-Mead evaluations (constrained least-squares solves)
    /// spent searching P for the lowest velocity error from the estimated P
    /// ([`crate::lpvds::psearch`]); 0 keeps the estimate.
    pub pqlf_search_evals: usize,
    /// P estimation skips samples closer to the target than this fraction of their
    /// demonstration's initial distance (velocity directions there are mostly noise).
    pub pqlf_min_distance: f64,
}

impl LpvDsParams {
    /// First-order defaults: P-QLF constraint with P searched for the fit (never worse
    /// than O1 on the training objective, better on LASA: BENCHMARKS.md), K by BIC over
    /// 1..=6, eps 1e-3.
    pub fn first_order() -> Self {
        LpvDsParams {
            order: Order::First,
            constraint: Constraint::Pqlf,
            components: ComponentCount::Auto { min: 1, max: 6 },
            scheduling: None,
            gmm_restarts: 3,
            direction_weight: 0.0,
            gmm_reg_relative: 1e-4,
            eps: DEFAULT_EPS_FIRST_ORDER,
            seed: 0,
            sg_window: 15,
            sg_order: 3,
            target: None,
            allow_unstable: false,
            max_alternations: 20,
            alternation_tol: 1e-4,
            reproduce: true,
            reproduction_dt: None,
            convergence_tol: 0.01,
            time_limit_factor: 3.0,
            pqlf_max_points: 2000,
            pqlf_min_distance: 0.05,
            pqlf_search_evals: 40,
        }
    }

    /// Second-order defaults: alternating shared-P constraint, eps 1e-4.
    pub fn second_order() -> Self {
        LpvDsParams {
            order: Order::Second,
            constraint: Constraint::Alternating,
            eps: DEFAULT_EPS_SECOND_ORDER,
            ..Self::first_order()
        }
    }

    /// Sets the constraint.
    pub fn constraint(mut self, constraint: Constraint) -> Self {
        self.constraint = constraint;
        self
    }

    /// Sets the component count.
    pub fn components(mut self, components: ComponentCount) -> Self {
        self.components = components;
        self
    }

    /// Uses a given scheduling GMM.
    pub fn scheduling(mut self, gmm: GaussianMixture) -> Self {
        self.scheduling = Some(gmm);
        self
    }

    /// Sets the weight of velocity directions in the scheduling GMM (first order).
    pub fn direction_weight(mut self, weight: f64) -> Self {
        self.direction_weight = weight;
        self
    }

    /// Sets eps.
    pub fn eps(mut self, eps: f64) -> Self {
        self.eps = eps;
        self
    }

    /// Sets the seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Sets the Savitzky-Golay window and order.
    pub fn savitzky_golay(mut self, window: usize, order: usize) -> Self {
        self.sg_window = window;
        self.sg_order = order;
        self
    }

    /// Allows (or forbids) fits without a negative certificate.
    pub fn allow_unstable(mut self, allow: bool) -> Self {
        self.allow_unstable = allow;
        self
    }

    /// Turns reproduction metrics on or off.
    pub fn reproduce(mut self, reproduce: bool) -> Self {
        self.reproduce = reproduce;
        self
    }

    /// The Savitzky-Golay filter these parameters describe.
    pub fn filter(&self) -> Result<SavitzkyGolay, LpvDsError> {
        SavitzkyGolay::new(self.sg_window, self.sg_order)
    }

    /// Validates every field and their combinations (dimension-dependent checks, such as
    /// the size of a given P, happen in the fit).
    pub(crate) fn validate(&self) -> Result<(), LpvDsError> {
        let invalid = |name, expected, got: String| LpvDsError::InvalidParameter {
            name,
            expected,
            got,
        };
        match (&self.constraint, self.order) {
            (Constraint::O1 | Constraint::Pqlf, Order::Second) => {
                return Err(invalid(
                    "constraint",
                    "Unconstrained, Alternating or GivenP for order 2 (O1 and Pqlf are first-order constraints; O1 is infeasible for [[0, I], [A1, A2]])",
                    format!("{:?}", self.constraint.kind()),
                ))
            }
            (Constraint::Alternating, Order::First) => {
                return Err(invalid(
                    "constraint",
                    "Unconstrained, O1, Pqlf or GivenP for order 1",
                    "Alternating".into(),
                ))
            }
            (Constraint::GivenP(p), _) => {
                let n = p.len();
                if n == 0 || p.iter().any(|r| r.len() != n) {
                    return Err(invalid("constraint P", "a non-empty square matrix", format!("{n} rows of lengths {:?}", p.iter().map(Vec::len).collect::<Vec<_>>())));
                }
                let m = nalgebra::DMatrix::from_fn(n, n, |i, j| p[i][j]);
                if m.iter().any(|v| !v.is_finite()) || (&m - m.transpose()).amax() > 1e-9 * m.amax().max(1.0) {
                    return Err(invalid("constraint P", "a finite symmetric matrix", format!("{p:?}")));
                }
                if m.cholesky().is_none() {
                    return Err(invalid("constraint P", "a positive definite matrix", format!("{p:?}")));
                }
            }
            _ => {}
        }
        match self.components {
            ComponentCount::Fixed(0) => return Err(invalid("components", "K >= 1", "0".into())),
            ComponentCount::Auto { min, max } if min == 0 || min > max => {
                return Err(invalid(
                    "components",
                    "a range min..=max with 1 <= min <= max",
                    format!("{min}..={max}"),
                ))
            }
            _ => {}
        }
        if self.gmm_restarts == 0 {
            return Err(invalid("gmm_restarts", "at least 1", "0".into()));
        }
        if !(self.gmm_reg_relative.is_finite() && self.gmm_reg_relative >= 0.0) {
            return Err(invalid(
                "gmm_reg_relative",
                "a finite value >= 0",
                self.gmm_reg_relative.to_string(),
            ));
        }
        if !(self.direction_weight.is_finite() && self.direction_weight >= 0.0) {
            return Err(invalid(
                "direction_weight",
                "a finite value >= 0",
                self.direction_weight.to_string(),
            ));
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(invalid("eps", "a finite value > 0", self.eps.to_string()));
        }
        self.filter()?;
        if self.order == Order::Second && self.sg_order < 2 {
            return Err(invalid(
                "sg_order",
                "at least 2 for second order (accelerations)",
                self.sg_order.to_string(),
            ));
        }
        if let Some(t) = &self.target {
            if t.is_empty() || t.iter().any(|v| !v.is_finite()) {
                return Err(invalid("target", "finite coordinates", format!("{t:?}")));
            }
        }
        if self.max_alternations == 0 {
            return Err(invalid("max_alternations", "at least 1", "0".into()));
        }
        if !(self.alternation_tol.is_finite() && self.alternation_tol > 0.0) {
            return Err(invalid(
                "alternation_tol",
                "a finite value > 0",
                self.alternation_tol.to_string(),
            ));
        }
        if let Some(dt) = self.reproduction_dt {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(invalid(
                    "reproduction_dt",
                    "a finite value > 0",
                    dt.to_string(),
                ));
            }
        }
        if !(self.convergence_tol > 0.0 && self.convergence_tol < 1.0) {
            return Err(invalid(
                "convergence_tol",
                "a fraction in (0, 1)",
                self.convergence_tol.to_string(),
            ));
        }
        if !(self.time_limit_factor.is_finite() && self.time_limit_factor > 0.0) {
            return Err(invalid(
                "time_limit_factor",
                "a finite value > 0",
                self.time_limit_factor.to_string(),
            ));
        }
        if !(self.pqlf_min_distance >= 0.0 && self.pqlf_min_distance < 1.0) {
            return Err(invalid(
                "pqlf_min_distance",
                "a fraction in [0, 1)",
                self.pqlf_min_distance.to_string(),
            ));
        }
        if self.pqlf_max_points < 10 {
            return Err(invalid(
                "pqlf_max_points",
                "at least 10",
                self.pqlf_max_points.to_string(),
            ));
        }
        Ok(())
    }
}

impl crate::learn::Params for LpvDsParams {
    type Error = LpvDsError;

    fn check(&self) -> Result<crate::learn::Checked<Self>, LpvDsError> {
        self.validate()?;
        Ok(crate::learn::Checked::vouched(self.clone()))
    }
}
