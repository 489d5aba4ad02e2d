//! Property tests of the kinematics: analytic Jacobians against central finite
//! differences, the vector-Jacobian product against J^T g, and the URDF and DH
//! descriptions of the iiwa 14 against each other.

use std::path::Path;
use std::sync::Arc;

use nalgebra::{DVector, IsometryMatrix3};
use proptest::prelude::*;
use tandem::kinematics::{chain::transform_xyz_rpy, Arm, ArmPair, Robot};

fn robot(file: &str) -> Arc<Robot> {
    Arc::new(Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap())
}

/// A joint vector within the limits of `r`, from unit-interval samples.
fn within_limits(r: &Robot, u: &[f64]) -> Vec<f64> {
    r.joints()
        .iter()
        .zip(u)
        .map(|(j, t)| j.limits.lower + t * (j.limits.upper - j.limits.lower))
        .collect()
}

fn unit_vec(n: usize) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(0.0..1.0f64, n)
}

/// Checks every point Jacobian of `arm` at `q` against central differences.
fn check_jacobians(arm: &Arm, q: &[f64]) -> Result<(), TestCaseError> {
    let mut s = arm.new_state();
    arm.forward(q, &mut s);
    let mut jac = arm.new_jacobians();
    arm.point_jacobians(&s, &mut jac);
    let h = 1e-6;
    let (mut sp, mut sm) = (arm.new_state(), arm.new_state());
    for j in 0..arm.dof() {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[j] += h;
        qm[j] -= h;
        arm.forward(&qp, &mut sp);
        arm.forward(&qm, &mut sm);
        for p in 0..arm.point_count() {
            let fd = (sp.points[p] - sm.points[p]) / (2.0 * h);
            let err = (jac.point(p)[j] - fd).abs().max();
            prop_assert!(err < 1e-7, "point {p} joint {j}: error {err:e}");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, .. ProptestConfig::default() })]

    #[test]
    fn dh_point_jacobians_match_finite_differences(u in unit_vec(7), base in unit_vec(6)) {
        let r = robot("kinematics/iiwa7.toml");
        let q = within_limits(&r, &u);
        let pose = transform_xyz_rpy([base[0], base[1] - 1.0, base[2]], [base[3], base[4], base[5]]);
        check_jacobians(&Arm::new("a", r, pose), &q)?;
    }

    #[test]
    fn urdf_point_jacobians_match_finite_differences(u in unit_vec(7)) {
        let r = robot("kinematics/iiwa14-urdf.toml");
        let q = within_limits(&r, &u);
        check_jacobians(&Arm::new("a", r, IsometryMatrix3::identity()), &q)?;
    }

    #[test]
    fn urdf_and_dh_iiwa14_agree(u in unit_vec(7)) {
        let dh = robot("kinematics/iiwa14.toml");
        let urdf = robot("kinematics/iiwa14-urdf.toml");
        let q = within_limits(&dh, &u);
        // docs/REFERENCE-FACTS.md: the DH file's q equals the URDF's with q2, q4, q6 negated.
        let signs = &dh.convention.ros_urdf_signs;
        let q_urdf: Vec<f64> = q.iter().zip(signs).map(|(v, s)| v * s).collect();
        let (a, b) = (
            Arm::new("dh", dh.clone(), IsometryMatrix3::identity()),
            Arm::new("urdf", urdf, IsometryMatrix3::identity()),
        );
        let (mut sa, mut sb) = (a.new_state(), b.new_state());
        a.forward(&q, &mut sa);
        b.forward(&q_urdf, &mut sb);
        for (pa, pb) in sa.points.iter().zip(&sb.points) {
            prop_assert!((pa - pb).norm() < 1e-12, "{pa} vs {pb}");
        }
        // Orientation of the flange agrees too, not only its position.
        let ra = sa.chain.end_effector.rotation.matrix();
        let rb = sb.chain.end_effector.rotation.matrix();
        prop_assert!((ra - rb).abs().max() < 1e-12);
    }

    #[test]
    fn pull_back_equals_jacobian_transpose_product(u in unit_vec(14), g in proptest::collection::vec(-1.0..1.0f64, 36)) {
        let r = robot("kinematics/iiwa7.toml");
        let pair = ArmPair::new(
            Arm::new("a", r.clone(), IsometryMatrix3::identity()),
            Arm::new("b", r.clone(), transform_xyz_rpy([0.0, -1.3, 0.144383], [0.0; 3])),
        );
        let qi = within_limits(&r, &u[..7]);
        let qj = within_limits(&r, &u[7..]);
        let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
        let mut f = vec![0.0; pair.feature_dim()];
        pair.features(&qi, &qj, &mut si, &mut sj, &mut f);
        let (mut ji, mut jj) = (pair.first.new_jacobians(), pair.second.new_jacobians());
        let jf = pair.feature_jacobian(&si, &sj, &mut ji, &mut jj);
        let expected = jf.transpose() * DVector::from_column_slice(&g);
        let (mut gi, mut gj) = (vec![0.0; 7], vec![0.0; 7]);
        pair.pull_back(&mut si, &mut sj, &g, &mut gi, &mut gj);
        for k in 0..7 {
            prop_assert!((gi[k] - expected[k]).abs() < 1e-12);
            prop_assert!((gj[k] - expected[7 + k]).abs() < 1e-12);
        }
    }
}

#[test]
fn pair_features_are_arm_i_points_then_arm_j_points_in_world() {
    let r = robot("kinematics/iiwa7.toml");
    let pair = ArmPair::new(
        Arm::new("a", r.clone(), IsometryMatrix3::identity()),
        Arm::new("b", r, transform_xyz_rpy([0.0, -1.3, 0.144383], [0.0; 3])),
    );
    let (mut si, mut sj) = (pair.first.new_state(), pair.second.new_state());
    let mut f = vec![0.0; 36];
    pair.features(&[0.0; 7], &[0.0; 7], &mut si, &mut sj, &mut f);
    // Arm j's flange at q = 0 sits 1.266 m above its base.
    assert_eq!(&f[15..18], &[0.0, 0.0, 1.266]);
    assert!((f[33] - 0.0).abs() < 1e-15 && (f[34] + 1.3).abs() < 1e-15);
    assert!((f[35] - (0.144383 + 1.266)).abs() < 1e-12);
}

#[test]
fn modified_dh_table_gives_the_same_end_effector() {
    // The iiwa 7 in Craig's convention: alpha_{i-1} moves one row down.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("kinematics/iiwa7.toml"),
    )
    .unwrap();
    let std_alpha = ["90", "-90", "-90", "90", "90", "-90", "0"];
    let mut modified = text.replace("convention = \"standard\"", "convention = \"modified\"");
    // Rewrite each `alpha = X` line with the previous joint's alpha (0 for the first).
    let mut k = 0;
    modified = modified
        .lines()
        .map(|l| {
            if l.starts_with("alpha = ") {
                let v = if k == 0 { "0" } else { std_alpha[k - 1] };
                k += 1;
                format!("alpha = {v}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(k, 7);
    let a = Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("kinematics/iiwa7.toml"))
        .unwrap();
    let b = Robot::from_toml_str(&modified, Path::new("modified.toml")).unwrap();
    let (a, b) = (
        Arm::new("s", Arc::new(a), IsometryMatrix3::identity()),
        Arm::new("m", Arc::new(b), IsometryMatrix3::identity()),
    );
    let (mut sa, mut sb) = (a.new_state(), b.new_state());
    for q in [
        [0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1],
        [1.0, 1.1, -0.7, -1.5, 2.0, 0.3, -2.5],
    ] {
        a.forward(&q, &mut sa);
        b.forward(&q, &mut sb);
        assert!((sa.end_effector() - sb.end_effector()).norm() < 1e-12);
    }
}
