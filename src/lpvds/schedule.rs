//! The scheduling GMM of an LPV-DS fit: a given one (dimension checked), or one fitted
//! with a fixed K or K by BIC, on the states or, first order, on positions augmented
//! with velocity directions.
//!
//! Why directions: a GMM on positions alone puts components where the samples are
//! dense, blind to where the motion turns, so one `A_k` must serve two directions on
//! either side of a bend (the loops of Snake and WShape are cut). The physically
//! consistent GMM of Figueroa & Billard (CoRL 2018) clusters with a similarity of
//! position and velocity direction. The cheap version here fits an ordinary GMM to
//! `[x, w s u]` (`u = v / |v|`, `s` the positions' RMS spread, `w` the
//! `direction_weight`) and keeps its position marginal (weights, position means and
//! position blocks of the covariances): the components are then segments along which
//! the direction is roughly constant, and the posteriors still depend on `x` only, as
//! the model needs.

use ndarray::{s, Array2, Array3, ArrayView2, Axis};

use super::error::LpvDsError;
use super::params::{ComponentCount, LpvDsParams, Order};
use crate::gmm::{select_components, Criterion, GaussianMixture, GmmParams, SelectionRow};

/// Rows `[x, w s v/|v|]` (a zero velocity contributes a zero direction).
pub fn directional_data(x: ArrayView2<f64>, v: ArrayView2<f64>, weight: f64) -> Array2<f64> {
    let d = x.ncols();
    let spread = x.var_axis(Axis(0), 0.0).sum().sqrt();
    let scale = weight * if spread > 0.0 { spread } else { 1.0 };
    let mut out = Array2::zeros((x.nrows(), 2 * d));
    for (i, (xi, vi)) in x.rows().into_iter().zip(v.rows()).enumerate() {
        let norm = vi.dot(&vi).sqrt();
        for c in 0..d {
            out[[i, c]] = xi[c];
            out[[i, d + c]] = if norm > 0.0 {
                scale * vi[c] / norm
            } else {
                0.0
            };
        }
    }
    out
}

/// The GMM over the first `d` coordinates of `gmm`.
pub fn marginal(gmm: &GaussianMixture, d: usize) -> Result<GaussianMixture, LpvDsError> {
    let k = gmm.n_components();
    let means = gmm.means().slice(s![.., ..d]).to_owned();
    let cov: Array3<f64> = gmm.covariances().slice(s![.., ..d, ..d]).to_owned();
    let weights = ndarray::Array1::from(gmm.weights().to_vec());
    debug_assert_eq!(means.nrows(), k);
    Ok(GaussianMixture::new(
        weights.view(),
        means.view(),
        cov.view(),
    )?)
}

/// The scheduling GMM over `states` (positions for order 1, `[x, v]` for order 2);
/// `velocities` feed the directional variant. Returns the BIC table when K was chosen.
pub fn scheduling_gmm(
    states: ArrayView2<f64>,
    velocities: ArrayView2<f64>,
    params: &LpvDsParams,
) -> Result<(GaussianMixture, Vec<SelectionRow>), LpvDsError> {
    if let Some(gmm) = &params.scheduling {
        if gmm.dim() != states.ncols() {
            return Err(LpvDsError::InvalidParameter {
                name: "scheduling",
                expected: "a GMM over the state (d for order 1, 2d for order 2)",
                got: format!(
                    "dimension {} for state dimension {}",
                    gmm.dim(),
                    states.ncols()
                ),
            });
        }
        return Ok((gmm.clone(), Vec::new()));
    }
    let directional = params.order == Order::First && params.direction_weight > 0.0;
    let augmented =
        directional.then(|| directional_data(states, velocities, params.direction_weight));
    let data = augmented.as_ref().map_or(states.view(), |a| a.view());
    let mean_variance = data.var_axis(Axis(0), 0.0).mean().unwrap_or(1.0);
    let scale = if mean_variance > 0.0 {
        mean_variance
    } else {
        1.0
    };
    let base = GmmParams::new(1)
        .reg(params.gmm_reg_relative * scale)
        .n_restarts(params.gmm_restarts)
        .seed(params.seed);
    let (gmm, rows) = match params.components {
        ComponentCount::Fixed(k) => (base.n_components(k).fit(data)?.model, Vec::new()),
        ComponentCount::Auto { min, max } => {
            let selection = select_components(data, min..=max, &base, Criterion::Bic)?;
            (selection.best_model().clone(), selection.rows.clone())
        }
    };
    if directional {
        Ok((marginal(&gmm, states.ncols())?, rows))
    } else {
        Ok((gmm, rows))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn directions_are_unit_scaled_by_the_spread() {
        let x = array![[0.0, 0.0], [3.0, 4.0]];
        let v = array![[2.0, 0.0], [0.0, 0.0]];
        let a = directional_data(x.view(), v.view(), 0.5);
        // spread = sqrt(var(x1) + var(x2)) = sqrt(2.25 + 4) = 2.5.
        assert_eq!(a.row(0).to_vec(), vec![0.0, 0.0, 1.25, 0.0]);
        assert_eq!(a.row(1).to_vec(), vec![3.0, 4.0, 0.0, 0.0]);
    }

    /// Two straight strokes over the same positions in opposite directions: on
    /// positions alone two components split the segment in halves; with directions
    /// they separate the strokes, whose position marginals then overlap.
    #[test]
    fn directional_components_follow_the_motion() {
        let n = 200;
        let mut x = Array2::zeros((2 * n, 2));
        let mut v = Array2::zeros((2 * n, 2));
        for i in 0..n {
            let t = i as f64 / n as f64;
            x[[i, 0]] = t;
            x[[i, 1]] = 0.01 * (i % 3) as f64;
            v[[i, 0]] = 1.0;
            x[[n + i, 0]] = t;
            x[[n + i, 1]] = 0.01 * (i % 3) as f64 + 0.02;
            v[[n + i, 0]] = -1.0;
        }
        let params = LpvDsParams::first_order()
            .components(ComponentCount::Fixed(2))
            .direction_weight(1.0);
        let (gmm, _) = scheduling_gmm(x.view(), v.view(), &params).unwrap();
        assert_eq!(gmm.dim(), 2);
        let (m0, m1) = (gmm.mean(0).unwrap()[0], gmm.mean(1).unwrap()[0]);
        assert!(
            (m0 - 0.5).abs() < 0.05 && (m1 - 0.5).abs() < 0.05,
            "{m0} {m1}"
        );
        let plain = LpvDsParams::first_order().components(ComponentCount::Fixed(2));
        let (gmm, _) = scheduling_gmm(x.view(), v.view(), &plain).unwrap();
        let (m0, m1) = (gmm.mean(0).unwrap()[0], gmm.mean(1).unwrap()[0]);
        assert!((m0 - m1).abs() > 0.3, "{m0} {m1}");
    }
}
