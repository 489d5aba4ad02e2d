//! `tandem query workspace`: densities and feasibility of a point under workspace GMMs;
//! `tandem query boundary`: Gamma, its joint-space gradients, the sphere distance and the
//! setup's label at one configuration pair.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::kinematics::Setup;
use tandem::pipeline::query::{query_boundary, query_workspace};

use super::{parse_list, GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum QueryCommand {
    /// Per-arm density and feasibility of a world point, and the joint feasibility
    /// (product of densities against the product of thresholds).
    Workspace(WorkspaceArgs),
    /// Gamma and dGamma/dq of a boundary at one configuration of each arm of a pair, with
    /// the closest spheres and the label the setup's rule gives there.
    Boundary(BoundaryArgs),
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct BoundaryArgs {
    /// Boundary model (.tndm).
    pub model: PathBuf,
    /// The setup the boundary belongs to (places the arms).
    #[arg(long)]
    pub setup: PathBuf,
    /// Joint values of the pair's first arm, then (a second --q) of its second arm,
    /// comma-separated (rad, or deg with --deg; m for prismatic joints).
    #[arg(
        long,
        value_name = "Q1,Q2,...",
        num_args = 1,
        required = true,
        allow_hyphen_values = true
    )]
    pub q: Vec<String>,
    /// Read revolute joint values in degrees.
    #[arg(long)]
    pub deg: bool,
    /// The arm pair, by its 0-based index in the setup's pair order.
    #[arg(long, default_value_t = 0)]
    pub pair: usize,
    /// Evaluate even when the model was trained on another setup.
    #[arg(long)]
    pub allow_other_setup: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct WorkspaceArgs {
    /// Workspace GMM model files (.tndm), one per arm.
    #[arg(required = true, num_args = 1..)]
    pub models: Vec<PathBuf>,
    /// The point x,y,z (world frame).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub point: String,
    /// Base position x,y,z of each model's arm, in model order (default: the origin for
    /// all); the point is evaluated at point - base.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub base: Vec<String>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

fn xyz(flag: &str, text: &str) -> Result<[f64; 3]> {
    let v = parse_list(flag, text)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| anyhow::anyhow!("{flag}: expected 3 numbers x,y,z, got {}", v.len()))
}

pub fn run(cmd: QueryCommand, global: &GlobalArgs) -> Result<Outcome> {
    match cmd {
        QueryCommand::Workspace(args) => workspace(args, global),
        QueryCommand::Boundary(args) => boundary(args, global),
    }
}

fn boundary(args: BoundaryArgs, global: &GlobalArgs) -> Result<Outcome> {
    let setup = Setup::from_file(&args.setup)?;
    // The joints are parsed against the pair's robots (their units and limits).
    let robots = setup
        .pairs
        .get(args.pair)
        .map(|_| setup.arm_pair(args.pair));
    let q = match (&args.q[..], &robots) {
        ([a, b], Some(pair)) => [
            super::parse_joints("--q (first)", a, &pair.first.robot, args.deg)?,
            super::parse_joints("--q (second)", b, &pair.second.robot, args.deg)?,
        ],
        (other, Some(pair)) => anyhow::bail!(
            "--q: expected two, one per arm of the pair ({} then {}), got {}",
            pair.first.name,
            pair.second.name,
            other.len()
        ),
        // query_boundary names the pair count.
        (_, None) => [Vec::new(), Vec::new()],
    };
    let r = query_boundary(
        &setup,
        &args.model,
        args.pair,
        [&q[0], &q[1]],
        args.allow_other_setup,
    )?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&r.summary_json())?);
    } else if !global.quiet {
        out!("{}", r.text());
    }
    Ok(Outcome::Success)
}

fn workspace(args: WorkspaceArgs, global: &GlobalArgs) -> Result<Outcome> {
    let point = xyz("--point", &args.point)?;
    let bases: Vec<[f64; 3]> = if args.base.is_empty() {
        vec![[0.0; 3]; args.models.len()]
    } else {
        args.base
            .iter()
            .map(|b| xyz("--base", b))
            .collect::<Result<_>>()?
    };
    let r = query_workspace(&args.models, &bases, point)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
    } else if !global.quiet {
        let verdict = |f: bool| if f { "feasible" } else { "infeasible" };
        for a in &r.arms {
            outln!(
                "{}: at ({:.6}, {:.6}, {:.6}) pdf {:e} (log {:.6}), threshold {:e}: {}",
                a.model.display(),
                a.position[0],
                a.position[1],
                a.position[2],
                a.pdf,
                a.log_pdf,
                a.threshold,
                verdict(a.feasible)
            );
        }
        outln!(
            "joint: log product of pdfs {:.6} vs log product of thresholds {:.6}: {}",
            r.joint.log_pdf_product,
            r.joint.log_threshold_product,
            verdict(r.joint.feasible)
        );
    }
    Ok(Outcome::Success)
}
