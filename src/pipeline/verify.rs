//! The closed-loop job: the QP controller of paper 001 eq. (17) driving the arms of a
//! setup on the Fig. 14 case, scenarios of one's own and random colliding ones under learned boundaries
//! (or the exact sphere distances), with its report files.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::eval::{check_model_setup, check_report_outputs, into_boundary};
use super::{invalid, write_texts_together, CommandLine, Context, PipelineError, Progress};
use crate::kinematics::collision::PackagePaths;
use crate::kinematics::Setup;
use crate::model::{ModelFile, PairBoundaryEvaluator, PairOptions};
use crate::report::verify::{verify_markdown, verify_plots};
use crate::sca::Truth;
use crate::verify::{
    read_targets, verify_sca, DistanceBoundary, MeshJudge, VerifyParams, VerifyRun,
};

/// Every file the plots directory may receive (checked before the run, so that a long
/// run does not end on an existing file).
pub const VERIFY_PLOT_FILES: [&str; 4] = [
    "distance.svg",
    "gamma.svg",
    "fig14-distance.svg",
    "fig14-gamma.svg",
];

/// Eq. (17d)'s barrier in the paper: the controller holds Gamma at 2 and above.
pub const PAPER_BARRIER: f64 = 1.0;

/// `tandem verify sca`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VerifyJob {
    pub setup: PathBuf,
    /// One boundary per arm pair, in the setup's pair order (empty with `exact_boundary`).
    pub models: Vec<PathBuf>,
    /// The sphere distances themselves instead of learned models.
    pub exact_boundary: bool,
    pub scenarios: usize,
    pub seed: u64,
    /// Drop the Gamma constraint (Gamma is still evaluated for the traces).
    pub no_gamma: bool,
    pub fig14: bool,
    /// Scenarios of one's own (`--targets FILE`: each arm's start and target), run
    /// besides the Fig. 14 case and the random ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets: Option<PathBuf>,
    pub barrier: f64,
    pub duration: f64,
    /// Scenarios with overlapping spheres the gate allows.
    pub max_failures: usize,
    /// Worst scenarios shown in the table and plots.
    pub worst: usize,
    pub allow_other_setup: bool,
    pub json: Option<PathBuf>,
    pub markdown: Option<PathBuf>,
    pub plots: Option<PathBuf>,
    pub force: bool,
    /// Judge the runs by the arms' collision geometry (a scenario fails on mesh
    /// contact) instead of by the spheres.
    #[serde(default, skip_serializing_if = "Truth::is_spheres")]
    pub truth: Truth,
    /// Where `package://` mesh names are looked for (mesh truth).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub package_paths: Vec<PathBuf>,
}

/// What the closed loop showed and the gate's verdict.
#[derive(Debug, Clone)]
pub struct VerifyOutput {
    pub run: VerifyRun,
    /// Indices into `run.results` of the worst scenarios.
    pub worst: Vec<usize>,
    /// The JSON when `json` was `-`.
    pub stdout_json: Option<String>,
    pub max_failures: usize,
}

impl VerifyOutput {
    /// More scenarios failed than the gate allows.
    pub fn gate_failed(&self) -> bool {
        self.run.summary.failures > self.max_failures
    }
}

impl VerifyJob {
    /// `scenarios` random scenarios plus Fig. 14 under `models`, gate at 0 failures.
    pub fn new(setup: impl Into<PathBuf>, models: Vec<PathBuf>, scenarios: usize) -> Self {
        VerifyJob {
            setup: setup.into(),
            models,
            exact_boundary: false,
            scenarios,
            seed: 0,
            no_gamma: false,
            fig14: true,
            targets: None,
            barrier: PAPER_BARRIER,
            duration: 10.0,
            max_failures: 0,
            worst: 5,
            allow_other_setup: false,
            json: None,
            markdown: None,
            plots: None,
            force: false,
            truth: Truth::Spheres,
            package_paths: Vec::new(),
        }
    }

    /// The same job writing report section `name` under `dir`.
    pub fn with_section(mut self, dir: &Path, name: &str) -> Self {
        let [md, js, plots] = super::eval::section_files(dir, name);
        self.markdown = Some(md);
        self.json = Some(js);
        self.plots = Some(plots);
        self
    }

    fn params(&self) -> VerifyParams {
        VerifyParams {
            scenarios: self.scenarios,
            seed: self.seed,
            fig14: self.fig14,
            gamma_constraint: !self.no_gamma,
            barrier: self.barrier,
            duration: self.duration,
            ..VerifyParams::default()
        }
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        if self.exact_boundary && !self.models.is_empty() {
            invalid!("verify sca: give boundary models or --exact-boundary, not both");
        }
        let given = usize::from(self.targets.is_some());
        self.params().check_with(given).context("verify sca")?;
        Ok(())
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<VerifyOutput, PipelineError> {
        let setup = Setup::from_file(&self.setup)?;
        self.check()?;
        let params = self.params();
        let given = match &self.targets {
            Some(path) => read_targets(path, &setup)?,
            None => Vec::new(),
        };
        check_report_outputs(
            [&self.markdown, &self.json],
            self.plots.as_deref(),
            &VERIFY_PLOT_FILES,
            self.force,
        )?;
        let to_stdout = self.json.as_deref() == Some(Path::new("-"));
        progress.start("scenarios");
        let shared = Mutex::new(&mut *progress);
        let report = |d, t| {
            if let Ok(mut p) = shared.lock() {
                p.update(d, t);
            }
        };
        let judge = match self.truth {
            Truth::Spheres => None,
            Truth::Mesh => Some(
                MeshJudge::new(
                    &setup,
                    &PackagePaths::with_ros_package_path(self.package_paths.clone()),
                )
                .map_err(|e| PipelineError::Invalid(e.to_string()))?,
            ),
        };
        let judge = judge.as_ref();
        let run = if self.exact_boundary {
            let exact: Vec<DistanceBoundary> = (0..setup.pairs.len())
                .map(|k| DistanceBoundary::with_defaults(setup.arm_pair(k)))
                .collect();
            verify_sca(&setup, &exact, &params, &given, judge, &report)
        } else {
            let boundaries = load_boundaries(&setup, &self.models, self.allow_other_setup)?;
            verify_sca(&setup, &boundaries, &params, &given, judge, &report)
        };
        // The lock borrowed `progress` for the scenarios only.
        let progress = shared.into_inner().unwrap_or_else(|e| e.into_inner());
        progress.finish();
        let run = run?;
        if run.summary.scenarios == 0 {
            invalid!(
                "verify sca: no scenario left to verify ({}); give --scenarios N",
                run.summary.excluded.join("; ")
            );
        }
        let worst = run.worst(self.worst);
        let mut images = Vec::new();
        let mut files: Vec<(PathBuf, String)> = Vec::new();
        if let Some(dir) = &self.plots {
            // Linked relative to the markdown file (or the working directory without one).
            let from = self
                .markdown
                .as_deref()
                .and_then(Path::parent)
                .unwrap_or(Path::new(""));
            for (name, caption, svg) in verify_plots(&run, &worst)? {
                let path = dir.join(&name);
                images.push((caption, crate::report::section::relative_link(from, &path)));
                files.push((path, svg));
            }
        }
        let mut stdout_json = None;
        if let Some(p) = &self.json {
            let text = serde_json::to_string_pretty(&run)? + "\n";
            if to_stdout {
                stdout_json = Some(text);
            } else {
                files.push((p.clone(), text));
            }
        }
        if let Some(p) = &self.markdown {
            let models: Vec<String> = if self.exact_boundary {
                vec!["the exact sphere-distance boundary".into()]
            } else {
                self.models
                    .iter()
                    .map(|m| format!("`{}`", m.display()))
                    .collect()
            };
            let title = format!("{} on `{}`", models.join(", "), self.setup.display());
            let md = verify_markdown(&title, &run, &worst, &images, self.max_failures);
            files.push((p.clone(), md));
        }
        // Nothing claims a verdict unless every report file could be written.
        write_texts_together(&files, self.force)?;
        Ok(VerifyOutput {
            run,
            worst,
            stdout_json,
            max_failures: self.max_failures,
        })
    }

    pub fn command(&self) -> CommandLine {
        let d = VerifyJob::new("", Vec::new(), 0);
        let mut cmd = CommandLine::new(&["verify", "sca"]).path(&self.setup);
        for m in &self.models {
            cmd = cmd.path(m);
        }
        let cmd = cmd
            .flag("--exact-boundary", self.exact_boundary)
            .opt("--scenarios", self.scenarios)
            .opt("--seed", self.seed)
            .opt("--max-failures", self.max_failures)
            .flag("--no-gamma", self.no_gamma)
            .flag("--no-fig14", !self.fig14)
            .opt_path_some("--targets", self.targets.as_deref())
            .opt_some(
                "--barrier",
                (self.barrier != d.barrier).then_some(self.barrier),
            )
            .opt_some(
                "--duration",
                (self.duration != d.duration).then_some(self.duration),
            )
            .opt_some("--worst", (self.worst != d.worst).then_some(self.worst))
            .flag("--allow-other-setup", self.allow_other_setup)
            .opt_path_some("--markdown", self.markdown.as_deref())
            .opt_path_some("--json", self.json.as_deref())
            .opt_path_some("--plots", self.plots.as_deref())
            .flag("--force", self.force)
            .opt_some("--truth", (self.truth == Truth::Mesh).then_some("mesh"));
        self.package_paths
            .iter()
            .fold(cmd, |c, p| c.opt_path("--package-path", p))
    }
}

/// The pair evaluators of `models`, one per arm pair of `setup` in its order, each
/// checked to be a boundary trained on this setup (unless `allow_other_setup`).
pub fn load_boundaries(
    setup: &Setup,
    models: &[PathBuf],
    allow_other_setup: bool,
) -> Result<Vec<PairBoundaryEvaluator>, PipelineError> {
    let setup_sha = crate::dataset::sca::sha256_hex(setup.text.as_bytes());
    if models.len() != setup.pairs.len() {
        invalid!(
            "{}: has {} arm pair(s), got {} model(s); give one boundary per pair in setup order",
            setup.path.display(),
            setup.pairs.len(),
            models.len()
        );
    }
    models
        .iter()
        .enumerate()
        .map(|(k, path)| {
            let file = ModelFile::load(path)?;
            let used_with = setup.path.display().to_string();
            check_model_setup(&file, path, &setup_sha, &used_with, allow_other_setup)?;
            let boundary = into_boundary(file, path)?;
            PairBoundaryEvaluator::new(setup.arm_pair(k), boundary, PairOptions::default())
                .with_context(|| format!("{}", path.display()))
        })
        .collect()
}
