//! Helpers shared by the benchmarks of the run-time boundary (`model`) and of the
//! verification controller (`verify`).
#![allow(dead_code)] // each bench uses its own subset

use std::time::{Duration, Instant};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use tandem::kinematics::{Arm, ArmPair};
use tandem::model::PairBoundaryEvaluator;
use tandem::verify::thread_cpu_seconds;

/// Time of `iters` calls of `f`: the benchmark thread's CPU time where available (the
/// machine is shared: time spent waiting for a core is not counted), else wall time.
pub fn cpu_time(iters: u64, mut f: impl FnMut()) -> Duration {
    let (c0, w0) = (thread_cpu_seconds(), Instant::now());
    for _ in 0..iters {
        f();
    }
    match (c0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => Duration::from_secs_f64((b - a).max(0.0)),
        _ => w0.elapsed(),
    }
}

/// A configuration of `arm` uniform within `share` of every joint's limits (1.0: the
/// full range; `x * 1.0` is exact, so that draws the same values as the bare limits).
pub fn random_q(rng: &mut ChaCha8Rng, arm: &Arm, share: f64) -> Vec<f64> {
    arm.robot
        .joints()
        .iter()
        .map(|j| rng.random_range(j.limits.lower * share..j.limits.upper * share))
        .collect()
}

/// A synthetic boundary's basis and weights, as a trained model's: `k` basis vectors at
/// the feature vectors of random configurations (`random_q` per arm), then `k` weights
/// uniform in [-10, 10], all drawn from `rng` in that order.
pub fn synthetic_basis(
    pair: &ArmPair,
    k: usize,
    rng: &mut ChaCha8Rng,
    random_q: impl Fn(&mut ChaCha8Rng, &Arm) -> Vec<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let d = pair.feature_dim();
    let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
    let mut f = vec![0.0; d];
    let mut basis = Vec::with_capacity(k * d);
    for _ in 0..k {
        let (qi, qj) = (random_q(rng, &pair.first), random_q(rng, &pair.second));
        pair.features(&qi, &qj, &mut si, &mut sj, &mut f);
        basis.extend_from_slice(&f);
    }
    let weights = (0..k).map(|_| rng.random_range(-10.0..10.0)).collect();
    (basis, weights)
}

/// CPU time of `iters` evaluations of Gamma and dGamma/dq (FK of both arms, the kernel and
/// the pull-back) at `(qi, qj)`, for `Bencher::iter_custom`.
pub fn pair_gamma_grad_time(
    iters: u64,
    eval: &mut PairBoundaryEvaluator,
    qi: &[f64],
    qj: &[f64],
) -> Duration {
    let (mut gi, mut gj) = (vec![0.0; qi.len()], vec![0.0; qj.len()]);
    cpu_time(iters, || {
        black_box(
            eval.gamma_gradient(black_box(qi), black_box(qj), &mut gi, &mut gj)
                .expect("finite input"),
        );
    })
}
