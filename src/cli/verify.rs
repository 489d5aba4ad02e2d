//! `tandem verify sca`: closed-loop proof of a self-collision boundary — the QP
//! controller of paper 001 eq. (17) on the Fig. 14 case and random colliding scenarios
//! (`tandem::verify`). Exit 1 when two spheres overlap in any scenario.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Subcommand;
use tandem::pipeline::{VerifyJob, VerifyOutput};
use tandem::report::text::verify_summary;

use super::sample::TruthArg;
use super::{GlobalArgs, Outcome, Progress};
use tandem::sca::Truth;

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
    /// Scenarios of one's own (TOML: each arm's start and target), run besides.
    #[arg(long, value_name = "FILE")]
    pub targets: Option<PathBuf>,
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
    /// What a failure is: spheres overlapping, or (mesh) the arms' collision geometry
    /// (URDF meshes and primitives) within the setup's [labels] safety_distance; every
    /// scenario then reports its closest mesh approach, links and sphere distance.
    #[arg(long, value_enum, default_value_t = TruthArg::Spheres)]
    pub truth: TruthArg,
    /// A directory holding ROS packages, for `package://` mesh names (repeatable).
    #[arg(long, value_name = "DIR")]
    pub package_path: Vec<PathBuf>,
}

pub fn run(cmd: VerifyCommand, global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        VerifyCommand::Sca(args) => sca(args, global),
    }
}

fn sca(args: ScaArgs, global: &GlobalArgs) -> Result<Outcome> {
    let job = VerifyJob {
        setup: args.setup,
        models: args.models,
        exact_boundary: args.exact_boundary,
        scenarios: args.scenarios,
        seed: args.seed,
        no_gamma: args.no_gamma,
        fig14: !args.no_fig14,
        targets: args.targets,
        barrier: args.barrier,
        duration: args.duration,
        max_failures: args.max_failures,
        worst: args.worst,
        allow_other_setup: args.allow_other_setup,
        json: args.json,
        markdown: args.markdown,
        plots: args.plots,
        force: args.force,
        truth: args.truth.into(),
        package_paths: args.package_path,
    };
    let to_stdout = job.json.as_deref() == Some(Path::new("-"));
    let quiet = global.quiet || to_stdout;
    let out = job.run(&mut Progress::new(quiet))?;
    if let Some(text) = &out.stdout_json {
        out!("{text}");
    }
    if !quiet {
        out!("{}", verify_summary(&out.run, &out.worst));
    }
    print_gate(&out);
    Ok(if out.gate_failed() {
        Outcome::GateFailed
    } else {
        Outcome::Success
    })
}

/// The scenarios with overlapping spheres, against what the gate allows (stderr).
pub fn print_gate(out: &VerifyOutput) {
    let s = &out.run.summary;
    if s.failures == 0 {
        return;
    }
    let what = match s.truth {
        Truth::Spheres => "spheres overlapped",
        Truth::Mesh => "the collision geometry touched",
    };
    if !out.gate_failed() {
        eprintln!(
            "{what} in {} of {} scenarios ({}); the gate allows {}",
            s.failures,
            s.scenarios,
            s.failed.join(", "),
            out.max_failures
        );
    } else {
        eprintln!(
            "gate failed: {what} in {} of {} scenarios: {}",
            s.failures,
            s.scenarios,
            s.failed.join(", ")
        );
    }
}
