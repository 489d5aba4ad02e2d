//! Known stable LPV systems and demonstrations simulated from them: the ground truth
//! of the tests, the benchmark, and the shipped `datasets/demos/synthetic-2d` set.
//!
//! Everything is deterministic: RK4 with fixed sub-steps and seeded ChaCha8 Gaussian
//! noise (Box-Muller).

use std::path::Path;

use nalgebra::DMatrix;
use ndarray::{arr1, arr2, Array2, Array3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::demos::{write_demonstration_csv, Demonstration};
use super::error::LpvDsError;
use super::fit::max_margin_p;
use super::metrics::Rk4;
use super::model::LpvDs;
use super::params::{ConstraintKind, Order};
use crate::gmm::GaussianMixture;

/// Attractor of the synthetic systems (files' coordinates).
pub const ATTRACTOR_2D: [f64; 2] = [2.0, -1.0];

/// The first-order 2-D ground truth: K = 2, `A_1` a contracting rotation, `A_2` a
/// non-normal contraction, both with `A_k + A_k^T < 0`; scheduling GMM over
/// `x - x*` with one component far from the target and one at it.
pub fn first_order_2d() -> Result<LpvDs, LpvDsError> {
    let a = vec![
        -1.0, -1.5, 1.5, -1.0, // A_1
        -2.0, 0.5, 0.3, -0.8, // A_2
    ];
    let gmm = GaussianMixture::new(
        arr1(&[0.5, 0.5]).view(),
        arr2(&[[-7.0, 3.0], [-1.0, -0.5]]).view(),
        Array3::from_shape_vec((2, 2, 2), vec![10.0, 2.0, 2.0, 10.0, 6.0, 0.0, 0.0, 6.0])
            .map_err(|e| LpvDsError::InvalidModel(e.to_string()))?
            .view(),
    )?;
    LpvDs::new(
        Order::First,
        gmm,
        a,
        DMatrix::<f64>::identity(2, 2).as_slice().to_vec(),
        ATTRACTOR_2D.to_vec(),
        1e-3,
        ConstraintKind::O1,
    )
}

/// The second-order 2-D ground truth: `A_k = [[0, I], [-W, -D_k]]` with a shared
/// stiffness W and damping `D_1` (symmetric), `D_2` (symmetric plus gyroscopic skew
/// part), so an energy-like common Lyapunov function exists; P is the maximum-margin
/// one. Scheduling GMM over `[x - x*; x_dot]`.
pub fn second_order_2d() -> Result<LpvDs, LpvDsError> {
    let w = [[4.0, 0.5], [0.5, 3.0]];
    let dampings = [[[3.0, 0.0], [0.0, 2.5]], [[2.0, 0.9], [-0.1, 3.5]]];
    let mut mats = Vec::new();
    for damping in dampings {
        let mut a = DMatrix::zeros(4, 4);
        for i in 0..2 {
            a[(i, 2 + i)] = 1.0;
            for j in 0..2 {
                a[(2 + i, j)] = -w[i][j];
                a[(2 + i, 2 + j)] = -damping[i][j];
            }
        }
        mats.push(a);
    }
    let (p, _) = max_margin_p(&mats, 1e-3 / 4.0)?;
    let gmm = GaussianMixture::new(
        arr1(&[0.5, 0.5]).view(),
        arr2(&[[-6.0, 2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]).view(),
        Array3::from_shape_fn((2, 4, 4), |(k, i, j)| {
            if i != j {
                0.0
            } else if k == 0 {
                [12.0, 12.0, 16.0, 16.0][i]
            } else {
                6.0
            }
        })
        .view(),
    )?;
    let row_major = |m: &DMatrix<f64>| m.transpose().as_slice().to_vec();
    LpvDs::new(
        Order::Second,
        gmm,
        mats.iter().flat_map(row_major).collect(),
        row_major(&p),
        ATTRACTOR_2D.to_vec(),
        1e-4,
        ConstraintKind::Alternating,
    )
}

/// Seven start positions (files' coordinates) on a circle of radius 10 around the
/// attractor, 20 degrees apart on its left side, like the LASA shapes.
pub fn starts_2d() -> Vec<Vec<f64>> {
    (0..7)
        .map(|i| {
            let angle = (110.0 + 20.0 * i as f64).to_radians();
            vec![
                ATTRACTOR_2D[0] + 10.0 * angle.cos(),
                ATTRACTOR_2D[1] + 10.0 * angle.sin(),
            ]
        })
        .collect()
}

/// What a simulated demonstration records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recorded {
    Positions,
    PositionsVelocities,
}

/// Simulates `model` from absolute start position `start` (zero initial velocity for
/// order 2): `n_samples` samples `dt` apart, each step integrated with 10 RK4
/// sub-steps; Gaussian noise of standard deviation `noise_std` on every recorded value.
pub fn simulate(
    model: &LpvDs,
    start: &[f64],
    dt: f64,
    n_samples: usize,
    noise_std: f64,
    rng: &mut ChaCha8Rng,
    recorded: Recorded,
) -> Result<Demonstration, LpvDsError> {
    const SUBSTEPS: usize = 10;
    let (d, n) = (model.dim(), model.state_dim());
    let mut eval = model.evaluator();
    let mut s = vec![0.0; n];
    for c in 0..d {
        s[c] = start[c] - model.attractor()[c];
    }
    let mut position = Array2::zeros((n_samples, d));
    let mut velocity = Array2::zeros((n_samples, d));
    let mut k1 = vec![0.0; n];
    let mut rk4 = Rk4::new(n);
    let h = dt / SUBSTEPS as f64;
    for i in 0..n_samples {
        eval.state_derivative(&s, &mut k1)?;
        for c in 0..d {
            position[[i, c]] = s[c] + model.attractor()[c] + noise_std * gaussian(rng);
            velocity[[i, c]] = k1[c] + noise_std * gaussian(rng);
        }
        for _ in 0..SUBSTEPS {
            rk4.step(&mut eval, &mut s, h)?;
        }
    }
    Ok(Demonstration {
        source: "synthetic".into(),
        time: (0..n_samples).map(|i| i as f64 * dt).collect(),
        position,
        velocity: (recorded == Recorded::PositionsVelocities).then_some(velocity),
        acceleration: None,
    })
}

/// One standard normal draw (Box-Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]: ln is finite
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Seven demonstrations of `model` from [`starts_2d`], 1000 samples at 100 Hz, noise
/// `noise_std`, seeded; sources are named `demo_<i>`.
pub fn demonstrations_2d(
    model: &LpvDs,
    noise_std: f64,
    seed: u64,
    recorded: Recorded,
) -> Result<Vec<Demonstration>, LpvDsError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    starts_2d()
        .iter()
        .enumerate()
        .map(|(i, start)| {
            let mut demo = simulate(model, start, 0.01, 1000, noise_std, &mut rng, recorded)?;
            demo.source = format!("demo_{i}").into();
            Ok(demo)
        })
        .collect()
}

/// Noise of the shipped set (position units).
pub const SHIPPED_NOISE_STD: f64 = 0.005;
/// Seed of the shipped set.
pub const SHIPPED_SEED: u64 = 7;

/// Writes the shipped set: [`first_order_2d`], positions only, to
/// `dir/demo_{0..6}.csv` with 4 decimals.
pub fn write_synthetic_2d(dir: &Path) -> Result<(), LpvDsError> {
    std::fs::create_dir_all(dir).map_err(|source| LpvDsError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let model = first_order_2d()?;
    for (i, demo) in
        demonstrations_2d(&model, SHIPPED_NOISE_STD, SHIPPED_SEED, Recorded::Positions)?
            .iter()
            .enumerate()
    {
        write_demonstration_csv(demo, &dir.join(format!("demo_{i}.csv")), 4)?;
    }
    Ok(())
}
