//! Run-time cost of the self-collision boundary: `Gamma` and `dGamma/dq` of the default
//! arm pair (36 features) with 3000 basis vectors, single thread — the paper's budget is
//! 2 ms, ours 20 us.
//!
//! Run with `cargo bench --bench model`. `pair_gamma_grad_3000_f64` / `_f32` include
//! forward kinematics of both arms and the pull-back to joint space;
//! `feature_gamma_grad_3000_f64` / `_f32` are the feature-space kernels alone (at the
//! features of the same configuration).
//!
//! `fig8/pair_gamma_grad_{f64,f32}/N` redoes the paper's Fig. 8: the same pair cost
//! against the basis size N from 500 to 5000, including the sizes of the published Fender
//! models (1697, 2769 and 4713 support vectors of the exact ones, 3000 of the CPSP ones).
//!
//! The machine this runs on is shared, so times are the benchmark thread's CPU time
//! (`tandem::verify::thread_cpu_seconds`: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on
//! Linux, wall time elsewhere): time spent waiting for a core is not counted.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;
use tandem::kinematics::Setup;
use tandem::model::{BasisPrecision, PairBoundaryEvaluator, PairOptions, RbfBoundary};

mod common;
use common::{cpu_time, pair_gamma_grad_time, random_q, synthetic_basis};

fn bench(c: &mut Criterion) {
    let setup = Setup::embedded_default().expect("embedded setup");
    let pair = setup.arm_pair(0);
    let d = pair.feature_dim();
    let k = 3000;
    let mut rng = ChaCha8Rng::seed_from_u64(3000);
    let random_q = |rng: &mut ChaCha8Rng, arm: &tandem::kinematics::Arm| random_q(rng, arm, 1.0);
    let (basis, weights) = synthetic_basis(&pair, k, &mut rng, random_q);
    let boundary = RbfBoundary::new(d, 0.7333, 0.0, basis, weights).expect("valid boundary");
    let qi = random_q(&mut rng, &pair.first);
    let qj = random_q(&mut rng, &pair.second);

    let mut group = c.benchmark_group("model");
    for precision in [BasisPrecision::F64, BasisPrecision::F32] {
        let b = boundary
            .clone()
            .with_precision(precision)
            .expect("fits f32");
        let mut eval = PairBoundaryEvaluator::new(pair.clone(), b, PairOptions::default())
            .expect("matching dimension");
        let name = format!("pair_gamma_grad_3000_{precision:?}").to_lowercase();
        group.bench_function(name, |bench| {
            bench.iter_custom(|iters| pair_gamma_grad_time(iters, &mut eval, &qi, &qj))
        });
    }
    // A feature vector of a random configuration, as the pair benchmark evaluates.
    let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
    let mut x = vec![0.0; d];
    pair.features(&qi, &qj, &mut si, &mut sj, &mut x);
    let mut g = vec![0.0; d];
    for precision in [BasisPrecision::F64, BasisPrecision::F32] {
        let b = boundary
            .clone()
            .with_precision(precision)
            .expect("fits f32");
        let name = format!("feature_gamma_grad_3000_{precision:?}").to_lowercase();
        group.bench_function(name, |bench| {
            bench.iter_custom(|iters| {
                cpu_time(iters, || {
                    black_box(
                        b.gamma_gradient(black_box(&x), &mut g)
                            .expect("finite input"),
                    );
                })
            })
        });
    }
    group.finish();
}

/// Basis sizes of the Fig. 8 sweep.
const FIG8_SIZES: [usize; 9] = [500, 1000, 1697, 2000, 2769, 3000, 4000, 4713, 5000];

fn fig8(c: &mut Criterion) {
    let setup = Setup::embedded_default().expect("embedded setup");
    let pair = setup.arm_pair(0);
    let d = pair.feature_dim();
    let mut group = c.benchmark_group("fig8");
    group.measurement_time(Duration::from_secs(2));
    group.warm_up_time(Duration::from_millis(500));
    for precision in [BasisPrecision::F64, BasisPrecision::F32] {
        let name = format!("pair_gamma_grad_{precision:?}").to_lowercase();
        for k in FIG8_SIZES {
            let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
            let random_q =
                |rng: &mut ChaCha8Rng, arm: &tandem::kinematics::Arm| random_q(rng, arm, 1.0);
            let (basis, weights) = synthetic_basis(&pair, k, &mut rng, random_q);
            let b = RbfBoundary::new(d, 0.7333, 0.0, basis, weights)
                .and_then(|b| b.with_precision(precision))
                .expect("valid boundary");
            let qi = random_q(&mut rng, &pair.first);
            let qj = random_q(&mut rng, &pair.second);
            let mut eval = PairBoundaryEvaluator::new(pair.clone(), b, PairOptions::default())
                .expect("matching dimension");
            group.bench_with_input(BenchmarkId::new(&name, k), &k, |bench, _| {
                bench.iter_custom(|iters| pair_gamma_grad_time(iters, &mut eval, &qi, &qj))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench, fig8);
criterion_main!(benches);
