//! Reports of a closed-loop verification run ([`crate::verify`]): a markdown summary
//! with the worst scenarios, and SVG traces of their sphere distance and Gamma over
//! time (the paper's Fig. 14 b and c).

use super::plots::{traces, PlotError, TraceSeries};
use crate::sca::Truth;
use crate::verify::{ScenarioKind, VerifyRun};

fn mm(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} mm", 1e3 * v)
    } else {
        "-".into()
    }
}

fn gamma(v: Option<f64>) -> String {
    v.map_or("-".into(), |g| format!("{g:.3}"))
}

/// The Gamma levels worth a reference line: the decision surface, the barrier's
/// singular level and the level the barrier holds (barrier + 1).
fn gamma_references(run: &VerifyRun) -> Vec<(f64, String)> {
    let b = run.params.barrier;
    let mut refs = vec![(b + 1.0, format!("held level (Gamma = {})", b + 1.0))];
    if run.params.gamma_constraint {
        refs.push((b, format!("barrier (log singular at {b})")));
    }
    if b != 0.0 {
        refs.push((0.0, "decision surface (Gamma = 0)".into()));
    }
    refs
}

/// A markdown summary: the verdict, a metrics table and the `worst` scenarios (indices
/// into `run.results`, e.g. from [`VerifyRun::worst`]); `images` are (caption, path)
/// pairs to embed. The gate passes with at most `max_failures` failed scenarios.
pub fn verify_markdown(
    title: &str,
    run: &VerifyRun,
    worst: &[usize],
    images: &[(String, String)],
    max_failures: usize,
) -> String {
    let s = &run.summary;
    let p = &run.params;
    let mut out = format!("### Closed-loop verification: {title}\n\n");
    let [fig, own, random] = run.kind_counts();
    out.push_str(&format!(
        "{} scenarios ({}{}{random} random, seed {}), 500 Hz QP controller (paper 001 eq. 17), {}.\n\n",
        s.scenarios,
        if fig > 0 { "Fig. 14 + " } else { "" },
        if own > 0 { format!("{own} from --targets + ") } else { String::new() },
        p.seed,
        if p.gamma_constraint {
            format!(
                "Gamma constraint on (dGamma/dt >= -{} log(Gamma - {}))",
                p.gamma_gain, p.barrier
            )
        } else {
            "**Gamma constraint off** (`--no-gamma`: Gamma monitored only)".into()
        }
    ));
    for e in &s.excluded {
        out.push_str(&format!("Not counted: {e}.\n\n"));
    }
    out.push_str("| metric | value |\n|---|---|\n");
    let by_pair = if s.failures_by_pair.len() > 1 {
        let parts: Vec<String> = s
            .failures_by_pair
            .iter()
            .map(|(p, n)| format!("{p} {n}"))
            .collect();
        format!(" (first overlap by pair: {})", parts.join(", "))
    } else {
        String::new()
    };
    let rows = [
        (
            match s.truth {
                Truth::Spheres => "failures (two spheres of different arms overlapped)",
                Truth::Mesh => "failures (the arms' collision geometry within the safety distance)",
            },
            format!("{} of {}{by_pair}", s.failures, s.scenarios),
        ),
        (
            "smallest collision-geometry (mesh) distance",
            match (s.mesh_min_distance, &s.mesh_worst) {
                (Some(d), Some(w)) => format!("{} ({w})", mm(d)),
                _ => "- (spheres only; `--truth mesh` measures it)".into(),
            },
        ),
        (
            "unconstrained motion collided",
            format!("{} of {}", s.unconstrained_collisions, s.scenarios),
        ),
        (
            "reachable without collision / reached",
            format!("{} / {}", s.reachable, s.reached),
        ),
        (
            "targets reached (all scenarios)",
            format!("{} of {}", s.reached_total, s.scenarios),
        ),
        (
            "smallest sphere surface distance",
            format!("{} ({})", mm(s.min_distance), s.worst),
        ),
        ("smallest Gamma", gamma(s.min_gamma)),
        (
            "scenarios where a Gamma row needed its slack",
            s.slack_scenarios.to_string(),
        ),
        (
            "controller cycle, mean / max (wall)",
            format!(
                "{:.1} us / {:.1} us over {} cycles",
                1e6 * s.mean_cycle_seconds,
                1e6 * s.max_cycle_seconds,
                s.cycles
            ),
        ),
        (
            "controller cycle, mean (thread CPU time)",
            s.mean_cycle_cpu_seconds
                .map_or("-".into(), |c| format!("{:.1} us", 1e6 * c)),
        ),
        ("wall time", format!("{:.1} s", s.wall_seconds)),
    ];
    for (k, v) in rows {
        out.push_str(&format!("| {k} | {v} |\n"));
    }
    out.push('\n');
    let (what, did) = match s.truth {
        Truth::Spheres => ("no sphere pair overlapped", "spheres overlapped"),
        Truth::Mesh => (
            "the arms' collision geometry stayed beyond the safety distance",
            "the collision geometry came within the safety distance",
        ),
    };
    if s.failures == 0 {
        out.push_str(&format!("**PASS**: {what} in every scenario.\n\n"));
    } else if s.failures <= max_failures {
        out.push_str(&format!(
            "**PASS (the gate allows {max_failures} failed scenarios)**, but {did} \
             in {} scenario(s): {}.\n\n",
            s.failures,
            s.failed.join(", ")
        ));
    } else {
        out.push_str(&format!(
            "**FAIL**: {did} in {} scenario(s): {}.\n\n",
            s.failures,
            s.failed.join(", ")
        ));
    }
    let shown = run.shown(worst);
    if !shown.is_empty() {
        out.push_str(if own > 0 {
            "#### Worst scenarios and those of --targets\n\n"
        } else {
            "#### Worst scenarios\n\n"
        });
        out.push_str(
            "| scenario | min distance | at | min Gamma | final errors | reached | unconstrained min distance | reachable |\n|---|---|---|---|---|---|---|---|\n",
        );
        for &k in &shown {
            let r = &run.results[k];
            let errors: Vec<String> = r.run.final_errors.iter().map(|&e| mm(e)).collect();
            out.push_str(&format!(
                "| {}{} | {} | {:.2} s | {} | {} | {} | {} | {} |\n",
                r.scenario.name,
                if r.failed { " (FAIL)" } else { "" },
                mm(r.run.min_distance),
                r.run.min_distance_time,
                gamma(r.run.min_gamma),
                errors.join(", "),
                if r.run.reached { "yes" } else { "no" },
                mm(r.unconstrained.min_distance),
                if r.reachable { "yes" } else { "no" },
            ));
        }
        out.push('\n');
    }
    let mesh_rows: Vec<String> = shown
        .iter()
        .filter_map(|&k| {
            let r = &run.results[k];
            let m = r.run.mesh.as_ref()?;
            Some(format!(
                "| {} | {} | {} | {:.2} s | {} / {} | {} |\n",
                r.scenario.name,
                if m.contact { "contact" } else { "clear" },
                mm(m.min_distance),
                m.min_distance_time,
                m.links[0],
                m.links[1],
                mm(m.sphere_distance),
            ))
        })
        .collect();
    if !mesh_rows.is_empty() {
        out.push_str("#### The same scenarios judged by the collision geometry\n\n");
        out.push_str("| scenario | meshes | min mesh distance | at | closest links | sphere distance then |\n|---|---|---|---|---|---|\n");
        for row in mesh_rows {
            out.push_str(&row);
        }
        out.push('\n');
    }
    for (caption, path) in images {
        out.push_str(&format!("![{caption}]({path})\n\n"));
    }
    out
}

/// SVG charts of the run: `distance.svg` and `gamma.svg` overlay the `worst` scenarios,
/// `fig14-distance.svg` and `fig14-gamma.svg` show the Fig. 14 case alone. Returns
/// (file name, caption, SVG text).
pub fn verify_plots(
    run: &VerifyRun,
    worst: &[usize],
) -> Result<Vec<(String, String, String)>, PlotError> {
    let names: Vec<String> = run
        .results
        .iter()
        .map(|r| {
            if r.failed {
                format!("{} (FAIL)", r.scenario.name)
            } else {
                r.scenario.name.clone()
            }
        })
        .collect();
    let series = |ks: &[usize], gamma: bool| -> Vec<TraceSeries> {
        ks.iter()
            .map(|&k| {
                let t = &run.results[k].run.trace;
                TraceSeries {
                    label: &names[k],
                    t: &t.t,
                    y: if gamma { &t.gamma } else { &t.distance },
                }
            })
            .collect()
    };
    let refs = gamma_references(run);
    let gamma_refs: Vec<(f64, &str)> = refs.iter().map(|(v, l)| (*v, l.as_str())).collect();
    let contact = [(0.0, "contact (spheres touch)")];
    let mode = if run.params.gamma_constraint {
        "with the Gamma constraint"
    } else {
        "without the Gamma constraint"
    };
    let mut out = Vec::new();
    if !worst.is_empty() {
        out.push((
            "distance.svg".to_string(),
            "sphere surface distance of the worst scenarios".to_string(),
            traces(
                &format!("Smallest sphere surface distance, worst scenarios, {mode}"),
                "distance (m)",
                &series(worst, false),
                &contact,
            )?,
        ));
        out.push((
            "gamma.svg".to_string(),
            "Gamma of the worst scenarios".to_string(),
            traces(
                &format!("Gamma, worst scenarios, {mode}"),
                "Gamma",
                &series(worst, true),
                &gamma_refs,
            )?,
        ));
    }
    if let Some(k) = run
        .results
        .iter()
        .position(|r| r.scenario.kind == ScenarioKind::Fig14)
    {
        out.push((
            "fig14-distance.svg".to_string(),
            "Fig. 14 case: sphere surface distance".to_string(),
            traces(
                &format!("Fig. 14 case: smallest sphere surface distance, {mode}"),
                "distance (m)",
                &series(&[k], false),
                &contact,
            )?,
        ));
        out.push((
            "fig14-gamma.svg".to_string(),
            "Fig. 14 case: Gamma".to_string(),
            traces(
                &format!("Fig. 14 case: Gamma, {mode}"),
                "Gamma",
                &series(&[k], true),
                &gamma_refs,
            )?,
        ));
    }
    Ok(out)
}
