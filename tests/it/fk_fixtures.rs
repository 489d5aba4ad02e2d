//! Forward-kinematics fixtures of docs/REFERENCE-FACTS.md (independent numbers).

use std::path::Path;
use std::sync::Arc;

use nalgebra::IsometryMatrix3;
use tandem::kinematics::{Arm, Robot};

const Q: [f64; 7] = [0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1];

fn arm(file: &str) -> Arm {
    let robot = Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
    Arm::new("a", Arc::new(robot), IsometryMatrix3::identity())
}

fn assert_close(got: [f64; 3], want: [f64; 3], tol: f64, what: &str) {
    for k in 0..3 {
        assert!(
            (got[k] - want[k]).abs() <= tol,
            "{what}: got {got:?}, want {want:?}"
        );
    }
}

#[test]
fn iiwa7_zero_pose_end_effector() {
    let a = arm("kinematics/iiwa7.toml");
    let mut s = a.new_state();
    a.forward(&[0.0; 7], &mut s);
    assert_close(
        s.end_effector().coords.into(),
        [0.0, 0.0, 1.266],
        1e-12,
        "ee",
    );
}

#[test]
fn iiwa14_zero_pose_end_effector() {
    let a = arm("kinematics/iiwa14.toml");
    let mut s = a.new_state();
    a.forward(&[0.0; 7], &mut s);
    assert_close(
        s.end_effector().coords.into(),
        [0.0, 0.0, 1.306],
        1e-12,
        "ee",
    );
}

#[test]
fn iiwa7_reference_configuration() {
    let a = arm("kinematics/iiwa7.toml");
    let mut s = a.new_state();
    a.forward(&Q, &mut s);
    assert_close(
        s.end_effector().coords.into(),
        [0.617098, 0.300144, 0.798402],
        1e-6,
        "ee",
    );
    // The reference gives the six points to 4 decimals.
    let want = [
        [0.0, 0.0, 0.17],
        [0.0, 0.0, 0.34],
        [0.0916, 0.0283, 0.5155],
        [0.1832, 0.0567, 0.6910],
        [0.3611, 0.1467, 0.7068],
        [0.6171, 0.3001, 0.7984],
    ];
    for (p, w) in s.points.iter().zip(want) {
        assert_close(p.coords.into(), w, 5.1e-5, "point");
    }
    assert_eq!(s.points[5], s.end_effector());
}

#[test]
fn iiwa14_reference_configuration() {
    let a = arm("kinematics/iiwa14.toml");
    let mut s = a.new_state();
    a.forward(&Q, &mut s);
    assert_close(
        s.end_effector().coords.into(),
        [0.626258, 0.302978, 0.835954],
        1e-6,
        "ee",
    );
}
