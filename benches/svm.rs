//! CPSP training and Gamma evaluation benchmarks on seeded synthetic 36-D data.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use ndarray::{Array1, Array2};
use tandem::svm::{self, CpspParams, SparseRbfModel};

/// SplitMix64-based uniform numbers in [-2, 2), so the bench needs no extra dependencies.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    }
}

/// 36-D points labelled by a curved (sine) surface.
fn sine_surface(n: usize, d: usize, seed: u64) -> (Array2<f64>, Array1<f64>) {
    let mut rng = Uniform(seed);
    let x = Array2::from_shape_fn((n, d), |_| rng.next());
    let y = x
        .outer_iter()
        .map(|row| {
            let s: f64 = row.iter().skip(1).sum::<f64>() / (d as f64).sqrt();
            if row[0] > (1.5 * s).sin() {
                1.0
            } else {
                -1.0
            }
        })
        .collect();
    (x, y)
}

fn cpsp_fit(c: &mut Criterion) {
    let (x, y) = sine_surface(20_000, 36, 1);
    let params = CpspParams::new(1000, 1.0, 4.0).seed(3);
    // One run up front to print where the time goes (iterations, QP, pre-image, kernel).
    let (model, report) = svm::fit(&params, x.view(), y.view()).expect("fit");
    let (xt, yt) = sine_surface(20_000, 36, 2);
    eprintln!(
        "cpsp 20k x 36, k_max 1000: test accuracy {:.4}, {report:?}",
        model.accuracy(xt.view(), yt.view()).expect("accuracy")
    );
    let mut group = c.benchmark_group("cpsp");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(1));
    group.bench_function("fit_20k_x36_kmax1000", |b| {
        b.iter(|| svm::fit(&params, black_box(x.view()), y.view()).expect("fit"))
    });
    group.finish();
}

fn gamma_evaluation(c: &mut Criterion) {
    let mut rng = Uniform(5);
    let (k, d) = (3000, 36);
    let basis = Array2::from_shape_fn((k, d), |_| rng.next());
    let weights = Array1::from_shape_fn(k, |_| rng.next());
    let model = SparseRbfModel::new(4.0, 0.1, basis, weights).expect("model");
    let x = Array1::from_shape_fn(d, |_| rng.next());
    let mut grad = Array1::zeros(d);
    c.bench_function("decision_gradient_3000x36", |b| {
        b.iter(|| {
            model
                .gradient(black_box(x.view()), grad.view_mut())
                .expect("gradient")
        })
    });
    c.bench_function("decision_3000x36", |b| {
        b.iter(|| model.decision(black_box(x.view())).expect("decision"))
    });
}

criterion_group!(benches, gamma_evaluation, cpsp_fit);
criterion_main!(benches);
