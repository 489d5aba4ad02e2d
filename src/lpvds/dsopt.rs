//! The metrics of the authors' ds-opt evaluation (`evaluate_LPVDS_PCGMM.m` and the
//! functions it calls), so tandem's first-order fits can be compared with the published
//! LASA figures on equal terms. They differ from [`super::metrics`] on purpose:
//!
//! - RMSE: per sample `sqrt(mean over dimensions of the squared velocity error)`
//!   (`|error| / sqrt(d)`), then the mean over samples (`rmse_error.m`);
//! - e_dot: mean over samples of `|1 - cos|` between predicted and demonstrated
//!   velocity, 0 where either is zero (`edot_error.m`);
//! - reproductions: explicit Euler with `dt = 0.01` from every start at once, stopping
//!   when every component of the last four velocities of every trajectory is below
//!   `tol = 0.1` in magnitude or after `i_max = 3000` iterations (`Simulation.m`);
//! - DTWD: the DTW distance (sum of Euclidean distances along the warping path, no
//!   window) between a reproduction and its demonstration (`dtw.m`).

use ndarray::{Array2, ArrayView2};

use super::error::LpvDsError;
use super::metrics::dtw_distance;
use super::model::LpvDs;
use super::params::Order;

/// ds-opt's `Simulation.m` options as `evaluate_LPVDS_PCGMM.m` sets them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulationOptions {
    /// Euler step (s).
    pub dt: f64,
    /// Iteration cap.
    pub i_max: usize,
    /// Velocity tolerance of the stop (the data's units per second).
    pub tol: f64,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        SimulationOptions {
            dt: 0.01,
            i_max: 3000,
            tol: 0.1,
        }
    }
}

/// The sample of every demonstration the reproduction starts from: ds-opt starts at
/// column 20 (1-based) of its subsampled data, not at the first sample.
pub const START_SAMPLE: usize = 19;

fn first_order(model: &LpvDs) -> Result<(), LpvDsError> {
    if model.order() != Order::First {
        return Err(LpvDsError::WrongOrder {
            order: 2,
            what: "ds-opt metrics (first order only)",
        });
    }
    Ok(())
}

/// Predicted velocities at the absolute positions (rows).
fn predict(model: &LpvDs, x: ArrayView2<f64>) -> Result<Array2<f64>, LpvDsError> {
    first_order(model)?;
    let d = model.dim();
    let mut eval = model.evaluator();
    let mut out = Array2::zeros((x.nrows(), d));
    let mut buf = vec![0.0; d];
    let mut row = vec![0.0; d];
    for (i, xi) in x.rows().into_iter().enumerate() {
        row.iter_mut().zip(xi).for_each(|(r, v)| *r = *v);
        eval.velocity(&row, &mut buf)?;
        out.row_mut(i)
            .iter_mut()
            .zip(&buf)
            .for_each(|(o, v)| *o = *v);
    }
    Ok(out)
}

/// `(RMSE, e_dot)` of the model on positions `x` and demonstrated velocities `v`
/// (rows are samples), ds-opt's definitions.
pub fn velocity_errors(
    model: &LpvDs,
    x: ArrayView2<f64>,
    v: ArrayView2<f64>,
) -> Result<(f64, f64), LpvDsError> {
    let pred = predict(model, x)?;
    let (n, d) = (x.nrows(), x.ncols());
    if n == 0 {
        return Ok((f64::NAN, f64::NAN));
    }
    let (mut rmse, mut edot) = (0.0, 0.0);
    for (p, y) in pred.rows().into_iter().zip(v.rows()) {
        let sq: f64 = p.iter().zip(y).map(|(a, b)| (a - b) * (a - b)).sum();
        rmse += (sq / d as f64).sqrt();
        let cos = p.dot(&y) / (p.dot(&p).sqrt() * y.dot(&y).sqrt());
        // ds-opt counts a NaN cosine (a zero velocity) as no error.
        if cos.is_finite() {
            edot += (1.0 - cos).abs();
        }
    }
    Ok((rmse / n as f64, edot / n as f64))
}

/// Joint Euler reproductions from the absolute `starts` (rows), as `Simulation.m`
/// runs them: one trajectory per start, all of the same length.
pub fn simulate(
    model: &LpvDs,
    starts: ArrayView2<f64>,
    opts: &SimulationOptions,
) -> Result<Vec<Array2<f64>>, LpvDsError> {
    first_order(model)?;
    let (m, d) = (starts.nrows(), model.dim());
    let mut eval = model.evaluator();
    let mut x: Vec<Vec<f64>> = starts.rows().into_iter().map(|r| r.to_vec()).collect();
    let mut paths: Vec<Vec<f64>> = x.clone();
    // Whether each of the last iterations' velocities was below tol everywhere.
    let mut slow = Vec::new();
    let mut v = vec![0.0; d];
    let mut i = 1;
    loop {
        let mut all_slow = true;
        for (xj, path) in x.iter_mut().zip(paths.iter_mut()) {
            eval.velocity(xj, &mut v)?;
            all_slow &= v.iter().all(|c| c.abs() < opts.tol);
            for (a, b) in xj.iter_mut().zip(&v) {
                *a += b * opts.dt;
            }
            path.extend_from_slice(xj);
        }
        slow.push(all_slow);
        let last4 = slow.len() >= 4 && slow[slow.len() - 4..].iter().all(|s| *s);
        if i > 3 && (last4 || i + 2 > opts.i_max) {
            // Simulation.m drops the state after the last velocity.
            for path in paths.iter_mut() {
                path.truncate(path.len() - d);
            }
            break;
        }
        i += 1;
    }
    let rows = paths.first().map_or(0, |p| p.len() / d);
    let out = paths
        .into_iter()
        .map(|p| Array2::from_shape_vec((rows, d), p))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| LpvDsError::InvalidModel(e.to_string()))?;
    debug_assert_eq!(out.len(), m);
    Ok(out)
}

/// ds-opt's figures of one model on a set of (test) demonstrations.
#[derive(Debug, Clone, PartialEq)]
pub struct DsOptScores {
    /// Mean over demonstrations of the per-demonstration RMSE (mm/s on LASA).
    pub rmse: f64,
    /// Mean over demonstrations of the per-demonstration e_dot.
    pub e_dot: f64,
    /// Mean DTWD over demonstrations.
    pub dtwd: f64,
    /// The reproductions (absolute positions), one per demonstration.
    pub reproductions: Vec<Array2<f64>>,
}

/// Scores `model` on demonstrations given as `(positions, velocities)` (absolute
/// positions, rows are samples): RMSE and e_dot over all samples pooled, as ds-opt
/// stacks its test data, and DTWD of Euler reproductions from sample [`START_SAMPLE`].
pub fn score(
    model: &LpvDs,
    demos: &[(ArrayView2<f64>, ArrayView2<f64>)],
    opts: &SimulationOptions,
) -> Result<DsOptScores, LpvDsError> {
    let d = model.dim();
    let total: usize = demos.iter().map(|(x, _)| x.nrows()).sum();
    let (mut rmse, mut e_dot) = (0.0, 0.0);
    let mut starts = Array2::zeros((demos.len(), d));
    for (j, (x, v)) in demos.iter().enumerate() {
        if x.ncols() != d || v.shape() != x.shape() || x.nrows() <= START_SAMPLE {
            return Err(LpvDsError::InvalidParameter {
                name: "demonstration",
                expected: "positions and velocities of the model's dimension, > 19 samples",
                got: format!("{} x {} positions", x.nrows(), x.ncols()),
            });
        }
        let (r, e) = velocity_errors(model, *x, *v)?;
        rmse += r * x.nrows() as f64;
        e_dot += e * x.nrows() as f64;
        starts.row_mut(j).assign(&x.row(START_SAMPLE));
    }
    let reproductions = simulate(model, starts.view(), opts)?;
    let dtwd = reproductions
        .iter()
        .zip(demos)
        .map(|(r, (x, _))| dtw_distance(r.view(), *x))
        .sum::<f64>()
        / demos.len().max(1) as f64;
    Ok(DsOptScores {
        rmse: rmse / total.max(1) as f64,
        e_dot: e_dot / total.max(1) as f64,
        dtwd,
        reproductions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gmm::GaussianMixture;
    use crate::lpvds::params::ConstraintKind;
    use ndarray::array;

    /// `x_dot = -x` with one component around the origin.
    fn linear(d: usize) -> LpvDs {
        let gmm = GaussianMixture::new(
            array![1.0].view(),
            Array2::zeros((1, d)).view(),
            ndarray::Array3::from_shape_fn((1, d, d), |(_, i, j)| f64::from(i == j)).view(),
        )
        .unwrap();
        let mut a = vec![0.0; d * d];
        for i in 0..d {
            a[i * d + i] = -1.0;
        }
        let mut p = vec![0.0; d * d];
        for i in 0..d {
            p[i * d + i] = 1.0;
        }
        LpvDs::new(
            Order::First,
            gmm,
            a,
            p,
            vec![0.0; d],
            1e-3,
            ConstraintKind::O1,
        )
        .unwrap()
    }

    #[test]
    fn errors_follow_ds_opt_definitions() {
        let m = linear(2);
        let x = array![[1.0, 0.0], [0.0, 2.0]];
        // Predictions (-1, 0) and (0, -2). Errors: (1, 0) -> 1/sqrt(2); a reversed
        // velocity (0, 2) -> |4| / sqrt(2) and 1 - cos = 2.
        let v = array![[-2.0, 0.0], [0.0, 2.0]];
        let (rmse, edot) = velocity_errors(&m, x.view(), v.view()).unwrap();
        let expect = (1.0 / 2f64.sqrt() + 4.0 / 2f64.sqrt()) / 2.0;
        assert!((rmse - expect).abs() < 1e-12, "{rmse} vs {expect}");
        assert!((edot - 1.0).abs() < 1e-12, "{edot}");
    }

    #[test]
    fn simulation_stops_when_every_trajectory_is_slow() {
        let m = linear(2);
        let starts = array![[10.0, 0.0], [0.0, -1.0]];
        let opts = SimulationOptions::default();
        let paths = simulate(&m, starts.view(), &opts).unwrap();
        assert_eq!(paths.len(), 2);
        assert_eq!(paths[0].nrows(), paths[1].nrows());
        // Euler: x_i = 10 * 0.99^i; the stop needs |x| < 0.1 for the slower start,
        // i.e. about ln(0.01) / ln(0.99) = 458 steps, well under i_max.
        let n = paths[0].nrows();
        assert!((455..=470).contains(&n), "{n} rows");
        let last = paths[0][[n - 1, 0]];
        assert!((last - 10.0 * 0.99f64.powi(n as i32 - 1)).abs() < 1e-9);
        // A tolerance never met runs to the cap.
        let capped = SimulationOptions {
            tol: 0.0,
            i_max: 50,
            ..opts
        };
        assert_eq!(simulate(&m, starts.view(), &capped).unwrap()[0].nrows(), 49);
    }

    #[test]
    fn score_starts_at_sample_20_and_rejects_short_demonstrations() {
        let m = linear(2);
        let x = Array2::from_shape_fn((30, 2), |(i, c)| (30 - i) as f64 * (c + 1) as f64);
        let v = x.mapv(|a| -a);
        let s = score(&m, &[(x.view(), v.view())], &SimulationOptions::default()).unwrap();
        assert!(s.rmse.abs() < 1e-12 && s.e_dot.abs() < 1e-12);
        assert_eq!(s.reproductions[0].row(0), x.row(START_SAMPLE));
        assert!(s.dtwd.is_finite() && s.dtwd > 0.0);
        let short = x.slice(ndarray::s![..10, ..]);
        let vs = v.slice(ndarray::s![..10, ..]);
        assert!(score(&m, &[(short, vs)], &SimulationOptions::default()).is_err());
    }
}
