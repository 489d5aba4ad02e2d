//! Quality of a fitted LPV-DS: derivative RMSE and cosine error on the demonstrations,
//! and reproductions (fixed-step RK4 from every demonstration's start) compared to the
//! demonstrations by dynamic time warping.

use std::path::PathBuf;

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use super::demos::{PreparedDemonstration, PreparedDemonstrations};
use super::error::LpvDsError;
use super::model::{LpvDs, LpvDsEvaluator};
use super::params::Order;

/// Hard cap on integration steps of one reproduction, whatever dt and the time limit.
pub const MAX_REPRODUCTION_STEPS: usize = 1_000_000;

/// How to reproduce demonstrations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReproductionOptions {
    /// Fixed RK4 step (s).
    pub dt: f64,
    /// Stop after this multiple of the demonstration's duration.
    pub time_limit_factor: f64,
    /// Converged once `|x - x*| <= convergence_tol * |x_0 - x*|`.
    pub convergence_tol: f64,
}

/// One reproduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reproduction {
    pub source: PathBuf,
    pub converged: bool,
    /// Integration steps taken.
    pub steps: usize,
    /// Final distance to the target.
    pub final_distance: f64,
    /// DTW distance to the demonstration's positions (sum of Euclidean distances along
    /// the optimal warping path).
    pub dtw: f64,
}

/// Metrics of a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// `sqrt(mean_i |y_hat_i - y_i|^2)` of the modelled derivative: velocity (order 1)
    /// or acceleration (order 2).
    pub rmse: f64,
    /// `mean_i |1 - cos angle(y_hat_i, y_i)|` over samples where both are non-zero.
    pub e_dot: f64,
    /// Mean DTW distance over reproductions.
    pub dtw_mean: f64,
    /// Whether every reproduction converged.
    pub all_converged: bool,
    pub reproductions: Vec<Reproduction>,
}

/// Median sample interval over all demonstrations (1e-2 if none has two samples).
pub fn median_sample_interval(prepared: &PreparedDemonstrations) -> f64 {
    median_interval(prepared.demos.iter().map(|d| &d.time[..]))
}

/// Median interval between consecutive time stamps of all the given series (1e-2 if
/// none has two samples): ds-opt's `dt`.
pub fn median_interval<'a>(times: impl Iterator<Item = &'a [f64]>) -> f64 {
    let mut dts: Vec<f64> = times
        .flat_map(|t| t.windows(2).map(|w| w[1] - w[0]))
        .collect();
    if dts.is_empty() {
        return 1e-2;
    }
    dts.sort_by(f64::total_cmp);
    dts[dts.len() / 2]
}

/// Evaluates `model` on `prepared` (which must use the model's target).
pub fn evaluate(
    model: &LpvDs,
    prepared: &PreparedDemonstrations,
    opts: &ReproductionOptions,
) -> Result<Metrics, LpvDsError> {
    let d = model.dim();
    let n = model.state_dim();
    if prepared.dim != d {
        return Err(LpvDsError::InputLength {
            name: "demonstrations",
            expected: d,
            got: prepared.dim,
        });
    }
    let mut eval = model.evaluator();
    let (mut state, mut deriv) = (vec![0.0; n], vec![0.0; n]);
    let (mut sq, mut cos_err, mut count, mut cos_count) = (0.0, 0.0, 0usize, 0usize);
    for demo in &prepared.demos {
        for i in 0..demo.time.len() {
            for c in 0..d {
                state[c] = demo.position[[i, c]];
                if model.order() == Order::Second {
                    state[d + c] = demo.velocity[[i, c]];
                }
            }
            eval.state_derivative(&state, &mut deriv)?;
            let (predicted, observed) = match model.order() {
                Order::First => (&deriv[..d], demo.velocity.row(i)),
                Order::Second => (&deriv[d..], demo.acceleration.row(i)),
            };
            let (mut dot, mut pp, mut oo, mut err) = (0.0, 0.0, 0.0, 0.0);
            for (p, o) in predicted.iter().zip(observed) {
                dot += p * o;
                pp += p * p;
                oo += o * o;
                err += (p - o) * (p - o);
            }
            sq += err;
            count += 1;
            if pp > 0.0 && oo > 0.0 {
                cos_err += (1.0 - dot / (pp.sqrt() * oo.sqrt())).abs();
                cos_count += 1;
            }
        }
    }
    let mut reproductions = Vec::with_capacity(prepared.demos.len());
    for demo in &prepared.demos {
        let Some((path, converged)) = reproduction_path(model, demo, opts)? else {
            continue; // nothing to start from (only hand-built prepared sets can be empty)
        };
        let last = path.row(path.nrows() - 1);
        reproductions.push(Reproduction {
            source: demo.source.clone(),
            converged,
            steps: path.nrows() - 1,
            final_distance: last.dot(&last).sqrt(),
            dtw: dtw_distance(path.view(), demo.position.view()),
        });
    }
    let dtw_mean =
        reproductions.iter().map(|r| r.dtw).sum::<f64>() / reproductions.len().max(1) as f64;
    Ok(Metrics {
        rmse: (sq / count.max(1) as f64).sqrt(),
        e_dot: cos_err / cos_count.max(1) as f64,
        dtw_mean,
        all_converged: reproductions.iter().all(|r| r.converged),
        reproductions,
    })
}

/// The reproduction [`evaluate`] compares with `demo`: RK4 from the demonstration's
/// first state (position, and velocity for order 2) for at least its duration, then
/// until within `opts.convergence_tol` of its initial distance to the target, at most
/// `opts.time_limit_factor` times its duration. Returns the relative positions visited
/// and whether it converged; `None` for a demonstration without samples.
pub fn reproduction_path(
    model: &LpvDs,
    demo: &PreparedDemonstration,
    opts: &ReproductionOptions,
) -> Result<Option<(Array2<f64>, bool)>, LpvDsError> {
    let (d, n) = (model.dim(), model.state_dim());
    if demo.time.is_empty() || demo.position.nrows() == 0 {
        return Ok(None);
    }
    let mut start = vec![0.0; n];
    for c in 0..d {
        start[c] = demo.position[[0, c]];
        if model.order() == Order::Second {
            start[d + c] = demo.velocity[[0, c]];
        }
    }
    let duration =
        demo.time.last().copied().unwrap_or(0.0) - demo.time.first().copied().unwrap_or(0.0);
    let initial = start[..d].iter().map(|v| v * v).sum::<f64>().sqrt();
    reproduce(
        model,
        &start,
        opts.dt,
        duration,
        opts.time_limit_factor.max(1.0) * duration,
        opts.convergence_tol * initial,
    )
    .map(Some)
}

/// Integrates `model` with RK4 from the relative state `start` (length n) with step
/// `dt` for at least `min_time` (so a reproduction spans its demonstration and DTW
/// compares like with like) and then until the position is within `radius` of the
/// target, but no longer than `time_limit` (or until the state stops being finite).
/// Returns the relative positions visited (`steps + 1` rows, `d` columns) and whether
/// the final position is within `radius`.
pub fn reproduce(
    model: &LpvDs,
    start: &[f64],
    dt: f64,
    min_time: f64,
    time_limit: f64,
    radius: f64,
) -> Result<(Array2<f64>, bool), LpvDsError> {
    let (d, n) = (model.dim(), model.state_dim());
    if start.len() != n {
        return Err(LpvDsError::InputLength {
            name: "start",
            expected: n,
            got: start.len(),
        });
    }
    let max_steps = ((time_limit / dt).ceil().max(0.0) as usize).min(MAX_REPRODUCTION_STEPS);
    let min_steps = ((min_time / dt).round().max(0.0) as usize).min(max_steps);
    let mut eval = model.evaluator();
    let mut s = start.to_vec();
    let mut rk4 = Rk4::new(n);
    let mut path: Vec<f64> = Vec::with_capacity((max_steps + 1).min(100_000) * d);
    path.extend_from_slice(&s[..d]);
    let distance = |s: &[f64]| s[..d].iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut converged = distance(&s) <= radius;
    let mut steps = 0;
    while (!converged || steps < min_steps) && steps < max_steps {
        rk4.step(&mut eval, &mut s, dt)?;
        steps += 1;
        path.extend_from_slice(&s[..d]);
        if s.iter().any(|v| !v.is_finite()) {
            break;
        }
        converged = distance(&s) <= radius;
    }
    let rows = path.len() / d;
    let path = Array2::from_shape_vec((rows, d), path)
        .map_err(|e| LpvDsError::InvalidModel(e.to_string()))?;
    Ok((path, converged))
}

/// Scratch space of the classical Runge-Kutta step, so integration never allocates
/// per step (reproductions here, synthetic demonstrations in `synthetic`).
pub(crate) struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    pub(crate) fn new(n: usize) -> Self {
        Rk4 {
            k: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
        }
    }

    /// Advances the state `s` by one step of length `h`, in place.
    pub(crate) fn step(
        &mut self,
        eval: &mut LpvDsEvaluator<'_>,
        s: &mut [f64],
        h: f64,
    ) -> Result<(), LpvDsError> {
        let [k1, k2, k3, k4] = &mut self.k;
        let tmp = &mut self.tmp;
        eval.state_derivative(s, k1)?;
        axpy(tmp, s, 0.5 * h, k1);
        eval.state_derivative(tmp, k2)?;
        axpy(tmp, s, 0.5 * h, k2);
        eval.state_derivative(tmp, k3)?;
        axpy(tmp, s, h, k3);
        eval.state_derivative(tmp, k4)?;
        for i in 0..s.len() {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        Ok(())
    }
}

fn axpy(out: &mut [f64], base: &[f64], scale: f64, dir: &[f64]) {
    for ((o, b), v) in out.iter_mut().zip(base).zip(dir) {
        *o = b + scale * v;
    }
}

/// Dynamic-time-warping distance between two paths (rows are points, same number of
/// columns): the minimum over monotone alignments of the sum of Euclidean distances
/// of aligned points. O(len(a) len(b)) time, O(len(b)) memory. Empty paths give
/// `f64::INFINITY` unless both are empty (0).
pub fn dtw_distance(a: ArrayView2<f64>, b: ArrayView2<f64>) -> f64 {
    let (n, m) = (a.nrows(), b.nrows());
    if n == 0 || m == 0 {
        return if n == m { 0.0 } else { f64::INFINITY };
    }
    let cost = |i: usize, j: usize| {
        a.row(i)
            .iter()
            .zip(b.row(j))
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    let mut prev = vec![f64::INFINITY; m];
    let mut cur = vec![f64::INFINITY; m];
    for i in 0..n {
        for j in 0..m {
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let up = prev[j];
                let left = if j > 0 { cur[j - 1] } else { f64::INFINITY };
                let diag = if j > 0 { prev[j - 1] } else { f64::INFINITY };
                up.min(left).min(diag)
            };
            cur[j] = best + cost(i, j);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[m - 1]
}
