//! A controller's use of tandem-runtime: load the models once, then every 2 ms tick
//! evaluate Gamma(q) and dGamma/dq for the arm pair, each arm's workspace feasibility and
//! the DS velocity, without allocating.
//!
//! ```sh
//! tandem run --quick                      # writes tandem-run/models/*.tndm
//! cargo run -p tandem-runtime --features setup --example controller -- \
//!     tandem-run/models kinematics/dual-iiwa.toml
//! ```
//!
//! The loop runs its ticks back to back and prints the time per tick; a real controller
//! waits for its next 2 ms period where the comment says so.
use std::path::{Path, PathBuf};
use std::time::Instant;

use tandem_runtime::kinematics::Setup;
use tandem_runtime::model::{joint_feasibility, ModelFile, PairBoundaryEvaluator, PairOptions};

fn main() {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let (models, setup) = match args.as_slice() {
        [m, s] => (m.clone(), s.clone()),
        [m] => (m.clone(), PathBuf::from("kinematics/dual-iiwa.toml")),
        _ => (
            PathBuf::from("tandem-run/models"),
            PathBuf::from("kinematics/dual-iiwa.toml"),
        ),
    };
    // One line on any bad input (missing file, wrong kind, corrupt model), exit code 2.
    if let Err(e) = run(&models, &setup) {
        eprintln!("controller: {e}");
        std::process::exit(2);
    }
}

fn run(models: &Path, setup: &Path) -> Result<(), Box<dyn std::error::Error>> {
    // --- Once, at start-up: the pair's kinematics from the setup the boundary was
    // trained on, and the three kinds of model.
    let setup = Setup::from_file(setup)?;
    let pair = setup.arm_pair(0);
    let (left, right) = (pair.first.clone(), pair.second.clone());
    let boundary = ModelFile::load_boundary(&models.join("boundary.tndm"))?;
    let mut gamma = PairBoundaryEvaluator::new(pair, boundary, PairOptions::default())?;
    let ws_left = ModelFile::load_workspace(&models.join(format!("workspace-{}.tndm", left.name)))?;
    let ws_right =
        ModelFile::load_workspace(&models.join(format!("workspace-{}.tndm", right.name)))?;
    let ds = ModelFile::load_lpvds(&models.join("ds.tndm"))?;
    // Buffers for the loop: nothing below allocates.
    let (mut sl, mut sr) = (left.new_state(), right.new_state());
    let (mut gl, mut gr) = (vec![0.0; left.dof()], vec![0.0; right.dof()]);
    let (mut theta, mut xdot) = (vec![0.0; ds.n_components()], vec![0.0; ds.dim()]);
    let (mut ql, mut qr) = (vec![0.0; left.dof()], vec![0.0; right.dof()]);
    let mut x: Vec<f64> = ds.attractor().iter().map(|a| a + 0.5).collect();

    // --- Every 2 ms tick.
    let ticks = 2000;
    let (mut min_gamma, mut infeasible) = (f64::INFINITY, 0);
    let start = Instant::now();
    for t in 0..ticks {
        let s = (t as f64 * 0.002).sin(); // stand-in for the measured joint angles
        ql.iter_mut().for_each(|q| *q = 0.3 * s);
        qr.iter_mut().for_each(|q| *q = -0.3 * s);
        let g = gamma.gamma_gradient(&ql, &qr, &mut gl, &mut gr)?; // Gamma, dGamma/dq
        left.forward(&ql, &mut sl);
        right.forward(&qr, &mut sr);
        let el = tandem_runtime::WorkspaceModel::to_base_frame(&sl.end_effector(), &left.base);
        let er = tandem_runtime::WorkspaceModel::to_base_frame(&sr.end_effector(), &right.base);
        let reach = joint_feasibility(&[(&ws_left, &el), (&ws_right, &er)])?;
        ds.velocity(&x, &mut theta, &mut xdot)?; // DS velocity at x
        x.iter_mut().zip(&xdot).for_each(|(x, v)| *x += 0.002 * v);
        // ... hand Gamma, dGamma/dq, reach.feasible and xdot to the QP; wait for the tick.
        min_gamma = min_gamma.min(g);
        infeasible += usize::from(!reach.feasible);
    }
    let per_tick = start.elapsed().as_secs_f64() / ticks as f64;
    let err: f64 = x
        .iter()
        .zip(ds.attractor())
        .map(|(x, a)| (x - a).powi(2))
        .sum();
    println!(
        "{ticks} ticks, {:.1} us per tick; min Gamma {min_gamma:.3}; {infeasible} ticks outside the joint workspace; DS {:.2e} from its attractor",
        per_tick * 1e6,
        err.sqrt()
    );
    Ok(())
}
