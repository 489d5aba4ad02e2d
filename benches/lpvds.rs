//! LPV-DS fit time on a LASA-sized 2-D shape: 7 demonstrations x 1000 samples.
//!
//! Run with `cargo bench --bench lpvds`. Each fit is the whole default pipeline of
//! `tandem::lpvds::fit`: Savitzky-Golay derivatives, GMM with K by BIC over 1..=6
//! (3 restarts each), the stability-constrained least squares (Clarabel), certificate
//! and reproduction metrics (RK4 + DTW). `first_order_o1` fits positions-only demos of
//! the synthetic first-order system; `second_order_alternating` fits positions and
//! velocities of the synthetic second-order system (GMM over 4-D states, P/A
//! alternation). Targets: <= 2 s and <= 10 s on 2 cores.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use tandem::lpvds::synthetic::{self, Recorded};
use tandem::lpvds::{fit, LpvDsParams};

fn bench_lpvds(c: &mut Criterion) {
    let (Ok(first), Ok(second)) = (synthetic::first_order_2d(), synthetic::second_order_2d())
    else {
        eprintln!("synthetic systems failed to build");
        return;
    };
    let (Ok(first_demos), Ok(second_demos)) = (
        synthetic::demonstrations_2d(&first, 0.005, 1, Recorded::Positions),
        synthetic::demonstrations_2d(&second, 0.001, 1, Recorded::PositionsVelocities),
    ) else {
        eprintln!("synthetic demonstrations failed to simulate");
        return;
    };
    let first_params = LpvDsParams::first_order();
    let second_params = LpvDsParams::second_order();
    let mut group = c.benchmark_group("lpvds");
    group.sample_size(10);
    group.bench_function("first_order_o1_7x1000", |b| {
        b.iter(|| black_box(fit(black_box(&first_demos), &first_params, |_| {})))
    });
    group.bench_function("second_order_alternating_7x1000", |b| {
        b.iter(|| black_box(fit(black_box(&second_demos), &second_params, |_| {})))
    });
    group.finish();
}

criterion_group!(benches, bench_lpvds);
criterion_main!(benches);
