//! One cycle of the verification controller (`tandem::verify::Controller::step`): FK and
//! end-effector Jacobians of both arms, Gamma and dGamma/dq of a 3000-basis-vector
//! 36-D boundary, and the QP (14 joint velocities + 1 slack, 30 rows) — the budget of
//! `tandem verify sca` is 200 us per cycle on average, the paper's 2 ms.
//!
//! Run with `cargo bench --bench verify`. `cycle_3000_constrained` has the Gamma row
//! active (the boundary's bias puts Gamma at 1.5, where eq. 17d demands that it grow);
//! `cycle_3000_free` has it inactive (Gamma = 20); `cycle_no_gamma` is the same cycle
//! without Gamma (FK, Jacobians, QP on the joint bounds); `gamma_grad_3000` is the
//! boundary evaluation alone.
//!
//! The machine is shared, so times are the benchmark thread's CPU time
//! (`tandem::verify::thread_cpu_seconds`, wall time where it is unavailable).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tandem::kinematics::{Arm, Setup};
use tandem::model::{PairBoundaryEvaluator, PairOptions, RbfBoundary};
use tandem::verify::{Controller, GammaMode, VerifyParams};

mod common;
use common::{cpu_time, pair_gamma_grad_time, synthetic_basis};

/// Configurations inside 80 % of the joint ranges, away from the limits.
fn random_q(rng: &mut ChaCha8Rng, arm: &Arm) -> Vec<f64> {
    common::random_q(rng, arm, 0.8)
}

fn bench(c: &mut Criterion) {
    let setup = Setup::embedded_default().expect("embedded setup");
    let pair = setup.arm_pair(0);
    let d = pair.feature_dim();
    let k = 3000;
    let mut rng = ChaCha8Rng::seed_from_u64(3000);
    let (basis, weights) = synthetic_basis(&pair, k, &mut rng, random_q);
    let (qi, qj) = (
        random_q(&mut rng, &pair.first),
        random_q(&mut rng, &pair.second),
    );
    let q: Vec<f64> = qi.iter().chain(&qj).copied().collect();
    let targets = [[0.3, -0.6, 0.6], [0.3, -0.7, 0.6]];
    let raw = RbfBoundary::new(d, 0.7333, 0.0, basis.clone(), weights.clone()).expect("valid");
    let mut eval = PairBoundaryEvaluator::new(pair.clone(), raw, PairOptions::default()).unwrap();
    let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
    let gamma0 = eval.gamma_gradient(&qi, &qj, &mut gi, &mut gj).unwrap();
    let with_gamma = |level: f64| {
        let b = RbfBoundary::new(d, 0.7333, level - gamma0, basis.clone(), weights.clone())
            .expect("valid");
        PairBoundaryEvaluator::new(pair.clone(), b, PairOptions::default()).unwrap()
    };
    let params = VerifyParams::default();
    let mut group = c.benchmark_group("verify");
    for (name, level, mode) in [
        ("cycle_3000_constrained", 1.5, GammaMode::Constrain),
        ("cycle_3000_free", 20.0, GammaMode::Constrain),
        ("cycle_no_gamma", 20.0, GammaMode::Off),
    ] {
        let mut ctrl = Controller::new(&setup, vec![with_gamma(level)], &params).unwrap();
        ctrl.set_mode(mode);
        let mut qdot = vec![0.0; q.len()];
        let info = ctrl.step(&q, &targets, &mut qdot).unwrap();
        eprintln!(
            "{name}: Gamma {:?}, {} active constraints, {} QP iterations",
            ctrl.gamma(),
            info.qp.active,
            info.qp.iterations
        );
        group.bench_function(name, |bench| {
            bench.iter_custom(|iters| {
                cpu_time(iters, || {
                    black_box(
                        ctrl.step(black_box(&q), &targets, &mut qdot)
                            .expect("finite input"),
                    );
                })
            })
        });
    }
    group.bench_function("gamma_grad_3000", |bench| {
        bench.iter_custom(|iters| pair_gamma_grad_time(iters, &mut eval, &qi, &qj))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
