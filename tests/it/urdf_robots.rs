//! The shipped published URDFs (kinematics/panda.toml, kinematics/ur5.toml): forward
//! kinematics against independent published DH tables at 100 random configurations,
//! and the fitted spheres covering every collision-mesh vertex at 100 more.

use crate::common;
use crate::common::root;

use std::sync::Arc;

use nalgebra::{IsometryMatrix3, Matrix4, Point3, Rotation3, Vector3};
use tandem::kinematics::collision::{CollisionModel, PackagePaths};
use tandem::kinematics::{urdf_robot_source, Arm, Chain, ChainState, Robot};
use tandem::util::SplitMix64;

fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
}

fn random_q(chain: &Chain, rng: &mut SplitMix64) -> Vec<f64> {
    chain
        .joints()
        .iter()
        .map(|j| uniform(rng, j.limits.lower, j.limits.upper))
        .collect()
}

fn rot_x(a: f64) -> Matrix4<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a).to_homogeneous()
}
fn rot_z(a: f64) -> Matrix4<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a).to_homogeneous()
}
fn trans(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    Matrix4::new_translation(&Vector3::new(x, y, z))
}

/// Franka's published modified (Craig) DH table, flange 0.107 m along the last z.
fn panda_dh(q: &[f64]) -> Matrix4<f64> {
    let a = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088];
    let d = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0];
    let alpha = [0.0f64, -90.0, 90.0, 90.0, -90.0, 90.0, 90.0].map(f64::to_radians);
    let mut t = Matrix4::<f64>::identity();
    for i in 0..7 {
        t = t * rot_x(alpha[i]) * trans(a[i], 0.0, 0.0) * rot_z(q[i]) * trans(0.0, 0.0, d[i]);
    }
    t * trans(0.0, 0.0, 0.107)
}

/// Universal Robots' published standard DH table of the UR5.
fn ur5_dh(q: &[f64]) -> Matrix4<f64> {
    let a = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0];
    let d = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823];
    let alpha = [90.0f64, 0.0, 0.0, 90.0, -90.0, 0.0].map(f64::to_radians);
    let mut t = Matrix4::<f64>::identity();
    for i in 0..6 {
        t = t * rot_z(q[i]) * trans(0.0, 0.0, d[i]) * trans(a[i], 0.0, 0.0) * rot_x(alpha[i]);
    }
    t
}

/// The URDF chain of a shipped robot file, end effector at q (base at the origin).
fn urdf_fk(robot: &str) -> (Chain, impl Fn(&Chain, &[f64]) -> Matrix4<f64>) {
    let src = urdf_robot_source(&root().join("kinematics").join(robot)).unwrap();
    let chain = Chain::new(src.chain.joints.clone(), src.chain.tip);
    let fk = |chain: &Chain, q: &[f64]| {
        let mut state = ChainState::new(chain.dof());
        chain.forward(&IsometryMatrix3::identity(), q, &mut state);
        state.end_effector.to_homogeneous()
    };
    (chain, fk)
}

fn max_abs(m: &Matrix4<f64>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}

#[test]
fn panda_urdf_matches_the_published_modified_dh_table() {
    let (chain, fk) = urdf_fk("panda.toml");
    assert_eq!(chain.dof(), 7);
    let mut rng = SplitMix64::new(17);
    for _ in 0..100 {
        let q = random_q(&chain, &mut rng);
        // The URDF's zero is the table's zero: no offsets, frames identical.
        let err = max_abs(&(fk(&chain, &q) - panda_dh(&q)));
        assert!(err < 1e-9, "q = {q:?}: |T_urdf - T_dh| = {err:e}");
    }
    // Limits come from the URDF (joint 4 is never straight).
    let j4 = &chain.joints()[3].limits;
    assert_eq!((j4.lower, j4.upper, j4.velocity), (-3.0718, -0.0698, 2.175));
}

#[test]
fn ur5_urdf_matches_the_published_standard_dh_table() {
    let (chain, fk) = urdf_fk("ur5.toml");
    assert_eq!(chain.dof(), 6);
    // The URDF's own offsets: base_link is the DH base turned by pi about z (the
    // URDF's `base` link is the DH one), and tool0 is the DH flange frame turned by a
    // constant rotation, fixed here at q = 0 and then required at every other q.
    let a = rot_z(std::f64::consts::PI);
    let zero = [0.0; 6];
    let b = (a * ur5_dh(&zero)).try_inverse().unwrap() * fk(&chain, &zero);
    assert!(
        b.fixed_view::<3, 1>(0, 3).norm() < 1e-9,
        "the tool offset is a pure rotation: {b}"
    );
    let mut rng = SplitMix64::new(18);
    for _ in 0..100 {
        let q = random_q(&chain, &mut rng);
        let err = max_abs(&(fk(&chain, &q) - a * ur5_dh(&q) * b));
        assert!(err < 1e-9, "q = {q:?}: |T_urdf - A T_dh B| = {err:e}");
    }
}

/// Every vertex of every collision mesh, moved with the arm, inside one of the arm's
/// spheres as the robot file (with its sidecar) places them.
fn spheres_cover_the_meshes(robot_file: &str) {
    let path = root().join("kinematics").join(robot_file);
    let model = CollisionModel::load(&path, &PackagePaths::default()).unwrap();
    let robot = Robot::from_file(&path).unwrap();
    let arm = Arm::new("arm", Arc::new(robot), IsometryMatrix3::identity());
    let mut state = arm.new_state();
    let vertices: Vec<(usize, Vec<Point3<f64>>)> = model
        .links
        .iter()
        .map(|l| (l.frame, l.vertices()))
        .collect();
    let total: usize = vertices.iter().map(|(_, v)| v.len()).sum();
    assert!(total > 500, "{robot_file}: only {total} vertices");
    let radii: Vec<f64> = arm.robot.points().iter().map(|p| p.radius).collect();
    let mut rng = SplitMix64::new(19);
    for _ in 0..100 {
        let q = random_q(arm.robot.chain(), &mut rng);
        arm.forward(&q, &mut state);
        for (frame, vs) in &vertices {
            let f = state.chain.frames[*frame];
            for v in vs {
                let w = f * v;
                let gap = state
                    .points
                    .iter()
                    .zip(&radii)
                    .map(|(c, r)| (w - c).norm() - r)
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    gap <= 0.0,
                    "{robot_file}: q = {q:?}: vertex {w} outside by {gap:e} m"
                );
            }
        }
    }
}

#[test]
fn panda_spheres_cover_every_mesh_vertex() {
    spheres_cover_the_meshes("panda.toml");
}

#[test]
fn ur5_spheres_cover_every_mesh_vertex() {
    spheres_cover_the_meshes("ur5.toml");
}

#[test]
fn robot_show_svg_draws_every_sphere_and_link_outline_in_two_views() {
    let tmp = tempfile::tempdir().unwrap();
    let svg = tmp.path().join("panda.svg");
    let args = [
        "robot",
        "show",
        "kinematics/panda.toml",
        "--svg",
        common::s(&svg),
        "--q",
        "0,-30,0,-120,0,90,45",
        "--deg",
        "-q",
    ];
    common::ok(&args);
    let text = std::fs::read_to_string(&svg).unwrap();
    let robot = Robot::from_file(&root().join("kinematics/panda.toml")).unwrap();
    let model = CollisionModel::load(
        &root().join("kinematics/panda.toml"),
        &PackagePaths::default(),
    )
    .unwrap();
    assert_eq!(text.matches("<circle ").count(), 2 * robot.points().len());
    assert_eq!(text.matches("<polygon ").count(), 2 * model.links.len());
    assert!(text.contains("front (x right, z up)") && text.contains("side (y right, z up)"));
    // No overwrite without --force.
    let out = common::tandem(&args);
    assert_eq!(out.status.code(), Some(2));
    let mut forced = args.to_vec();
    forced.push("--force");
    common::ok(&forced);
}

#[test]
fn a_refit_of_the_spheres_makes_the_sampling_stage_stale() {
    use tandem::pipeline::{stamp::stage_key, Job, SampleScaJob};
    let tmp = tempfile::tempdir().unwrap();
    let k = tmp.path().join("k");
    let tree = "example-robot-data/robots/panda_description";
    let urdf = k.join(tree).join("urdf/panda.urdf");
    std::fs::create_dir_all(urdf.parent().unwrap()).unwrap();
    std::fs::copy(
        root().join("kinematics").join(tree).join("urdf/panda.urdf"),
        urdf,
    )
    .unwrap();
    for f in ["dual-panda.toml", "panda.toml", "panda.spheres.toml"] {
        std::fs::copy(root().join("kinematics").join(f), k.join(f)).unwrap();
    }
    let job = Job::SampleSca(SampleScaJob::new(
        k.join("dual-panda.toml"),
        tmp.path().join("o"),
    ));
    let inputs = job.inputs();
    assert_eq!(inputs.len(), 4, "{inputs:?}"); // setup, URDF, sidecar, robot file
    let before = stage_key(&job).unwrap();
    assert_eq!(before, stage_key(&job).unwrap());
    let sidecar = k.join("panda.spheres.toml");
    let text = std::fs::read_to_string(&sidecar).unwrap();
    std::fs::write(&sidecar, text + "# refitted\n").unwrap();
    assert_ne!(before, stage_key(&job).unwrap());
}
