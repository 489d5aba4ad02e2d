//! Queries of models at points: Gamma and its joint-space gradients at one
//! configuration pair (with the closest spheres and the label the setup's rule gives
//! there), and workspace densities and joint feasibility at a world point.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::eval::{check_model_setup, into_boundary};
use super::{invalid, Context, PipelineError};
use crate::kinematics::Setup;
use crate::model::{
    joint_feasibility, Model, ModelFile, ModelKind, PairBoundaryEvaluator, PairOptions,
    WorkspaceModel,
};
use crate::sca::{BoundaryLabel, PairLabeler};

/// A boundary at one configuration pair.
#[derive(Debug, Clone, Serialize)]
pub struct BoundaryQuery {
    pub gamma: f64,
    /// The pair's arm names, first then second.
    pub arms: [String; 2],
    /// `dGamma/dq` of each arm.
    pub grad_q: [Vec<f64>; 2],
    pub closest: ClosestSpheres,
    /// The setup's label there (`None`: between the collision distance and the band,
    /// or beyond it).
    pub label: Option<BoundaryLabel>,
}

impl BoundaryQuery {
    /// Gamma, its gradients per arm, the closest spheres and the label, one per line.
    pub fn text(&self) -> String {
        let fmt = |g: &[f64]| {
            g.iter()
                .map(|v| format!("{v:.6}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let label = match self.label {
            Some(BoundaryLabel::Collided) => "collided (-1)",
            Some(BoundaryLabel::Boundary) => "boundary (+1)",
            None => "not labelled (between the collision distance and the band, or beyond it)",
        };
        let side = if self.gamma > 0.0 {
            "free: the boundary side"
        } else {
            "collided side"
        };
        let (a, c) = (&self.arms, &self.closest);
        format!(
            "Gamma {:.6} ({side})\n\
             dGamma/dq {}: [{}]\n\
             dGamma/dq {}: [{}]\n\
             closest spheres: {}.{} - {}.{}, centres {:.6} m apart, surfaces {:.6} m\n\
             label by the setup's rule: {label}\n",
            self.gamma,
            a[0],
            fmt(&self.grad_q[0]),
            a[1],
            fmt(&self.grad_q[1]),
            a[0],
            c.points[0],
            a[1],
            c.points[1],
            c.centre_distance,
            c.surface_distance
        )
    }

    /// As `tandem query boundary --json` prints it (the label as -1 / +1 / null).
    pub fn summary_json(&self) -> serde_json::Value {
        serde_json::json!({
            "gamma": self.gamma,
            "free": self.gamma > 0.0,
            "arms": self.arms,
            "grad_q": self.grad_q,
            "closest": self.closest,
            "label": self.label.map(|l| l.as_i8()),
        })
    }
}

/// The closest pair of spheres of different arms.
#[derive(Debug, Clone, Serialize)]
pub struct ClosestSpheres {
    /// The points' names in their robot files.
    pub points: [String; 2],
    pub centre_distance: f64,
    pub surface_distance: f64,
}

/// Gamma of the boundary `model` (trained on `setup`, unless `allow_other_setup`) for
/// arm pair `pair` at joint values `q` (one vector per arm).
pub fn query_boundary(
    setup: &Setup,
    model: &Path,
    pair: usize,
    q: [&[f64]; 2],
    allow_other_setup: bool,
) -> Result<BoundaryQuery, PipelineError> {
    if pair >= setup.pairs.len() {
        invalid!(
            "--pair {pair}: {} has {} arm pair(s) (0-based)",
            setup.path.display(),
            setup.pairs.len()
        );
    }
    let file = ModelFile::load(model)?;
    check_model_setup(
        &file,
        model,
        &crate::dataset::sca::sha256_hex(setup.text.as_bytes()),
        &setup.path.display().to_string(),
        allow_other_setup,
    )?;
    let b = into_boundary(file, model)?;
    let arm_pair = setup.arm_pair(pair);
    let (ri, rj) = (arm_pair.first.robot.clone(), arm_pair.second.robot.clone());
    let arms = [arm_pair.first.name.clone(), arm_pair.second.name.clone()];
    let mut eval = PairBoundaryEvaluator::new(arm_pair, b, PairOptions::default())
        .with_context(|| format!("{}", model.display()))?;
    let [qi, qj] = q;
    let mut gi = vec![0.0; qi.len()];
    let mut gj = vec![0.0; qj.len()];
    let gamma = eval
        .gamma_gradient(qi, qj, &mut gi, &mut gj)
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
    // The labeller takes coordinates as x..., y..., z... of every point.
    let soa =
        |p: &[[f64; 3]]| -> Vec<f64> { (0..3).flat_map(|c| p.iter().map(move |x| x[c])).collect() };
    let label = PairLabeler::new(&setup.labels, &ri, &rj).label(&soa(pa), &soa(pb));
    let (d, k, l) = closest;
    let (pk, pl) = (&ri.points()[k], &rj.points()[l]);
    Ok(BoundaryQuery {
        gamma,
        arms,
        grad_q: [gi, gj],
        closest: ClosestSpheres {
            points: [pk.name.clone(), pl.name.clone()],
            centre_distance: d,
            surface_distance: d - pk.radius - pl.radius,
        },
        label,
    })
}

/// One arm's workspace GMM at a point.
#[derive(Debug, Clone, Serialize)]
pub struct ArmDensity {
    pub model: PathBuf,
    /// The point in the arm's base frame.
    pub position: [f64; 3],
    pub pdf: f64,
    pub log_pdf: f64,
    pub threshold: f64,
    pub feasible: bool,
}

/// Every arm's density at a world point, and their joint feasibility.
#[derive(Debug, Clone, Serialize)]
pub struct WorkspaceQuery {
    pub point: [f64; 3],
    pub arms: Vec<ArmDensity>,
    pub joint: JointQuery,
}

/// The product of densities against the product of thresholds.
#[derive(Debug, Clone, Serialize)]
pub struct JointQuery {
    pub log_pdf_product: f64,
    pub log_threshold_product: f64,
    pub feasible: bool,
}

/// A workspace GMM model file, or an error naming what it holds instead.
pub fn load_workspace(path: &Path) -> Result<WorkspaceModel, PipelineError> {
    let file = ModelFile::load_kind(path, ModelKind::WorkspaceGmm)?;
    match file.model {
        Model::WorkspaceGmm(ws) => Ok(ws),
        _ => invalid!("{}: not a workspace GMM", path.display()),
    }
}

/// The workspace GMMs `models` (one per arm, with its base position in `bases`) at the
/// world point `point`.
pub fn query_workspace(
    models: &[PathBuf],
    bases: &[[f64; 3]],
    point: [f64; 3],
) -> Result<WorkspaceQuery, PipelineError> {
    if bases.len() != models.len() {
        invalid!(
            "--base: expected one per model ({}), got {}",
            models.len(),
            bases.len()
        );
    }
    let loaded = models
        .iter()
        .map(|p| load_workspace(p))
        .collect::<Result<Vec<_>, _>>()?;
    let local: Vec<[f64; 3]> = bases
        .iter()
        .map(|b| [point[0] - b[0], point[1] - b[1], point[2] - b[2]])
        .collect();
    let mut arms = Vec::new();
    for ((path, m), x) in models.iter().zip(&loaded).zip(&local) {
        let log_pdf = m
            .log_pdf(x)
            .with_context(|| format!("evaluating {}", path.display()))?;
        arms.push(ArmDensity {
            model: path.clone(),
            position: *x,
            pdf: log_pdf.exp(),
            log_pdf,
            threshold: m.threshold(),
            feasible: log_pdf.exp() >= m.threshold(),
        });
    }
    let pairs: Vec<_> = loaded
        .iter()
        .zip(&local)
        .map(|(m, x)| (m, &x[..]))
        .collect();
    let joint = joint_feasibility(&pairs).context("joint feasibility")?;
    Ok(WorkspaceQuery {
        point,
        arms,
        joint: JointQuery {
            log_pdf_product: joint.log_pdf_product,
            log_threshold_product: joint.log_threshold_product,
            feasible: joint.feasible,
        },
    })
}
