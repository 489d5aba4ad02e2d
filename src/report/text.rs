//! Renderings of tandem's results for terminals and logs: tables, one-line evaluation
//! summaries, the closed-loop summary, a dataset's, a setup's and a robot's description
//! (and the last as JSON, for `--json`). The command line prints them.

use std::fmt::Write as _;

use super::{BoundaryEvaluation, LpvEvaluation, WorkspaceEvaluation};
use crate::dataset::{DatasetError, Sampling, ScaDataset, WrittenDataset};
use crate::gmm::select::SelectionRow;
use crate::kinematics::robot::ChainSource;
use crate::kinematics::{ArmState, JointKind, PointPlacement, Robot, Setup};
use crate::sca::{GridSummary, Truth};
use crate::svm::cv::CvTable;
use crate::verify::VerifyRun;

// Writing into a String cannot fail: the `let _ =` below drop an always-Ok result.

/// Renders rows as a left-aligned text table with a header.
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: Vec<&str>| {
        cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect::<Vec<_>>()
            .join("  ")
            .trim_end()
            .to_string()
    };
    let mut out = line(header.to_vec());
    out.push('\n');
    for r in rows {
        out.push_str(&line(r.iter().map(String::as_str).collect()));
        out.push('\n');
    }
    out
}

/// An angle in degrees as a user typed it: `30`, not the `29.999999999999996` that the
/// round trip through radians leaves (9 decimals at most, trailing zeros dropped).
pub fn fmt_angle_deg(deg: f64) -> String {
    let s = format!("{deg:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// `tandem setup check --json`: the setup's labelling and its grid summary.
pub fn setup_summary_json(setup: &Setup, summary: &GridSummary) -> serde_json::Value {
    serde_json::json!({
        "setup": setup.name,
        "path": setup.path,
        "label_rule": setup.labels.rule,
        "boundary": setup.labels.boundary,
        "band": setup.labels.band,
        "arms": summary.arms,
        "pairs": summary.pairs,
    })
}

/// A setup's arms, grids and pairs as tables, and its label rule (`tandem setup check`).
pub fn setup_summary(setup: &Setup, summary: &GridSummary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: {} ({} arms, valid)",
        setup.name,
        setup.description,
        setup.arms.len()
    );
    let rows: Vec<Vec<String>> = summary
        .arms
        .iter()
        .zip(&setup.arms)
        .map(|(c, a)| {
            let b = a.arm.base.translation.vector;
            vec![
                c.arm.clone(),
                c.robot.clone(),
                format!("({:.4}, {:.4}, {:.4})", b.x, b.y, b.z),
                c.values_per_joint
                    .iter()
                    .map(|n| n.to_string())
                    .collect::<Vec<_>>()
                    .join("x"),
                c.configurations.to_string(),
                c.accepted.to_string(),
            ]
        })
        .collect();
    let _ = write!(
        t,
        "\n{}",
        table(
            &[
                "arm",
                "robot",
                "base (m)",
                "grid",
                "configurations",
                "after filter"
            ],
            &rows
        )
    );
    let rows: Vec<Vec<String>> = summary
        .pairs
        .iter()
        .map(|p| {
            vec![
                format!("{} / {}", p.first, p.second),
                p.brute_force_pairs.to_string(),
            ]
        })
        .collect();
    let _ = write!(t, "\n{}", table(&["pair", "brute-force pairs"], &rows));
    let b = setup.labels.boundary;
    let _ = writeln!(
        t,
        "\nlabels: rule {:?}, collided below {}, boundary band [{}, {}] m{}",
        setup.labels.rule,
        setup
            .labels
            .collision_distance
            .map(|d| format!("{d} m"))
            .unwrap_or_else(|| "the closest pair's radii sum".into()),
        b[0],
        b[1],
        if setup.labels.band.is_centre() {
            ""
        } else {
            " of surface distance (centre distance minus the pair's radii)"
        }
    );
    // URDF arms can be judged by their collision geometry instead (`--truth mesh`).
    let urdf = setup
        .arms
        .iter()
        .all(|a| matches!(a.arm.robot.source, ChainSource::Urdf { .. }));
    if let (true, Some(m)) = (urdf, setup.labels.mesh) {
        // A centre band less the radii sum carries float noise (0.3 - 0.2): print to the nm.
        let nm = |x: f64| (x * 1e9).round() / 1e9;
        let collided = if m.safety == 0.0 {
            "on contact".to_string()
        } else {
            format!("at or below {} m", nm(m.safety))
        };
        let _ = writeln!(
            t,
            "mesh truth (--truth mesh): collided {collided}, boundary band [{}, {}] m of collision-geometry distance",
            nm(m.band[0]),
            nm(m.band[1])
        );
    }
    t
}

/// A robot's chain, joints with limits, tool and collision points (`tandem robot show`).
pub fn robot_description(robot: &Robot) -> String {
    let mut t = String::new();
    let source = chain_source(robot);
    let unit = |k: JointKind| match k {
        JointKind::Revolute => (180.0 / std::f64::consts::PI, "deg"),
        JointKind::Prismatic => (1.0, "m"),
    };
    let _ = writeln!(t, "{}: {}", robot.name, robot.description);
    let _ = writeln!(t, "chain: {source}, {} joints", robot.dof());
    let _ = writeln!(
        t,
        "joint signs vs ROS URDF ({}): {:?}",
        robot.convention.name, robot.convention.ros_urdf_signs
    );
    let rows: Vec<Vec<String>> = robot
        .joints()
        .iter()
        .map(|j| {
            let (s, u) = unit(j.kind);
            vec![
                j.name.clone(),
                format!("{:?}", j.kind).to_lowercase(),
                format!("{:.3} {u}", j.limits.lower * s),
                format!("{:.3} {u}", j.limits.upper * s),
                format!("{:.3} {u}/s", j.limits.velocity * s),
            ]
        })
        .collect();
    let _ = write!(
        t,
        "\n{}",
        table(&["joint", "kind", "lower", "upper", "velocity"], &rows)
    );
    let tool = robot.chain().tool().translation.vector;
    let _ = writeln!(
        t,
        "\ntool (from the last frame): ({:.4}, {:.4}, {:.4}) m",
        tool.x, tool.y, tool.z
    );
    let rows: Vec<Vec<String>> = robot
        .points()
        .iter()
        .map(|p| {
            vec![
                p.name.clone(),
                placement_text(robot, &p.placement),
                format!("{:.3} m", p.radius),
            ]
        })
        .collect();
    let _ = write!(t, "\n{}", table(&["point", "at", "radius"], &rows));
    t
}

/// A robot as `tandem robot show --json` prints it (SI units).
pub fn robot_json(robot: &Robot) -> serde_json::Value {
    use serde_json::json;
    let joints: Vec<_> = robot
        .joints()
        .iter()
        .map(|j| {
            json!({
                "name": j.name, "kind": j.kind,
                "lower": j.limits.lower, "upper": j.limits.upper, "velocity": j.limits.velocity,
            })
        })
        .collect();
    let points: Vec<_> = robot
        .points()
        .iter()
        .map(|p| json!({"name": p.name, "at": placement_text(robot, &p.placement), "radius": p.radius}))
        .collect();
    let tool = robot.chain().tool();
    json!({
        "name": robot.name, "description": robot.description, "chain": chain_source(robot),
        "convention": {"name": robot.convention.name, "ros_urdf_signs": robot.convention.ros_urdf_signs},
        "joints": joints, "points": points,
        "tool": {"xyz": tool.translation.vector.as_slice(), "rotation": tool.rotation.matrix().as_slice()},
        "units": "SI (m, rad, rad/s)",
    })
}

/// Forward kinematics at `q` as `tandem robot fk --json` prints it.
pub fn fk_json(robot: &Robot, q: &[f64], state: &ArmState) -> serde_json::Value {
    let xyz = |p: nalgebra::Point3<f64>| [p.x, p.y, p.z];
    let origin = |f: &nalgebra::IsometryMatrix3<f64>| nalgebra::Point3::from(f.translation.vector);
    serde_json::json!({
        "robot": robot.name,
        "q": q,
        "end_effector": xyz(state.end_effector()),
        "points": state.points.iter().map(|p| xyz(*p)).collect::<Vec<_>>(),
        "point_names": robot.points().iter().map(|p| &p.name).collect::<Vec<_>>(),
        "frames": state.chain.frames.iter().map(|f| xyz(origin(f))).collect::<Vec<_>>(),
        "frame_names": robot.frame_names(),
    })
}

/// Frame origins, collision points and the end effector at a configuration (`tandem
/// robot fk`).
pub fn fk_text(robot: &Robot, state: &ArmState) -> String {
    let mut t = String::new();
    let origin = |f: &nalgebra::IsometryMatrix3<f64>| nalgebra::Point3::from(f.translation.vector);
    let rows: Vec<Vec<String>> = state
        .chain
        .frames
        .iter()
        .zip(robot.frame_names())
        .map(|(f, n)| vec![n.clone(), fmt_point(&origin(f))])
        .collect();
    let _ = write!(t, "{}", table(&["frame", "origin (m)"], &rows));
    let rows: Vec<Vec<String>> = state
        .points
        .iter()
        .zip(robot.points())
        .map(|(p, c)| vec![c.name.clone(), fmt_point(p)])
        .collect();
    let _ = write!(t, "\n{}", table(&["point", "position (m)"], &rows));
    let _ = writeln!(t, "\nend effector: {}", fmt_point(&state.end_effector()));
    t
}

/// A point as `(x, y, z)` with 6 decimals.
pub fn fmt_point(p: &nalgebra::Point3<f64>) -> String {
    format!("({:.6}, {:.6}, {:.6})", p.x, p.y, p.z)
}

/// Where a robot's chain comes from: `dh (standard)` or `URDF FILE (BASE -> TIP)`.
pub fn chain_source(robot: &Robot) -> String {
    match &robot.source {
        ChainSource::Dh { convention } => format!("DH ({convention:?})").to_lowercase(),
        ChainSource::Urdf {
            file,
            base_link,
            tip_link,
        } => format!("URDF {} ({base_link} -> {tip_link})", file.display()),
    }
}

/// Where a collision point sits, in words.
pub fn placement_text(robot: &Robot, p: &PointPlacement) -> String {
    let frame = |i: usize, off: &nalgebra::Vector3<f64>| {
        let name = &robot.frame_names()[i];
        if off.norm() == 0.0 {
            format!("frame {name}")
        } else {
            format!("frame {name} + ({:.4}, {:.4}, {:.4})", off.x, off.y, off.z)
        }
    };
    match p {
        PointPlacement::At(a) => frame(a.frame, &a.offset),
        PointPlacement::Midpoint(a, b) => format!(
            "midpoint of {} and {}",
            frame(a.frame, &a.offset),
            frame(b.frame, &b.offset)
        ),
    }
}

/// The cross-validation table, the chosen setting starred.
pub fn cv_table(t: &CvTable) -> String {
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            vec![
                format!("{}{:.4}", if i == t.best { "* " } else { "  " }, r.c),
                format!("{:.4}", r.sigma),
                format!("{:.4}%", 100.0 * r.fpr),
                format!("{:.4}%", 100.0 * r.tpr),
                format!("{:.4}%", 100.0 * r.acc),
                format!("{:.4}", r.f1),
                format!("{:.0}", r.mean_basis),
            ]
        })
        .collect();
    table(&["C", "sigma", "FPR", "TPR", "ACC", "F1", "basis"], &rows)
}

/// The GMM model-selection table over K (the chosen K starred), with each K's seconds.
pub fn selection_table(rows: &[SelectionRow], best_index: usize, k_seconds: &[f64]) -> String {
    let table_rows: Vec<Vec<String>> = rows
        .iter()
        .zip(k_seconds)
        .enumerate()
        .map(|(i, (r, s))| {
            vec![
                format!(
                    "{}{}",
                    r.n_components,
                    if i == best_index { " *" } else { "" }
                ),
                format!("{:.6}", r.mean_log_likelihood),
                format!("{:.2}", r.bic),
                format!("{:.2}", r.aic),
                r.iterations.to_string(),
                if r.converged { "yes" } else { "no" }.into(),
                format!("{s:.2}"),
            ]
        })
        .collect();
    table(
        &["K", "mean log-lik", "BIC", "AIC", "iters", "converged", "s"],
        &table_rows,
    )
}

/// One line of a boundary's metrics.
pub fn boundary_line(e: &BoundaryEvaluation) -> String {
    let c = &e.confusion;
    // Sphere labels are the default and every line before mesh truth; name only the other.
    let truth = if e.truth.is_spheres() {
        String::new()
    } else {
        "; labels from mesh truth".into()
    };
    format!(
        "FPR {:.4}%  TPR {:.4}%  ACC {:.4}%  F1 {:.4}  N_sv {}  ({} pairs: TP {} FN {} FP {} TN {}; {:.0} pairs/s{truth})",
        100.0 * e.fpr, 100.0 * e.tpr, 100.0 * e.acc, e.f1, e.n_sv, e.rows, c.tp, c.fn_, c.fp, c.tn, e.throughput
    )
}

/// One line of a workspace GMM's metrics.
pub fn workspace_line(e: &WorkspaceEvaluation) -> String {
    let kinds: Vec<String> = e
        .probes_by_kind
        .iter()
        .map(|g| format!("{} {:.4}%", g.kind.describe(), 100.0 * g.share.fraction))
        .collect();
    format!(
        "reachable above delta {:.4}% ({} of {})  unreachable probes below {:.4}% ({} of {}: {})  K {}  delta {:.4e}  reach {:.4} m",
        100.0 * e.reachable_above.fraction,
        e.reachable_above.expected_side,
        e.reachable_above.count,
        100.0 * e.unreachable_below.fraction,
        e.unreachable_below.expected_side,
        e.unreachable_below.count,
        kinds.join(", "),
        e.n_components,
        e.threshold,
        e.reach.radius
    )
}

/// One line of an LPV-DS's metrics.
pub fn lpvds_line(e: &LpvEvaluation) -> String {
    let cert = e.certificate.as_ref().map_or("none".to_string(), |c| {
        format!(
            "{:.4e} ({})",
            c.certificate,
            if c.certificate < 0.0 {
                "certified"
            } else {
                "NOT certified"
            }
        )
    });
    format!(
        "RMSE {:.4e}  e_dot {:.4e}  DTW {:.4e}  final distance max {:.4e}  converged {} of {}  certificate {cert}  (order {}, K {}, {} demonstrations)",
        e.rmse,
        e.e_dot,
        e.dtw_mean,
        e.final_error_max,
        e.converged,
        e.reproductions.len(),
        e.order,
        e.n_components,
        e.n_demonstrations
    )
}

/// The text summary of a closed-loop run and a table of its `worst` scenarios (indices
/// into `run.results`), as `tandem verify sca` prints it.
pub fn verify_summary(run: &VerifyRun, worst: &[usize]) -> String {
    let mut t = String::new();
    let s = &run.summary;
    let _ = writeln!(
        t,
        "{} scenarios, Gamma constraint {}",
        s.scenarios,
        if s.gamma_constraint {
            "on"
        } else {
            "OFF (--no-gamma)"
        }
    );
    for e in &s.excluded {
        let _ = writeln!(t, "not counted: {e}");
    }
    let by_pair: Vec<String> = s
        .failures_by_pair
        .iter()
        .map(|(p, n)| format!("{p} {n}"))
        .collect();
    let failure = match s.truth {
        Truth::Spheres => "failures (spheres overlapped):  ",
        Truth::Mesh => "failures (mesh contact):        ",
    };
    let _ = writeln!(
        t,
        "{failure} {}{}",
        s.failures,
        if by_pair.len() > 1 {
            format!(" (first overlap by pair: {})", by_pair.join(", "))
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        t,
        "unconstrained motion collided:   {} of {}",
        s.unconstrained_collisions, s.scenarios
    );
    let _ = writeln!(
        t,
        "reachable without collision:     {} (reached {}); reached in all: {}",
        s.reachable, s.reached, s.reached_total
    );
    let _ = writeln!(
        t,
        "smallest surface distance:       {:.4} m ({}); smallest Gamma {}",
        s.min_distance,
        s.worst,
        s.min_gamma.map_or("-".into(), |g| format!("{g:.3}"))
    );
    if let (Some(d), Some(w)) = (s.mesh_min_distance, &s.mesh_worst) {
        let _ = writeln!(t, "smallest mesh distance:          {d:.4} m ({w})");
    }
    let _ = writeln!(
        t,
        "controller cycle:                mean {:.1} us, max {:.1} us (wall){} over {} cycles; {:.1} s in all",
        1e6 * s.mean_cycle_seconds,
        1e6 * s.max_cycle_seconds,
        s.mean_cycle_cpu_seconds
            .map_or(String::new(), |c| format!(", mean {:.1} us CPU", 1e6 * c)),
        s.cycles,
        s.wall_seconds
    );
    let rows: Vec<Vec<String>> = run
        .shown(worst)
        .into_iter()
        .map(|k| {
            let r = &run.results[k];
            vec![
                r.scenario.name.clone(),
                if r.failed { "FAIL" } else { "ok" }.into(),
                format!("{:.4}", r.run.min_distance),
                format!("{:.2}", r.run.min_distance_time),
                r.run.min_gamma.map_or("-".into(), |g| format!("{g:.3}")),
                format!("{:.4}", r.run.max_final_error()),
                if r.run.reached { "yes" } else { "no" }.into(),
                if r.reachable { "yes" } else { "no" }.into(),
            ]
        })
        .collect();
    if !rows.is_empty() {
        let _ = writeln!(t);
        let _ = write!(
            t,
            "{}",
            table(
                &[
                    "scenario",
                    "verdict",
                    "min distance (m)",
                    "at (s)",
                    "min Gamma",
                    "max final error (m)",
                    "reached",
                    "reachable",
                ],
                &rows
            )
        );
    }
    let mesh_rows: Vec<Vec<String>> = run
        .shown(worst)
        .into_iter()
        .filter_map(|k| {
            let r = &run.results[k];
            let m = r.run.mesh.as_ref()?;
            Some(vec![
                r.scenario.name.clone(),
                if m.contact { "contact" } else { "clear" }.into(),
                format!("{:.4}", m.min_distance),
                format!("{:.2}", m.min_distance_time),
                format!("{} / {}", m.links[0], m.links[1]),
                format!("{:.4}", m.sphere_distance),
            ])
        })
        .collect();
    if !mesh_rows.is_empty() {
        let _ = writeln!(t);
        let _ = write!(
            t,
            "{}",
            table(
                &[
                    "scenario",
                    "meshes",
                    "min mesh distance (m)",
                    "at (s)",
                    "closest links",
                    "sphere distance then (m)",
                ],
                &mesh_rows
            )
        );
    }
    t
}

/// What `tandem dataset info` prints of a dataset: where it came from, its labels and
/// counts, what it was derived from, and whether its checksums hold.
pub fn dataset_info(ds: &ScaDataset) -> Result<String, DatasetError> {
    let mut t = String::new();
    let distinct = ds.distinct_rows()?;
    let multiplicity: u64 = ds.multiplicity()?.iter().sum();
    let m = &ds.meta;
    let _ = writeln!(
        t,
        "{}: SCA dataset of setup {} ({}), arms {} / {}",
        ds.dir.display(),
        m.setup_name,
        &m.setup.sha256[..12],
        m.arms[0],
        m.arms[1]
    );
    let sampling = match &m.sampling {
        Sampling::Grid {
            step_deg,
            subsample,
            seed,
            grids,
            rows,
        } => format!(
            "grid (step {}, {} x {} values), {} rows, subsample: {subsample}, seed {seed}",
            step_deg
                .map(|s| format!("{} deg", fmt_angle_deg(s)))
                .unwrap_or_else(|| "as in the setup".into()),
            grids[0]
                .iter()
                .map(|a| a.len().to_string())
                .collect::<Vec<_>>()
                .join("x"),
            grids[1]
                .iter()
                .map(|a| a.len().to_string())
                .collect::<Vec<_>>()
                .join("x"),
            match rows {
                crate::sca::RowSelection::Distinct => "distinct",
                crate::sca::RowSelection::All => "all",
            },
        ),
        Sampling::Random {
            drawn,
            drawn_passing_filters,
            seed,
        } => {
            format!("random: {drawn} pairs drawn, {drawn_passing_filters} passed the filters, seed {seed}")
        }
    };
    let _ = writeln!(t, "sampling: {sampling}");
    let _ = writeln!(
        t,
        "labels: rule {}, band [{}, {}] m{}",
        m.rule,
        m.boundary[0],
        m.boundary[1],
        m.shard
            .map(|s| format!(", shard {}/{}", s.index, s.count))
            .unwrap_or_default()
    );
    if !m.truth.is_spheres() {
        // The rule and band above are the spheres'; these labels are not theirs.
        let _ = writeln!(t, "truth: {}", m.truth.describe());
    }
    let c = &m.counts;
    let rows = vec![
        vec![
            "collided (-1)".to_string(),
            c.labelled.collided.to_string(),
            c.kept.collided.to_string(),
        ],
        vec![
            "boundary (+1)".to_string(),
            c.labelled.boundary.to_string(),
            c.kept.boundary.to_string(),
        ],
        vec![
            "total".to_string(),
            c.labelled.total().to_string(),
            c.kept.total().to_string(),
        ],
    ];
    let _ = write!(t, "\n{}", table(&["label", "labelled", "rows"], &rows));
    let configurations = match &m.sampling {
        Sampling::Random { drawn, .. } => format!(
            "configurations passing each arm's filters {} / {} of {drawn} drawn",
            c.accepted_configurations[0], c.accepted_configurations[1]
        ),
        Sampling::Grid { .. } => format!(
            "configurations per arm {} / {} (of {} / {} on the grid)",
            c.accepted_configurations[0],
            c.accepted_configurations[1],
            c.grid_configurations[0],
            c.grid_configurations[1]
        ),
    };
    let _ = writeln!(
        t,
        "\nrows {}, features {} (f32), joints {}, {configurations}, pairs decided {}",
        m.rows,
        m.feature_dim(),
        m.joint_names
            .as_ref()
            .map(|j| j.len().to_string())
            .unwrap_or_else(|| "not stored".into()),
        c.decided
    );
    for d in &m.derived_from {
        let _ = writeln!(
            t,
            "derived: {} of {} rows (seed {}, parameter {})",
            d.operation, d.source_rows, d.seed, d.parameter
        );
    }
    if ds.verify()? {
        let _ = writeln!(t, "checksums: every array matches its CRC-32 in meta.json");
    } else {
        let _ = writeln!(
            t,
            "checksums: none recorded (written by an earlier tandem); labels match the counts"
        );
    }
    let _ = writeln!(
        t,
        "rows {}, distinct feature rows {distinct}, total multiplicity {multiplicity} (configuration pairs the rows stand for)",
        ds.meta.rows
    );
    Ok(t)
}

/// `meta.json` with the distinct row count and total multiplicity, as `tandem dataset
/// info --json` prints it (the embedded file texts left out: their hashes stay).
pub fn dataset_info_json(ds: &ScaDataset) -> Result<serde_json::Value, DatasetError> {
    let distinct = ds.distinct_rows()?;
    let multiplicity: u64 = ds.multiplicity()?.iter().sum();
    let mut v = serde_json::to_value(&ds.meta).map_err(|e| DatasetError::Invalid {
        path: ds.dir.join("meta.json"),
        message: e.to_string(),
    })?;
    v["distinct_rows"] = distinct.into();
    v["total_multiplicity"] = multiplicity.into();
    // Sphere-labelled files leave the field out (their bytes predate it); say it here.
    if v.get("truth").is_none() {
        v["truth"] = "spheres".into();
    }
    v["setup"]["text"] = serde_json::Value::Null;
    for r in v["robots"].as_array_mut().into_iter().flatten() {
        r["text"] = serde_json::Value::Null;
    }
    Ok(v)
}

/// The line `tandem sample sca` prints for one arm pair's dataset.
pub fn sample_summary(w: &WrittenDataset) -> String {
    let s = &w.summary;
    format!(
        "{} / {}: {} + {} configurations ({} + {} distinct), {} pairs decided, {} examined, kept {} collided + {} boundary (labelled {} + {}, standing for {} + {} configuration pairs) in {:.2} s -> {}",
        s.first_arm,
        s.second_arm,
        s.accepted_configurations[0],
        s.accepted_configurations[1],
        s.distinct_configurations[0],
        s.distinct_configurations[1],
        s.decided,
        s.examined,
        s.kept[0],
        s.kept[1],
        s.labelled[0],
        s.labelled[1],
        s.labelled_multiplicity[0],
        s.labelled_multiplicity[1],
        s.seconds,
        w.path.display()
    )
}

/// `tandem robot spheres`: per link the sphere count, mesh and union volumes, the
/// overshoot (union minus mesh) and the largest gap of the cover check.
pub fn spheres_text(w: &crate::pipeline::SpheresWritten) -> String {
    let rows: Vec<Vec<String>> = w
        .fit
        .reports
        .iter()
        .map(|r| {
            vec![
                r.link.clone(),
                r.spheres.to_string(),
                format!("{:.3}", r.mesh_volume * 1e3),
                format!("{:.3}", r.union_volume * 1e3),
                format!("{:.3}", r.overshoot_volume * 1e3),
                format!("{:.2e}", r.largest_gap),
                r.points_checked.to_string(),
            ]
        })
        .collect();
    let mut t = table(
        &[
            "link",
            "spheres",
            "mesh (l)",
            "union (l)",
            "overshoot (l)",
            "largest gap (m)",
            "points checked",
        ],
        &rows,
    );
    let total: usize = w.fit.reports.iter().map(|r| r.spheres).sum();
    let over: f64 = w.fit.reports.iter().map(|r| r.overshoot_volume).sum();
    let padded = if w.fit.params.pad > 0.0 {
        format!(" (radii padded by {} m)", w.fit.params.pad)
    } else {
        String::new()
    };
    let _ = writeln!(
        t,
        "{total} spheres{padded}, overshoot {:.3} l in all; fit {:.3} s, checks {:.3} s; wrote {}",
        over * 1e3,
        w.fit_seconds,
        w.check_seconds,
        w.path.display()
    );
    t
}

/// `tandem robot spheres`: [`spheres_text`], or everything as pretty JSON.
pub fn spheres_output(w: &crate::pipeline::SpheresWritten, json: bool) -> String {
    if json {
        format!("{:#}\n", serde_json::to_value(w).unwrap_or_default())
    } else {
        spheres_text(w)
    }
}

/// `tandem robot show`: the robot as tables, or as pretty JSON (with a newline).
pub fn robot_show(robot: &Robot, json: bool) -> String {
    if json {
        format!("{:#}\n", robot_json(robot))
    } else {
        robot_description(robot)
    }
}

/// `tandem robot fk`: the arm at `q` (base at the origin) as tables, or as pretty JSON.
pub fn fk_report(
    robot: Robot,
    q: &[f64],
    json: bool,
) -> Result<String, crate::kinematics::KinematicsError> {
    let arm = crate::kinematics::Arm::new(
        robot.name.clone(),
        std::sync::Arc::new(robot),
        nalgebra::IsometryMatrix3::identity(),
    );
    let mut state = arm.new_state();
    arm.forward_checked(q, &mut state)?;
    Ok(if json {
        format!("{:#}\n", fk_json(&arm.robot, q, &state))
    } else {
        fk_text(&arm.robot, &state)
    })
}
