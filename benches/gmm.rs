//! EM throughput on a workspace-sized problem: 100k 3-D points, K = 6.
//!
//! Run with `cargo bench --bench gmm`. `fit_100k_k6_5iter` is one restart: k-means++
//! seeding, up to 10 Lloyd iterations, then exactly 5 EM iterations (tol is tiny), i.e.
//! 6 E-steps over the data. `score_samples_100k_k6` is one parallel scoring pass.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ndarray::Array2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem::gmm::GmmParams;

/// `n` points around six centres on a ring of radius 0.6 m with 5-10 cm spread.
fn workspace_like(n: usize) -> Array2<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut normal = move || {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    Array2::from_shape_fn((n, 3), |(row, col)| {
        let k = row % 6;
        let angle = k as f64 * std::f64::consts::PI / 3.0;
        let centre = [0.6 * angle.cos(), 0.6 * angle.sin(), 0.4 + 0.05 * k as f64][col];
        centre + (0.05 + 0.01 * k as f64) * normal()
    })
}

fn bench_gmm(c: &mut Criterion) {
    let data = workspace_like(100_000);
    let params = GmmParams::new(6).max_iter(5).tol(1e-12).seed(1);
    let mut group = c.benchmark_group("gmm");
    group.sample_size(10);
    group.bench_function("fit_100k_k6_5iter", |b| {
        b.iter(|| black_box(params.fit(black_box(data.view()))))
    });
    let model = match params.fit(data.view()) {
        Ok(report) => report.model,
        Err(e) => panic!("benchmark fit failed: {e}"),
    };
    group.bench_function("score_samples_100k_k6", |b| {
        b.iter(|| black_box(model.score_samples(black_box(data.view()))))
    });
    group.finish();
}

criterion_group!(benches, bench_gmm);
criterion_main!(benches);
