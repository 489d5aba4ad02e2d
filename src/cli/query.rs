//! `tandem query workspace`: densities and feasibility of a point under workspace GMMs;
//! `tandem query boundary`: Gamma, its joint-space gradients, the sphere distance and the
//! setup's label at one configuration pair.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::kinematics::Setup;
use tandem::model::{joint_feasibility, ModelFile, PairBoundaryEvaluator, PairOptions};
use tandem::sca::{BoundaryLabel, PairLabeler};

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
    anyhow::ensure!(
        args.pair < setup.pairs.len(),
        "--pair {}: {} has {} arm pair(s) (0-based)",
        args.pair,
        args.setup.display(),
        setup.pairs.len()
    );
    let file = ModelFile::load(&args.model)?;
    super::check_model_setup(
        &file,
        &args.model,
        &tandem::dataset::sca::sha256_hex(setup.text.as_bytes()),
        &args.setup.display().to_string(),
        args.allow_other_setup,
    )?;
    let b = super::into_boundary(file, &args.model)?;
    let pair = setup.arm_pair(args.pair);
    let [qi, qj] = match &args.q[..] {
        [a, b] => [
            super::robot::parse_joints("--q (first)", a, &pair.first.robot, args.deg)?,
            super::robot::parse_joints("--q (second)", b, &pair.second.robot, args.deg)?,
        ],
        other => anyhow::bail!(
            "--q: expected two, one per arm of the pair ({} then {}), got {}",
            pair.first.name,
            pair.second.name,
            other.len()
        ),
    };
    let (ri, rj) = (pair.first.robot.clone(), pair.second.robot.clone());
    let names = [pair.first.name.clone(), pair.second.name.clone()];
    let mut eval = PairBoundaryEvaluator::new(pair, b, PairOptions::default())
        .with_context(|| format!("{}", args.model.display()))?;
    let mut gi = vec![0.0; qi.len()];
    let mut gj = vec![0.0; qj.len()];
    let gamma = eval
        .gamma_gradient(&qi, &qj, &mut gi, &mut gj)
        .context("--q")?;
    // The closest sphere pair between the arms, and the setup's label.
    let points: Vec<[f64; 3]> = eval.points().map(|p| [p.x, p.y, p.z]).collect();
    let (pa, pb) = points.split_at(ri.points().len());
    let mut closest = (f64::INFINITY, 0, 0);
    for (k, a) in pa.iter().enumerate() {
        for (l, b) in pb.iter().enumerate() {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            if d < closest.0 {
                closest = (d, k, l);
            }
        }
    }
    let soa =
        |p: &[[f64; 3]]| -> Vec<f64> { (0..3).flat_map(|c| p.iter().map(move |x| x[c])).collect() };
    let label = PairLabeler::new(&setup.labels, &ri, &rj).label(&soa(pa), &soa(pb));
    let label_text = match label {
        Some(BoundaryLabel::Collided) => "collided (-1)",
        Some(BoundaryLabel::Boundary) => "boundary (+1)",
        None => "not labelled (between the collision distance and the band, or beyond it)",
    };
    let (d, k, l) = closest;
    let (pk, pl) = (&ri.points()[k], &rj.points()[l]);
    let surface = d - pk.radius - pl.radius;
    if args.json {
        let v = serde_json::json!({
            "gamma": gamma,
            "free": gamma > 0.0,
            "arms": names,
            "grad_q": [gi, gj],
            "closest": {
                "points": [pk.name, pl.name],
                "centre_distance": d,
                "surface_distance": surface,
            },
            "label": label.map(|l| l.as_i8()),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        let fmt = |g: &[f64]| {
            g.iter()
                .map(|v| format!("{v:.6}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        outln!(
            "Gamma {gamma:.6} ({})",
            if gamma > 0.0 {
                "free: the boundary side"
            } else {
                "collided side"
            }
        );
        outln!("dGamma/dq {}: [{}]", names[0], fmt(&gi));
        outln!("dGamma/dq {}: [{}]", names[1], fmt(&gj));
        outln!(
            "closest spheres: {}.{} - {}.{}, centres {d:.6} m apart, surfaces {surface:.6} m",
            names[0],
            pk.name,
            names[1],
            pl.name
        );
        outln!("label by the setup's rule: {label_text}");
    }
    Ok(Outcome::Success)
}

fn workspace(args: WorkspaceArgs, global: &GlobalArgs) -> Result<Outcome> {
    let point = xyz("--point", &args.point)?;
    let bases: Vec<[f64; 3]> = if args.base.is_empty() {
        vec![[0.0; 3]; args.models.len()]
    } else if args.base.len() == args.models.len() {
        args.base
            .iter()
            .map(|b| xyz("--base", b))
            .collect::<Result<_>>()?
    } else {
        anyhow::bail!(
            "--base: expected one per model ({}), got {}",
            args.models.len(),
            args.base.len()
        );
    };
    let models = args
        .models
        .iter()
        .map(|p| super::workspace::load_workspace(p))
        .collect::<Result<Vec<_>>>()?;
    let local: Vec<[f64; 3]> = bases
        .iter()
        .map(|b| [point[0] - b[0], point[1] - b[1], point[2] - b[2]])
        .collect();
    let mut arms = Vec::new();
    for ((path, m), x) in args.models.iter().zip(&models).zip(&local) {
        let log_pdf = m
            .log_pdf(x)
            .with_context(|| format!("evaluating {}", path.display()))?;
        arms.push(serde_json::json!({
            "model": path,
            "position": x,
            "pdf": log_pdf.exp(),
            "log_pdf": log_pdf,
            "threshold": m.threshold(),
            "feasible": log_pdf.exp() >= m.threshold(),
        }));
    }
    let pairs: Vec<_> = models
        .iter()
        .zip(&local)
        .map(|(m, x)| (m, &x[..]))
        .collect();
    let joint = joint_feasibility(&pairs).context("joint feasibility")?;
    if args.json {
        let v = serde_json::json!({
            "point": point,
            "arms": arms,
            "joint": {
                "log_pdf_product": joint.log_pdf_product,
                "log_threshold_product": joint.log_threshold_product,
                "feasible": joint.feasible,
            },
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !global.quiet {
        for a in &arms {
            outln!(
                "{}: at ({:.6}, {:.6}, {:.6}) pdf {:e} (log {:.6}), threshold {:e}: {}",
                a["model"].as_str().unwrap_or("?"),
                a["position"][0].as_f64().unwrap_or(f64::NAN),
                a["position"][1].as_f64().unwrap_or(f64::NAN),
                a["position"][2].as_f64().unwrap_or(f64::NAN),
                a["pdf"].as_f64().unwrap_or(f64::NAN),
                a["log_pdf"].as_f64().unwrap_or(f64::NAN),
                a["threshold"].as_f64().unwrap_or(f64::NAN),
                if a["feasible"].as_bool() == Some(true) {
                    "feasible"
                } else {
                    "infeasible"
                }
            );
        }
        outln!(
            "joint: log product of pdfs {:.6} vs log product of thresholds {:.6}: {}",
            joint.log_pdf_product,
            joint.log_threshold_product,
            if joint.feasible {
                "feasible"
            } else {
                "infeasible"
            }
        );
    }
    Ok(Outcome::Success)
}
