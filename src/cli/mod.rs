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
    run_command(cli.command, &cli.global)
}

/// Runs one subcommand (the thread pool is already set up).
fn run_command(command: Command, global: &GlobalArgs) -> Result<Outcome> {
    match command {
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

/// Runs a subcommand given as its command line (without the leading `tandem`), as the
/// binary would, with the caller's global options. `tandem run` drives its stages this
/// way so that every stage is exactly a command a user can run by hand.
pub fn invoke(argv: &[String], global: &GlobalArgs) -> Result<Outcome> {
    let cli =
        Cli::try_parse_from(std::iter::once("tandem".to_string()).chain(argv.iter().cloned()))
            .map_err(|e| anyhow::anyhow!("internal: tandem {}: {e}", argv.join(" ")))?;
    run_command(cli.command, global)
}

/// Parses a comma-separated list of numbers (`--q 0.1,-0.2,...`).
pub fn parse_list(flag: &str, text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| anyhow::anyhow!("{flag}: `{s}` is not a finite number"))
        })
        .collect()
}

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

/// Writes a text file atomically (temporary name, then rename); an existing file is
/// kept unless `force`.
pub fn write_text(path: &std::path::Path, text: &str, force: bool) -> Result<()> {
    Ok(tandem::dataset::write_file_atomic(
        path,
        text.as_bytes(),
        force,
    )?)
}

/// Refuses a model trained on another setup than the one it is used with (compared by
/// the setup file's sha256 the model recorded) unless `allow_other_setup`. `used_with`
/// names that setup or dataset in the message.
pub fn check_model_setup(
    file: &tandem::model::ModelFile,
    model: &std::path::Path,
    setup_sha: &str,
    used_with: &str,
    allow_other_setup: bool,
) -> Result<()> {
    let short = |sha: &str| sha[..sha.len().min(12)].to_string();
    match file.meta.param("setup_sha256") {
        Some(trained) if trained != setup_sha && !allow_other_setup => anyhow::bail!(
            "{}: trained on a setup with sha256 {}, but {used_with} has sha256 {}; pass --allow-other-setup to use it there anyway",
            model.display(),
            short(trained),
            short(setup_sha)
        ),
        _ => Ok(()),
    }
}

/// The boundary in a model file, or an error naming the kind it holds instead.
pub fn into_boundary(
    file: tandem::model::ModelFile,
    model: &std::path::Path,
) -> Result<tandem::model::RbfBoundary> {
    match file.model {
        tandem::model::Model::Boundary(b) => Ok(b),
        _ => anyhow::bail!(
            "{}: is a {} model, expected a boundary",
            model.display(),
            file.kind()
        ),
    }
}

/// Refuses, before any work, report outputs that exist (without `force`) or are not
/// what tandem writes there: the `--json` / `--markdown` files (`-` is stdout) and the
/// `--plots` directory with the `plot_files` it will hold (those known in advance).
pub fn check_report_outputs(
    files: [&Option<std::path::PathBuf>; 2],
    plots: Option<&std::path::Path>,
    plot_files: &[&str],
    force: bool,
) -> Result<()> {
    use tandem::dataset::{check_destination, Owned};
    for p in files.into_iter().flatten() {
        if p.as_path() != std::path::Path::new("-") {
            check_destination(p, force, Owned::File)?;
        }
    }
    if let Some(dir) = plots {
        if dir.exists() && !dir.is_dir() {
            anyhow::bail!(
                "{}: --plots: exists and is not a directory; expected a directory for the SVG plots",
                dir.display()
            );
        }
        for name in plot_files {
            check_destination(&dir.join(name), force, Owned::File)?;
        }
    }
    Ok(())
}

/// Writes several text files so that none appears unless all were written: each goes
/// to a temporary file first (refusing existing outputs without `force`), and only when
/// every one is complete are they renamed into place.
pub fn write_texts_together(files: &[(std::path::PathBuf, String)], force: bool) -> Result<()> {
    use std::io::Write as _;
    let mut pending = Vec::with_capacity(files.len());
    for (path, text) in files {
        let (out, mut f) = tandem::dataset::AtomicFile::create(path, force)?;
        f.write_all(text.as_bytes())
            .and_then(|()| f.sync_all())
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        pending.push(out);
    }
    for out in pending {
        out.commit()?;
    }
    Ok(())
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

/// Formats a point as `(x, y, z)` with 6 decimals.
pub fn fmt_point(p: &nalgebra::Point3<f64>) -> String {
    format!("({:.6}, {:.6}, {:.6})", p.x, p.y, p.z)
}

/// A progress bar with rate and ETA on stderr, silent when quiet.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    pub fn new(quiet: bool, unit: &str) -> Self {
        let bar = (!quiet).then(|| {
            let b = indicatif::ProgressBar::new(0);
            let style = indicatif::ProgressStyle::with_template(&format!(
                "{{bar:30}} {{human_pos}}/{{human_len}} {unit} ({{per_sec}}, ETA {{eta}})"
            ))
            .expect("valid template");
            b.set_style(style);
            b
        });
        Progress { bar }
    }

    pub fn update(&self, done: u64, total: u64) {
        if let Some(b) = &self.bar {
            b.set_length(total);
            b.set_position(done);
        }
    }

    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
