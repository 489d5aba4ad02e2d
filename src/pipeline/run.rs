//! `tandem run`, the main job: from one setup it samples the SCA dataset on the grid and
//! at random off-grid configurations, splits both, trains the CPSP boundary on the two
//! training halves, evaluates it on both test halves against gates, verifies it in
//! closed loop, samples and fits one workspace GMM per arm, fits the demonstration DS,
//! exports every runtime file and writes one report (`<out>/report.md`, SVGs under
//! `<out>/report/`).
//!
//! Every stage is a [`Job`] run on the run's own output directory, and the run shows its
//! command, so any stage can be repeated or tuned by hand. Stages whose [`stamp`] is
//! current are skipped.
//!
//! A failed gate does not stop the run: every stage still runs, the report says which
//! gate failed, and the outcome says so at the end (so CI sees it, and the user sees
//! why).
//!
//! [`stamp`]: super::stamp

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::reuse::{fit_note, FromModels};
use super::run_dir::{check_run_dir, default_setup, resolve_demos, resolve_setup};
use super::stamp::{stage_key, Stamp, Stamps};
use super::{
    EvaluateJob, ExportFormat, ExportJob, FitDsJob, Job, JobOutput, PipelineError, Progress,
    RunOptions, RunPlan, SampleScaJob, SampleWorkspaceJob, SplitJob, SubsampleJob,
    TrainBoundaryJob, TrainWorkspaceJob, VerifyJob,
};
use crate::dataset::workspace::{moving_joints, RandomDraws};
use crate::dataset::{write_file_atomic, ScaDataset};
use crate::kinematics::Setup;
use crate::sca::{grid_summary, GridSummary, Truth};

/// One stage as it ended.
#[derive(Debug, Clone, Serialize)]
pub struct StageRecord {
    pub name: String,
    /// The equivalent command (empty for a stage the plan did not need).
    pub command: String,
    pub skipped: bool,
    /// How long the stage took (when skipped: when it last ran).
    pub seconds: f64,
    pub gate_failed: bool,
    /// A training stage's model: `trained` (and why a `--from-models` model was not
    /// taken) or `reused from PATH`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit: Option<String>,
}

/// Where a run is, for whoever shows it (the command line prints; tests may record).
pub trait RunObserver {
    /// The setup is read and its grid known, before any stage.
    fn setup(&mut self, _setup: &Setup, _grid: &GridSummary) -> Result<(), PipelineError> {
        Ok(())
    }
    /// Stage `index` of `total` (1-based) starts running `job`.
    fn stage_started(
        &mut self,
        _index: usize,
        _total: usize,
        _name: &str,
        _job: &Job,
    ) -> Result<(), PipelineError> {
        Ok(())
    }
    /// The stage ran and made `output`.
    fn stage_finished(&mut self, _name: &str, _output: &JobOutput) -> Result<(), PipelineError> {
        Ok(())
    }
    /// The stage was skipped (`why`: current, or not needed).
    fn stage_skipped(
        &mut self,
        _index: usize,
        _total: usize,
        _name: &str,
        _why: &str,
    ) -> Result<(), PipelineError> {
        Ok(())
    }
    /// Where the running stage reports its progress.
    fn progress(&mut self) -> &mut dyn Progress;
}

/// How a run ended (serialised as `tandem run --json` prints it).
#[derive(Debug, Clone, Serialize)]
pub struct RunOutcome {
    #[serde(rename = "setup")]
    pub setup_name: String,
    pub setup_file: PathBuf,
    /// The arms' grids and the pairs' sizes (`arms`, `pairs`).
    #[serde(flatten)]
    pub grid: GridSummary,
    pub plan: RunPlan,
    pub stages: Vec<StageRecord>,
    pub passed: bool,
    pub failed_gates: Vec<String>,
    pub outputs: RunOutputs,
    pub seconds: f64,
}

/// The files a run made that a user picks up.
#[derive(Debug, Clone, Serialize)]
pub struct RunOutputs {
    /// Each arm pair's datasets, boundary and export, in the setup's pair order.
    pub pairs: Vec<PairOutputs>,
    pub workspace_models: Vec<PathBuf>,
    pub ds_model: Option<PathBuf>,
    pub export: PathBuf,
    /// The run's report (`report.md`).
    pub report: PathBuf,
}

/// One arm pair's files.
#[derive(Debug, Clone, Serialize)]
pub struct PairOutputs {
    /// `first-second`, by the arms' names.
    pub pair: String,
    pub sca_dataset: PathBuf,
    /// The boundary's training sets: the grid's training half, then the off-grid one.
    pub train: Vec<PathBuf>,
    pub test: PathBuf,
    pub offgrid_test: Option<PathBuf>,
    pub boundary: PathBuf,
    /// The SVMGrad export of the boundary.
    pub svmgrad: PathBuf,
}

/// How a pair's stages, files and report sections are named: as they always were for a
/// setup of one pair, with `-first-second` appended when there are several.
#[derive(Debug, Clone)]
struct PairNames {
    name: String,
    /// `""` for a single pair, `-first-second` otherwise.
    suffix: String,
}

impl PairNames {
    fn new(setup: &Setup, k: usize) -> Self {
        let name = crate::dataset::sca::pair_dir_name(setup, k);
        let suffix = if setup.pairs.len() == 1 {
            String::new()
        } else {
            format!("-{name}")
        };
        PairNames { name, suffix }
    }

    fn stage(&self, base: &str) -> String {
        format!("{base}{}", self.suffix)
    }

    /// The pair's dataset under a sampling stage's output `root` (the root itself for
    /// a single pair), and the prefix of its split halves (beside the root, so that the
    /// sampling stage's output holds only what it wrote).
    fn dataset_and_prefix(&self, root: &Path) -> (PathBuf, PathBuf) {
        if self.suffix.is_empty() {
            (root.to_path_buf(), root.to_path_buf())
        } else {
            (
                root.join(&self.name),
                PathBuf::from(format!("{}{}", root.display(), self.suffix)),
            )
        }
    }
}

/// The arms' names, in the setup's order.
fn arm_names(setup: &Setup) -> Vec<String> {
    setup.arms.iter().map(|a| a.arm.name.clone()).collect()
}

/// Every pair's suffix of stage and section names, in pair order.
fn pair_suffixes(setup: &Setup) -> Vec<String> {
    (0..setup.pairs.len())
        .map(|k| PairNames::new(setup, k).suffix)
        .collect()
}

/// The Fig. 14 case is defined for 7-joint arms (the paper's cell, and its every-arm-to-
/// one-point form for three or more, [`crate::verify::fig14`]); other setups verify on
/// the random scenarios alone.
fn fig14_applies(setup: &Setup) -> bool {
    setup.arms.len() >= 2 && setup.arms.iter().all(|a| a.arm.dof() == 7)
}

/// Runs stages, skipping those whose stamp is current.
struct Runner<'a> {
    stamps: Stamps,
    force: bool,
    names: Vec<String>,
    records: Vec<StageRecord>,
    observer: &'a mut dyn RunObserver,
}

impl Runner<'_> {
    fn total(&self) -> usize {
        self.names.len()
    }

    /// The next stage must be the one the plan listed next.
    fn next(&self, name: &str) -> Result<usize, PipelineError> {
        let index = self.records.len();
        match self.names.get(index) {
            Some(n) if n == name => Ok(index + 1),
            other => Err(PipelineError::invalid(format!(
                "internal: stage {name} ran where the plan has {}",
                other.map_or("no stage", String::as_str)
            ))),
        }
    }

    /// Runs `job` as stage `name` unless it is current.
    fn stage(&mut self, name: &str, job: Job) -> Result<Option<JobOutput>, PipelineError> {
        let index = self.next(name)?;
        let total = self.total();
        let command = job.to_string();
        let key = stage_key(&job)?;
        let outputs_exist = job.outputs().iter().all(|p| p.exists());
        if let (false, Some(stamp), true) =
            (self.force, self.stamps.current(name, &key), outputs_exist)
        {
            self.observer
                .stage_skipped(index, total, name, "current, skipped")?;
            self.records.push(StageRecord {
                name: name.into(),
                command,
                skipped: true,
                seconds: stamp.seconds,
                gate_failed: stamp.gate_failed,
                fit: fit_note(&job, None),
            });
            return Ok(None);
        }
        self.observer.stage_started(index, total, name, &job)?;
        // No stamp while the stage runs: an interrupted stage is redone.
        self.stamps.clear(name)?;
        let t = Instant::now();
        let output = job
            .run(self.observer.progress())
            .map_err(|e| PipelineError::Context {
                context: format!("stage {name}"),
                source: Box::new(e),
            })?;
        let stamp = Stamp {
            gate_failed: output.gate_failed(),
            seconds: t.elapsed().as_secs_f64(),
        };
        self.stamps.write(name, &key, stamp)?;
        self.observer.stage_finished(name, &output)?;
        self.records.push(StageRecord {
            name: name.into(),
            command,
            skipped: false,
            seconds: stamp.seconds,
            gate_failed: stamp.gate_failed,
            fit: fit_note(&job, Some(&output)),
        });
        Ok(Some(output))
    }

    /// Records a stage the plan did not need.
    fn not_needed(&mut self, name: &str, why: &str) -> Result<(), PipelineError> {
        let index = self.next(name)?;
        let total = self.total();
        self.observer.stage_skipped(index, total, name, why)?;
        self.records.push(StageRecord {
            name: name.into(),
            command: String::new(),
            skipped: true,
            seconds: 0.0,
            gate_failed: false,
            fit: None,
        });
        Ok(())
    }

    /// Splits pair `p`'s dataset under the sampling output `root` as stage `stage`
    /// (with the pair's suffix); gives the train and test halves.
    fn split_pair(
        &mut self,
        p: &PairNames,
        root: &Path,
        stage: &str,
        test_fraction: f64,
        seed: u64,
    ) -> Result<[PathBuf; 2], PipelineError> {
        let (dataset, prefix) = p.dataset_and_prefix(root);
        let halves = SplitJob::halves(&prefix);
        let split = SplitJob {
            dataset,
            test_fraction,
            seed,
            prefix,
            force: true,
        };
        self.stage(&p.stage(stage), Job::Split(split))?;
        Ok(halves)
    }

    /// A stratified subsample of `n` pairs of `full` as its own stage, or `full` itself
    /// when it has no more than `n` (or `n` is not set).
    fn subsample(
        &mut self,
        name: &str,
        full: &Path,
        n: Option<u64>,
        seed: u64,
    ) -> Result<PathBuf, PipelineError> {
        let Some(n) = n else {
            return Ok(full.to_path_buf());
        };
        let rows = ScaDataset::open(full)?.meta.rows;
        if rows <= n {
            self.not_needed(
                name,
                &format!("{} has {rows} <= {n} pairs, used whole", full.display()),
            )?;
            return Ok(full.to_path_buf());
        }
        let output = PathBuf::from(format!("{}-{n}", full.display()));
        let job = SubsampleJob {
            dataset: full.to_path_buf(),
            n,
            seed,
            output: output.clone(),
            force: true,
        };
        self.stage(name, Job::Subsample(job))?;
        Ok(output)
    }
}

/// Runs the whole pipeline of `options`, showing it through `observer`.
pub fn run(
    options: &RunOptions,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, PipelineError> {
    let plan = RunPlan::new(options);
    plan.check()?;
    let out = options.out.clone();
    // A given setup (and the --from-models directory's models for it) is read before
    // anything is created, so a typo leaves nothing behind.
    let from_models = |setup: &Setup| match &options.from_models {
        Some(dir) => FromModels::open(dir, &pair_suffixes(setup), &arm_names(setup)).map(Some),
        None => Ok(None),
    };
    let from = match (&options.setup, &options.from_models) {
        (Some(p), _) => from_models(&Setup::from_file(p)?)?,
        (None, Some(_)) => from_models(&default_setup()?)?,
        (None, None) => None,
    };
    check_run_dir(&out)?;
    // The stamps directory first: it marks the directory as a run's, to resume.
    let stamps = Stamps::new(&out);
    crate::dataset::output::create_dir_all(stamps.dir())?;

    let setup_path = resolve_setup(options.setup.as_deref(), &out)?;
    let setup = Setup::from_file(&setup_path)?;
    let reusable = |name: String| from.as_ref().and_then(|f| f.model(&name));
    let grid =
        grid_summary(&setup, Some(plan.step.to_radians())).map_err(|e| PipelineError::Context {
            context: "grid".into(),
            source: Box::new(e.into()),
        })?;
    observer.setup(&setup, &grid)?;
    // The plan records what runs: no Fig. 14 case where it is not defined.
    let mut plan = plan;
    plan.fig14 &= fig14_applies(&setup);
    let demos = if plan.ds {
        Some(resolve_demos(options.demos.as_deref(), &out)?)
    } else {
        None
    };
    let arms = arm_names(&setup);
    let started = Instant::now();
    let mut r = Runner {
        stamps,
        force: options.force,
        names: plan.stage_names(&arms, &pair_suffixes(&setup)),
        records: Vec::new(),
        observer,
    };
    let seed = |k: u64| RunPlan::stage_seed(options.seed, k);
    let data = out.join("datasets");
    let models = out.join("models");
    let export = out.join("export");
    let report = out.join("report");
    for d in [&data, &models, &export, &report] {
        std::fs::create_dir_all(d).map_err(PipelineError::io(d))?;
    }

    // Self-collision boundaries, one per arm pair: one sampling stage writes every
    // pair's dataset (a directory per pair when there are several).
    let pairs: Vec<PairNames> = (0..setup.pairs.len())
        .map(|k| PairNames::new(&setup, k))
        .collect();
    let sca = data.join(format!("sca-{}deg", plan.step));
    let mut sample = SampleScaJob::new(&setup_path, &sca);
    sample.step_deg = Some(plan.step);
    sample.max_per_label = plan.max_per_label;
    sample.seed = seed(1);
    sample.truth = plan.truth;
    sample.package_paths = options.package_paths.clone();
    sample.force = true;
    r.stage("sca-dataset", Job::SampleSca(sample))?;
    let mut grid_halves = Vec::new();
    for p in &pairs {
        let [train_half, test_half] =
            r.split_pair(p, &sca, "sca-split", plan.test_fraction, seed(2))?;
        let train = r.subsample(
            &p.stage("sca-train"),
            &train_half,
            plan.train_points,
            seed(3),
        )?;
        let test = r.subsample(&p.stage("sca-test"), &test_half, plan.test_points, seed(4))?;
        grid_halves.push([train, test]);
    }
    // Off-grid pairs: random configurations within the grid's joint spans.
    let mut random_halves: Vec<Option<[PathBuf; 2]>> = vec![None; pairs.len()];
    if plan.random_pairs > 0 {
        let rnd = data.join("sca-random");
        let mut sample = SampleScaJob::new(&setup_path, &rnd);
        sample.random = Some(plan.random_pairs);
        sample.seed = seed(9);
        sample.truth = plan.truth;
        sample.package_paths = options.package_paths.clone();
        sample.force = true;
        r.stage("sca-random", Job::SampleSca(sample))?;
        for (p, halves) in pairs.iter().zip(&mut random_halves) {
            let [rnd_train, rnd_test] =
                r.split_pair(p, &rnd, "sca-random-split", plan.test_fraction, seed(10))?;
            let rnd_train = r.subsample(
                &p.stage("sca-random-train"),
                &rnd_train,
                plan.random_train_points,
                seed(11),
            )?;
            *halves = Some([rnd_train, rnd_test]);
        }
    }
    let mut pair_outputs = Vec::new();
    for ((p, [train, test]), random) in pairs.iter().zip(&grid_halves).zip(&random_halves) {
        let boundary = models.join(format!("boundary{}.tndm", p.suffix));
        let mut training = vec![train.clone()];
        training.extend(random.as_ref().map(|[t, _]| t.clone()));
        let mut train_job = TrainBoundaryJob::new(training.clone(), &boundary);
        train_job.kmax = plan.kmax;
        // The cell's own C and sigma when its setup gives them (`[boundary]`), else the
        // published values of the paper's cell.
        if let Some(b) = setup.boundary {
            (train_job.c, train_job.sigma) = (b.c, b.sigma);
        }
        train_job.gamma_offset = plan.gamma_offset;
        train_job.seed = seed(5);
        train_job.force = true;
        train_job.reuse_fit = reusable(format!("boundary{}.tndm", p.suffix));
        r.stage(&p.stage("boundary"), Job::TrainBoundary(train_job))?;
        let boundary_eval = |data: &Path, section: &str| {
            let mut job = EvaluateJob::new(&boundary, data).with_section(&report, section);
            job.boundary.max_fpr = Some(plan.max_fpr);
            job.boundary.min_tpr = Some(plan.min_tpr);
            job.force = true;
            Job::Evaluate(job)
        };
        r.stage(
            &p.stage("boundary-eval"),
            boundary_eval(test, &p.stage("boundary")),
        )?;
        if let Some([_, rnd_test]) = random {
            r.stage(
                &p.stage("boundary-offgrid-eval"),
                boundary_eval(rnd_test, &p.stage("boundary-offgrid")),
            )?;
        }
        pair_outputs.push(PairOutputs {
            pair: p.name.clone(),
            sca_dataset: p.dataset_and_prefix(&sca).0,
            train: training,
            test: test.clone(),
            offgrid_test: random.as_ref().map(|[_, t]| t.clone()),
            boundary,
            svmgrad: export.join(format!("boundary{}-svmgrad.txt", p.suffix)),
        });
    }
    // The closed loop moves every arm at once, one Gamma row per pair.
    if plan.verifies() {
        let boundaries = pair_outputs.iter().map(|o| o.boundary.clone()).collect();
        let mut job =
            VerifyJob::new(&setup_path, boundaries, plan.scenarios).with_section(&report, "verify");
        job.seed = seed(12);
        job.max_failures = plan.max_failures;
        job.barrier = plan.barrier;
        job.fig14 = plan.fig14;
        job.targets = plan.verify_targets.clone();
        job.truth = plan.truth;
        job.package_paths = options.package_paths.clone();
        job.force = true;
        r.stage("verify", Job::Verify(job))?;
    }
    for (k, (p, o)) in pairs.iter().zip(&pair_outputs).enumerate() {
        let mut job = ExportJob::new(&o.boundary, ExportFormat::Svmgrad, &o.svmgrad);
        (job.setup, job.pair) = (Some(setup_path.clone()), Some(k));
        job.force = true;
        r.stage(&p.stage("boundary-export"), Job::Export(job))?;
    }

    // Reachable workspace, one GMM per arm.
    let mut workspace_models: Vec<PathBuf> = Vec::new();
    let draws = RandomDraws {
        count: plan.workspace_heldout_points,
        seed: seed(13),
    };
    for (name, arm) in arms.iter().zip(&setup.arms) {
        let values = if moving_joints(arm, 0.0) <= 4 {
            plan.workspace_values_few_joints
        } else {
            plan.workspace_values
        };
        let ws = data.join(format!("workspace-{name}"));
        let heldout = data.join(format!("workspace-{name}-heldout"));
        for (stage, dir, random) in [("dataset", &ws, None), ("heldout", &heldout, Some(draws))] {
            let mut job = SampleWorkspaceJob::new(&setup_path, name, dir);
            job.values_per_joint = values;
            job.random = random;
            job.force = true;
            r.stage(
                &format!("workspace-{name}-{stage}"),
                Job::SampleWorkspace(job),
            )?;
        }
        let model = models.join(format!("workspace-{name}.tndm"));
        let mut fit = TrainWorkspaceJob::new(&ws, &model);
        fit.k = plan.gmm_k.clone();
        fit.restarts = plan.gmm_restarts;
        fit.seed = seed(6);
        fit.force = true;
        // The --from-models fit, else (identical arms on identical grids have
        // bit-identical base-frame points) the first arm's: the job checks the points and
        // parameters.
        fit.reuse_fit = reusable(format!("workspace-{name}.tndm"))
            .or_else(|| workspace_models.first().cloned());
        r.stage(&format!("workspace-{name}-gmm"), Job::TrainWorkspace(fit))?;
        let mut eval =
            EvaluateJob::new(&model, &heldout).with_section(&report, &format!("workspace-{name}"));
        eval.workspace.seed = Some(seed(8));
        eval.workspace.min_reachable_above = plan.min_reachable_above;
        eval.force = true;
        r.stage(&format!("workspace-{name}-eval"), Job::Evaluate(eval))?;
        let mut job = ExportJob::new(
            &model,
            ExportFormat::MultiarmDs,
            export.join(format!("workspace-{name}")),
        );
        job.force = true;
        r.stage(&format!("workspace-{name}-export"), Job::Export(job))?;
        workspace_models.push(model);
    }

    // The demonstration DS.
    let ds = models.join("ds.tndm");
    if let Some(demos) = &demos {
        let mut fit = FitDsJob::new(demos, &ds);
        fit.seed = seed(7);
        fit.force = true;
        r.stage("ds", Job::FitDs(fit))?;
        let mut eval = EvaluateJob::new(&ds, demos).with_section(&report, "ds");
        eval.force = true;
        r.stage("ds-eval", Job::Evaluate(eval))?;
        for (stage, format, path) in [
            ("ds-export", ExportFormat::MultiarmDs, export.join("ds")),
            (
                "ds-export-yaml",
                ExportFormat::LpvdsYaml,
                export.join("ds.yml"),
            ),
        ] {
            let mut job = ExportJob::new(&ds, format, path);
            job.force = true;
            r.stage(stage, Job::Export(job))?;
        }
    }

    // One report of everything the run trained.
    let records = std::mem::take(&mut r.records);
    let sections = plan.section_names(&arms, &pair_suffixes(&setup));
    let report_md = out.join("report.md");
    let passed = records.iter().all(|s| !s.gate_failed);
    let text = assemble_report(&setup, &plan, &records, &sections, &report, &out, passed)?;
    write_file_atomic(&report_md, text.as_bytes(), true)?;
    let failed_gates: Vec<String> = records
        .iter()
        .filter(|s| s.gate_failed)
        .map(|s| s.name.clone())
        .collect();
    Ok(RunOutcome {
        setup_name: setup.name.clone(),
        setup_file: setup_path,
        grid,
        plan,
        stages: records,
        passed,
        failed_gates,
        outputs: RunOutputs {
            pairs: pair_outputs,
            workspace_models,
            ds_model: demos.is_some().then_some(ds),
            export,
            report: report_md,
        },
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The run's report: a verdict, the stages, then each evaluation's own section with
/// its plots linked (paths relative to the report). It is stitched from the files the
/// stamped evaluation stages wrote, not rebuilt from in-memory sections, so a resumed
/// run reports stages it skipped without redoing them.
fn assemble_report(
    setup: &Setup,
    plan: &RunPlan,
    records: &[StageRecord],
    sections: &[String],
    report_dir: &Path,
    out: &Path,
    passed: bool,
) -> Result<String, PipelineError> {
    use std::fmt::Write as _;
    let mut t = String::new();
    let failed: Vec<&str> = records
        .iter()
        .filter(|s| s.gate_failed)
        .map(|s| s.name.as_str())
        .collect();
    let verdict = if passed {
        "**PASS**: every gate passed".to_string()
    } else {
        format!("**FAIL**: gates failed in {}", failed.join(", "))
    };
    // Writing to a String cannot fail.
    let _ = writeln!(t, "# tandem run: {}\n\n{verdict}\n", setup.name);
    let hints = gate_hints(&failed);
    if !hints.is_empty() {
        let _ = writeln!(t, "What to try:\n");
        for h in hints {
            let _ = writeln!(t, "- {h}");
        }
        let _ = writeln!(t);
    }
    let _ = writeln!(
        t,
        "SCA grid {} deg and {} random off-grid pairs drawn, boundary k_max {}, gates \
         FPR <= {} and TPR >= {}; closed loop: {} random scenarios{}{}{}, at most {} \
         failing; workspace grid {} values per joint ({} where at most four joints move \
         the end effector), {} random held-out configurations, K in {}.\n",
        plan.step,
        plan.random_pairs,
        plan.kmax,
        plan.max_fpr,
        plan.min_tpr,
        plan.scenarios,
        if plan.fig14 { " + Fig. 14" } else { "" },
        plan.verify_targets
            .as_ref()
            .map(|t| format!(" + those of `{}`", t.display()))
            .unwrap_or_default(),
        // Named only when it is not the paper's.
        if !plan.barrier_is_papers() {
            format!(
                " with barrier {} (Gamma held at {})",
                plan.barrier,
                plan.barrier + 1.0
            )
        } else {
            String::new()
        },
        plan.max_failures,
        plan.workspace_values,
        plan.workspace_values_few_joints,
        plan.workspace_heldout_points,
        plan.gmm_k
    );
    let truth = match plan.truth {
        Truth::Spheres => "the spheres (the setup's `[labels]` rule on sphere distances)",
        Truth::Mesh => {
            "the arms' collision geometry (mesh truth: exact distances between the URDF \
             collision pieces, the setup's `mesh_band` and `safety_distance`)"
        }
    };
    let _ = writeln!(
        t,
        "Truth of every figure: every SCA label (training, FPR and TPR) and every \
         closed-loop failure comes from {truth}.\n"
    );
    let _ = writeln!(
        t,
        "## Stages\n\n| stage | status | seconds (last run) | command |\n|---|---|---|---|"
    );
    for s in records {
        let status = match (s.skipped, s.gate_failed) {
            (_, true) => "gate failed",
            (true, false) => "current",
            (false, false) => "ran",
        };
        let status = match &s.fit {
            Some(fit) => format!("{status}; {fit}"),
            None => status.to_string(),
        };
        let _ = writeln!(
            t,
            "| {} | {status} | {:.1} | `{}` |",
            s.name, s.seconds, s.command
        );
    }
    let _ = writeln!(t, "\n## Evaluations");
    for name in sections {
        let [md, _js, plots] = super::eval::section_files(report_dir, name);
        let body = std::fs::read_to_string(&md).map_err(PipelineError::io(&md))?;
        let _ = writeln!(t);
        // Evaluations write their section at heading level 3, under the `##` above.
        // Images are linked below, relative to the report; a section's own links
        // (`verify sca` writes them) are relative to where it was run.
        let kept: Vec<&str> = body.lines().filter(|l| !l.starts_with("![")).collect();
        let text = kept.join("\n");
        let mut blank = false;
        for line in text.trim_end().lines() {
            // One blank line where the removed links left several.
            if line.trim().is_empty() && blank {
                continue;
            }
            blank = line.trim().is_empty();
            t.push_str(line);
            t.push('\n');
        }
        let mut svgs: Vec<PathBuf> = std::fs::read_dir(&plots)
            .map_err(PipelineError::io(&plots))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "svg"))
            .collect();
        svgs.sort();
        if !svgs.is_empty() {
            let _ = writeln!(t);
        }
        for svg in svgs {
            let rel = svg.strip_prefix(out).unwrap_or(&svg);
            let stem = svg
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let _ = writeln!(t, "![{name}: {stem}]({})", rel.display());
        }
    }
    Ok(t)
}

/// What to try when the named stages failed their gates, in the order a user would.
pub fn gate_hints(failed: &[&str]) -> Vec<&'static str> {
    let mut hints = Vec::new();
    if failed.iter().any(|f| f.starts_with("boundary")) {
        hints.extend([
            "a boundary with more basis vectors (`--kmax`, e.g. 2x) and more training pairs \
             (`--random-train-points`, `--train-points`)",
            "C and sigma chosen for this cell: `tandem train svm TRAIN --cv 5 --c-grid 1:10000:9 \
             --sigma-grid 0.2:2:7 --select fpr-at-tpr:0.95` on the run's training set, then \
             rerun the eval stages with that model (the published C = 223, sigma = 0.733 \
             were chosen for the default cell)",
            "a smaller safety offset (`--gamma-offset 0.5`) if TPR is the failing gate; it \
             trades TPR for FPR",
        ]);
    }
    if failed.contains(&"verify") {
        hints.push(
            "the failing scenarios' traces in report/verify-plots: a boundary with lower \
             off-grid FPR (above), or `--no-fig14` when the cell is not the default placement",
        );
        hints.push(
            "a larger controller barrier for the same boundary (`--barrier 2` or 3; on the \
             dual Panda under mesh truth it took the default boundary from 5 to 1 to 0 \
             contacts in 1,001 runs at one seed, 2 at another), or a margin in the labels: \
             spheres grown by `tandem robot spheres --pad 0.02` took it to 0 in 2,002",
        );
    }
    if failed.iter().any(|f| f.starts_with("workspace")) {
        hints.push("a denser workspace grid (`--workspace-values`) or a wider `--gmm-k` range");
    }
    if failed.iter().any(|f| f.starts_with("ds")) {
        hints.push("the cell's own demonstrations (`--demos DIR`), or `--no-ds` until they exist");
    }
    hints
}
