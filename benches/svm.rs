//! CPSP training and Gamma evaluation benchmarks on seeded synthetic 36-D data.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use ndarray::Array1;
use tandem::svm::{self, CpspParams, SparseRbfModel};

use tandem::svm::synthetic::sine_surface;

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
    // Uniform values in [-2, 2): the synthetic problem's points, labels unused.
    let (k, d) = (3000, 36);
    let basis = sine_surface(k, d, 5).0;
    let weights = sine_surface(k, 1, 6).0.column(0).to_owned();
    let model = SparseRbfModel::new(4.0, 0.1, basis, weights).expect("model");
    let x = sine_surface(1, d, 7).0.row(0).to_owned();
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
