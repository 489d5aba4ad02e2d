//! Runtime evaluation: dGamma/dq of an arm pair against central finite differences
//! through forward kinematics, the f32 basis path, gradient normalisation, workspace
//! feasibility relative to the base, and the LPV-DS velocity.

use std::path::Path;

use nalgebra::{IsometryMatrix3, Point3, Translation3};
use ndarray::{arr1, arr2, arr3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem::gmm::GaussianMixture;
use tandem::kinematics::{ArmPair, Setup};
use tandem::model::*;

fn pair() -> ArmPair {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("kinematics/dual-iiwa.toml");
    Setup::from_file(&path).unwrap().arm_pair(0)
}

fn random_q(rng: &mut ChaCha8Rng, pair: &ArmPair, first: bool) -> Vec<f64> {
    let arm = if first { &pair.first } else { &pair.second };
    arm.robot
        .joints()
        .iter()
        .map(|j| rng.random_range(j.limits.lower..j.limits.upper))
        .collect()
}

/// A boundary whose 36-D basis vectors are feature vectors of random configurations
/// (so that at random q many kernels are non-negligible), with random signed weights.
fn random_pair_boundary(rng: &mut ChaCha8Rng, pair: &ArmPair, k: usize) -> RbfBoundary {
    let d = pair.feature_dim();
    let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
    let mut f = vec![0.0; d];
    let mut basis = Vec::with_capacity(k * d);
    for _ in 0..k {
        let (qi, qj) = (random_q(rng, pair, true), random_q(rng, pair, false));
        pair.features(&qi, &qj, &mut si, &mut sj, &mut f);
        basis.extend(f.iter().map(|v| v + rng.random_range(-0.05..0.05)));
    }
    let weights = (0..k).map(|_| rng.random_range(-10.0..10.0)).collect();
    RbfBoundary::new(d, 0.7, 0.3, basis, weights).unwrap()
}

#[test]
fn joint_gradient_matches_central_differences_through_fk() {
    let mut rng = ChaCha8Rng::seed_from_u64(36);
    let pair = pair();
    assert_eq!(pair.feature_dim(), 36);
    let b = random_pair_boundary(&mut rng, &pair, 300);
    let mut eval = PairBoundaryEvaluator::new(pair.clone(), b, PairOptions::default()).unwrap();
    let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
    let h = 1e-6;
    for _ in 0..20 {
        let qi = random_q(&mut rng, &pair, true);
        let qj = random_q(&mut rng, &pair, false);
        let gamma = eval.gamma_gradient(&qi, &qj, &mut gi, &mut gj).unwrap();
        assert_eq!(eval.gamma(&qi, &qj).unwrap(), gamma);
        let scale = gi.iter().chain(&gj).fold(1e-3f64, |m, v| m.max(v.abs()));
        for a in 0..14 {
            let (mut qp, mut qm) = ((qi.clone(), qj.clone()), (qi.clone(), qj.clone()));
            if a < 7 {
                qp.0[a] += h;
                qm.0[a] -= h;
            } else {
                qp.1[a - 7] += h;
                qm.1[a - 7] -= h;
            }
            let fd =
                (eval.gamma(&qp.0, &qp.1).unwrap() - eval.gamma(&qm.0, &qm.1).unwrap()) / (2.0 * h);
            let an = if a < 7 { gi[a] } else { gj[a - 7] };
            assert!(
                (fd - an).abs() <= 1e-6 * scale,
                "joint {a}: analytic {an}, fd {fd}"
            );
        }
    }
}

#[test]
fn normalised_gradients_are_unit_and_parallel() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let pair = pair();
    let b = random_pair_boundary(&mut rng, &pair, 100);
    let mut plain =
        PairBoundaryEvaluator::new(pair.clone(), b.clone(), PairOptions::default()).unwrap();
    let mut unit = PairBoundaryEvaluator::new(
        pair.clone(),
        b,
        PairOptions {
            normalise_arm_gradients: true,
        },
    )
    .unwrap();
    let (qi, qj) = (
        random_q(&mut rng, &pair, true),
        random_q(&mut rng, &pair, false),
    );
    let (mut gi, mut gj, mut ui, mut uj) = ([0.0; 7], [0.0; 7], [0.0; 7], [0.0; 7]);
    let g1 = plain.gamma_gradient(&qi, &qj, &mut gi, &mut gj).unwrap();
    let g2 = unit.gamma_gradient(&qi, &qj, &mut ui, &mut uj).unwrap();
    assert_eq!(g1, g2);
    for (g, u) in [(gi, ui), (gj, uj)] {
        let n = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((u.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
        for (a, b) in g.iter().zip(&u) {
            assert!((a / n - b).abs() < 1e-12);
        }
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pair = pair();
    let b = random_pair_boundary(&mut rng, &pair, 10);
    let wrong = RbfBoundary::new(35, 1.0, 0.0, vec![0.0; 35], vec![1.0]).unwrap();
    assert!(PairBoundaryEvaluator::new(pair.clone(), wrong, PairOptions::default()).is_err());
    let mut eval = PairBoundaryEvaluator::new(pair, b.clone(), PairOptions::default()).unwrap();
    let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
    assert!(eval.gamma(&[0.0; 6], &[0.0; 7]).is_err());
    assert!(eval.gamma(&[f64::NAN; 7], &[0.0; 7]).is_err());
    assert!(eval
        .gamma_gradient(&[0.0; 7], &[0.0; 7], &mut gi[..6], &mut gj)
        .is_err());
    assert!(b.gamma(&[0.0; 3]).is_err());
    assert!(RbfBoundary::new(2, 0.0, 0.0, vec![0.0; 2], vec![1.0]).is_err());
    assert!(RbfBoundary::new(2, 1.0, 0.0, vec![0.0; 3], vec![1.0]).is_err());
    assert!(RbfBoundary::new(2, 1.0, 0.0, vec![], vec![]).is_err());
    assert!(RbfBoundary::new(2, 1.0, f64::INFINITY, vec![0.0; 2], vec![1.0]).is_err());
}

#[test]
fn f32_basis_stays_close_to_f64() {
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    let pair = pair();
    let b = random_pair_boundary(&mut rng, &pair, 500);
    let b32 = b.clone().with_precision(BasisPrecision::F32).unwrap();
    assert_eq!(b32.precision(), BasisPrecision::F32);
    assert_eq!(b32.clone().with_precision(BasisPrecision::F64).unwrap(), b);
    let (mut g64, mut g32) = ([0.0; 36], [0.0; 36]);
    for s in 0..20 {
        let x: Vec<f64> = b.basis_vector(s).unwrap().iter().map(|v| v + 0.1).collect();
        let a = b.gamma_gradient(&x, &mut g64).unwrap();
        let c = b32.gamma_gradient(&x, &mut g32).unwrap();
        let wsum: f64 = b.weights().iter().map(|w| w.abs()).sum();
        assert!((a - c).abs() < 1e-5 * wsum, "{a} vs {c}");
        for (p, q) in g64.iter().zip(&g32) {
            assert!((p - q).abs() < 1e-4 * wsum);
        }
    }
}

/// The f32 path of an arm pair at random configurations: Gamma and dGamma/dx within
/// `f32_error_bound`, and dGamma/dq within that bound pushed through |J_f|.
#[test]
fn f32_pair_gradient_stays_within_its_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(3232);
    let pair = pair();
    let b = random_pair_boundary(&mut rng, &pair, 400);
    let b32 = b.clone().with_precision(BasisPrecision::F32).unwrap();
    let abs_weights = b.weights().iter().map(|w| w.abs()).collect();
    let abs = RbfBoundary::new(36, b.sigma(), 0.0, b.basis().to_vec(), abs_weights).unwrap();
    let opts = PairOptions::default();
    let mut e64 = PairBoundaryEvaluator::new(pair.clone(), b.clone(), opts).unwrap();
    let mut e32 = PairBoundaryEvaluator::new(pair.clone(), b32, opts).unwrap();
    let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
    let (mut ji, mut jj) = (pair.first.new_jacobians(), pair.second.new_jacobians());
    let mut x = vec![0.0; 36];
    let mut gb = vec![0.0; 36];
    for t in 0..30 {
        let (qi, qj) = (
            random_q(&mut rng, &pair, true),
            random_q(&mut rng, &pair, false),
        );
        let (mut a_i, mut a_j, mut c_i, mut c_j) = ([0.0; 7], [0.0; 7], [0.0; 7], [0.0; 7]);
        let g64 = e64.gamma_gradient(&qi, &qj, &mut a_i, &mut a_j).unwrap();
        let g32 = e32.gamma_gradient(&qi, &qj, &mut c_i, &mut c_j).unwrap();
        pair.features(&qi, &qj, &mut si, &mut sj, &mut x);
        let bound = b.f32_error_bound(&x, &mut gb).unwrap();
        // Not vacuous: a small multiple of u = 6e-8 times A(x) = sum_s |w_s| K_s(x).
        let a = abs.gamma(&x).unwrap();
        assert!(
            bound > 0.0 && bound < 1e-4 * a,
            "t {t}: bound {bound}, A {a}"
        );
        // Both paths add the bias in f64: one rounding of |Gamma| each on top.
        let rounding = 2.0 * f64::EPSILON * g64.abs();
        assert!(
            (g32 - g64).abs() <= bound * (1.0 + 1e-6) + rounding,
            "t {t}: {g32} vs {g64}, bound {bound}"
        );
        for ((p, q), g) in e64
            .feature_gradient()
            .iter()
            .zip(e32.feature_gradient())
            .zip(&gb)
        {
            assert!((p - q).abs() <= g * (1.0 + 1e-6));
        }
        let jf = pair.feature_jacobian(&si, &sj, &mut ji, &mut jj);
        // The f64 pull-back's own rounding, relative to the largest joint gradient (a
        // joint whose axis passes through its points has a gradient of rounding noise).
        let scale = a_i.iter().chain(&a_j).fold(0.0f64, |m, v| m.max(v.abs()));
        for a in 0..14 {
            let limit: f64 = (0..36).map(|r| jf[(r, a)].abs() * gb[r]).sum();
            let (p, q) = if a < 7 {
                (a_i[a], c_i[a])
            } else {
                (a_j[a - 7], c_j[a - 7])
            };
            assert!(
                (p - q).abs() <= limit * (1.0 + 1e-6) + 1e-14 * scale,
                "t {t} joint {a}: {p} vs {q}, bound {limit}"
            );
        }
    }
}

fn ws() -> WorkspaceModel {
    let g = GaussianMixture::new(
        arr1(&[0.5, 0.5]).view(),
        arr2(&[[0.3, 0.0, 0.5], [-0.3, 0.0, 0.5]]).view(),
        arr3(&[
            [[0.02, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]],
            [[0.02, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]],
        ])
        .view(),
    )
    .unwrap();
    WorkspaceModel::new(g, 3.0).unwrap()
}

#[test]
fn workspace_feasibility_is_relative_to_the_base() {
    let ws = ws();
    let base = IsometryMatrix3::from_parts(
        Translation3::new(0.0, -1.3, 0.144383),
        nalgebra::Rotation3::identity(),
    );
    let p = Point3::new(0.3, -1.3, 0.644383);
    let local = ws.pdf(&[0.3, 0.0, 0.5]).unwrap();
    assert!((ws.pdf_world(&p, &base).unwrap() - local).abs() < 1e-12 * local);
    assert!(ws.is_feasible_world(&p, &base).unwrap());
    assert!(!ws
        .is_feasible_world(&Point3::new(0.3, 0.0, 0.5), &base)
        .unwrap());
    assert!(ws.margin(&[0.3, 0.0, 0.5]).unwrap() > 0.0);
    assert!(ws.pdf(&[0.0, 0.0]).is_err());

    // Product of pdfs against product of thresholds: one arm deep inside can carry one
    // slightly outside.
    let inside = [0.3, 0.0, 0.5];
    let edge = [0.3, 0.0, 0.75];
    let (pi, pe) = (ws.pdf(&inside).unwrap(), ws.pdf(&edge).unwrap());
    assert!(
        pe < ws.threshold() && pi * pe >= ws.threshold().powi(2),
        "{pi} {pe}"
    );
    let j = joint_feasibility(&[(&ws, &inside), (&ws, &edge)]).unwrap();
    assert!(j.feasible);
    assert!((j.log_pdf_product - (pi * pe).ln()).abs() < 1e-9);
    let far = [3.0, 3.0, 3.0];
    assert!(
        !joint_feasibility(&[(&ws, &inside), (&ws, &far)])
            .unwrap()
            .feasible
    );
}

#[test]
fn lpv_velocity_blends_the_local_systems() {
    let g = GaussianMixture::new(
        arr1(&[0.5, 0.5]).view(),
        arr2(&[[-1.0, 0.0], [1.0, 0.0]]).view(),
        arr3(&[[[0.1, 0.0], [0.0, 0.1]], [[0.1, 0.0], [0.0, 0.1]]]).view(),
    )
    .unwrap();
    let ds = LpvDsModel::new(
        g,
        vec![-1.0, 0.0, 0.0, -1.0, -2.0, 0.0, 0.0, -2.0],
        vec![0.0, 0.0],
    )
    .unwrap();
    let (mut theta, mut v) = ([0.0; 2], [0.0; 2]);
    ds.velocity(&[-1.0, 0.5], &mut theta, &mut v).unwrap();
    assert!(theta[0] > 0.999 && (v[0] - 1.0).abs() < 1e-3 && (v[1] + 0.5).abs() < 1e-3);
    // Far from the data, theta falls back to 1/K.
    ds.velocity(&[100.0, 100.0], &mut theta, &mut v).unwrap();
    assert_eq!(theta, [0.5, 0.5]);
    assert!((v[0] + 150.0).abs() < 1e-9);
    assert!(ds.velocity(&[0.0], &mut theta, &mut v).is_err());
}
