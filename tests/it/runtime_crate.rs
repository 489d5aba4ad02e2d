//! The runtime crate reads what the toolchain writes: a tiny model of each kind is
//! trained with `tandem`'s learners, saved as a native file, loaded with
//! `tandem_runtime` alone (its own loaders and types, as a controller would), and its
//! evaluations are checked against the learner's own evaluation of the same model (the
//! SVM's decision function, the EM mixture's batch scores, the LPV-DS evaluator).

use std::path::Path;

use ndarray::{Array1, Array2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem::gmm::{fit_workspace_model, Criterion, GmmParams};
use tandem::lpvds::synthetic::{self, Recorded};
use tandem::lpvds::{fit, LpvDsParams};
use tandem::svm::{self, CpspParams};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

fn save(path: &Path, model: tandem::model::Model) {
    tandem::model::ModelFile::new(tandem::model::ModelMeta::now(), model)
        .save(path, false)
        .unwrap();
}

#[test]
fn a_boundary_trained_by_tandem_evaluates_the_same_in_the_runtime() {
    // Random configuration pairs of the default setup, labelled by whether any two
    // spheres come closer than the median of the closest distances (a stand-in for the
    // collision labels, balanced by construction).
    let setup = tandem::kinematics::Setup::embedded_default().unwrap();
    let pair = setup.arm_pair(0);
    let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
    let (dof, d) = (pair.first.dof(), pair.feature_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 400;
    let mut joints = Vec::with_capacity(n);
    let mut x = Array2::zeros((n, d));
    let mut closest = Vec::with_capacity(n);
    let mut f = vec![0.0; d];
    for i in 0..n {
        let qi: Vec<f64> = (0..dof).map(|_| rng.random_range(-1.5..1.5)).collect();
        let qj: Vec<f64> = (0..dof).map(|_| rng.random_range(-1.5..1.5)).collect();
        pair.features(&qi, &qj, &mut si, &mut sj, &mut f);
        x.row_mut(i).assign(&ndarray::ArrayView1::from(&f[..]));
        let min = si
            .points
            .iter()
            .flat_map(|p| sj.points.iter().map(move |q| (p - q).norm()))
            .fold(f64::INFINITY, f64::min);
        closest.push(min);
        joints.push((qi, qj));
    }
    let mut sorted = closest.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[n / 2];
    let y = Array1::from_iter(closest.iter().map(|&c| if c > median { 1.0 } else { -1.0 }));
    let (model, _) = svm::fit(&CpspParams::new(30, 10.0, 2.0).seed(3), x.view(), y.view()).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("boundary.tndm");
    let boundary = tandem::model::RbfBoundary::try_from(&model).unwrap();
    save(&path, tandem::model::Model::Boundary(boundary));

    // The controller's side: the runtime's loader, setup reader and pair evaluator.
    let loaded = tandem_runtime::ModelFile::load_boundary(&path).unwrap();
    let rt_setup = tandem_runtime::kinematics::Setup::embedded_default().unwrap();
    let mut eval = tandem_runtime::PairBoundaryEvaluator::new(
        rt_setup.arm_pair(0),
        loaded.clone(),
        tandem_runtime::model::PairOptions::default(),
    )
    .unwrap();
    let (mut gi, mut gj) = (vec![0.0; dof], vec![0.0; dof]);
    let mut signs_agree = 0;
    for (i, (qi, qj)) in joints.iter().enumerate().take(100) {
        let want = model.decision(x.row(i)).unwrap();
        let got = eval.gamma_gradient(qi, qj, &mut gi, &mut gj).unwrap();
        assert!(
            close(got, want, 1e-12),
            "pair {i}: runtime {got}, svm {want}"
        );
        assert!(close(
            loaded.gamma(x.row(i).as_slice().unwrap()).unwrap(),
            want,
            1e-12
        ));
        signs_agree += usize::from((got > 0.0) == (y[i] > 0.0));
        // dGamma/dq against central differences of the learner's decision function.
        let h = 1e-6;
        for k in [0, 3, dof - 1] {
            let mut at = |delta: f64| {
                let mut q = qi.clone();
                q[k] += delta;
                pair.features(&q, qj, &mut si, &mut sj, &mut f);
                model.decision(ndarray::ArrayView1::from(&f[..])).unwrap()
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!(close(gi[k], fd, 1e-5), "pair {i}, q{k}: {} vs {fd}", gi[k]);
        }
    }
    // The model learned something (so the comparison above is not of two constants).
    assert!(
        signs_agree > 70,
        "{signs_agree} of 100 training pairs on the right side"
    );
}

#[test]
fn a_workspace_gmm_fitted_by_tandem_evaluates_the_same_in_the_runtime() {
    // Two blobs of end-effector-like points.
    let points = Array2::from_shape_fn((600, 3), |(i, j)| {
        let c = if i < 300 { 0.2 } else { 0.7 };
        let t = (i * 7 + j * 13) as f64;
        c + 0.05 * (t * 0.37).sin() + 0.03 * (t * 1.91).cos()
    });
    let base = GmmParams::new(1).seed(3).n_restarts(1).reg(1e-4);
    let fit = fit_workspace_model(
        points.view(),
        &base,
        1..=3,
        Criterion::Bic,
        0.01,
        &mut |_, _| {},
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("workspace-left.tndm");
    save(&path, tandem::model::Model::WorkspaceGmm(fit.model.clone()));

    let ws = tandem_runtime::ModelFile::load_workspace(&path).unwrap();
    assert_eq!(ws.threshold(), fit.threshold.pdf);
    let best = fit.selection.best_model();
    assert!(best.n_components() >= 2, "the blobs need two components");
    let scores = best.score_samples(points.view()).unwrap();
    let mut feasible = 0;
    for (i, row) in points.outer_iter().enumerate() {
        let x = row.as_slice().unwrap();
        let got = ws.log_pdf(x).unwrap();
        assert!(
            close(got, scores[i], 1e-12),
            "point {i}: {got} vs {}",
            scores[i]
        );
        let joint = tandem_runtime::joint_feasibility(&[(&ws, x), (&ws, x)]).unwrap();
        assert_eq!(joint.feasible, ws.is_feasible(x).unwrap(), "point {i}");
        feasible += usize::from(ws.is_feasible(x).unwrap());
    }
    // The 1% quantile threshold: 99% of the training points are feasible.
    assert!(feasible >= 594, "{feasible} of 600 feasible");
    assert!(!ws.is_feasible(&[3.0, 3.0, 3.0]).unwrap());
}

#[test]
fn an_lpvds_fitted_by_tandem_evaluates_the_same_in_the_runtime() {
    let truth = synthetic::first_order_2d().unwrap();
    let demos = synthetic::demonstrations_2d(&truth, 0.005, 11, Recorded::Positions).unwrap();
    let params = LpvDsParams::first_order().scheduling(truth.gmm().clone());
    let fitted = fit(&demos, &params, |_| {}).unwrap().model;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ds.tndm");
    let runtime_model = tandem::model::LpvDsModel::try_from(&fitted).unwrap();
    save(&path, tandem::model::Model::LpvDs(runtime_model));

    let ds = tandem_runtime::ModelFile::load_lpvds(&path).unwrap();
    assert!(ds.is_certified());
    assert!(close(ds.certificate().unwrap(), fitted.certificate(), 1e-9));
    let mut learner = fitted.evaluator();
    let (mut theta, mut v, mut want) = (vec![0.0; ds.n_components()], [0.0; 2], [0.0; 2]);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let x = [rng.random_range(-15.0..15.0), rng.random_range(-15.0..15.0)];
        ds.velocity(&x, &mut theta, &mut v).unwrap();
        learner.velocity(&x, &mut want).unwrap();
        for k in 0..2 {
            assert!(close(v[k], want[k], 1e-12), "x {x:?}: {v:?} vs {want:?}");
        }
        assert!((theta.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    // At the attractor the velocity vanishes.
    ds.velocity(ds.attractor(), &mut theta, &mut v).unwrap();
    assert!(v.iter().all(|c| c.abs() < 1e-12), "{v:?}");
}

#[test]
fn the_runtime_refuses_a_file_of_the_wrong_kind_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("b.tndm");
    let b = tandem::model::RbfBoundary::new(2, 0.5, 0.0, vec![0.0, 1.0], vec![1.0]).unwrap();
    save(&path, tandem::model::Model::Boundary(b));
    let e = tandem_runtime::ModelFile::load_workspace(&path).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("b.tndm") && msg.contains("boundary"), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");
    std::fs::write(&path, b"TNDM\x01\x00").unwrap();
    assert!(tandem_runtime::ModelFile::load_boundary(&path)
        .unwrap_err()
        .to_string()
        .contains("truncated"));
}
