//! The closed loop of `tandem::verify` with an exact sphere-distance boundary (no
//! training): the Fig. 14 case and random scenarios collide without the Gamma row and
//! stay apart with it, the barrier holds Gamma at 2, results do not depend on threads.

use tandem::kinematics::Setup;
use tandem::verify::{
    fig14, random_scenario, simulate, verify_sca, Controller, DistanceBoundary, GammaMode,
    PairBoundary, VerifyParams, VerifyRun,
};

fn setup() -> Setup {
    Setup::embedded_default().unwrap()
}

fn distance_boundary(setup: &Setup) -> DistanceBoundary {
    DistanceBoundary::with_defaults(setup.arm_pair(0))
}

fn params(scenarios: usize) -> VerifyParams {
    VerifyParams {
        scenarios,
        seed: 5,
        ..VerifyParams::default()
    }
}

/// Everything but the wall and CPU times.
fn deterministic(run: &VerifyRun) -> Vec<String> {
    run.results
        .iter()
        .map(|r| {
            let mut a = r.run.clone();
            let mut b = r.unconstrained.clone();
            a.cycle_times = Default::default();
            b.cycle_times = Default::default();
            format!("{:?} {:?} {:?} {:?}", r.scenario, a, b, a.trace)
        })
        .collect()
}

#[test]
fn distance_boundary_gradient_matches_finite_differences() {
    let s = setup();
    let mut b = distance_boundary(&s);
    let qi = [0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1];
    let qj = [-0.2, -0.9, 0.4, 1.2, 0.3, -0.5, 0.0];
    let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
    let g0 = b.gamma_gradient(&qi, &qj, &mut gi, &mut gj).unwrap();
    let h = 1e-6;
    for k in 0..14 {
        let (mut a, mut c) = (qi, qj);
        if k < 7 {
            a[k] += h;
        } else {
            c[k - 7] += h;
        }
        let (mut di, mut dj) = ([0.0; 7], [0.0; 7]);
        let g1 = b.gamma_gradient(&a, &c, &mut di, &mut dj).unwrap();
        let numeric = (g1 - g0) / h;
        let analytic = if k < 7 { gi[k] } else { gj[k - 7] };
        assert!(
            (numeric - analytic).abs() < 1e-3 * (1.0 + analytic.abs()),
            "joint {k}: {numeric} vs {analytic}"
        );
    }
    assert!(b.gamma_gradient(&qi[..6], &qj, &mut gi, &mut gj).is_err());
}

#[test]
fn fig14_collides_without_the_constraint_and_not_with_it() {
    let s = setup();
    let f = fig14(&s).unwrap();
    let p = params(0);
    let mut ctrl = Controller::new(&s, vec![distance_boundary(&s)], &p).unwrap();
    ctrl.set_mode(GammaMode::Monitor);
    let free = simulate(&mut ctrl, &f.start, &f.targets, &p, true, None).unwrap();
    assert!(free.collided, "min distance {}", free.min_distance);
    // Both end effectors reach the common target: the spheres coincide.
    assert!(free.min_distance < -0.19, "{}", free.min_distance);
    assert!(free.min_gamma.unwrap() < -1.0);
    ctrl.set_mode(GammaMode::Constrain);
    let safe = simulate(&mut ctrl, &f.start, &f.targets, &p, true, None).unwrap();
    assert!(!safe.collided);
    // Gamma = 2 is a smooth-min centre distance of 0.35 m: 0.15 m between surfaces.
    assert!(safe.min_distance > 0.14, "{}", safe.min_distance);
    let g = safe.min_gamma.unwrap();
    assert!((1.99..2.2).contains(&g), "min Gamma {g}");
    // The targets coincide, so neither arm gets there; both stop short symmetrically-ish.
    assert!(!safe.reached);
    assert!(
        safe.final_errors.iter().all(|&e| e > 0.05 && e < 0.4),
        "{:?}",
        safe.final_errors
    );
    assert_eq!(safe.trace.t.len(), safe.trace.distance.len());
    assert!(safe.trace.t.len() >= safe.cycles / p.trace_every);
}

#[test]
fn random_scenarios_collide_unconstrained_and_reach_their_targets_constrained() {
    let s = setup();
    let p = params(3);
    let run = verify_sca(&s, &[distance_boundary(&s)], &p, &[], None, &|_, _| {}).unwrap();
    let sm = &run.summary;
    assert_eq!(sm.scenarios, 4);
    assert_eq!(sm.unconstrained_collisions, 4);
    assert_eq!(sm.failures, 0, "{:?}", sm.failed);
    assert_eq!(sm.reachable, 3);
    assert!(sm.min_distance > 0.14);
    for r in &run.results[1..] {
        assert!(r.unconstrained.collided);
        assert!(r.reachable && r.scenario.goal.is_some());
        assert!(r.run.min_gamma.unwrap() > 1.95, "{}", r.scenario.name);
    }
    assert!(sm.reached >= 2, "reached {} of 3", sm.reached);
    assert!(sm.mean_cycle_seconds > 0.0 && sm.cycles > 1000);

    // The same scenarios without the constraint all collide: the test is not vacuous.
    let off = VerifyParams {
        gamma_constraint: false,
        ..p
    };
    let free = verify_sca(&s, &[distance_boundary(&s)], &off, &[], None, &|_, _| {}).unwrap();
    assert_eq!(free.summary.failures, 4);
    for (a, b) in run.results.iter().zip(&free.results) {
        assert_eq!(a.scenario, b.scenario);
        assert_eq!(a.unconstrained.min_distance, b.run.min_distance);
    }

    // Thread count does not change anything but timing.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| verify_sca(&s, &[distance_boundary(&s)], &p, &[], None, &|_, _| {}).unwrap());
    assert_eq!(deterministic(&one), deterministic(&run));
    let order = run.worst(2);
    assert_eq!(order.len(), 2);
    assert!(run.results[order[0]].run.min_distance <= run.results[order[1]].run.min_distance);
}

#[test]
fn random_scenario_generation_is_seeded() {
    let s = setup();
    let p = params(0);
    let mut ctrl = Controller::new(&s, vec![distance_boundary(&s)], &p).unwrap();
    let (a, ra) = random_scenario(&s, &mut ctrl, &p, 7).unwrap();
    let (b, rb) = random_scenario(&s, &mut ctrl, &p, 7).unwrap();
    let (c, _) = random_scenario(&s, &mut ctrl, &p, 8).unwrap();
    assert_eq!(a, b);
    assert_eq!(ra.min_distance, rb.min_distance);
    assert_ne!(a.start, c.start);
    assert!(ra.collided);
    // Start and goal respect the conservative limits and the filters.
    let (lo, hi) = ctrl.limits();
    for q in [&a.start, a.goal.as_ref().unwrap()] {
        assert!(q
            .iter()
            .zip(lo.iter().zip(hi))
            .all(|(v, (l, h))| l <= v && v <= h));
    }
    assert_eq!(ctrl.mode(), GammaMode::Constrain);
}

#[test]
fn bad_parameters_and_inputs_are_errors() {
    let s = setup();
    let b = distance_boundary(&s);
    let check = |p: VerifyParams, needle: &str| {
        let e = verify_sca(&s, std::slice::from_ref(&b), &p, &[], None, &|_, _| {})
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "`{needle}` not in `{e}`");
    };
    check(
        VerifyParams {
            dt: 0.0,
            ..params(1)
        },
        "dt",
    );
    check(
        VerifyParams {
            limit_gain: 1000.0,
            ..params(1)
        },
        "limit_gain",
    );
    check(
        VerifyParams {
            duration: f64::NAN,
            ..params(1)
        },
        "duration",
    );
    check(
        VerifyParams {
            velocity_scale: 2.0,
            ..params(1)
        },
        "velocity_scale",
    );
    check(
        VerifyParams {
            fig14: false,
            ..params(0)
        },
        "scenarios",
    );
    let e = verify_sca(
        &s,
        &[b.clone(), b.clone()],
        &params(1),
        &[],
        None,
        &|_, _| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("boundaries"), "{e}");
    let mut ctrl = Controller::new(&s, vec![b], &params(1)).unwrap();
    let mut qdot = [0.0; 14];
    assert!(ctrl.step(&[0.0; 13], &[[0.0; 3]; 2], &mut qdot).is_err());
    assert!(ctrl.step(&[0.0; 14], &[[0.0; 3]; 2], &mut qdot).is_ok());
}
