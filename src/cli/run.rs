//! `tandem run`: the whole pipeline on one setup (`tandem::pipeline::run`). This file
//! parses the options into a [`RunOptions`] and prints the stages as they go: each
//! stage's command, then what the stage's own subcommand would print.

use std::path::PathBuf;

use anyhow::Result;
use tandem::kinematics::Setup;
use tandem::pipeline::run::{gate_hints, RunObserver};
use tandem::pipeline::{Job, JobOutput, PipelineError, RunOptions};
use tandem::sca::GridSummary;

use super::sample::TruthArg;
use super::{GlobalArgs, Outcome, Progress};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Setup description (default: kinematics/dual-iiwa.toml if present, else the copy
    /// embedded in tandem).
    #[arg(long)]
    setup: Option<PathBuf>,
    /// Output directory of the run.
    #[arg(long, default_value = "tandem-run")]
    out: PathBuf,
    /// Coarse grids and small budgets: the whole run in under a minute (40 deg grid,
    /// 6,000 pairs per label, 12,000 off-grid pairs, 1000 basis vectors, 50 closed-loop
    /// scenarios, K = 1..6).
    #[arg(long)]
    quick: bool,
    /// Grid step of the SCA dataset (degrees; default 30, quick 40).
    #[arg(long, value_name = "DEG")]
    step: Option<f64>,
    /// Keep at most N pairs per label while sampling (default: all; quick 6000).
    #[arg(long, value_name = "N")]
    max_per_label: Option<u64>,
    /// Train the boundary on a stratified subsample of N pairs of the grid's training
    /// half (default: the whole half, about 40,200 distinct rows at 30 deg).
    #[arg(long, value_name = "N")]
    train_points: Option<u64>,
    /// Evaluate on a stratified subsample of N pairs of the test half (default: the
    /// whole half, which shares no feature vector with the training half).
    #[arg(long, value_name = "N")]
    test_points: Option<u64>,
    /// Random off-grid configuration pairs drawn for the boundary (`sample sca --random`;
    /// default 120,000,000, about 330,000 labelled; quick 10,000,000; 0: grid only).
    #[arg(long, value_name = "N")]
    random_pairs: Option<u64>,
    /// Train the boundary on a stratified subsample of N pairs of the off-grid training
    /// half as well (default 150,000; quick 12,000).
    #[arg(long, value_name = "N")]
    random_train_points: Option<u64>,
    /// Basis budget of the boundary (default 3000, the paper's; quick 1000).
    #[arg(long, value_name = "K")]
    kmax: Option<usize>,
    /// Safety offset subtracted from the boundary's Gamma (`train svm --gamma-offset`;
    /// default 1: pairs are called free one SVM margin above the decision surface, and
    /// the paper's controller holds the learned Gamma at 3).
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    gamma_offset: Option<f64>,
    /// Gate: largest test FPR of the boundary (default 0.03; quick 0.06).
    #[arg(long, value_name = "X")]
    max_fpr: Option<f64>,
    /// Gate: smallest test TPR of the boundary (default 0.95; quick 0.90).
    #[arg(long, value_name = "Y")]
    min_tpr: Option<f64>,
    /// Closed-loop verification: random colliding scenarios on top of Fig. 14 (default
    /// 200; quick 50; 0: no verification stage).
    #[arg(long, value_name = "N")]
    scenarios: Option<usize>,
    /// Gate: scenarios in which spheres may overlap (default 0; quick 5, a small model).
    #[arg(long, value_name = "N")]
    max_failures: Option<usize>,
    /// Closed loop: the Gamma barrier of the controller's constraint (`verify sca
    /// --barrier`; default the paper's 1, Gamma held at 2); a larger value is a safety
    /// margin (on the dual Panda under mesh truth, 3 took the default boundary's mesh
    /// contacts from 5 to 0 in 1,001 runs at one seed, 2 at another).
    #[arg(long, value_name = "B")]
    barrier: Option<f64>,
    /// Leave the paper's Fig. 14 case out of the closed loop: its start and targets are
    /// those of the default placement and mean nothing on another cell.
    #[arg(long)]
    no_fig14: bool,
    /// Closed loop: scenarios of one's own besides (`verify sca --targets FILE`).
    #[arg(long, value_name = "FILE")]
    verify_targets: Option<PathBuf>,
    /// Workspace grid: values per joint (default 9, the reference's; quick 6).
    #[arg(long, value_name = "N")]
    workspace_values: Option<usize>,
    /// Held-out workspace set: random configurations per arm (default 200000; quick 20000).
    #[arg(long, value_name = "N")]
    workspace_heldout: Option<u64>,
    /// Gate: share of held-out reachable points above each workspace threshold
    /// (default: `tandem eval`'s 0.98; quick 0.94).
    #[arg(long, value_name = "F")]
    min_reachable_above: Option<f64>,
    /// Component counts tried for each workspace GMM (default 1..20; quick 1..6).
    #[arg(long, value_name = "LO..HI")]
    gmm_k: Option<String>,
    /// Demonstrations for the DS stage (default: datasets/demos/synthetic-2d if present,
    /// else the copy embedded in tandem).
    #[arg(long, value_name = "DIR")]
    demos: Option<PathBuf>,
    /// Skip the demonstration DS (its fit, evaluation and exports): for a cell whose
    /// own demonstrations are not recorded yet.
    #[arg(long, conflicts_with = "demos")]
    no_ds: bool,
    /// Seed of every random choice of the run (each stage derives its own).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Redo every stage, even those that are current.
    #[arg(long)]
    force: bool,
    /// Take DIR's boundary.tndm and workspace-ARM.tndm (e.g. models/fender) instead of
    /// training where each is provably the run's fit (same data, parameters, version).
    #[arg(long, value_name = "DIR")]
    from_models: Option<PathBuf>,
    /// Which distance labels the SCA datasets and fails a closed-loop scenario: the
    /// spheres, or the arms' collision geometry (URDF robots; `sample sca --truth`).
    #[arg(long, value_enum, default_value_t = TruthArg::Spheres)]
    truth: TruthArg,
    /// A directory holding ROS packages, for `package://` mesh names (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    package_paths: Vec<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

impl RunArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            setup: self.setup.clone(),
            out: self.out.clone(),
            quick: self.quick,
            step: self.step,
            max_per_label: self.max_per_label,
            train_points: self.train_points,
            test_points: self.test_points,
            random_pairs: self.random_pairs,
            random_train_points: self.random_train_points,
            kmax: self.kmax,
            gamma_offset: self.gamma_offset,
            max_fpr: self.max_fpr,
            min_tpr: self.min_tpr,
            scenarios: self.scenarios,
            max_failures: self.max_failures,
            barrier: self.barrier,
            no_fig14: self.no_fig14,
            verify_targets: self.verify_targets.clone(),
            workspace_values: self.workspace_values,
            workspace_heldout: self.workspace_heldout,
            min_reachable_above: self.min_reachable_above,
            gmm_k: self.gmm_k.clone(),
            demos: self.demos.clone(),
            no_ds: self.no_ds,
            seed: self.seed,
            force: self.force,
            from_models: self.from_models.clone(),
            truth: self.truth.into(),
            package_paths: self.package_paths.clone(),
        }
    }
}

/// Prints the run as it goes (nothing when quiet).
struct Printer {
    quiet: bool,
    progress: Progress,
}

/// A failed print (a closed stdout) as the pipeline's error, keeping the io error.
fn printed(r: Result<()>) -> Result<(), PipelineError> {
    r.map_err(|e| match e.downcast::<std::io::Error>() {
        Ok(io) => PipelineError::Io {
            path: PathBuf::from("stdout"),
            source: io,
        },
        Err(e) => PipelineError::invalid(super::one_line(&e)),
    })
}

impl RunObserver for Printer {
    fn setup(&mut self, setup: &Setup, grid: &GridSummary) -> Result<(), PipelineError> {
        printed(super::setup::print_summary(setup, grid, false, self.quiet))
    }

    fn stage_started(
        &mut self,
        index: usize,
        total: usize,
        name: &str,
        job: &Job,
    ) -> Result<(), PipelineError> {
        if self.quiet {
            return Ok(());
        }
        printed((|| {
            outln!("\n[{index}/{total}] {name}: {job}");
            Ok(())
        })())
    }

    fn stage_skipped(
        &mut self,
        index: usize,
        total: usize,
        name: &str,
        why: &str,
    ) -> Result<(), PipelineError> {
        if self.quiet {
            return Ok(());
        }
        printed((|| {
            outln!("[{index}/{total}] {name}: {why}");
            Ok(())
        })())
    }

    fn stage_finished(&mut self, _name: &str, output: &JobOutput) -> Result<(), PipelineError> {
        printed(print_output(output, self.quiet))
    }

    fn progress(&mut self) -> &mut dyn tandem::pipeline::Progress {
        &mut self.progress
    }
}

/// What the stage's own subcommand prints of its output.
fn print_output(output: &JobOutput, quiet: bool) -> Result<()> {
    match output {
        JobOutput::SampleSca(w) => super::sample::print_written(w, false, quiet),
        JobOutput::SampleWorkspace(w) => super::workspace::print_workspace_sample(w, false, quiet),
        JobOutput::Split(s) => super::dataset::print_split(s, quiet),
        JobOutput::Subsample(p) => {
            if !quiet {
                outln!("{}", p.display());
            }
            Ok(())
        }
        JobOutput::TrainBoundary(t) => super::train_svm::print_boundary(t, false, quiet),
        JobOutput::TrainWorkspace(t) => super::train::print_workspace_fit(t, false, quiet),
        JobOutput::FitDs(f) => {
            if !quiet {
                super::fit::print_summary(f, false)?;
            }
            super::fit::print_not_saved(f, false);
            Ok(())
        }
        JobOutput::Evaluate(e) => {
            if !quiet {
                super::eval::print_evaluation_of(e)?;
            }
            for f in &e.verdict.failures {
                eprintln!("gate failed: {f}");
            }
            Ok(())
        }
        JobOutput::Verify(v) => {
            if !quiet {
                out!("{}", tandem::report::text::verify_summary(&v.run, &v.worst));
            }
            super::verify::print_gate(v);
            Ok(())
        }
        JobOutput::Export(_) => Ok(()),
    }
}

pub fn run(args: RunArgs, global: &GlobalArgs) -> Result<Outcome> {
    let quiet = global.quiet || args.json;
    let mut printer = Printer {
        quiet,
        progress: Progress::new(quiet),
    };
    let outcome = tandem::pipeline::run::run(&args.options(), &mut printer)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&outcome)?);
    } else if !quiet {
        let ran = outcome.stages.iter().filter(|s| !s.skipped).count();
        outln!(
            "\n{} stages ({ran} run, {} current) in {:.1} s; report: {}",
            outcome.stages.len(),
            outcome.stages.len() - ran,
            outcome.seconds,
            outcome.outputs.report.display()
        );
        if outcome.failed_gates.is_empty() {
            outln!("every gate passed");
        } else {
            outln!("FAILED gates: {}", outcome.failed_gates.join(", "));
            let failed: Vec<&str> = outcome.failed_gates.iter().map(String::as_str).collect();
            for hint in gate_hints(&failed) {
                outln!("  try: {hint}");
            }
        }
    }
    Ok(if outcome.passed {
        Outcome::Success
    } else {
        Outcome::GateFailed
    })
}
