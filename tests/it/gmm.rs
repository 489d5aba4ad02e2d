//! Behaviour of the Gaussian-mixture EM on data drawn from known mixtures.

use linfa::traits::{Fit, Predict};
use linfa::DatasetBase;
use ndarray::{Array1, Array2, ArrayView2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem::gmm::{
    select_components, threshold_quantile, Criterion, FitReport, GaussianMixture, GmmError,
    GmmParams, CHUNK_SIZE,
};
use tandem::learn::Params;

/// Ground truth: three well-separated 3-D Gaussians (mean separation 3, standard
/// deviations 0.25..0.5) with different full covariances `L L^T`.
struct Truth {
    weights: [f64; 3],
    means: [[f64; 3]; 3],
    chol: [[[f64; 3]; 3]; 3],
}

const TRUTH: Truth = Truth {
    weights: [0.3, 0.3, 0.4],
    means: [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 3.0, 0.0]],
    chol: [
        [[0.4, 0.0, 0.0], [0.1, 0.3, 0.0], [0.05, -0.1, 0.35]],
        [[0.3, 0.0, 0.0], [-0.15, 0.45, 0.0], [0.1, 0.05, 0.25]],
        [[0.5, 0.0, 0.0], [0.2, 0.25, 0.0], [-0.1, 0.1, 0.3]],
    ],
};

impl Truth {
    fn covariance(&self, k: usize) -> Array2<f64> {
        let l = &self.chol[k];
        Array2::from_shape_fn((3, 3), |(i, j)| (0..3).map(|m| l[i][m] * l[j][m]).sum())
    }
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller; 1 - u keeps the logarithm's argument in (0, 1].
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// `n` points from [`TRUTH`] with exactly `round(w_k n)` points per component, and the
/// true component of each point.
fn sample_truth(n: usize, seed: u64) -> (Array2<f64>, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Array2::zeros((n, 3));
    let mut labels = Vec::with_capacity(n);
    let counts = [
        (TRUTH.weights[0] * n as f64).round() as usize,
        (TRUTH.weights[1] * n as f64).round() as usize,
    ];
    for row in 0..n {
        let k = if row < counts[0] {
            0
        } else if row < counts[0] + counts[1] {
            1
        } else {
            2
        };
        let z = [
            standard_normal(&mut rng),
            standard_normal(&mut rng),
            standard_normal(&mut rng),
        ];
        for i in 0..3 {
            let offset: f64 = (0..3).map(|j| TRUTH.chol[k][i][j] * z[j]).sum();
            data[[row, i]] = TRUTH.means[k][i] + offset;
        }
        labels.push(k);
    }
    (data, labels)
}

/// For each true component, the index of the fitted component with the nearest mean.
fn match_components(model: &GaussianMixture) -> Vec<usize> {
    (0..3)
        .map(|k| {
            (0..model.n_components())
                .min_by(|&a, &b| {
                    let da = dist(model.mean(a).unwrap(), &TRUTH.means[k]);
                    let db = dist(model.mean(b).unwrap(), &TRUTH.means[k]);
                    da.total_cmp(&db)
                })
                .unwrap()
        })
        .collect()
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn frobenius(a: &Array2<f64>) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn bits(model: &GaussianMixture) -> Vec<u64> {
    model
        .weights()
        .iter()
        .chain(model.means().iter())
        .chain(model.covariances().iter())
        .map(|v| v.to_bits())
        .collect()
}

fn fit_in_pool(threads: usize, params: &GmmParams, data: ArrayView2<f64>) -> FitReport {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| params.fit(data))
        .unwrap()
}

#[test]
fn em_recovers_means_covariances_and_weights_of_a_known_mixture() {
    let (data, _) = sample_truth(6000, 11);
    let report = GmmParams::new(3)
        .seed(1)
        .n_restarts(2)
        .fit(data.view())
        .unwrap();
    assert!(
        report.converged,
        "did not converge: {:?}",
        report.iterations
    );
    let model = &report.model;
    let matched = match_components(model);
    let mut sorted = matched.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, vec![0, 1, 2], "components not matched one to one");
    for (k, &f) in matched.iter().enumerate() {
        let mean_error = dist(model.mean(f).unwrap(), &TRUTH.means[k]);
        assert!(mean_error < 0.05, "component {k}: mean error {mean_error}");
        let truth = TRUTH.covariance(k);
        let fitted = model.covariance(f).unwrap().to_owned();
        let rel = frobenius(&(&fitted - &truth)) / frobenius(&truth);
        assert!(rel < 0.15, "component {k}: covariance relative error {rel}");
        let weight_error = (model.weights()[f] - TRUTH.weights[k]).abs();
        assert!(
            weight_error < 0.01,
            "component {k}: weight error {weight_error}"
        );
    }
    // The recorded log-likelihood is the returned model's, to the bit.
    let mean_ll = model.mean_log_likelihood(data.view()).unwrap();
    assert_eq!(
        mean_ll.to_bits(),
        report.log_likelihood_history.last().unwrap().to_bits()
    );
    assert_eq!(report.log_likelihood_history.len(), report.iterations + 1);
    // EM never decreases the likelihood (up to the tiny effect of the regulariser).
    for w in report.log_likelihood_history.windows(2) {
        assert!(w[1] >= w[0] - 1e-9, "likelihood decreased: {w:?}");
    }
}

#[test]
fn bic_over_one_to_six_components_selects_three() {
    let (data, _) = sample_truth(4000, 12);
    let base = GmmParams::new(1).seed(3).n_restarts(2);
    let selection = select_components(data.view(), 1..=6, &base, Criterion::Bic).unwrap();
    assert_eq!(selection.rows.len(), 6);
    let ks: Vec<usize> = selection.rows.iter().map(|r| r.n_components).collect();
    assert_eq!(ks, vec![1, 2, 3, 4, 5, 6]);
    assert_eq!(
        selection.best_n_components(),
        3,
        "table: {:#?}",
        selection.rows
    );
    // The table's BIC is the model's BIC on the same data.
    for (row, fit) in selection.rows.iter().zip(&selection.fits) {
        assert_eq!(row.bic, fit.model.bic(data.view()).unwrap());
        assert_eq!(row.aic, fit.model.aic(data.view()).unwrap());
        assert_eq!(row.n_parameters, fit.model.n_parameters());
    }
    // Likelihood rises from K = 1 to K = 3 by a lot, then barely.
    let ll: Vec<f64> = selection
        .rows
        .iter()
        .map(|r| r.mean_log_likelihood)
        .collect();
    assert!(ll[2] > ll[0] + 0.5 && ll[2] > ll[1] + 0.1, "{ll:?}");
    assert_eq!(selection.best_model().n_components(), 3);
}

#[test]
fn aic_selection_also_runs_and_reports_its_criterion() {
    let (data, _) = sample_truth(1500, 13);
    let base = GmmParams::new(1).seed(3);
    let selection = select_components(data.view(), 2..=4, &base, Criterion::Aic).unwrap();
    assert_eq!(selection.criterion, Criterion::Aic);
    let best = &selection.rows[selection.best_index];
    assert!(selection.rows.iter().all(|r| r.aic >= best.aic));
}

#[test]
fn ninety_nine_percent_of_training_points_lie_at_or_above_delta() {
    let (data, _) = sample_truth(5003, 14);
    let model = GmmParams::new(3).seed(2).fit(data.view()).unwrap().model;
    let threshold = threshold_quantile(&model, data.view(), 0.01).unwrap();
    let n = data.nrows();
    assert_eq!(threshold.rank, 50); // floor(0.01 * 5003)
    let at_or_above_pdf = data
        .outer_iter()
        .filter(|x| model.pdf(x.as_slice().unwrap()).unwrap() >= threshold.pdf)
        .count();
    let at_or_above_log = data
        .outer_iter()
        .filter(|x| model.log_pdf(x.as_slice().unwrap()).unwrap() >= threshold.log_density)
        .count();
    assert!(
        at_or_above_pdf as f64 >= 0.99 * n as f64,
        "{at_or_above_pdf} of {n}"
    );
    assert_eq!(at_or_above_log, threshold.n_at_or_above);
    assert!(at_or_above_log as f64 >= 0.99 * n as f64);
    // It is the tightest such order statistic: exactly `rank` points lie strictly below.
    assert_eq!(n - at_or_above_log, threshold.rank);
    assert!(threshold.pdf > 0.0);
    assert_eq!(threshold.pdf, threshold.log_density.exp());
    // q = 0 is the minimum: everything at or above.
    let min = threshold_quantile(&model, data.view(), 0.0).unwrap();
    assert_eq!(min.n_at_or_above, n);
    for bad in [-0.1, 1.0, f64::NAN] {
        assert!(matches!(
            threshold_quantile(&model, data.view(), bad),
            Err(GmmError::InvalidParameter { name: "q", .. })
        ));
    }
}

#[test]
fn same_seed_gives_identical_bits_on_one_and_two_threads() {
    // More than two chunks, with a ragged last one.
    let (data, _) = sample_truth(2 * CHUNK_SIZE + 1234, 15);
    let params = GmmParams::new(4).seed(42).n_restarts(2);
    let one = fit_in_pool(1, &params, data.view());
    let two = fit_in_pool(2, &params, data.view());
    assert_eq!(bits(&one.model), bits(&two.model));
    let history_bits = |r: &FitReport| -> Vec<u64> {
        r.log_likelihood_history
            .iter()
            .map(|v| v.to_bits())
            .collect()
    };
    assert_eq!(history_bits(&one), history_bits(&two));
    assert_eq!(one.iterations, two.iterations);
    assert_eq!(one.best_restart, two.best_restart);
    // And scoring is thread-count independent too.
    let pool = |t| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    let s1 = pool(1).install(|| one.model.score_samples(data.view()).unwrap());
    let s2 = pool(2).install(|| one.model.score_samples(data.view()).unwrap());
    assert_eq!(s1, s2);
}

#[test]
fn different_seeds_start_differently() {
    let (data, _) = sample_truth(3000, 16);
    let a = GmmParams::new(3).seed(1).fit(data.view()).unwrap();
    let b = GmmParams::new(3).seed(2).fit(data.view()).unwrap();
    assert_ne!(bits(&a.model), bits(&b.model));
}

#[test]
fn restarts_are_independent_and_the_best_one_wins() {
    let (data, _) = sample_truth(3000, 17);
    // Five components for three clusters: local optima differ between seedings.
    let params = GmmParams::new(5).seed(9).n_restarts(3).lloyd_iters(0);
    let multi = params.fit(data.view()).unwrap();
    let singles: Vec<FitReport> = (0..3)
        .map(|r| params.fit_restart(data.view(), r).unwrap())
        .collect();
    let single_lls: Vec<f64> = singles.iter().map(|s| s.mean_log_likelihood()).collect();
    assert_eq!(multi.restart_log_likelihoods, single_lls);
    let best = (0..3)
        .reduce(|a, b| if single_lls[b] > single_lls[a] { b } else { a })
        .unwrap();
    assert_eq!(multi.best_restart, best);
    assert_eq!(multi.model, singles[best].model);
    assert_eq!(
        multi.log_likelihood_history,
        singles[best].log_likelihood_history
    );
    // Restart 0 of a multi-restart fit is a plain single-restart fit.
    let plain = params.clone().n_restarts(1).fit(data.view()).unwrap();
    assert_eq!(plain.model, singles[0].model);
    // The restarts really are different runs, not copies.
    assert!(
        singles[0].model != singles[1].model && singles[1].model != singles[2].model,
        "restarts produced identical models"
    );
}

#[test]
fn far_points_have_finite_log_density_and_uniform_posteriors() {
    let (data, labels) = sample_truth(3000, 18);
    let model = GmmParams::new(3).seed(4).fit(data.view()).unwrap().model;
    let far = [1e4, -1e4, 1e4];
    let log_pdf = model.log_pdf(&far).unwrap();
    assert!(log_pdf.is_finite(), "log_pdf = {log_pdf}");
    assert!(log_pdf < -1e6);
    assert_eq!(model.pdf(&far).unwrap(), 0.0);
    let mut theta = [0.0; 3];
    let returned = model.posteriors(&far, &mut theta).unwrap();
    assert_eq!(returned, log_pdf);
    let sum: f64 = theta.iter().sum();
    assert!((sum - 1.0).abs() < 1e-12, "{theta:?}");
    assert!(theta.iter().all(|t| (t - 1.0 / 3.0).abs() < 1e-15));

    // Near the data: posteriors sum to one and pick the generating component.
    let matched = match_components(&model);
    for row in [0, 1500, 2999] {
        let x = data.row(row).to_vec();
        model.posteriors(&x, &mut theta).unwrap();
        assert!((theta.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let argmax = (0..3)
            .max_by(|&a, &b| theta[a].total_cmp(&theta[b]))
            .unwrap();
        assert_eq!(argmax, matched[labels[row]]);
        assert_eq!(model.most_likely_component(&x).unwrap(), argmax);
    }

    // Moderately far (pdf ~ 1e-60): log-domain posteriors, not the uniform fallback.
    let x = [-4.0, 0.0, 0.0];
    let log_pdf = model.posteriors(&x, &mut theta).unwrap();
    assert!(log_pdf.exp() > 1e-100 && log_pdf.exp() < 1e-3, "{log_pdf}");
    assert!((theta.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let max = theta.iter().copied().fold(0.0, f64::max);
    assert!(max > 0.9, "uniform fallback used too early: {theta:?}");
}

#[test]
fn collinear_data_gives_a_finite_fit_with_a_regulariser() {
    // Points on a line in 3-D: every sample covariance is rank one.
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let data = Array2::from_shape_fn((2000, 3), |_| 0.0);
    let mut data = data;
    for mut row in data.outer_iter_mut() {
        let t: f64 = rng.random::<f64>() * 4.0 - 2.0;
        row[0] = 0.5 + t;
        row[1] = -1.0 + 2.0 * t;
        row[2] = 2.0 + 3.0 * t;
    }
    let report = GmmParams::new(2)
        .reg(1e-3)
        .seed(5)
        .fit(data.view())
        .unwrap();
    let ll = report.mean_log_likelihood();
    assert!(ll.is_finite(), "{ll}");
    assert!(report.log_likelihood_history.iter().all(|v| v.is_finite()));
    assert!(bits_finite(&report.model));
    let on_line = model_log_pdf(&report.model, &[0.5, -1.0, 2.0]);
    assert!(on_line.is_finite());
    // The regulariser sets the spread across the line: sqrt(1e-3) ~ 0.03.
    let off_line = model_log_pdf(&report.model, &[0.5 + 0.3, -1.0, 2.0]);
    assert!(off_line < on_line - 10.0);

    // Without a regulariser the same data is rejected, not turned into NaN.
    let err = GmmParams::new(2)
        .reg(0.0)
        .seed(5)
        .fit(data.view())
        .unwrap_err();
    assert!(
        matches!(err, GmmError::SingularCovariance { reg, .. } if reg == 0.0),
        "{err:?}"
    );
    assert!(err.to_string().contains("increase reg"));
}

#[test]
fn repeated_points_and_emptied_components_do_not_produce_nan() {
    // Three distinct points, 100 copies each, and five components: k-means++ must reuse
    // a location, two clusters end up empty.
    let mut data = Array2::zeros((300, 2));
    for (i, mut row) in data.outer_iter_mut().enumerate() {
        row[0] = (i % 3) as f64;
        row[1] = ((i % 3) * (i % 3)) as f64;
    }
    let report = GmmParams::new(5)
        .reg(1e-4)
        .seed(6)
        .n_restarts(3)
        .fit(data.view())
        .unwrap();
    assert!(bits_finite(&report.model));
    assert!(report.mean_log_likelihood().is_finite());
    // Two components received no points: weight 0, parameters kept, no NaN.
    let empty = report.model.weights().iter().filter(|w| **w == 0.0).count();
    assert_eq!(empty, 2, "{:?}", report.model.weights());
    let weight_sum: f64 = report.model.weights().iter().sum();
    assert!((weight_sum - 1.0).abs() < 1e-12);
    let mut theta = [0.0; 5];
    report.model.posteriors(&[1.0, 1.0], &mut theta).unwrap();
    assert!(theta.iter().all(|t| t.is_finite()));
    assert!((theta.iter().sum::<f64>() - 1.0).abs() < 1e-12);

    // All points identical.
    let same = Array2::from_elem((50, 3), 1.5);
    let report = GmmParams::new(3).reg(1e-3).fit(same.view()).unwrap();
    assert!(bits_finite(&report.model));
    assert!(report.mean_log_likelihood().is_finite());
}

fn bits_finite(model: &GaussianMixture) -> bool {
    model
        .weights()
        .iter()
        .chain(model.means().iter())
        .chain(model.covariances().iter())
        .all(|v| v.is_finite())
}

fn model_log_pdf(model: &GaussianMixture, x: &[f64]) -> f64 {
    model.log_pdf(x).unwrap()
}

#[test]
fn non_convergence_is_reported_not_an_error() {
    let (data, _) = sample_truth(2000, 20);
    let report = GmmParams::new(6)
        .max_iter(1)
        .tol(1e-12)
        .fit(data.view())
        .unwrap();
    assert!(!report.converged);
    assert_eq!(report.iterations, 1);
    assert_eq!(report.log_likelihood_history.len(), 2);
}

#[test]
fn parameter_and_data_validation_errors_name_the_culprit() {
    let (data, _) = sample_truth(100, 21);
    let cases: Vec<(GmmParams, &str)> = vec![
        (GmmParams::new(0), "n_components"),
        (GmmParams::new(2).reg(-1.0), "reg"),
        (GmmParams::new(2).reg(f64::NAN), "reg"),
        (GmmParams::new(2).reg(f64::INFINITY), "reg"),
        (GmmParams::new(2).tol(0.0), "tol"),
        (GmmParams::new(2).tol(f64::NAN), "tol"),
        (GmmParams::new(2).max_iter(0), "max_iter"),
        (GmmParams::new(2).n_restarts(0), "n_restarts"),
    ];
    for (params, name) in cases {
        let err = params.check().unwrap_err();
        assert!(
            matches!(&err, GmmError::InvalidParameter { name: n, .. } if *n == name),
            "{err:?}"
        );
        let message = err.to_string();
        assert!(
            message.contains(name) && !message.contains('\n'),
            "{message}"
        );
        assert!(params.fit(data.view()).is_err());
    }
    assert!(GmmParams::new(2).check().is_ok());

    let params = GmmParams::new(3);
    assert!(matches!(
        params.fit(Array2::<f64>::zeros((0, 3)).view()),
        Err(GmmError::EmptyData)
    ));
    assert!(matches!(
        params.fit(Array2::<f64>::zeros((5, 0)).view()),
        Err(GmmError::ZeroDimension)
    ));
    assert!(matches!(
        params.fit(Array2::<f64>::zeros((2, 3)).view()),
        Err(GmmError::TooFewPoints {
            n_points: 2,
            n_components: 3
        })
    ));
    let mut bad = data.clone();
    bad[[7, 2]] = f64::NAN;
    assert!(matches!(
        params.fit(bad.view()),
        Err(GmmError::NonFiniteData {
            row: 7,
            column: 2,
            ..
        })
    ));
    bad[[7, 2]] = f64::INFINITY;
    assert!(params.fit(bad.view()).is_err());

    // Model selection ranges.
    #[allow(clippy::reversed_empty_ranges)]
    let inverted = 3..=2;
    assert!(matches!(
        select_components(data.view(), inverted, &params, Criterion::Bic),
        Err(GmmError::InvalidRange { start: 3, end: 2 })
    ));
    assert!(matches!(
        select_components(data.view(), 0..=3, &params, Criterion::Bic),
        Err(GmmError::InvalidRange { .. })
    ));
    assert!(matches!(
        select_components(data.view(), 1..=101, &params, Criterion::Bic),
        Err(GmmError::TooFewPoints { .. })
    ));

    // Evaluation with the wrong dimension.
    let model = params.fit(data.view()).unwrap().model;
    assert!(matches!(
        model.log_pdf(&[1.0, 2.0]),
        Err(GmmError::DimensionMismatch {
            expected: 3,
            got: 2
        })
    ));
    assert!(model.posteriors(&[0.0; 3], &mut [0.0; 2]).is_err());
    assert!(model.log_pdf(&[0.0, f64::NAN, 0.0]).is_err());
    assert!(model.score_samples(Array2::zeros((4, 2)).view()).is_err());
    assert!(model.bic(Array2::zeros((0, 3)).view()).is_err());
}

#[test]
fn model_round_trips_through_json_and_rejects_invalid_files() {
    let (data, _) = sample_truth(1000, 22);
    let model = GmmParams::new(3).seed(7).fit(data.view()).unwrap().model;
    let json = serde_json::to_string(&model).unwrap();
    let back: GaussianMixture = serde_json::from_str(&json).unwrap();
    // serde_json without its `float_roundtrip` feature may parse a float 1 ulp off, so
    // compare to rounding; the caches are rebuilt from the loaded parameters.
    assert_eq!(back.dim(), model.dim());
    assert_eq!(back.n_components(), model.n_components());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * (1.0 + a.abs());
    for (a, b) in back
        .weights()
        .iter()
        .chain(back.means().iter())
        .chain(back.covariances().iter())
        .zip(
            model
                .weights()
                .iter()
                .chain(model.means().iter())
                .chain(model.covariances().iter()),
        )
    {
        assert!(close(*a, *b), "{a} vs {b}");
    }
    let x = [0.1, 0.2, 0.3];
    assert!(close(back.log_pdf(&x).unwrap(), model.log_pdf(&x).unwrap()));

    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["covariances"][0][0][0] = serde_json::json!(-1.0);
    assert!(serde_json::from_value::<GaussianMixture>(value).is_err());
    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["weights"][0] = serde_json::json!(5.0);
    assert!(serde_json::from_value::<GaussianMixture>(value).is_err());
}

#[test]
fn explicit_models_evaluate_the_textbook_density() {
    // One standard 2-D Gaussian: log N(0; 0, I) = -ln(2 pi).
    let model = GaussianMixture::new(
        Array1::from(vec![1.0]).view(),
        Array2::zeros((1, 2)).view(),
        ndarray::Array3::from_shape_fn((1, 2, 2), |(_, i, j)| if i == j { 1.0 } else { 0.0 })
            .view(),
    )
    .unwrap();
    let expected = -(2.0 * std::f64::consts::PI).ln();
    assert!((model.log_pdf(&[0.0, 0.0]).unwrap() - expected).abs() < 1e-14);
    assert!((model.log_pdf(&[1.0, 1.0]).unwrap() - (expected - 1.0)).abs() < 1e-14);
    assert_eq!(model.n_parameters(), 2 + 3);
    // 1-D, two components: n_parameters = 1 + 2 + 2.
    let model = GaussianMixture::new(
        Array1::from(vec![0.5, 0.5]).view(),
        Array2::from_shape_vec((2, 1), vec![-1.0, 1.0])
            .unwrap()
            .view(),
        ndarray::Array3::from_elem((2, 1, 1), 0.25).view(),
    )
    .unwrap();
    assert_eq!(model.n_parameters(), 5);
    assert!(GaussianMixture::new(
        Array1::from(vec![0.5, 0.6]).view(),
        Array2::zeros((2, 1)).view(),
        ndarray::Array3::from_elem((2, 1, 1), 1.0).view(),
    )
    .is_err());
}

#[test]
fn linfa_traits_fit_and_predict_components() {
    let (data, labels) = sample_truth(3000, 23);
    let params = GmmParams::new(3).seed(8);
    let dataset = DatasetBase::from(data.clone());
    let model: GaussianMixture = Fit::fit(&params, &dataset).unwrap();
    assert_eq!(model, params.fit(data.view()).unwrap().model);
    let predicted: Array1<usize> = model.predict(&data);
    let matched = match_components(&model);
    let correct = predicted
        .iter()
        .zip(&labels)
        .filter(|(p, l)| **p == matched[**l])
        .count();
    assert!(correct as f64 > 0.99 * labels.len() as f64, "{correct}");
    assert_eq!(predicted, model.predict_components(data.view()).unwrap());
    // Wrong dimension through the infallible linfa trait: no panic, "no component".
    let wrong: Array1<usize> = model.predict(&Array2::<f64>::zeros((4, 2)));
    assert!(wrong.iter().all(|&l| l == usize::MAX));
}

#[test]
fn memory_layout_of_the_data_does_not_change_the_fit() {
    let (data, _) = sample_truth(2000, 24);
    let params = GmmParams::new(3).seed(10);
    let standard = params.fit(data.view()).unwrap();
    // Column-major copy of the same points.
    let fortran = data.t().as_standard_layout().t().to_owned();
    assert!(!fortran.is_standard_layout());
    let column_major = params.fit(fortran.view()).unwrap();
    assert_eq!(bits(&standard.model), bits(&column_major.model));
}

#[test]
fn works_in_other_dimensions() {
    // 2-D and 6-D: the scheduling spaces of LPV systems.
    for d in [2usize, 6] {
        let mut rng = ChaCha8Rng::seed_from_u64(25 + d as u64);
        let data = Array2::from_shape_fn((1500, d), |(row, col)| {
            let centre = if row % 2 == 0 { 0.0 } else { 4.0 };
            let _ = col;
            centre + 0.5 * standard_normal(&mut rng)
        });
        let report = GmmParams::new(2).seed(1).fit(data.view()).unwrap();
        assert_eq!(report.model.dim(), d);
        let means = report.model.means();
        let (lo, hi) = if means[[0, 0]] < means[[1, 0]] {
            (0, 1)
        } else {
            (1, 0)
        };
        for c in 0..d {
            assert!(means[[lo, c]].abs() < 0.1, "d={d}: {means:?}");
            assert!((means[[hi, c]] - 4.0).abs() < 0.1, "d={d}: {means:?}");
        }
        let mut theta = vec![0.0; 2];
        report.model.posteriors(&vec![4.0; d], &mut theta).unwrap();
        assert!(theta[hi] > 0.999);
    }
}

#[test]
fn given_initial_centres_replace_the_seeding_and_fix_the_result() {
    let (data, _) = sample_truth(3000, 21);
    // Centres off the true means, so EM has work to do from them.
    let centres: Vec<f64> = TRUTH
        .means
        .iter()
        .flat_map(|m| m.iter().map(|v| v + 0.3))
        .collect();
    let params = |seed| {
        GmmParams::new(3)
            .seed(seed)
            .n_restarts(2)
            .initial_centres(centres.clone())
    };
    let a = params(0).fit(data.view()).unwrap();
    let b = params(99).fit(data.view()).unwrap();
    // The seed only drives the k-means++ seeding, which the given centres replace.
    assert_eq!(bits(&a.model), bits(&b.model));
    // Both restarts would start alike: one EM runs.
    assert_eq!(a.restart_log_likelihoods.len(), 1);
    let order = match_components(&a.model);
    for (k, &j) in order.iter().enumerate() {
        assert!(
            dist(a.model.mean(j).unwrap(), &TRUTH.means[k]) < 0.1,
            "component {k}"
        );
    }
    // A poor start (two centres in one cluster) is used as given: EM starts where the
    // k-means++ seeding, which finds the three clusters here, does not.
    let poor = vec![0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 1.5, 1.5, 0.0];
    let from_poor = GmmParams::new(3)
        .initial_centres(poor)
        .fit(data.view())
        .unwrap();
    let seeded = GmmParams::new(3).seed(99).fit(data.view()).unwrap();
    assert_eq!(
        seeded.log_likelihood_history[0],
        a.log_likelihood_history[0]
    );
    assert!(
        from_poor.log_likelihood_history[0] < seeded.log_likelihood_history[0] - 0.1,
        "{} vs {}",
        from_poor.log_likelihood_history[0],
        seeded.log_likelihood_history[0]
    );

    // Wrong shapes and non-finite centres are parameter errors naming the field.
    for bad in [vec![0.0; 8], vec![0.0; 6], vec![f64::NAN; 9]] {
        let e = GmmParams::new(3)
            .initial_centres(bad.clone())
            .fit(data.view())
            .unwrap_err();
        assert!(
            matches!(
                e,
                GmmError::InvalidParameter {
                    name: "initial_centres",
                    ..
                }
            ),
            "{bad:?}: {e}"
        );
    }
}
