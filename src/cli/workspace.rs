//! `tandem sample workspace` (end-effector positions of one arm in its base frame) and
//! `tandem workspace export` (a workspace GMM as Multiarm_ds `readMatrix` files).
//!
//! The export lives under `tandem workspace` rather than `tandem export` so that the
//! generic export command (other model kinds) stays in its own file.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::dataset::workspace::{RandomDraws, DEFAULT_MIN_Z, DEFAULT_VALUES_PER_JOINT};
use tandem::model::{export_workspace_gmm, WORKSPACE_FILES};
use tandem::pipeline::SampleWorkspaceJob;

use super::{GlobalArgs, Outcome, Progress};

#[derive(Debug, clap::Args)]
pub struct SampleWorkspaceArgs {
    /// Setup description (TOML).
    pub setup: PathBuf,
    /// The arm: its name in the setup or its 0-based index.
    #[arg(long, value_name = "NAME|INDEX")]
    pub arm: String,
    /// Evenly spaced values over the limits of every joint but the last (fixed at 0).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_VALUES_PER_JOINT)]
    pub values_per_joint: usize,
    /// Keep only positions with base-frame z above Z (m).
    #[arg(long, value_name = "Z", default_value_t = DEFAULT_MIN_Z, allow_negative_numbers = true)]
    pub min_z: f64,
    /// Keep every position (no z filter).
    #[arg(long, conflicts_with = "min_z")]
    pub no_filter: bool,
    /// Tool length (m) along the end-effector frame's z axis, added to the robot's
    /// end effector.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub tool_length: f64,
    /// Also store the joint values (`joints.npy`).
    #[arg(long)]
    pub keep_joints: bool,
    /// Instead of the grid, N configurations drawn uniformly over its joint spans (an
    /// off-grid set, to hold out from a grid's fit).
    #[arg(long, value_name = "N")]
    pub random: Option<u64>,
    /// Seed of the `--random` draws.
    #[arg(long, default_value_t = 0, requires = "random")]
    pub seed: u64,
    /// Output dataset directory.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn sample(args: SampleWorkspaceArgs, global: &GlobalArgs) -> Result<Outcome> {
    let job = SampleWorkspaceJob {
        setup: args.setup,
        arm: args.arm,
        output: args.output,
        values_per_joint: args.values_per_joint,
        min_z: (!args.no_filter).then_some(args.min_z),
        tool_length: args.tool_length,
        keep_joints: args.keep_joints,
        random: args.random.map(|count| RandomDraws {
            count,
            seed: args.seed,
        }),
        force: args.force,
    };
    let w = job.run(&mut Progress::new(global.quiet || args.json))?;
    print_workspace_sample(&w, args.json, global.quiet)?;
    Ok(Outcome::Success)
}

/// One summary line of a workspace sample, or JSON.
pub fn print_workspace_sample(
    w: &tandem::dataset::WrittenWorkspace,
    json: bool,
    quiet: bool,
) -> Result<()> {
    if json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&SampleWorkspaceJob::summary_json(w))?
        );
    } else if !quiet {
        outln!("{}", SampleWorkspaceJob::summary_line(w));
    }
    Ok(())
}

#[derive(Debug, Subcommand)]
pub enum WorkspaceCommand {
    /// Write a workspace GMM as the Multiarm_ds readMatrix files (prior.txt, mu.txt,
    /// Sigma.txt, threshold.txt).
    Export(ExportArgs),
}

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// A workspace GMM model file (.tndm).
    pub model: PathBuf,
    /// Only `multiarm-ds` (the default).
    #[arg(long, value_enum, default_value_t = ExportFormat::MultiarmDs)]
    pub format: ExportFormat,
    /// Output directory.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Print the written files as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ExportFormat {
    MultiarmDs,
}

pub fn run(cmd: WorkspaceCommand, global: &GlobalArgs) -> Result<Outcome> {
    let WorkspaceCommand::Export(args) = cmd;
    let ExportFormat::MultiarmDs = args.format;
    let ws = tandem::pipeline::query::load_workspace(&args.model)?;
    export_workspace_gmm(&args.output, &ws, args.force)?;
    let files: Vec<PathBuf> = WORKSPACE_FILES
        .iter()
        .map(|f| args.output.join(f))
        .collect();
    if args.json {
        let v = serde_json::json!({
            "path": args.output,
            "files": files,
            "components": ws.gmm().n_components(),
            "threshold": ws.threshold(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        outln!(
            "K = {}, threshold {:e}: wrote {} -> {}",
            ws.gmm().n_components(),
            ws.threshold(),
            WORKSPACE_FILES.join(", "),
            args.output.display()
        );
    }
    Ok(Outcome::Success)
}
