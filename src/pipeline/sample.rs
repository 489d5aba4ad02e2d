//! Sampling jobs: the labelled SCA dataset of a setup's arm pairs (on the grid or at
//! random off-grid configurations) and one arm's workspace dataset.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{invalid, CommandLine, Context, PipelineError, Progress};
use crate::dataset::workspace::{find_arm, RandomDraws, DEFAULT_MIN_Z, DEFAULT_VALUES_PER_JOINT};
use crate::dataset::{
    sample_grid_to_dir, sample_random_to_dir, sample_workspace_to_dir, WorkspaceGridParams,
    WrittenDataset, WrittenWorkspace,
};
use crate::kinematics::collision::PackagePaths;
use crate::kinematics::{LabelRule, Setup};
use crate::sca::{GridSampleParams, PairingMode, RowSelection, Shard, Subsample, Truth};

/// `tandem sample sca`: label configuration pairs of every arm pair of a setup and write
/// one SCA dataset per pair (a sub-directory per pair when there are several).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleScaJob {
    pub setup: PathBuf,
    pub output: PathBuf,
    /// Draw this many random configuration pairs within the grid's joint spans instead
    /// of the grid (`None`: the grid).
    pub random: Option<u64>,
    /// Step (degrees) replacing every revolute range axis' step.
    pub step_deg: Option<f64>,
    /// Label rule replacing the setup's.
    pub rule: Option<LabelRule>,
    /// Shard `[i, n]` (1-based) of the first arm's configurations, or of the random
    /// draws' chunks.
    pub shard: Option<[usize; 2]>,
    pub keep_joints: bool,
    pub brute_force: bool,
    /// One row per configuration pair instead of one per distinct feature vector.
    pub all_rows: bool,
    pub max_per_label: Option<u64>,
    pub keep_fraction: Option<f64>,
    pub seed: u64,
    pub force: bool,
    /// Which distance decides the labels (spheres unless asked).
    #[serde(default, skip_serializing_if = "Truth::is_spheres")]
    pub truth: Truth,
    /// Where `package://` mesh names are looked for (mesh truth), before
    /// `ROS_PACKAGE_PATH`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub package_paths: Vec<PathBuf>,
}

impl SampleScaJob {
    /// Grid sampling of `setup` into `output` with every option at its default.
    pub fn new(setup: impl Into<PathBuf>, output: impl Into<PathBuf>) -> Self {
        SampleScaJob {
            setup: setup.into(),
            output: output.into(),
            random: None,
            step_deg: None,
            rule: None,
            shard: None,
            keep_joints: false,
            brute_force: false,
            all_rows: false,
            max_per_label: None,
            keep_fraction: None,
            seed: 0,
            force: false,
            truth: Truth::Spheres,
            package_paths: Vec::new(),
        }
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        if self.random.is_some() {
            let grid_only = [
                ("--brute-force", self.brute_force),
                ("--all-rows", self.all_rows),
                ("--max-per-label", self.max_per_label.is_some()),
                ("--keep-fraction", self.keep_fraction.is_some()),
                ("--step", self.step_deg.is_some()),
            ];
            if let Some((flag, _)) = grid_only.iter().find(|(_, on)| *on) {
                invalid!("{flag}: applies to grid sampling, not to --random");
            }
        }
        if self.max_per_label.is_some() && self.keep_fraction.is_some() {
            invalid!("--max-per-label and --keep-fraction: give one of them");
        }
        self.grid_params()?.check()?;
        Ok(())
    }

    fn grid_params(&self) -> Result<GridSampleParams, PipelineError> {
        let subsample = match (self.max_per_label, self.keep_fraction) {
            (Some(n), _) => Subsample::MaxPerLabel(n),
            (None, Some(f)) => Subsample::KeepFraction(f),
            (None, None) => Subsample::All,
        };
        Ok(GridSampleParams {
            step: self.step_deg.map(f64::to_radians),
            mode: if self.brute_force {
                PairingMode::BruteForce
            } else {
                PairingMode::Pruned
            },
            rows: if self.all_rows {
                RowSelection::All
            } else {
                RowSelection::Distinct
            },
            keep_joints: self.keep_joints,
            shard: self.shard.map(|[i, n]| Shard::new(i, n)).transpose()?,
            subsample,
            seed: self.seed,
        })
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<Vec<WrittenDataset>, PipelineError> {
        self.check()?;
        let mut setup = Setup::from_file(&self.setup)?;
        if let Some(rule) = self.rule {
            setup.labels.rule = rule;
        }
        let context = || format!("sampling {}", self.setup.display());
        let written = if let Some(n) = self.random {
            progress.start("pairs drawn");
            sample_random_to_dir(
                &setup,
                n,
                self.seed,
                self.grid_params()?.shard,
                self.truth,
                &PackagePaths::with_ros_package_path(self.package_paths.clone()),
                &self.output,
                self.force,
                &mut |_, d, t| progress.update(d, t),
            )
            .with_context(context)
        } else {
            progress.start("pairs decided");
            sample_grid_to_dir(
                &setup,
                &self.grid_params()?,
                self.truth,
                &PackagePaths::with_ros_package_path(self.package_paths.clone()),
                &self.output,
                self.force,
                &mut |_, d, t| progress.update(d, t),
            )
            .with_context(context)
        };
        progress.finish();
        written
    }

    /// Warnings about what was written: a dataset with no rows, or one label missing.
    pub fn warnings(written: &[WrittenDataset]) -> Vec<String> {
        let mut out = Vec::new();
        for w in written {
            let s = &w.summary;
            let why = if s.accepted_configurations.contains(&0) {
                "an arm's end-effector filters keep no configuration"
            } else {
                "no pair is collided or in the boundary band"
            };
            if s.kept.iter().all(|k| *k == 0) {
                out.push(format!(
                    "{}: the dataset has no rows ({why}); check the grid step and filters with `tandem setup check`",
                    w.path.display()
                ));
            } else if s.kept.contains(&0) {
                out.push(format!(
                    "{}: one label has no rows ({} collided, {} boundary): a boundary cannot be trained or evaluated on it",
                    w.path.display(),
                    s.kept[0],
                    s.kept[1]
                ));
            }
        }
        out
    }

    /// What was written, as `tandem sample sca --json` prints it.
    pub fn summary_json(written: &[WrittenDataset]) -> serde_json::Value {
        written
            .iter()
            .map(|w| serde_json::json!({"path": w.path, "summary": w.summary, "seconds": w.summary.seconds}))
            .collect()
    }

    pub fn command(&self) -> CommandLine {
        let rule = self.rule.map(|r| match r {
            LabelRule::Paper => "paper",
            LabelRule::Reference => "reference",
        });
        let cmd = CommandLine::new(&["sample", "sca"])
            .path(&self.setup)
            .opt_some("--random", self.random)
            .opt_some("--step", self.step_deg)
            .opt_some("--rule", rule)
            .opt_some("--shard", self.shard.map(|[i, n]| format!("{i}/{n}")))
            .flag("--keep-joints", self.keep_joints)
            .flag("--brute-force", self.brute_force)
            .flag("--all-rows", self.all_rows)
            .opt_some("--max-per-label", self.max_per_label)
            .opt_some("--keep-fraction", self.keep_fraction)
            .opt("--seed", self.seed)
            .opt_some("--truth", (self.truth == Truth::Mesh).then_some("mesh"));
        let cmd = self
            .package_paths
            .iter()
            .fold(cmd, |c, p| c.opt_path("--package-path", p));
        cmd.opt_path("-o", &self.output).flag("--force", self.force)
    }
}

/// `tandem sample workspace`: one arm's end-effector positions in its base frame over a
/// joint grid, or at configurations drawn at random over the same joint spans.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleWorkspaceJob {
    pub setup: PathBuf,
    /// The arm: its name in the setup or its 0-based index.
    pub arm: String,
    pub output: PathBuf,
    pub values_per_joint: usize,
    /// Keep only positions with base-frame z above this (`None`: keep all).
    pub min_z: Option<f64>,
    pub tool_length: f64,
    pub keep_joints: bool,
    /// Draws instead of the grid (an off-grid, held-out set).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomDraws>,
    pub force: bool,
}

impl SampleWorkspaceJob {
    /// The reference's grid (9 values per joint, z above 0.17 m) of `arm`.
    pub fn new(
        setup: impl Into<PathBuf>,
        arm: impl Into<String>,
        output: impl Into<PathBuf>,
    ) -> Self {
        SampleWorkspaceJob {
            setup: setup.into(),
            arm: arm.into(),
            output: output.into(),
            values_per_joint: DEFAULT_VALUES_PER_JOINT,
            min_z: Some(DEFAULT_MIN_Z),
            tool_length: 0.0,
            keep_joints: false,
            random: None,
            force: false,
        }
    }

    /// The grid and filter are checked by the sampler, against the setup's arm.
    pub fn check(&self) -> Result<(), PipelineError> {
        Ok(())
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<WrittenWorkspace, PipelineError> {
        self.check()?;
        let setup = Setup::from_file(&self.setup)?;
        let arm = find_arm(&setup, &self.arm)?;
        let params = WorkspaceGridParams {
            values_per_joint: self.values_per_joint,
            min_z: self.min_z,
            tool_length: self.tool_length,
            keep_joints: self.keep_joints,
            random: self.random,
        };
        progress.start("configurations");
        let written = sample_workspace_to_dir(
            &setup,
            arm,
            &params,
            &self.output,
            self.force,
            &mut |d, t| progress.update(d, t),
        )
        .with_context(|| format!("sampling the workspace of {}", self.setup.display()));
        progress.finish();
        written
    }

    /// What was written, as one line for people.
    pub fn summary_line(w: &WrittenWorkspace) -> String {
        let m = &w.meta;
        format!(
            "{}: {} configurations ({}), kept {} points, rejected {} in {:.2} s -> {}",
            m.arm,
            m.configurations,
            m.sampling(),
            m.rows,
            m.rejected,
            w.seconds,
            w.path.display()
        )
    }

    /// What was written, as `tandem sample workspace --json` prints it.
    pub fn summary_json(w: &WrittenWorkspace) -> serde_json::Value {
        let m = &w.meta;
        serde_json::json!({
            "path": w.path,
            "arm": m.arm,
            "configurations": m.configurations,
            "rows": m.rows,
            "rejected": m.rejected,
            "values_per_joint": m.grid.iter().map(Vec::len).collect::<Vec<_>>(),
            "params": m.params,
            "points_sha256": m.points_sha256,
            "seconds": w.seconds,
        })
    }

    pub fn command(&self) -> CommandLine {
        let default_z = self.min_z == Some(DEFAULT_MIN_Z);
        CommandLine::new(&["sample", "workspace"])
            .path(&self.setup)
            .opt("--arm", &self.arm)
            .opt_some("--random", self.random.map(|r| r.count))
            .opt_some("--seed", self.random.map(|r| r.seed))
            .opt("--values-per-joint", self.values_per_joint)
            .opt_some("--min-z", self.min_z.filter(|_| !default_z))
            .flag("--no-filter", self.min_z.is_none())
            .opt_some(
                "--tool-length",
                (self.tool_length != 0.0).then_some(self.tool_length),
            )
            .flag("--keep-joints", self.keep_joints)
            .opt_path("-o", &self.output)
            .flag("--force", self.force)
    }
}
