//! `tandem sample sca`: label configuration pairs of a setup and write SCA datasets
//! (`tandem sample workspace` is in `workspace.rs`).

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::dataset::WrittenDataset;
use tandem::kinematics::LabelRule;
use tandem::pipeline::SampleScaJob;
use tandem::sca::{Shard, Truth};

use super::{GlobalArgs, Outcome, Progress};

#[derive(Debug, Subcommand)]
pub enum SampleCommand {
    /// Self-collision datasets: every configured arm pair's grid configurations (or
    /// random off-grid configurations) labelled collided / boundary.
    Sca(ScaArgs),
    /// Workspace datasets: one arm's end-effector positions in its base frame over a
    /// joint grid (9 values per joint, last joint fixed, z > 0.17 by default).
    Workspace(super::workspace::SampleWorkspaceArgs),
}

#[derive(Debug, clap::Args)]
pub struct ScaArgs {
    /// Setup description (TOML).
    pub setup: PathBuf,
    /// Output dataset directory (one sub-directory per arm pair if there are several).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace the step of every revolute range axis (degrees).
    #[arg(long, value_name = "DEG")]
    pub step: Option<f64>,
    /// Label rule (default: the setup's).
    #[arg(long, value_enum)]
    pub rule: Option<RuleArg>,
    /// Sample only shard I of N (1-based): of the first arm's configurations, or of the
    /// --random draws (`dataset merge` of all N gives the unsharded bytes).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Also store both arms' joint values.
    #[arg(long)]
    pub keep_joints: bool,
    /// Label every pair instead of the spatial-index candidates (same output, slower).
    #[arg(long)]
    pub brute_force: bool,
    /// One row per configuration pair, the grid's symmetric duplicates included (the
    /// default writes each distinct feature vector once, with its multiplicity).
    #[arg(long)]
    pub all_rows: bool,
    /// Keep at most N pairs per label: those with the smallest hashes under --seed.
    #[arg(long, value_name = "N", conflicts_with = "keep_fraction")]
    pub max_per_label: Option<u64>,
    /// Keep each labelled pair with probability F (decided by its hash under --seed).
    #[arg(long, value_name = "F")]
    pub keep_fraction: Option<f64>,
    /// Draw N random configuration pairs within the grid's joint spans instead of the grid.
    #[arg(long, value_name = "N", conflicts_with_all = ["brute_force", "all_rows", "max_per_label", "keep_fraction", "step"])]
    pub random: Option<u64>,
    /// Seed of every random choice (subsampling hashes, random draws).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which distance decides the labels: the spheres (the setup's [labels] rule) or
    /// the arms' collision geometry (URDF meshes and primitives: collided at or below
    /// [labels] safety_distance, boundary within mesh_band). On the grid it keeps the
    /// joints, and a collapsed row takes the least distance of the pairs it stands for.
    #[arg(long, value_enum, default_value_t = TruthArg::Spheres)]
    pub truth: TruthArg,
    /// A directory holding ROS packages, for `package://` mesh names (repeatable;
    /// ROS_PACKAGE_PATH is searched after these).
    #[arg(long, value_name = "DIR")]
    pub package_path: Vec<PathBuf>,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TruthArg {
    Spheres,
    Mesh,
}

impl From<TruthArg> for Truth {
    fn from(t: TruthArg) -> Truth {
        match t {
            TruthArg::Spheres => Truth::Spheres,
            TruthArg::Mesh => Truth::Mesh,
        }
    }
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum RuleArg {
    Paper,
    Reference,
}

fn parse_shard(text: &str) -> Result<[usize; 2]> {
    let (i, n) = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)))
        .ok_or_else(|| anyhow::anyhow!("--shard: expected I/N (e.g. 2/8), got `{text}`"))?;
    Shard::new(i, n)?;
    Ok([i, n])
}

pub fn run(cmd: SampleCommand, global: &GlobalArgs) -> Result<Outcome> {
    let args = match cmd {
        SampleCommand::Sca(a) => a,
        SampleCommand::Workspace(a) => return super::workspace::sample(a, global),
    };
    let job = SampleScaJob {
        setup: args.setup,
        output: args.output,
        random: args.random,
        step_deg: args.step,
        rule: args.rule.map(|r| match r {
            RuleArg::Paper => LabelRule::Paper,
            RuleArg::Reference => LabelRule::Reference,
        }),
        shard: args.shard.as_deref().map(parse_shard).transpose()?,
        keep_joints: args.keep_joints,
        brute_force: args.brute_force,
        all_rows: args.all_rows,
        max_per_label: args.max_per_label,
        keep_fraction: args.keep_fraction,
        seed: args.seed,
        force: args.force,
        truth: args.truth.into(),
        package_paths: args.package_path,
    };
    let written = job.run(&mut Progress::new(global.quiet || args.json))?;
    print_written(&written, args.json, global.quiet)?;
    Ok(Outcome::Success)
}

/// Prints one summary line per arm pair, or JSON.
pub fn print_written(written: &[WrittenDataset], json: bool, quiet: bool) -> Result<()> {
    if !quiet {
        for w in SampleScaJob::warnings(written) {
            eprintln!("warning: {w}");
        }
    }
    if json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&SampleScaJob::summary_json(written))?
        );
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    for w in written {
        outln!("{}", tandem::report::text::sample_summary(w));
    }
    Ok(())
}
