//! Integration tests of the sparse RBF SVM (CPSP) against the exact SMO SVM and hand-checkable
//! properties. Data are synthetic and seeded.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem::svm::{
    self, BasisMethod, CpspParams, ExactParams, IterationInfo, SparseRbfModel, SvmError,
};

/// Points uniform in [-2, 2]^2, +1 outside the circle of radius 1.2 around (0.3, -0.2), -1 inside.
fn circle(n: usize, seed: u64) -> (Array2<f64>, Array1<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Array2::zeros((n, 2));
    let mut y = Array1::zeros(n);
    for i in 0..n {
        let (a, b) = (rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
        x[[i, 0]] = a;
        x[[i, 1]] = b;
        let r2: f64 = (a - 0.3f64).powi(2) + (b + 0.2f64).powi(2);
        y[i] = if r2 > 1.44 { 1.0 } else { -1.0 };
    }
    (x, y)
}

/// d-dimensional points labelled by a sine surface, so the boundary is curved in every direction.
fn sine_surface(n: usize, d: usize, seed: u64) -> (Array2<f64>, Array1<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Array2::zeros((n, d));
    let mut y = Array1::zeros(n);
    for i in 0..n {
        for j in 0..d {
            x[[i, j]] = rng.random_range(-2.0..2.0);
        }
        let s: f64 = (1..d).map(|j| x[[i, j]]).sum::<f64>() / (d as f64).sqrt();
        y[i] = if x[[i, 0]] > (1.5 * s).sin() {
            1.0
        } else {
            -1.0
        };
    }
    (x, y)
}

fn kernel(a: ArrayView1<f64>, b: ArrayView1<f64>, sigma: f64) -> f64 {
    let d2: f64 = a.iter().zip(b.iter()).map(|(u, v)| (u - v) * (u - v)).sum();
    (-d2 / (2.0 * sigma * sigma)).exp()
}

/// libsvm primal 1/2 ||w||^2 + C sum_i hinge_i of a bias-free model, computed from its expansion.
fn primal_objective(model: &SparseRbfModel, x: ArrayView2<f64>, y: ArrayView1<f64>, c: f64) -> f64 {
    let k = model.n_basis();
    let mut norm2 = 0.0;
    for i in 0..k {
        for j in 0..k {
            norm2 += model.weights[i]
                * model.weights[j]
                * kernel(model.basis.row(i), model.basis.row(j), model.sigma);
        }
    }
    let f = model.decision_batch(x).unwrap();
    let hinge: f64 = f
        .iter()
        .zip(y.iter())
        .map(|(fi, yi)| (1.0 - yi * fi).max(0.0))
        .sum();
    0.5 * norm2 + c * hinge
}

/// Bias-free exact SVM by dual coordinate descent (max sum a - 1/2 a^T Q a, 0 <= a <= C), run to
/// a tiny projected-gradient tolerance; the reference optimum for the objective test.
fn exact_no_bias(x: ArrayView2<f64>, y: ArrayView1<f64>, c: f64, sigma: f64) -> SparseRbfModel {
    let n = x.nrows();
    let mut q = Array2::zeros((n, n));
    for i in 0..n {
        for j in 0..n {
            q[[i, j]] = y[i] * y[j] * kernel(x.row(i), x.row(j), sigma);
        }
    }
    let mut a = vec![0.0f64; n];
    let mut grad = vec![-1.0f64; n]; // Q a - 1
    for _ in 0..100_000 {
        let mut max_pg: f64 = 0.0;
        for i in 0..n {
            let pg = if a[i] <= 0.0 {
                grad[i].min(0.0)
            } else if a[i] >= c {
                grad[i].max(0.0)
            } else {
                grad[i]
            };
            max_pg = max_pg.max(pg.abs());
            if pg.abs() > 1e-14 {
                let new = (a[i] - grad[i] / q[[i, i]]).clamp(0.0, c);
                let delta = new - a[i];
                a[i] = new;
                for j in 0..n {
                    grad[j] += delta * q[[i, j]];
                }
            }
        }
        if max_pg < 1e-10 {
            break;
        }
    }
    let weights: Array1<f64> = (0..n).map(|i| a[i] * y[i]).collect();
    SparseRbfModel::new(sigma, 0.0, x.to_owned(), weights).unwrap()
}

#[test]
fn cpsp_with_50_basis_vectors_is_within_one_percent_of_exact_svm() {
    let (x, y) = circle(1500, 1);
    let (xt, yt) = circle(4000, 2);
    let (c, sigma) = (10.0, 0.5);
    let exact = ExactParams::new(c, sigma).fit(x.view(), y.view()).unwrap();
    let exact_acc = exact.accuracy(xt.view(), yt.view()).unwrap();
    let params = CpspParams::new(50, c, sigma).seed(7);
    let (model, report) = svm::fit(&params, x.view(), y.view()).unwrap();
    let cpsp_acc = model.accuracy(xt.view(), yt.view()).unwrap();
    eprintln!(
        "exact: {} SVs, acc {exact_acc:.4}; cpsp: {} basis, acc {cpsp_acc:.4}, {report:?}",
        exact.n_basis(),
        model.n_basis()
    );
    assert!(model.n_basis() <= 50);
    assert!(
        cpsp_acc >= exact_acc - 0.01,
        "CPSP accuracy {cpsp_acc} vs exact {exact_acc}"
    );
    assert!(report.converged, "{report:?}");
}

#[test]
fn cpsp_without_approximation_reaches_exact_objective() {
    let (x, y) = circle(250, 3);
    let (c, sigma, epsilon) = (1.0, 0.6, 1e-4);
    let reference = exact_no_bias(x.view(), y.view(), c, sigma);
    let reference_primal = primal_objective(&reference, x.view(), y.view(), c);
    // Both iterations: the OCAS-style line search (default) and plain CPSP cuts.
    for line_search in [true, false] {
        let params = CpspParams::new(250, c, sigma)
            .basis_method(BasisMethod::TrainingPoints)
            .epsilon(epsilon)
            .line_search(line_search);
        let (model, report) = svm::fit(&params, x.view(), y.view()).unwrap();
        let primal = primal_objective(&model, x.view(), y.view(), c);
        let n = x.nrows() as f64;
        eprintln!("line search {line_search}: reference {reference_primal}, cpsp {primal}, report {report:?}");
        assert!(report.converged, "{report:?}");
        assert_eq!(report.qp_fallbacks, 0, "{report:?}");
        // The 1-slack guarantee: primal <= optimum + C1 * epsilon with C1 = C n.
        assert!(
            primal <= reference_primal + c * n * epsilon + 1e-9,
            "cpsp {primal} vs optimum {reference_primal}"
        );
        assert!(
            primal >= reference_primal * (1.0 - 1e-6),
            "below the optimum: {primal}"
        );
        // The objective CPSP reports is the same quantity (up to its f32 kernel cache).
        assert!((report.primal_objective - primal).abs() <= 1e-4 * primal);
    }
}

fn model_bits(model: &SparseRbfModel) -> Vec<u64> {
    let mut bits = vec![model.bias.to_bits(), model.sigma.to_bits()];
    bits.extend(model.weights.iter().map(|w| w.to_bits()));
    bits.extend(model.basis.iter().map(|b| b.to_bits()));
    bits
}

#[test]
fn same_seed_gives_identical_bits_at_one_and_two_threads() {
    // More than one column chunk (2048) and pre-image chunk (4096) so the reductions matter.
    let (x, y) = sine_surface(5000, 5, 4);
    let params = CpspParams::new(25, 5.0, 1.0).seed(11).max_iterations(40);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| svm::fit(&params, x.view(), y.view()).unwrap())
    };
    let (one, report_one) = run(1);
    let (two, report_two) = run(2);
    assert!(one.n_basis() <= 25 && two.n_basis() <= 25);
    assert_eq!(report_one.iterations, report_two.iterations);
    assert_eq!(model_bits(&one), model_bits(&two));
    // A different seed changes the pre-image starting points and so the model.
    let (other, _) = svm::fit(&params.clone().seed(12), x.view(), y.view()).unwrap();
    assert_ne!(model_bits(&one), model_bits(&other));
}

#[test]
fn basis_never_exceeds_budget_and_progress_is_reported() {
    let (x, y) = sine_surface(1200, 4, 5);
    for k_max in [1, 7, 40] {
        let mut infos: Vec<IterationInfo> = Vec::new();
        let params = CpspParams::new(k_max, 10.0, 0.8).max_iterations(300);
        let (model, report) =
            svm::fit_with_progress(&params, x.view(), y.view(), |info| infos.push(info.clone()))
                .unwrap();
        assert!(model.n_basis() <= k_max);
        assert!(infos.iter().all(|i| i.basis_size <= k_max));
        assert_eq!(infos.len(), report.iterations);
        assert!(infos
            .windows(2)
            .all(|w| w[0].iteration + 1 == w[1].iteration));
        assert!(infos
            .iter()
            .all(|i| i.dual_objective <= i.primal_objective + 1e-9));
        assert!(report.training_time >= report.qp_time);
    }
}

#[test]
fn tiny_cache_budget_recomputes_kernel_rows_and_still_learns() {
    let (x, y) = circle(3000, 6);
    let (xt, yt) = circle(3000, 7);
    let full = CpspParams::new(40, 10.0, 0.5);
    let (cached, cached_report) = svm::fit(&full, x.view(), y.view()).unwrap();
    // Exactly one recomputation block: no rows can be cached.
    let tiny = full.clone().cache_bytes(40 * 2048 * 4);
    let (recomputed, recomputed_report) = svm::fit(&tiny, x.view(), y.view()).unwrap();
    assert_eq!(recomputed_report.cached_basis_rows, 0);
    assert_eq!(cached_report.cached_basis_rows, cached.n_basis());
    let a = cached.accuracy(xt.view(), yt.view()).unwrap();
    let b = recomputed.accuracy(xt.view(), yt.view()).unwrap();
    assert!((a - b).abs() < 0.01, "cached {a} vs recomputed {b}");
    let too_small = full.cache_bytes(40 * 2048 * 4 - 1);
    assert!(matches!(
        svm::fit(&too_small, x.view(), y.view()),
        Err(SvmError::CacheBudgetTooSmall { .. })
    ));
}

#[test]
fn gradient_matches_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (k, d) = (30, 6);
    let basis = Array2::from_shape_fn((k, d), |_| rng.random_range(-1.0..1.0));
    let weights = Array1::from_shape_fn(k, |_| rng.random_range(-2.0..2.0));
    let model = SparseRbfModel::new(0.7, 0.3, basis, weights).unwrap();
    for _ in 0..5 {
        let x = Array1::from_shape_fn(d, |_| rng.random_range(-1.0..1.0));
        let mut grad = Array1::zeros(d);
        let value = model.gradient(x.view(), grad.view_mut()).unwrap();
        assert!((value - model.decision(x.view()).unwrap()).abs() < 1e-12);
        let h = 1e-5;
        for j in 0..d {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[j] += h;
            xm[j] -= h;
            let fd = (model.decision(xp.view()).unwrap() - model.decision(xm.view()).unwrap())
                / (2.0 * h);
            assert!((fd - grad[j]).abs() < 1e-7, "d/dx{j}: {fd} vs {}", grad[j]);
        }
    }
    let batch = model.decision_batch(Array2::zeros((3, d)).view()).unwrap();
    assert!((batch[0] - model.decision(Array1::zeros(d).view()).unwrap()).abs() < 1e-15);
    assert!(matches!(
        model.decision(Array1::zeros(d + 1).view()),
        Err(SvmError::DimensionMismatch {
            expected: 6,
            found: 7
        })
    ));
}

#[test]
fn exact_model_conversion_matches_linfa_predictions() {
    use linfa::prelude::*;
    let (x, y) = circle(400, 9);
    let (xt, _) = circle(500, 10);
    let (c, sigma) = (3.0, 0.5);
    let params = ExactParams::new(c, sigma);
    let model = params.fit(x.view(), y.view()).unwrap();
    let targets: Array1<bool> = y.iter().map(|&l| l > 0.0).collect();
    let linfa_model = linfa_svm::Svm::<f64, bool>::params()
        .pos_neg_weights(c, c)
        .gaussian_kernel(2.0 * sigma * sigma)
        .eps(params.tolerance)
        .fit(&Dataset::new(x.clone(), targets))
        .unwrap();
    let predicted: Array1<bool> = linfa_model.predict(&xt);
    let gamma = model.decision_batch(xt.view()).unwrap();
    for (i, (&p, &g)) in predicted.iter().zip(gamma.iter()).enumerate() {
        let direct = linfa_model.weighted_sum(&xt.row(i)) - linfa_model.rho;
        assert!((g - direct).abs() < 1e-9, "row {i}: {g} vs {direct}");
        assert_eq!(p, g >= 0.0, "row {i}");
    }
    assert!(model.bias != 0.0);
    let serialized = serde_json::to_string(&model).unwrap();
    let back: SparseRbfModel = serde_json::from_str(&serialized).unwrap();
    assert_eq!(back, model);
}

#[test]
fn exact_refuses_sets_too_large_for_its_dense_kernel() {
    let (x, y) = circle(300, 11);
    let params = ExactParams::with_memory_budget(1.0, 0.5, 299 * 299 * 8);
    assert_eq!(params.max_points, 299);
    let err = params.fit(x.view(), y.view()).unwrap_err();
    assert!(matches!(
        err,
        SvmError::ExactTooLarge {
            n: 300,
            max_points: 299,
            ..
        }
    ));
    assert!(err.to_string().contains("subsample"));
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (x, y) = circle(100, 12);
    let ok = CpspParams::new(10, 1.0, 0.5);
    let fit = |p: &CpspParams, x: ArrayView2<f64>, y: ArrayView1<f64>| svm::fit(p, x, y).err();

    assert_eq!(
        fit(&CpspParams::new(0, 1.0, 0.5), x.view(), y.view()),
        Some(SvmError::ZeroBasisBudget)
    );
    assert_eq!(
        fit(&CpspParams::new(101, 1.0, 0.5), x.view(), y.view()),
        Some(SvmError::BasisBudgetExceedsPoints { k_max: 101, n: 100 })
    );
    assert_eq!(
        fit(&CpspParams::new(10, 0.0, 0.5), x.view(), y.view()),
        Some(SvmError::NonPositiveC(0.0))
    );
    assert_eq!(
        fit(&CpspParams::new(10, -1.0, 0.5), x.view(), y.view()),
        Some(SvmError::NonPositiveC(-1.0))
    );
    assert_eq!(
        fit(&CpspParams::new(10, 1.0, 0.0), x.view(), y.view()),
        Some(SvmError::NonPositiveSigma(0.0))
    );
    assert!(matches!(
        fit(&CpspParams::new(10, 1.0, f64::NAN), x.view(), y.view()),
        Some(SvmError::NonPositiveSigma(_))
    ));
    assert_eq!(
        fit(&ok.clone().epsilon(0.0), x.view(), y.view()),
        Some(SvmError::NonPositiveEpsilon(0.0))
    );
    assert_eq!(
        fit(&ok.clone().max_iterations(0), x.view(), y.view()),
        Some(SvmError::ZeroIterations)
    );
    for mu in [-0.1, 1.5, f64::NAN] {
        assert!(matches!(
            fit(&ok.clone().cutting_point(mu), x.view(), y.view()),
            Some(SvmError::InvalidParameter {
                name: "cutting_point",
                ..
            })
        ));
    }

    let empty_x = Array2::<f64>::zeros((0, 2));
    let empty_y = Array1::<f64>::zeros(0);
    assert_eq!(
        fit(&ok, empty_x.view(), empty_y.view()),
        Some(SvmError::EmptyTrainingSet)
    );

    let ones = Array1::from_elem(100, 1.0);
    assert_eq!(
        fit(&ok, x.view(), ones.view()),
        Some(SvmError::SingleClass { label: 1.0 })
    );

    let mut nan_x = x.clone();
    nan_x[[17, 1]] = f64::NAN;
    assert!(matches!(
        fit(&ok, nan_x.view(), y.view()),
        Some(SvmError::NonFiniteFeature {
            row: 17,
            col: 1,
            ..
        })
    ));

    let mut bad_y = y.clone();
    bad_y[3] = 0.0;
    assert_eq!(
        fit(&ok, x.view(), bad_y.view()),
        Some(SvmError::InvalidLabel { row: 3, value: 0.0 })
    );

    assert_eq!(
        fit(&ok, x.view(), y.slice(ndarray::s![..99])),
        Some(SvmError::LabelCountMismatch {
            features: 100,
            labels: 99
        })
    );

    let exact = ExactParams::new(1.0, 0.5);
    assert_eq!(
        exact.fit(x.view(), ones.view()).err(),
        Some(SvmError::SingleClass { label: 1.0 })
    );
    assert_eq!(
        ExactParams::new(-2.0, 0.5).fit(x.view(), y.view()).err(),
        Some(SvmError::NonPositiveC(-2.0))
    );

    // Error messages are single lines.
    let err = fit(&CpspParams::new(101, 1.0, 0.5), x.view(), y.view()).unwrap();
    assert!(!err.to_string().contains('\n'));

    // Malformed models are rejected instead of panicking at evaluation.
    assert!(SparseRbfModel::new(0.5, 0.0, Array2::zeros((3, 2)), Array1::zeros(2)).is_err());
}

/// Shrinking (on by default) leaves points out of the sweeps on a set large enough for it,
/// yet the objective and gap it reports hold on every training point (recomputed here in
/// f64), the model is as good as a fit without it, and its bits do not depend on the thread
/// count.
#[test]
fn shrinking_keeps_the_gap_on_the_whole_set_and_the_bits_at_any_thread_count() {
    let n = 12_000;
    let (x, y) = circle(n, 21);
    let (xt, yt) = circle(4000, 22);
    let (c, epsilon) = (10.0, 1e-3);
    let params = CpspParams::new(60, c, 0.5);
    let run = |threads: usize, params: &CpspParams| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| svm::fit(params, x.view(), y.view()).unwrap())
    };
    let (shrunk, report) = run(2, &params);
    assert!(
        report.compactions > 0 && report.left_out_points >= 4096,
        "{report:?}"
    );
    assert!(report.converged, "{report:?}");
    let primal = primal_objective(&shrunk, x.view(), y.view(), c);
    assert!(
        (report.primal_objective - primal).abs() <= 1e-4 * primal,
        "reported {} vs {primal}",
        report.primal_objective
    );
    assert!(
        primal - report.dual_objective <= c * n as f64 * epsilon + 1e-4 * primal,
        "gap {} on the whole set",
        primal - report.dual_objective
    );
    let (plain, plain_report) = run(2, &params.clone().shrinking(false));
    assert_eq!(
        (plain_report.compactions, plain_report.left_out_points),
        (0, 0)
    );
    let a = shrunk.accuracy(xt.view(), yt.view()).unwrap();
    let b = plain.accuracy(xt.view(), yt.view()).unwrap();
    assert!((a - b).abs() < 0.01, "shrinking {a} vs without {b}");
    let plain_primal = primal_objective(&plain, x.view(), y.view(), c);
    assert!(
        (primal - plain_primal).abs() <= 0.01 * plain_primal,
        "{primal} vs {plain_primal}"
    );
    let (one, _) = run(1, &params);
    assert_eq!(model_bits(&one), model_bits(&shrunk));
}
