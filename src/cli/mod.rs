//! Command-line parsing and printing. Each subcommand has one file here that parses its
//! arguments, calls the library and prints; no pipeline logic lives in the CLI.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// `println!` that returns an error instead of panicking when stdout is gone (a closed
/// pipe: `tandem robot show F | head -1`); [`main`] then exits quietly.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*).map_err(anyhow::Error::from)?
    }};
}

/// `print!` in the manner of [`outln!`].
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($t)*).map_err(anyhow::Error::from)?
    }};
}

mod check;
mod dataset;
mod eval;
mod export;
mod fit;
mod import;
mod model;
mod query;
mod robot;
mod run;
mod sample;
mod setup;
mod train;
mod train_svm;
mod verify;
mod workspace;

/// Learns the models a coordinated multi-arm robot controller needs: self-collision
/// boundaries, reachable-workspace GMMs and LPV dynamical systems.
#[derive(Debug, Parser)]
#[command(name = "tandem", version, about, long_about = None)]
pub struct Cli {
    #[command(flatten)]
    pub global: GlobalArgs,
    #[command(subcommand)]
    pub command: Command,
}

/// Options every subcommand takes.
#[derive(Debug, Clone, clap::Args)]
pub struct GlobalArgs {
    /// Print nothing but errors and requested machine output.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: run the pipeline on a setup (default: the embedded dual-iiwa).
    Run(run::RunArgs),
    /// Inspect robot description files.
    #[command(subcommand)]
    Robot(robot::RobotCommand),
    /// Validate multi-arm setups.
    #[command(subcommand)]
    Setup(setup::SetupCommand),
    /// Sample labelled datasets.
    #[command(subcommand)]
    Sample(sample::SampleCommand),
    /// Inspect, split, subsample, export and merge datasets.
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// Train models from datasets.
    #[command(subcommand)]
    Train(train::TrainCommand),
    /// Fit models (LPV dynamical systems) from demonstrations.
    #[command(subcommand)]
    Fit(fit::FitCommand),
    /// Evaluate a model on its data (boundary: SCA dataset; workspace GMM: workspace
    /// dataset; LPV-DS: demonstrations): metrics, CI gates (exit 1 on failure), reports.
    Eval(eval::EvalArgs),
    /// Closed-loop checks of models: `verify sca` simulates the QP controller (exit 1 when
    /// spheres overlap).
    #[command(subcommand)]
    Verify(verify::VerifyCommand),
    /// Reports over several models.
    #[command(subcommand)]
    Report(eval::ReportCommand),
    /// Evaluate models at points.
    #[command(subcommand)]
    Query(query::QueryCommand),
    /// Inspect native model files.
    #[command(subcommand)]
    Model(model::ModelCommand),
    /// Write a native model in a consumer's format (svmgrad, multiarm-ds, lpvds-yaml, json).
    Export(export::ExportArgs),
    /// Read a model from a consumer's format into a native file.
    #[command(subcommand)]
    Import(import::ImportCommand),
    /// Check a model against reference data.
    #[command(subcommand)]
    Check(check::CheckCommand),
    /// Workspace GMMs: export to the controller's files.
    #[command(subcommand)]
    Workspace(workspace::WorkspaceCommand),
}

/// How a command ended when it did not fail with an error.
pub enum Outcome {
    Success,
    /// A quality gate failed (exit code 1).
    GateFailed,
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e),
    };
    match dispatch(cli) {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::GateFailed) => ExitCode::from(1),
        // The reader went away (`| head`): nothing more is wanted, as ripgrep does.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

/// Help and version go to stdout as clap prints them; a usage error is one line (clap's
/// first, naming the argument) with a pointer to `--help`, exit code 2.
fn usage_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
    }
    // clap's first paragraph, its indented lines (the missing arguments) joined in.
    let text = e.render().to_string();
    let mut line = String::new();
    for l in text.lines().skip_while(|l| l.trim().is_empty()) {
        if l.trim().is_empty() {
            break;
        }
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { ", " });
        }
        line.push_str(l.trim());
    }
    eprintln!("{line} (see `{} --help`)", command_path());
    ExitCode::from(2)
}

/// The subcommand the command line names (`tandem train svm`), for pointers to its help.
fn command_path() -> String {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    let mut path = vec!["tandem".to_string()];
    for arg in std::env::args().skip(1) {
        let Some(sub) = cmd.find_subcommand(&arg).cloned() else {
            continue;
        };
        path.push(arg);
        cmd = sub;
    }
    path.join(" ")
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The context chain joined by ": " on one line, each cause once: library errors
/// embed their cause's text, so a cause already printed is not repeated.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line.replace('\n', " ")
}

/// Threads per core beyond which `--threads` is refused: more only adds switching.
const MAX_THREADS_PER_CORE: usize = 8;

fn dispatch(cli: Cli) -> Result<Outcome> {
    if let Some(n) = cli.global.threads {
        if n == 0 {
            anyhow::bail!("--threads: expected at least 1");
        }
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        let limit = cores * MAX_THREADS_PER_CORE;
        if n > limit {
            anyhow::bail!(
                "--threads {n}: expected at most {limit} ({MAX_THREADS_PER_CORE} per core on this machine's {cores} cores)"
            );
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| anyhow::anyhow!("--threads: {e}"))?;
    }
    let global = &cli.global;
    match cli.command {
        Command::Robot(c) => robot::run(c, global),
        Command::Setup(c) => setup::run(c, global),
        Command::Sample(c) => sample::run(c, global),
        Command::Dataset(c) => dataset::run(c, global),
        Command::Eval(a) => eval::run(a, global),
        Command::Report(c) => eval::run_report(c, global),
        Command::Train(c) => train::run(c, global),
        Command::Query(c) => query::run(c, global),
        Command::Workspace(c) => workspace::run(c, global),
        Command::Run(a) => run::run(a, global),
        Command::Fit(c) => fit::run(c, global),
        Command::Model(c) => model::run(c, global),
        Command::Export(a) => export::run(a, global),
        Command::Import(c) => import::run(c, global),
        Command::Check(c) => check::run(c, global),
        Command::Verify(c) => verify::run(c, global),
    }
}

pub use tandem::pipeline::args::{parse_joints, parse_list};
pub use tandem::report::text::table;

/// Progress on stderr, silent when quiet: a bar with rate and ETA for counted work, a
/// spinner with the job's message for the rest.
pub struct Progress {
    quiet: bool,
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    pub fn new(quiet: bool) -> Self {
        Progress { quiet, bar: None }
    }
}

impl tandem::pipeline::Progress for Progress {
    fn start(&mut self, unit: &str) {
        self.finish();
        if self.quiet {
            return;
        }
        let b = indicatif::ProgressBar::new(0);
        let style = indicatif::ProgressStyle::with_template(&format!(
            "{{bar:30}} {{human_pos}}/{{human_len}} {unit} ({{per_sec}}, ETA {{eta}})"
        ))
        .expect("valid template");
        b.set_style(style);
        self.bar = Some(b);
    }

    fn update(&mut self, done: u64, total: u64) {
        if let Some(b) = &self.bar {
            b.set_length(total);
            b.set_position(done);
        }
    }

    fn message(&mut self, text: &str) {
        if self.quiet {
            return;
        }
        let b = self.bar.get_or_insert_with(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                    .expect("valid template"),
            );
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            b
        });
        b.set_message(text.to_string());
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        tandem::pipeline::Progress::finish(self);
    }
}
