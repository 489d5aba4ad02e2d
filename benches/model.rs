//! Run-time cost of the self-collision boundary: `Gamma` and `dGamma/dq` of the default
//! arm pair (36 features) with 3000 basis vectors, single thread — the paper's budget is
//! 2 ms, ours 20 us.
//!
//! Run with `cargo bench --bench model`. `pair_gamma_grad_3000_f64` / `_f32` include
//! forward kinematics of both arms and the pull-back to joint space;
//! `feature_gamma_grad_3000_f64` / `_f32` are the feature-space kernels alone (at the
//! features of the same configuration).
//!
//! The machine this runs on is shared, so times are the benchmark thread's CPU time
//! (`tandem::verify::thread_cpu_seconds`: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on
//! Linux, wall time elsewhere): time spent waiting for a core is not counted.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use tandem::kinematics::Setup;
use tandem::model::{BasisPrecision, PairBoundaryEvaluator, PairOptions, RbfBoundary};

mod common;
use common::{cpu_time, random_q, synthetic_basis};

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
        let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
        let name = format!("pair_gamma_grad_3000_{precision:?}").to_lowercase();
        group.bench_function(name, |bench| {
            bench.iter_custom(|iters| {
                cpu_time(iters, || {
                    black_box(
                        eval.gamma_gradient(black_box(&qi), black_box(&qj), &mut gi, &mut gj)
                            .expect("finite input"),
                    );
                })
            })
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

criterion_group!(benches, bench);
criterion_main!(benches);
