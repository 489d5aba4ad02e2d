//! The plan of `tandem run`: the options a user gives (`--quick` and overrides) resolved
//! into the numbers every stage uses, and the stages that follow from them.
//!
//! Why off-grid pairs: the reference grid has two values of q5 and three of q6, while
//! the controller moves every joint continuously. A boundary trained on grid pairs alone
//! called 1.5% of off-grid collided pairs free and let spheres overlap in 4 of 201
//! closed-loop scenarios; with half its budget spent on off-grid pairs it called 0.25%
//! free and kept every scenario apart (BENCHMARKS.md, "Closed-loop verification").

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::train::parse_k_range;
use super::verify::PAPER_BARRIER;
use super::{invalid, PipelineError};
use crate::sca::Truth;

/// What a user asks of a run; `None` takes the default (or `--quick`'s).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunOptions {
    /// The setup (default: `kinematics/dual-iiwa.toml` when run from a checkout, else
    /// the embedded default, written into the run directory).
    pub setup: Option<PathBuf>,
    /// The run directory.
    pub out: PathBuf,
    /// Coarse grids and small budgets: the whole run in about a minute.
    pub quick: bool,
    pub step: Option<f64>,
    pub max_per_label: Option<u64>,
    pub train_points: Option<u64>,
    pub test_points: Option<u64>,
    pub random_pairs: Option<u64>,
    pub random_train_points: Option<u64>,
    pub kmax: Option<usize>,
    pub gamma_offset: Option<f64>,
    pub max_fpr: Option<f64>,
    pub min_tpr: Option<f64>,
    pub scenarios: Option<usize>,
    pub max_failures: Option<usize>,
    /// The closed loop's Gamma barrier (`verify sca --barrier`; default the paper's 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub barrier: Option<f64>,
    pub no_fig14: bool,
    /// Scenarios of one's own for the closed-loop stage (`verify sca --targets`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verify_targets: Option<PathBuf>,
    pub workspace_values: Option<usize>,
    pub workspace_heldout: Option<u64>,
    pub min_reachable_above: Option<f64>,
    pub gmm_k: Option<String>,
    /// Demonstrations of the DS stage (default: the shipped synthetic set).
    pub demos: Option<PathBuf>,
    /// No DS stages.
    pub no_ds: bool,
    /// Seed of every random choice (each stage derives its own).
    pub seed: u64,
    /// Redo every stage, even those that are current.
    pub force: bool,
    /// Take the boundary and workspace models of this directory (`boundary.tndm`,
    /// `workspace-<arm>.tndm`) where each is provably the fit the run would make.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_models: Option<PathBuf>,
    /// Which distance labels the SCA datasets and fails a closed-loop scenario.
    #[serde(default, skip_serializing_if = "Truth::is_spheres")]
    pub truth: Truth,
    /// Where `package://` mesh names are looked for (mesh truth).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub package_paths: Vec<PathBuf>,
}

/// What the run makes, after `--quick` and the overrides are applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunPlan {
    pub step: f64,
    pub max_per_label: Option<u64>,
    pub test_fraction: f64,
    pub train_points: Option<u64>,
    pub test_points: Option<u64>,
    pub random_pairs: u64,
    pub random_train_points: Option<u64>,
    pub kmax: usize,
    pub gamma_offset: f64,
    pub max_fpr: f64,
    pub min_tpr: f64,
    pub scenarios: usize,
    pub max_failures: usize,
    /// The closed loop's Gamma barrier: Gamma is held at `barrier + 1` (the paper: 1).
    #[serde(default = "paper_barrier", skip_serializing_if = "is_paper_barrier")]
    pub barrier: f64,
    pub fig14: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verify_targets: Option<PathBuf>,
    pub workspace_values: usize,
    /// Values per joint for an arm whose end-effector point moves with four joints or
    /// fewer (an arm described to its wrist centre, as the Fender setup's): its grid has
    /// far fewer points, and 9 values leave 97.95% of held-out points above delta on the
    /// Fender iiwa 7, 13 values 99.58% (measured; BENCHMARKS.md).
    pub workspace_values_few_joints: usize,
    /// Configurations of the held-out workspace set, drawn at random over the grid's
    /// joint spans: off the grid, so no held-out point is a training point, and the
    /// figure is the one a controller meets between the nodes.
    pub workspace_heldout_points: u64,
    pub gmm_k: String,
    pub gmm_restarts: usize,
    /// Workspace gate: share of held-out reachable points above the threshold (None:
    /// `tandem eval`'s default, 0.98, meant for the reference's 9-value grid).
    pub min_reachable_above: Option<f64>,
    pub ds: bool,
    /// Which distance decides every label and closed-loop failure of the run.
    #[serde(default, skip_serializing_if = "Truth::is_spheres")]
    pub truth: Truth,
}

fn paper_barrier() -> f64 {
    PAPER_BARRIER
}

fn is_paper_barrier(b: &f64) -> bool {
    *b == PAPER_BARRIER
}

impl RunPlan {
    /// Whether the closed loop runs at the paper's barrier.
    pub fn barrier_is_papers(&self) -> bool {
        is_paper_barrier(&self.barrier)
    }

    pub fn new(a: &RunOptions) -> Self {
        let q = a.quick;
        let workspace_values = a.workspace_values.unwrap_or(if q { 6 } else { 9 });
        RunPlan {
            step: a.step.unwrap_or(if q { 40.0 } else { 30.0 }),
            max_per_label: a.max_per_label.or(q.then_some(6000)),
            test_fraction: 0.5,
            // The 30 deg grid has 80,415 distinct rows: both halves are used whole.
            train_points: a.train_points,
            test_points: a.test_points,
            random_pairs: a
                .random_pairs
                .unwrap_or(if q { 10_000_000 } else { 120_000_000 }),
            random_train_points: a
                .random_train_points
                .or(Some(if q { 12_000 } else { 150_000 })),
            kmax: a.kmax.unwrap_or(if q { 1000 } else { 3000 }),
            gamma_offset: a.gamma_offset.unwrap_or(1.0),
            max_fpr: a.max_fpr.unwrap_or(if q { 0.06 } else { 0.03 }),
            min_tpr: a.min_tpr.unwrap_or(if q { 0.90 } else { 0.95 }),
            scenarios: a.scenarios.unwrap_or(if q { 50 } else { 200 }),
            // The quick model (1000 basis vectors on 18 k pairs, Gamma offset 1) let
            // spheres overlap in 2 and 1 of 201 scenarios (seeds 0, 1; 0 and 1 when its
            // grid rows repeated feature vectors; 0 of its own 51). The gate allows 5,
            // so that a regression of the controller or of the learner still fails it;
            // the default model is held to 0.
            max_failures: a.max_failures.unwrap_or(if q { 5 } else { 0 }),
            barrier: a.barrier.unwrap_or(PAPER_BARRIER),
            fig14: !a.no_fig14,
            verify_targets: a.verify_targets.clone(),
            workspace_values,
            workspace_values_few_joints: a.workspace_values.unwrap_or(if q { 9 } else { 13 }),
            workspace_heldout_points: a.workspace_heldout.unwrap_or(if q {
                20_000
            } else {
                200_000
            }),
            gmm_k: a
                .gmm_k
                .clone()
                .unwrap_or_else(|| if q { "1..6" } else { "1..20" }.to_string()),
            gmm_restarts: if q { 2 } else { 5 },
            // A 6-value grid leaves wide gaps between its nodes: 95.06 / 94.94 / 94.92%
            // of 20,000 random held-out configurations lie above delta (K = 6, seeds 13,
            // 5, 7; dual-iiwa left arm, measured), not 98%.
            min_reachable_above: a.min_reachable_above.or(q.then_some(0.94)),
            ds: !a.no_ds,
            truth: a.truth,
        }
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        if !(self.step.is_finite() && self.step > 0.0) {
            invalid!("--step: expected a positive angle in degrees");
        }
        if !self.gamma_offset.is_finite() {
            invalid!("--gamma-offset: expected a finite number");
        }
        if !(self.barrier.is_finite() && self.barrier >= 0.0) {
            invalid!("--barrier: expected a finite number >= 0 (the paper's is 1)");
        }
        if self.workspace_values < 3 {
            invalid!("--workspace-values: expected at least 3");
        }
        if self.workspace_heldout_points == 0 {
            invalid!("--workspace-heldout: expected at least 1 configuration");
        }
        for (flag, v) in [("--max-fpr", self.max_fpr), ("--min-tpr", self.min_tpr)] {
            if !(0.0..=1.0).contains(&v) {
                invalid!("{flag}: expected a fraction in [0, 1], got {v}");
            }
        }
        parse_k_range(&self.gmm_k).map_err(|e| PipelineError::Context {
            context: "--gmm-k".into(),
            source: Box::new(e),
        })?;
        Ok(())
    }

    /// Whether the run has a closed-loop stage: random scenarios or one's own.
    pub fn verifies(&self) -> bool {
        self.scenarios > 0 || self.verify_targets.is_some()
    }

    /// The seed of stage `k`: every stage draws from its own stream of the run's seed.
    pub fn stage_seed(seed: u64, k: u64) -> u64 {
        seed.wrapping_mul(1000).wrapping_add(k)
    }

    /// Every stage the plan may run, in order, for arms named `arms` and arm pairs whose
    /// stage names end in `pairs` (`""` for a setup of one pair, `-first-second`
    /// otherwise). A subsample stage that turns out not to be needed is still listed:
    /// the run records it as such.
    pub fn stage_names(&self, arms: &[String], pairs: &[String]) -> Vec<String> {
        let per_pair = |names: &mut Vec<String>, stages: &[&str]| {
            for p in pairs {
                names.extend(stages.iter().map(|s| format!("{s}{p}")));
            }
        };
        let mut names: Vec<String> = vec!["sca-dataset".into()];
        let mut grid = vec!["sca-split"];
        if self.train_points.is_some() {
            grid.push("sca-train");
        }
        if self.test_points.is_some() {
            grid.push("sca-test");
        }
        per_pair(&mut names, &grid);
        if self.random_pairs > 0 {
            names.push("sca-random".into());
            let mut random = vec!["sca-random-split"];
            if self.random_train_points.is_some() {
                random.push("sca-random-train");
            }
            per_pair(&mut names, &random);
        }
        let mut boundary = vec!["boundary", "boundary-eval"];
        if self.random_pairs > 0 {
            boundary.push("boundary-offgrid-eval");
        }
        per_pair(&mut names, &boundary);
        if self.verifies() {
            names.push("verify".into());
        }
        per_pair(&mut names, &["boundary-export"]);
        for a in arms {
            for s in ["dataset", "heldout", "gmm", "eval", "export"] {
                names.push(format!("workspace-{a}-{s}"));
            }
        }
        if self.ds {
            names.extend([
                "ds".into(),
                "ds-eval".into(),
                "ds-export".into(),
                "ds-export-yaml".into(),
            ]);
        }
        names
    }

    /// The report sections the run's evaluations write, in the report's order (`pairs`
    /// as for [`RunPlan::stage_names`]).
    pub fn section_names(&self, arms: &[String], pairs: &[String]) -> Vec<String> {
        let mut names = Vec::new();
        for p in pairs {
            names.push(format!("boundary{p}"));
            if self.random_pairs > 0 {
                names.push(format!("boundary-offgrid{p}"));
            }
        }
        if self.verifies() {
            names.push("verify".into());
        }
        names.extend(arms.iter().map(|a| format!("workspace-{a}")));
        if self.ds {
            names.push("ds".into());
        }
        names
    }
}
