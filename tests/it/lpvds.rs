//! Tests of `tandem::lpvds`: solver layout, filter, DTW, input errors, recovery of known
//! first- and second-order systems, the stability constraint on unstable data, and the
//! shipped demonstrations.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use ndarray::{arr1, arr2, Array1, Array2, Array3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tandem::gmm::GaussianMixture;
use tandem::learn::Params;
use tandem::lpvds::sdp::{Affine, ConicProgram};
use tandem::lpvds::synthetic::{self, Recorded};
use tandem::lpvds::{
    dtw_distance, fit, fit_directory, load_demonstrations, read_demonstration, ComponentCount,
    Constraint, ConstraintKind, Demonstration, LpvDs, LpvDsError, LpvDsParams, Order,
    SavitzkyGolay, Stage,
};

/// One component at the origin with covariance 4 I: the scheduling of a single linear DS.
fn one_wide_component() -> GaussianMixture {
    GaussianMixture::new(
        arr1(&[1.0]).view(),
        arr2(&[[0.0, 0.0]]).view(),
        Array3::from_shape_vec((1, 2, 2), vec![4.0, 0.0, 0.0, 4.0])
            .unwrap()
            .view(),
    )
    .unwrap()
}

fn shipped_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/demos/synthetic-2d")
}

/// `||A_hat - A||_F / ||A||_F` over all components stacked.
fn relative_error(fitted: &[DMatrix<f64>], truth: &[DMatrix<f64>]) -> f64 {
    let num: f64 = fitted
        .iter()
        .zip(truth)
        .map(|(f, t)| (f - t).norm_squared())
        .sum();
    let den: f64 = truth.iter().map(|t| t.norm_squared()).sum();
    (num / den).sqrt()
}

// ---------------------------------------------------------------- Clarabel PSD layout

/// Nearest PSD matrix in the Frobenius norm (known answer: clip the negative
/// eigenvalues) and the largest eigenvalue as `min s: s I - C >= 0`, on a 4x4 matrix
/// with distinct off-diagonal entries, so a wrong triangle, column order or sqrt(2)
/// scaling in the PSD-cone vectorisation changes the answer.
#[test]
fn clarabel_psd_triangle_layout_4x4() {
    let c = DMatrix::from_row_slice(
        4,
        4,
        &[
            2.0, -1.0, 0.5, 3.0, //
            -1.0, 1.0, -2.0, 0.25, //
            0.5, -2.0, -1.5, 1.0, //
            3.0, 0.25, 1.0, 0.5,
        ],
    );
    let eig = c.clone().symmetric_eigen();
    let clipped = eig.eigenvalues.map(|l: f64| l.max(0.0));
    let expected =
        &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose();
    assert!(
        eig.eigenvalues.min() < -0.5,
        "test matrix must be indefinite"
    );

    let mut prog = ConicProgram::new();
    let vars = prog.add_variables(16); // X row-major, symmetrised by add_psd
    let t = prog.add_variable();
    prog.minimise(t, 1.0);
    let x = |i: usize, j: usize| Affine::var(vars.start + 4 * i.min(j) + i.max(j), 1.0);
    let mut residual = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            let mut e = x(i, j);
            e.constant -= c[(i, j)];
            residual.push(e);
        }
    }
    prog.add_second_order_cone(Affine::var(t, 1.0), residual);
    let matrix: Vec<Affine> = (0..16).map(|k| x(k / 4, k % 4)).collect();
    prog.add_psd(4, &matrix);
    let sol = prog.solve().expect("nearest PSD problem solves");
    let got = DMatrix::from_fn(4, 4, |i, j| sol.x[vars.start + 4 * i.min(j) + i.max(j)]);
    // Interior-point accuracy on the solution is ~1e-6 here (the objective is flat at
    // the optimum); a layout mistake moves entries by O(0.1).
    assert!(
        (&got - &expected).amax() < 1e-4,
        "nearest PSD mismatch:\n{got}\nvs\n{expected}"
    );
    let dist = (&c - &expected).norm();
    assert!((sol.objective - dist).abs() < 1e-6);

    // lambda_max(C) = min s subject to s I - C >= 0.
    let mut prog = ConicProgram::new();
    let s = prog.add_variable();
    prog.minimise(s, 1.0);
    let m: Vec<Affine> = (0..16)
        .map(|k| {
            let (i, j) = (k / 4, k % 4);
            let mut e = Affine::constant(-c[(i, j)]);
            if i == j {
                e.add_term(s, 1.0);
            }
            e
        })
        .collect();
    prog.add_psd(4, &m);
    let sol = prog.solve().expect("max eigenvalue problem solves");
    assert!((sol.x[s] - eig.eigenvalues.max()).abs() < 1e-6);
}

// ------------------------------------------------------------------- Savitzky-Golay

#[test]
fn savitzky_golay_is_exact_on_polynomials_up_to_its_order() {
    let f = |t: f64| 1.0 + 2.0 * t - 0.5 * t * t + 0.3 * t * t * t;
    let df = |t: f64| 2.0 - t + 0.9 * t * t;
    let ddf = |t: f64| -1.0 + 1.8 * t;
    let filter = SavitzkyGolay::new(11, 3).unwrap();
    // Uniform and jittered (non-uniform) time stamps, edges included.
    for jitter in [0.0, 0.3] {
        let time: Vec<f64> = (0..40)
            .map(|i| 0.05 * i as f64 + jitter * 0.05 * ((i * 7 % 5) as f64 / 5.0 - 0.4))
            .collect();
        let values = Array2::from_shape_fn((40, 1), |(i, _)| f(time[i]));
        for (deriv, g) in [(0usize, &f as &dyn Fn(f64) -> f64), (1, &df), (2, &ddf)] {
            let out = filter.apply(&time, values.view(), deriv).unwrap();
            for (i, &t) in time.iter().enumerate() {
                assert!(
                    (out[[i, 0]] - g(t)).abs() < 1e-8,
                    "deriv {deriv} at sample {i} (jitter {jitter}): {} vs {}",
                    out[[i, 0]],
                    g(t)
                );
            }
        }
    }
    // The classical 5-point quadratic smoothing coefficients (-3, 12, 17, 12, -3) / 35.
    let c = SavitzkyGolay::new(5, 2).unwrap().coefficients(0).unwrap();
    for (got, want) in c.iter().zip([-3.0, 12.0, 17.0, 12.0, -3.0]) {
        assert!((got - want / 35.0).abs() < 1e-12);
    }
    assert!(SavitzkyGolay::new(4, 2).is_err());
    assert!(SavitzkyGolay::new(5, 5).is_err());
}

// ------------------------------------------------------------------------------ DTW

#[test]
fn dtw_on_hand_examples() {
    let line = |v: &[f64]| Array2::from_shape_vec((v.len(), 1), v.to_vec()).unwrap();
    // A repeated sample aligns at no cost.
    assert_eq!(
        dtw_distance(
            line(&[0.0, 1.0, 2.0]).view(),
            line(&[0.0, 0.0, 1.0, 2.0, 2.0]).view()
        ),
        0.0
    );
    // Endpoints must align: |0-0| + |1-2| = 1.
    assert_eq!(
        dtw_distance(line(&[0.0, 1.0]).view(), line(&[0.0, 2.0]).view()),
        1.0
    );
    // [0, 5] vs [0, 1, 5]: 1 aligns to 0 or 5 at best: cost 1.
    assert_eq!(
        dtw_distance(line(&[0.0, 5.0]).view(), line(&[0.0, 1.0, 5.0]).view()),
        1.0
    );
    // 2-D: both points of a align to the single point of b: 1 + sqrt(2).
    let a = arr2(&[[0.0, 0.0], [1.0, 0.0]]);
    let b = arr2(&[[0.0, 1.0]]);
    assert!((dtw_distance(a.view(), b.view()) - (1.0 + 2f64.sqrt())).abs() < 1e-12);
    // Symmetric.
    assert_eq!(
        dtw_distance(b.view(), a.view()),
        dtw_distance(a.view(), b.view())
    );
    let empty = Array2::<f64>::zeros((0, 2));
    assert_eq!(dtw_distance(empty.view(), a.view()), f64::INFINITY);
}

// ------------------------------------------------------------------- bad inputs

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn csv_rows(n: usize) -> String {
    let mut s = String::from("t,x1,x2\n");
    for i in 0..n {
        let t = i as f64 * 0.1;
        s += &format!("{t},{},{}\n", 1.0 - t, 0.5 - 0.5 * t);
    }
    s
}

#[test]
fn bad_inputs_give_typed_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Empty directory.
    let err = load_demonstrations(dir.path()).unwrap_err();
    assert!(matches!(err, LpvDsError::EmptyDirectory { .. }), "{err}");

    // NaN: file, line and column named.
    let p = write(dir.path(), "nan.csv", "t,x1,x2\n0,1,2\n0.1,NaN,2\n");
    let err = read_demonstration(&p).unwrap_err();
    assert!(
        matches!(
            err,
            LpvDsError::NonFinite {
                line: 3,
                column: 2,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("nan.csv:3:2"), "{err}");

    // Non-monotonic time.
    let p = write(dir.path(), "time.csv", "t,x1\n0,1\n0.2,2\n0.1,3\n");
    let err = read_demonstration(&p).unwrap_err();
    assert!(
        matches!(err, LpvDsError::NonMonotonicTime { line: 4, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("time.csv:4"), "{err}");

    // Not a number; ragged row; bad header.
    let p = write(dir.path(), "parse.csv", "t,x1\n0,1\n0.1,abc\n");
    assert!(matches!(
        read_demonstration(&p).unwrap_err(),
        LpvDsError::Parse {
            line: 3,
            column: 2,
            ..
        }
    ));
    let p = write(dir.path(), "ragged.csv", "t,x1\n0,1,4\n");
    assert!(matches!(
        read_demonstration(&p).unwrap_err(),
        LpvDsError::RowLength { line: 2, .. }
    ));
    let p = write(dir.path(), "header.csv", "t,x1,v2\n0,1,4\n");
    assert!(matches!(
        read_demonstration(&p).unwrap_err(),
        LpvDsError::Header { .. }
    ));
    for name in [
        "nan.csv",
        "time.csv",
        "parse.csv",
        "ragged.csv",
        "header.csv",
    ] {
        std::fs::remove_file(dir.path().join(name)).unwrap();
    }

    // Differing dimensions across files.
    write(dir.path(), "a.csv", &csv_rows(30));
    write(dir.path(), "b.csv", "t,x1\n0,1\n0.1,2\n");
    let err = load_demonstrations(dir.path()).unwrap_err();
    assert!(
        matches!(
            err,
            LpvDsError::DimensionMismatch {
                expected: 2,
                got: 1,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string().contains("b.csv") && err.to_string().contains("a.csv"),
        "{err}"
    );
    std::fs::remove_file(dir.path().join("b.csv")).unwrap();

    // Fewer samples than the filter window (positions only, so SG is needed).
    write(dir.path(), "short.csv", &csv_rows(10));
    let err = fit_directory(dir.path(), &LpvDsParams::first_order(), |_| {}).unwrap_err();
    assert!(
        matches!(
            err,
            LpvDsError::TooFewSamples {
                samples: 10,
                window: 15,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("short.csv"), "{err}");
    assert_eq!(err.to_string().lines().count(), 1);
}

#[test]
fn params_check_rejects_bad_combinations() {
    let second = LpvDsParams::second_order();
    assert!(second.clone().constraint(Constraint::O1).check().is_err());
    assert!(LpvDsParams::first_order()
        .constraint(Constraint::Alternating)
        .check()
        .is_err());
    assert!(LpvDsParams::first_order().eps(0.0).check().is_err());
    assert!(LpvDsParams::first_order()
        .savitzky_golay(14, 3)
        .check()
        .is_err());
    assert!(LpvDsParams::first_order()
        .components(ComponentCount::Auto { min: 3, max: 2 })
        .check()
        .is_err());
    let not_pd = Constraint::GivenP(vec![vec![1.0, 2.0], vec![2.0, 1.0]]);
    assert!(LpvDsParams::first_order()
        .constraint(not_pd)
        .check()
        .is_err());
    assert!(LpvDsParams::first_order().check().is_ok() && second.check().is_ok());
}

// ---------------------------------------------------------------- first order

#[test]
fn first_order_recovers_a_known_stable_system() {
    let truth = synthetic::first_order_2d().unwrap();
    assert!(truth.certificate() < 0.0);
    let demos = synthetic::demonstrations_2d(&truth, 0.005, 11, Recorded::Positions).unwrap();
    let params = LpvDsParams::first_order().scheduling(truth.gmm().clone());
    let mut stages = Vec::new();
    let fitted = fit(&demos, &params, |s| stages.push(s)).unwrap();
    let err = relative_error(&fitted.model.a_matrices(), &truth.a_matrices());
    println!(
        "first order: relative error {err:.4}, certificate {:.4e}, metrics {:?}",
        fitted.model.certificate(),
        fitted
            .report
            .metrics
            .as_ref()
            .map(|m| (m.rmse, m.e_dot, m.dtw_mean))
    );
    // Noise 0.005 on positions of magnitude ~10 differentiated over a 15-sample window
    // gives velocity noise ~0.05 against velocities ~1-10: the least-squares estimate
    // lands within a few percent; 0.05 leaves margin without hiding a wrong model
    // (swapping A_1 and A_2 gives ~0.9).
    assert!(err < 0.05, "relative Frobenius error {err}");
    assert!(fitted.model.certificate() <= -params.eps + 1e-6);
    assert_eq!(fitted.model.constraint(), ConstraintKind::Pqlf);
    let metrics = fitted.report.metrics.as_ref().unwrap();
    assert!(metrics.all_converged, "{metrics:?}");
    // On noisy data RMSE and e_dot are dominated by differentiated noise near the
    // target; the fit must do at least as well as the true system on the same samples.
    let prepared = tandem::lpvds::prepare_demonstrations(
        &demos,
        &params.filter().unwrap(),
        Some(fitted.model.attractor()),
    )
    .unwrap();
    let opts = tandem::lpvds::ReproductionOptions {
        dt: 0.01,
        time_limit_factor: 3.0,
        convergence_tol: 0.01,
    };
    let true_metrics = tandem::lpvds::metrics::evaluate(&truth, &prepared, &opts).unwrap();
    println!(
        "true system on the same data: {:?}",
        (true_metrics.rmse, true_metrics.e_dot, true_metrics.dtw_mean)
    );
    assert!(
        metrics.rmse <= true_metrics.rmse * 1.001,
        "{} vs {}",
        metrics.rmse,
        true_metrics.rmse
    );
    assert!(
        metrics.e_dot <= true_metrics.e_dot * 1.05,
        "{} vs {}",
        metrics.e_dot,
        true_metrics.e_dot
    );
    assert!(
        metrics.dtw_mean <= 2.0 * true_metrics.dtw_mean + 1.0,
        "{} vs {}",
        metrics.dtw_mean,
        true_metrics.dtw_mean
    );
    assert_eq!(
        stages,
        vec![
            Stage::Smoothing,
            Stage::Gmm,
            Stage::PEstimation,
            Stage::Sdp,
            Stage::Certificate,
            Stage::Reproduction
        ]
    );
    // The attractor is the mean of the final points: close to the true one.
    let target_err = (fitted.model.attractor()[0] - 2.0).hypot(fitted.model.attractor()[1] + 1.0);
    assert!(target_err < 0.02, "{:?}", fitted.model.attractor());
}

/// A spiral outward: the best least-squares fit is unstable; every constrained fit is
/// certified and refuses nothing, the unconstrained one is refused without
/// `allow_unstable`.
#[test]
fn unstable_data_is_fitted_under_the_constraint() {
    let single = one_wide_component();
    let spiral = LpvDs::new(
        Order::First,
        single.clone(),
        vec![0.3, -1.0, 1.0, 0.3],
        vec![1.0, 0.0, 0.0, 1.0],
        vec![0.0, 0.0],
        1e-3,
        ConstraintKind::Unconstrained,
    )
    .unwrap();
    assert!(spiral.certificate() > 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let demos: Vec<Demonstration> = [[0.5, 0.0], [0.0, -0.4], [-0.3, 0.3]]
        .iter()
        .map(|s| {
            synthetic::simulate(
                &spiral,
                s,
                0.01,
                300,
                0.0,
                &mut rng,
                Recorded::PositionsVelocities,
            )
            .unwrap()
        })
        .collect();
    let base = LpvDsParams::first_order()
        .scheduling(single)
        .reproduce(false);
    let base = LpvDsParams {
        target: Some(vec![0.0, 0.0]),
        ..base
    };

    let free = fit(
        &demos,
        &base
            .clone()
            .constraint(Constraint::Unconstrained)
            .allow_unstable(true),
        |_| {},
    )
    .unwrap();
    assert!(
        free.model.certificate() > 0.1,
        "unconstrained fit should be unstable: {}",
        free.model.certificate()
    );
    assert!(relative_error(&free.model.a_matrices(), &spiral.a_matrices()) < 1e-3);
    let refused = fit(
        &demos,
        &base.clone().constraint(Constraint::Unconstrained),
        |_| {},
    )
    .unwrap_err();
    assert!(matches!(refused, LpvDsError::Unstable { .. }), "{refused}");

    for constraint in [Constraint::O1, Constraint::Pqlf] {
        let fitted = fit(&demos, &base.clone().constraint(constraint.clone()), |_| {}).unwrap();
        let c = fitted.model.certificate();
        assert!(
            c < 0.0 && c <= -base.eps + 1e-6,
            "{constraint:?}: certificate {c}"
        );
        assert!(fitted.report.objective >= fitted.report.unconstrained_objective);
        let eig = fitted.model.a_matrix(0).unwrap().complex_eigenvalues();
        assert!(eig.iter().all(|l| l.re < 0.0), "{constraint:?}: {eig}");
    }
}

#[test]
fn shipped_demos_fit_with_bic_and_both_first_order_constraints() {
    let dir = shipped_dir();
    let demos = load_demonstrations(&dir).unwrap();
    assert_eq!(demos.len(), 7);
    assert!(demos
        .iter()
        .all(|d| d.len() == 1000 && d.velocity.is_none()));
    for constraint in [Constraint::O1, Constraint::Pqlf] {
        let params = LpvDsParams::first_order().constraint(constraint.clone());
        let mut stages = Vec::new();
        let fitted = fit_directory(&dir, &params, |s| stages.push(s)).unwrap();
        let m = fitted.report.metrics.as_ref().unwrap();
        println!(
            "shipped {constraint:?}: K {} certificate {:.3e} rmse {:.4} e_dot {:.4} dtw {:.3} margin {:?}",
            fitted.model.n_components(),
            fitted.model.certificate(),
            m.rmse,
            m.e_dot,
            m.dtw_mean,
            fitted.report.p_margin
        );
        assert!(fitted.model.certificate() < 0.0);
        assert!(m.all_converged, "{m:?}");
        assert!(!fitted.report.gmm_selection.is_empty());
        assert_eq!(stages[0], Stage::Loading);
        if constraint == Constraint::Pqlf {
            assert!(stages.contains(&Stage::PEstimation));
            // The demonstrations come from a system with V = |x|^2: a Lyapunov function
            // agreeing with every sample exists, so the estimated margin is positive.
            assert!(fitted.report.p_margin.unwrap() > 0.0);
        }
    }
}

/// The shipped files are exactly what the committed generator writes; run with
/// `TANDEM_REGENERATE_DEMOS=1` to rewrite them.
#[test]
fn shipped_demos_match_the_generator() {
    if std::env::var_os("TANDEM_REGENERATE_DEMOS").is_some() {
        synthetic::write_synthetic_2d(&shipped_dir()).unwrap();
    }
    let tmp = tempfile::tempdir().unwrap();
    synthetic::write_synthetic_2d(tmp.path()).unwrap();
    let mut total = 0;
    for i in 0..7 {
        let name = format!("demo_{i}.csv");
        let fresh = std::fs::read_to_string(tmp.path().join(&name)).unwrap();
        let shipped = std::fs::read_to_string(shipped_dir().join(&name)).unwrap();
        assert!(fresh == shipped, "{name} differs from the generator");
        total += shipped.len();
    }
    assert!(total < 400_000, "shipped set is {total} bytes");
}

// --------------------------------------------------------------- second order

#[test]
fn second_order_recovers_a_known_stable_system() {
    let truth = synthetic::second_order_2d().unwrap();
    assert!(truth.certificate() < 0.0);
    let demos =
        synthetic::demonstrations_2d(&truth, 0.001, 5, Recorded::PositionsVelocities).unwrap();
    let params = LpvDsParams::second_order().scheduling(truth.gmm().clone());
    let mut iterations = Vec::new();
    let fitted = fit(&demos, &params, |s| {
        if let Stage::Alternation {
            iteration,
            objective,
        } = s
        {
            iterations.push((iteration, objective));
        }
    })
    .unwrap();
    let err = relative_error(&fitted.model.a_matrices(), &truth.a_matrices());
    println!(
        "second order: relative error {err:.4}, certificate {:.4e}, alternations {}, history {:?}, metrics {:?}",
        fitted.model.certificate(),
        fitted.report.alternations,
        fitted.report.objective_history,
        fitted.report.metrics.as_ref().map(|m| (m.rmse, m.e_dot, m.dtw_mean))
    );
    // Full 4x4 matrices compared, including the exact [0, I] rows, so the error is
    // that of A1_k, A2_k diluted by at most sqrt(2); accelerations are SG derivatives
    // of velocities with noise 0.001.
    assert!(err < 0.05, "relative Frobenius error {err}");
    assert!(fitted.model.certificate() <= -params.eps + 1e-6);
    assert_eq!(fitted.report.alternations, iterations.len());
    assert!(fitted.report.alternations >= 1);
    // The objective never increases across alternations' accepted steps.
    let best = fitted.report.objective;
    assert!(best <= fitted.report.objective_history[0] * (1.0 + 1e-9));
    assert!(fitted.report.metrics.as_ref().unwrap().all_converged);
    let a0 = fitted.model.a_matrix(0).unwrap();
    assert_eq!(
        a0.view((0, 0), (2, 4)),
        DMatrix::from_row_slice(2, 4, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    );
}

// ------------------------------------------------------------- model and evaluator

#[test]
fn model_serde_round_trip_and_evaluation() {
    let truth = synthetic::first_order_2d().unwrap();
    let json = serde_json::to_string(&truth).unwrap();
    let back: LpvDs = serde_json::from_str(&json).unwrap();
    assert_eq!(back, truth);
    let tampered = json.replace(
        &format!(
            "\"certificate\":{}",
            serde_json::to_string(&truth.certificate()).unwrap()
        ),
        "\"certificate\":-100.0",
    );
    assert_ne!(tampered, json);
    assert!(serde_json::from_str::<LpvDs>(&tampered).is_err());

    let mut eval = truth.evaluator();
    let mut out = [1.0; 2];
    eval.velocity(truth.attractor(), &mut out).unwrap();
    assert_eq!(out, [0.0, 0.0]);
    // Far from both components theta is uniform: x_dot = (A_1 + A_2)/2 (x - x*).
    let x = [2.0 + 1e4, -1.0];
    eval.velocity(&x, &mut out).unwrap();
    let mean = (truth.a_matrix(0).unwrap() + truth.a_matrix(1).unwrap()) * 0.5;
    let want = &mean * nalgebra::DVector::from_vec(vec![1e4, 0.0]);
    assert!((out[0] - want[0]).abs() < 1e-6 && (out[1] - want[1]).abs() < 1e-6);
    assert!(matches!(
        eval.velocity(&[1.0], &mut out),
        Err(LpvDsError::InputLength { .. })
    ));
    assert!(matches!(
        eval.acceleration(&x, &x, &mut out),
        Err(LpvDsError::WrongOrder { .. })
    ));

    let second = synthetic::second_order_2d().unwrap();
    let mut eval = second.evaluator();
    eval.acceleration(&[3.0, -1.0], &[0.0, 0.0], &mut out)
        .unwrap();
    // Near zero velocity both components share A1 = -W: a = -W (x - x*).
    assert!(
        (out[0] + 4.0).abs() < 1e-9 && (out[1] + 0.5).abs() < 1e-9,
        "{out:?}"
    );
    let _ = Array1::<f64>::zeros(0);
}

/// A given P: the true system's P makes the LMI feasible, the fit keeps that P and
/// its certificate is negative.
#[test]
fn second_order_with_given_p_keeps_it() {
    let truth = synthetic::second_order_2d().unwrap();
    let demos =
        synthetic::demonstrations_2d(&truth, 0.001, 9, Recorded::PositionsVelocities).unwrap();
    let p = truth.p_matrix();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| p[(i, j)]).collect())
        .collect();
    let params = LpvDsParams::second_order()
        .scheduling(truth.gmm().clone())
        .constraint(Constraint::GivenP(rows))
        .reproduce(false);
    let fitted = fit(&demos, &params, |_| {}).unwrap();
    assert_eq!(fitted.model.constraint(), ConstraintKind::GivenP);
    assert!((fitted.model.p_matrix() - &p).amax() < 1e-12);
    assert!(fitted.model.certificate() <= -params.eps + 1e-6);
    assert!(relative_error(&fitted.model.a_matrices(), &truth.a_matrices()) < 0.05);
    // A wrongly sized P is a parameter error, not a panic.
    let bad = params
        .clone()
        .constraint(Constraint::GivenP(vec![vec![1.0, 0.0], vec![0.0, 1.0]]));
    assert!(matches!(
        fit(&demos, &bad, |_| {}),
        Err(LpvDsError::InvalidParameter { .. })
    ));
}

/// Second-order data from a negatively damped oscillator: no stable fit reproduces it,
/// the alternation still returns a certified model (and the unconstrained fit is not).
#[test]
fn second_order_unstable_data_is_fitted_under_the_shared_p() {
    let single = GaussianMixture::new(
        arr1(&[1.0]).view(),
        arr2(&[[0.0, 0.0, 0.0, 0.0]]).view(),
        Array3::from_shape_fn((1, 4, 4), |(_, i, j)| if i == j { 4.0 } else { 0.0 }).view(),
    )
    .unwrap();
    #[rustfmt::skip]
    let a = vec![
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        -4.0, 0.5, 0.2, 0.0,
        0.5, -3.0, 0.0, 0.3,
    ];
    let unstable = LpvDs::new(
        Order::Second,
        single.clone(),
        a,
        DMatrix::<f64>::identity(4, 4).as_slice().to_vec(),
        vec![0.0, 0.0],
        1e-4,
        ConstraintKind::Unconstrained,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let demos: Vec<Demonstration> = [[0.5, 0.0], [0.0, -0.4], [-0.3, 0.3]]
        .iter()
        .map(|s| {
            synthetic::simulate(
                &unstable,
                s,
                0.01,
                300,
                0.0,
                &mut rng,
                Recorded::PositionsVelocities,
            )
            .unwrap()
        })
        .collect();
    let params = LpvDsParams {
        target: Some(vec![0.0, 0.0]),
        ..LpvDsParams::second_order()
            .scheduling(single)
            .reproduce(false)
    };
    let free = fit(
        &demos,
        &params
            .clone()
            .constraint(Constraint::Unconstrained)
            .allow_unstable(true),
        |_| {},
    )
    .unwrap();
    assert!(
        free.model.certificate() > 0.0,
        "{}",
        free.model.certificate()
    );
    let fitted = fit(&demos, &params, |_| {}).unwrap();
    println!(
        "unstable second order: certificate {:.3e}, alternations {}, history {:?}",
        fitted.model.certificate(),
        fitted.report.alternations,
        fitted.report.objective_history
    );
    assert!(fitted.model.certificate() <= -params.eps + 1e-6);
    assert!(fitted.report.objective >= free.report.objective);
    let history = &fitted.report.objective_history;
    // The alternation ran (the unconstrained optimum is infeasible) and every accepted
    // step improved the objective.
    assert!(fitted.report.alternations > 2, "{history:?}");
    assert!(
        history.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-6)),
        "{history:?}"
    );
}

/// The P search of P-QLF starts from the better of the estimated P and the identity and
/// keeps its best point: its objective is no worse than either fit's, and it stays
/// certified. Data of the stable `A = [[-1, 6], [0, -1]]`, which no A with
/// `A + A^T < 0` matches: the searched P must fit it far better than O1.
#[test]
fn pqlf_search_is_no_worse_than_the_estimate_or_o1() {
    let single = one_wide_component();
    let shear = LpvDs::new(
        Order::First,
        single.clone(),
        vec![-1.0, 6.0, 0.0, -1.0],
        vec![1.0, 0.0, 0.0, 1.0],
        vec![0.0, 0.0],
        1e-3,
        ConstraintKind::Unconstrained,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let demos: Vec<Demonstration> = [[0.5, 0.5], [-0.4, 0.3], [0.2, -0.5]]
        .iter()
        .map(|s| {
            let r = Recorded::PositionsVelocities;
            synthetic::simulate(&shear, s, 0.01, 400, 0.0, &mut rng, r).unwrap()
        })
        .collect();
    let base = LpvDsParams {
        target: Some(vec![0.0, 0.0]),
        ..LpvDsParams::first_order()
            .scheduling(single)
            .reproduce(false)
    };
    let objective = |p: LpvDsParams| {
        let f = fit(&demos, &p, |_| {}).unwrap();
        assert!(f.model.certificate() < 0.0);
        f.report.objective
    };
    let o1 = objective(base.clone().constraint(Constraint::O1));
    let mut no_search = base.clone().constraint(Constraint::Pqlf);
    no_search.pqlf_search_evals = 0;
    let estimate = objective(no_search);
    let searched = objective(base.clone().constraint(Constraint::Pqlf));
    println!("objectives: o1 {o1:.6e}, estimated P {estimate:.6e}, searched P {searched:.6e}");
    assert!(searched <= o1 * (1.0 + 1e-9) && searched <= estimate * (1.0 + 1e-9));
    assert!(searched < 0.2 * o1, "{searched} vs O1 {o1}");
}
