//! `tandem verify sca`: closed-loop proof of a self-collision boundary — the QP
//! controller of paper 001 eq. (17) on the Fig. 14 case and random colliding scenarios
//! (`tandem::verify`). Exit 1 when two spheres overlap in any scenario.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::kinematics::Setup;
use tandem::model::{ModelFile, PairBoundaryEvaluator, PairOptions};
use tandem::report::verify::{verify_markdown, verify_plots};
use tandem::verify::{verify_sca, DistanceBoundary, VerifyParams, VerifyRun};

use super::{check_report_outputs, table, write_texts_together, GlobalArgs, Outcome, Progress};

#[derive(Debug, Subcommand)]
pub enum VerifyCommand {
    /// Simulate both arms at 500 Hz under the Gamma-constrained QP on the Fig. 14 case and
    /// N random scenarios whose unconstrained motion collides; fail (exit 1) when spheres
    /// of different arms overlap.
    Sca(ScaArgs),
}

#[derive(Debug, clap::Args)]
pub struct ScaArgs {
    /// Setup file (the arms, their pairs and collision spheres).
    pub setup: PathBuf,
    /// Boundary model (.tndm), one per arm pair of the setup, in the setup's pair order.
    #[arg(num_args = 0.., required_unless_present = "exact_boundary")]
    pub models: Vec<PathBuf>,
    /// Use the sphere distances themselves instead of learned models (a smooth minimum
    /// distance scaled so that Gamma is -1 at contact and +1 at 0.3 m): what the
    /// controller does with a perfect boundary, to tell its own limits (deadlocks) from
    /// the model's.
    #[arg(long, conflicts_with = "models")]
    pub exact_boundary: bool,
    /// Random scenarios (on top of the Fig. 14 case).
    #[arg(long, default_value_t = 200)]
    pub scenarios: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Drop the Gamma constraint (Gamma is still evaluated for the traces): shows that the
    /// scenarios do collide.
    #[arg(long)]
    pub no_gamma: bool,
    /// Leave out the Fig. 14 case (it needs two 7-joint arms).
    #[arg(long)]
    pub no_fig14: bool,
    /// The Gamma level where eq. (17d)'s logarithm is singular (paper: 1, so Gamma is held
    /// at 2 and above); a larger value is a safety margin.
    #[arg(long, default_value_t = 1.0)]
    pub barrier: f64,
    /// Longest simulated time per scenario, s.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Write the summary and per-scenario metrics as JSON to FILE, or stdout without FILE.
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Write a markdown report (summary, worst scenarios, plot links).
    #[arg(long, value_name = "FILE")]
    pub markdown: Option<PathBuf>,
    /// Write SVG traces (distance and Gamma over time) of the worst scenarios and of the
    /// Fig. 14 case into DIR.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// The gate: fail (exit 1) when more than N scenarios had overlapping spheres. A
    /// scenario fails at its first overlap either way; keep 0 except for small models
    /// whose failures are known and reported (the CI model).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub max_failures: usize,
    /// How many of the worst scenarios the table and plots show.
    #[arg(long, default_value_t = 5)]
    pub worst: usize,
    /// Verify even when a model was trained on another setup than SETUP (compared by
    /// the setup file's sha256).
    #[arg(long)]
    pub allow_other_setup: bool,
    /// Replace existing report files.
    #[arg(long)]
    pub force: bool,
}

pub fn run(cmd: VerifyCommand, global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        VerifyCommand::Sca(args) => sca(args, global),
    }
}

fn load_boundaries(
    setup: &Setup,
    models: &[PathBuf],
    allow_other_setup: bool,
) -> Result<Vec<PairBoundaryEvaluator>> {
    let setup_sha = tandem::dataset::sca::sha256_hex(setup.text.as_bytes());
    anyhow::ensure!(
        models.len() == setup.pairs.len(),
        "{}: has {} arm pair(s), got {} model(s); give one boundary per pair in setup order",
        setup.path.display(),
        setup.pairs.len(),
        models.len()
    );
    models
        .iter()
        .enumerate()
        .map(|(k, path)| {
            let file = ModelFile::load(path)?;
            let used_with = setup.path.display().to_string();
            super::check_model_setup(&file, path, &setup_sha, &used_with, allow_other_setup)?;
            let boundary = super::into_boundary(file, path)?;
            PairBoundaryEvaluator::new(setup.arm_pair(k), boundary, PairOptions::default())
                .with_context(|| format!("{}", path.display()))
        })
        .collect()
}

fn params(args: &ScaArgs) -> VerifyParams {
    VerifyParams {
        scenarios: args.scenarios,
        seed: args.seed,
        fig14: !args.no_fig14,
        gamma_constraint: !args.no_gamma,
        barrier: args.barrier,
        duration: args.duration,
        ..VerifyParams::default()
    }
}

fn print_summary(run: &VerifyRun, worst: &[usize]) -> Result<()> {
    let s = &run.summary;
    outln!(
        "{} scenarios, Gamma constraint {}",
        s.scenarios,
        if s.gamma_constraint {
            "on"
        } else {
            "OFF (--no-gamma)"
        }
    );
    for e in &s.excluded {
        outln!("not counted: {e}");
    }
    outln!("failures (spheres overlapped):   {}", s.failures);
    outln!(
        "unconstrained motion collided:   {} of {}",
        s.unconstrained_collisions,
        s.scenarios
    );
    outln!(
        "reachable without collision:     {} (reached {}); reached in all: {}",
        s.reachable,
        s.reached,
        s.reached_total
    );
    outln!(
        "smallest surface distance:       {:.4} m ({}); smallest Gamma {}",
        s.min_distance,
        s.worst,
        s.min_gamma.map_or("-".into(), |g| format!("{g:.3}"))
    );
    outln!(
        "controller cycle:                mean {:.1} us, max {:.1} us (wall){} over {} cycles; {:.1} s in all",
        1e6 * s.mean_cycle_seconds,
        1e6 * s.max_cycle_seconds,
        s.mean_cycle_cpu_seconds
            .map_or(String::new(), |c| format!(", mean {:.1} us CPU", 1e6 * c)),
        s.cycles,
        s.wall_seconds
    );
    let rows: Vec<Vec<String>> = worst
        .iter()
        .map(|&k| {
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
        outln!();
        out!(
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
    Ok(())
}

/// Every file `--plots` may write (checked before the run, so that a long run does not
/// end on an existing file).
const PLOT_FILES: [&str; 4] = [
    "distance.svg",
    "gamma.svg",
    "fig14-distance.svg",
    "fig14-gamma.svg",
];

fn sca(args: ScaArgs, global: &GlobalArgs) -> Result<Outcome> {
    let setup = Setup::from_file(&args.setup)?;
    let params = params(&args);
    params.check().context("verify sca")?;
    check_report_outputs(
        [&args.markdown, &args.json],
        args.plots.as_deref(),
        &PLOT_FILES,
        args.force,
    )?;
    let to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let quiet = global.quiet || to_stdout;
    let bar = Progress::new(quiet, "scenarios");
    let progress = |d, t| bar.update(d, t);
    let run = if args.exact_boundary {
        let exact: Vec<DistanceBoundary> = (0..setup.pairs.len())
            .map(|k| DistanceBoundary::with_defaults(setup.arm_pair(k)))
            .collect();
        verify_sca(&setup, &exact, &params, &progress)?
    } else {
        let boundaries = load_boundaries(&setup, &args.models, args.allow_other_setup)?;
        verify_sca(&setup, &boundaries, &params, &progress)?
    };
    drop(bar);
    if run.summary.scenarios == 0 {
        anyhow::bail!(
            "verify sca: no scenario left to verify ({}); give --scenarios N",
            run.summary.excluded.join("; ")
        );
    }
    let worst = run.worst(args.worst);
    let mut images = Vec::new();
    let mut files: Vec<(PathBuf, String)> = Vec::new();
    if let Some(dir) = &args.plots {
        // Linked relative to the markdown file (or the working directory without one).
        let from = args
            .markdown
            .as_deref()
            .and_then(Path::parent)
            .unwrap_or(Path::new(""));
        for (name, caption, svg) in verify_plots(&run, &worst)? {
            let path = dir.join(&name);
            images.push((caption, tandem::report::section::relative_link(from, &path)));
            files.push((path, svg));
        }
    }
    let mut json_text = None;
    if let Some(p) = &args.json {
        let text = serde_json::to_string_pretty(&run)? + "\n";
        if to_stdout {
            json_text = Some(text);
        } else {
            files.push((p.clone(), text));
        }
    }
    if let Some(p) = &args.markdown {
        let models: Vec<String> = if args.exact_boundary {
            vec!["the exact sphere-distance boundary".into()]
        } else {
            args.models
                .iter()
                .map(|m| format!("`{}`", m.display()))
                .collect()
        };
        let title = format!("{} on `{}`", models.join(", "), args.setup.display());
        let md = verify_markdown(&title, &run, &worst, &images, args.max_failures);
        files.push((p.clone(), md));
    }
    // Nothing claims a verdict unless every report file could be written.
    write_texts_together(&files, args.force)?;
    if let Some(text) = json_text {
        out!("{text}");
    }
    if !quiet {
        print_summary(&run, &worst)?;
    }
    let s = &run.summary;
    if s.failures == 0 {
        Ok(Outcome::Success)
    } else if s.failures <= args.max_failures {
        eprintln!(
            "spheres overlapped in {} of {} scenarios ({}); the gate allows {}",
            s.failures,
            s.scenarios,
            s.failed.join(", "),
            args.max_failures
        );
        Ok(Outcome::Success)
    } else {
        eprintln!(
            "gate failed: spheres overlapped in {} of {} scenarios: {}",
            s.failures,
            s.scenarios,
            s.failed.join(", ")
        );
        Ok(Outcome::GateFailed)
    }
}
