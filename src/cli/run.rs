//! `tandem run`: the main job. From one setup it samples the SCA dataset on the grid
//! and at random off-grid configurations, splits both, trains the CPSP boundary on the
//! two training halves, evaluates it on both test halves against gates, verifies it in
//! closed loop (`verify sca`), samples and fits one workspace GMM per arm, fits the
//! demonstration DS, exports every runtime file and writes one report
//! (`<out>/report.md`, SVGs under `<out>/report/`).
//!
//! Why off-grid pairs: the reference grid has two values of q5 and three of q6, while
//! the controller moves every joint continuously. A boundary trained on grid pairs alone
//! called 1.5% of off-grid collided pairs free and let spheres overlap in 4 of 201
//! closed-loop scenarios; with half its budget spent on off-grid pairs it called 0.25%
//! free and kept every scenario apart (BENCHMARKS.md, "Closed-loop verification").
//!
//! Every stage is a `tandem` subcommand run on the run's own output directory, and the
//! run prints that command, so any stage can be repeated or tuned by hand. A stage is
//! skipped when its stamp (`<out>/.stamps/<stage>`) holds the digest of its command line
//! and of its inputs' contents and its outputs exist: a re-run after an interruption, or
//! after changing one input, redoes only what depends on the change. A dataset directory
//! is identified by its `meta.json` (what made it: setup text and hash, grid, rule,
//! seeds, counts) and its files' sizes, so a 1 GB dataset is not hashed byte by byte;
//! model files and demonstrations are hashed whole.
//!
//! A failed gate does not stop the run: every stage still runs, the report says which
//! gate failed, and the run exits 1 at the end (so CI sees it, and the user sees why).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use tandem::dataset::write_file_atomic;
use tandem::kinematics::setup::DEFAULT_SETUP_NAME;
use tandem::kinematics::Setup;
use tandem::sca::grid_summary;

use super::{invoke, GlobalArgs, Outcome};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Setup description (default: kinematics/dual-iiwa.toml if present, else the copy
    /// embedded in tandem).
    #[arg(long)]
    setup: Option<PathBuf>,
    /// Output directory of the run.
    #[arg(long, default_value = "tandem-run")]
    out: PathBuf,
    /// Coarse grids and small budgets: the whole run in under a minute (40 deg grid,
    /// 6,000 pairs per label, 12,000 off-grid pairs, 1000 basis vectors, 50 closed-loop
    /// scenarios, K = 1..6).
    #[arg(long)]
    quick: bool,
    /// Grid step of the SCA dataset (degrees; default 30, quick 40).
    #[arg(long, value_name = "DEG")]
    step: Option<f64>,
    /// Keep at most N pairs per label while sampling (default: all; quick 6000).
    #[arg(long, value_name = "N")]
    max_per_label: Option<u64>,
    /// Train the boundary on a stratified subsample of N pairs of the grid's training
    /// half (default: the whole half, about 40,200 distinct rows at 30 deg).
    #[arg(long, value_name = "N")]
    train_points: Option<u64>,
    /// Evaluate on a stratified subsample of N pairs of the test half (default: the
    /// whole half, which shares no feature vector with the training half).
    #[arg(long, value_name = "N")]
    test_points: Option<u64>,
    /// Random off-grid configuration pairs drawn for the boundary (`sample sca --random`;
    /// default 120,000,000, about 330,000 labelled; quick 10,000,000; 0: grid only).
    #[arg(long, value_name = "N")]
    random_pairs: Option<u64>,
    /// Train the boundary on a stratified subsample of N pairs of the off-grid training
    /// half as well (default 150,000; quick 12,000).
    #[arg(long, value_name = "N")]
    random_train_points: Option<u64>,
    /// Basis budget of the boundary (default 3000, the paper's; quick 1000).
    #[arg(long, value_name = "K")]
    kmax: Option<usize>,
    /// Safety offset subtracted from the boundary's Gamma (`train svm --gamma-offset`;
    /// default 1: pairs are called free one SVM margin above the decision surface, and
    /// the paper's controller holds the learned Gamma at 3).
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    gamma_offset: Option<f64>,
    /// Gate: largest test FPR of the boundary (default 0.03; quick 0.06).
    #[arg(long, value_name = "X")]
    max_fpr: Option<f64>,
    /// Gate: smallest test TPR of the boundary (default 0.95; quick 0.90).
    #[arg(long, value_name = "Y")]
    min_tpr: Option<f64>,
    /// Closed-loop verification: random colliding scenarios on top of Fig. 14 (default
    /// 200; quick 50; 0: no verification stage).
    #[arg(long, value_name = "N")]
    scenarios: Option<usize>,
    /// Gate: scenarios in which spheres may overlap (default 0; quick 5, a small model).
    #[arg(long, value_name = "N")]
    max_failures: Option<usize>,
    /// Leave the paper's Fig. 14 case out of the closed loop: its start and targets are
    /// those of the default placement and mean nothing on another cell.
    #[arg(long)]
    no_fig14: bool,
    /// Workspace grid: values per joint (default 9, the reference's; quick 6).
    #[arg(long, value_name = "N")]
    workspace_values: Option<usize>,
    /// Gate: share of held-out reachable points above each workspace threshold
    /// (default: `tandem eval`'s 0.98; quick 0.96).
    #[arg(long, value_name = "F")]
    min_reachable_above: Option<f64>,
    /// Component counts tried for each workspace GMM (default 1..20; quick 1..6).
    #[arg(long, value_name = "LO..HI")]
    gmm_k: Option<String>,
    /// Demonstrations for the DS stage (default: datasets/demos/synthetic-2d if present,
    /// else the copy embedded in tandem).
    #[arg(long, value_name = "DIR")]
    demos: Option<PathBuf>,
    /// Skip the demonstration DS (its fit, evaluation and exports): for a cell whose
    /// own demonstrations are not recorded yet.
    #[arg(long, conflicts_with = "demos")]
    no_ds: bool,
    /// Seed of every random choice of the run (each stage derives its own).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Redo every stage, even those that are current.
    #[arg(long)]
    force: bool,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

/// What the run makes, after `--quick` and the overrides are applied.
#[derive(Debug, Clone, serde::Serialize)]
struct Plan {
    step: f64,
    max_per_label: Option<u64>,
    test_fraction: f64,
    train_points: Option<u64>,
    test_points: Option<u64>,
    random_pairs: u64,
    random_train_points: Option<u64>,
    kmax: usize,
    gamma_offset: f64,
    max_fpr: f64,
    min_tpr: f64,
    scenarios: usize,
    max_failures: usize,
    fig14: bool,
    workspace_values: usize,
    /// Values per joint of the held-out workspace grid: a different grid, so its points
    /// are not the training points.
    workspace_heldout_values: usize,
    gmm_k: String,
    gmm_restarts: usize,
    /// Workspace gate: share of held-out reachable points above the threshold (None:
    /// `tandem eval`'s default, 0.98, meant for the reference's 9-value grid).
    min_reachable_above: Option<f64>,
}

impl Plan {
    fn from_args(a: &RunArgs) -> Self {
        let q = a.quick;
        let workspace_values = a.workspace_values.unwrap_or(if q { 6 } else { 9 });
        Plan {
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
            fig14: !a.no_fig14,
            workspace_values,
            workspace_heldout_values: workspace_values - 1,
            gmm_k: a
                .gmm_k
                .clone()
                .unwrap_or_else(|| if q { "1..6" } else { "1..20" }.to_string()),
            gmm_restarts: if q { 2 } else { 5 },
            // A 6-value grid leaves wide gaps between its nodes: about 97.5% of a
            // held-out grid's points lie above delta (measured), not 98%.
            min_reachable_above: a.min_reachable_above.or(q.then_some(0.96)),
        }
    }

    fn check(&self) -> Result<()> {
        if !(self.step.is_finite() && self.step > 0.0) {
            anyhow::bail!("--step: expected a positive angle in degrees");
        }
        if !self.gamma_offset.is_finite() {
            anyhow::bail!("--gamma-offset: expected a finite number");
        }
        if self.workspace_values < 3 {
            anyhow::bail!("--workspace-values: expected at least 3");
        }
        for (flag, v) in [("--max-fpr", self.max_fpr), ("--min-tpr", self.min_tpr)] {
            if !(0.0..=1.0).contains(&v) {
                anyhow::bail!("{flag}: expected a fraction in [0, 1], got {v}");
            }
        }
        super::train::parse_k_range(&self.gmm_k).context("--gmm-k")?;
        Ok(())
    }
}

/// One stage as it ended.
#[derive(Debug, serde::Serialize)]
struct StageRecord {
    name: String,
    command: String,
    skipped: bool,
    /// How long the stage took (when skipped: when it last ran).
    seconds: f64,
    gate_failed: bool,
}

/// A command line of `to_string`-able parts.
macro_rules! argv {
    ($($x:expr),* $(,)?) => { vec![$($x.to_string()),*] };
}

/// Runs stages, skipping those whose stamp is current.
struct Runner<'a> {
    out: PathBuf,
    force: bool,
    quiet: bool,
    global: &'a GlobalArgs,
    total: usize,
    records: Vec<StageRecord>,
}

impl Runner<'_> {
    fn stamp_path(&self, name: &str) -> PathBuf {
        self.out.join(".stamps").join(name)
    }

    /// Runs `tandem <argv>` as stage `name` unless it is current. `inputs` are the
    /// files and directories it reads; `outputs` what it writes.
    fn stage(
        &mut self,
        name: &str,
        argv: Vec<String>,
        inputs: &[&Path],
        outputs: &[&Path],
    ) -> Result<()> {
        let command = format!("tandem {}", argv.join(" "));
        let key = stage_key(&argv, inputs)?;
        let stamp = self.stamp_path(name);
        let index = self.records.len() + 1;
        let previous = std::fs::read_to_string(&stamp).ok();
        let current = previous.as_deref().and_then(|s| s.strip_prefix(&key));
        if let (false, Some(rest), true) = (self.force, current, outputs.iter().all(|p| p.exists()))
        {
            let mut fields = rest.split_whitespace();
            let gate_failed = fields.next() == Some("gate-failed");
            let seconds = fields.next().and_then(|t| t.parse().ok()).unwrap_or(0.0);
            if !self.quiet {
                outln!("[{index}/{}] {name}: current, skipped", self.total);
            }
            self.records.push(StageRecord {
                name: name.into(),
                command,
                skipped: true,
                seconds,
                gate_failed,
            });
            return Ok(());
        }
        if !self.quiet {
            outln!("\n[{index}/{}] {name}: {command}", self.total);
        }
        // No stamp while the stage runs: an interrupted stage is redone.
        match std::fs::remove_file(&stamp) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("{}", stamp.display())),
        }
        let t = Instant::now();
        let outcome = invoke(&argv, self.global).with_context(|| format!("stage {name}"))?;
        let gate_failed = matches!(outcome, Outcome::GateFailed);
        let status = if gate_failed { "gate-failed" } else { "ok" };
        let seconds = t.elapsed().as_secs_f64();
        write_text(&stamp, &format!("{key} {status} {seconds:.3}\n"))?;
        self.records.push(StageRecord {
            name: name.into(),
            command,
            skipped: false,
            seconds,
            gate_failed,
        });
        Ok(())
    }

    /// `tandem eval MODEL DATA [options]` as stage `name`, writing its markdown, JSON and
    /// plots as report section `section` (see [`section_files`]).
    fn eval(
        &mut self,
        name: &str,
        section: &str,
        model: &Path,
        data: &Path,
        options: Vec<String>,
    ) -> Result<()> {
        let mut a = argv!["eval", s(model), s(data)];
        a.extend(options);
        self.section_stage(name, section, a, &[model, data])
    }

    /// A stage whose command writes report section `section` (`--markdown`, `--json`,
    /// `--plots`, as `tandem eval` and `tandem verify sca` do): those flags are appended
    /// to `argv` and the three paths are its outputs.
    fn section_stage(
        &mut self,
        name: &str,
        section: &str,
        mut argv: Vec<String>,
        inputs: &[&Path],
    ) -> Result<()> {
        let [md, js, plots] = section_files(&self.out.join("report"), section);
        argv.extend(argv![
            "--markdown",
            s(&md),
            "--json",
            s(&js),
            "--plots",
            s(&plots),
            "--force"
        ]);
        self.stage(name, argv, inputs, &[&md, &js, &plots])
    }

    /// Records a stage the plan did not need.
    fn not_needed(&mut self, name: &str, why: &str) -> Result<()> {
        if !self.quiet {
            outln!("[{}/{}] {name}: {why}", self.records.len() + 1, self.total);
        }
        self.records.push(StageRecord {
            name: name.into(),
            command: String::new(),
            skipped: true,
            seconds: 0.0,
            gate_failed: false,
        });
        Ok(())
    }
}

/// The files of report section `name`: its markdown, its JSON metrics, its plot directory.
fn section_files(report: &Path, name: &str) -> [PathBuf; 3] {
    [
        report.join(format!("{name}.md")),
        report.join(format!("{name}.json")),
        report.join(name),
    ]
}

/// Digest of a stage: the tool version, its command line and its inputs' contents.
/// Bumped when a stage's command writes something else than before for the same command
/// line, so that stamps of the earlier tandem are not current (2: `sample sca` writes one
/// row per distinct feature vector, and splits group rows by their features).
const STAGE_OUTPUTS_VERSION: &str = "2";

fn stage_key(argv: &[String], inputs: &[&Path]) -> Result<String> {
    let mut h = Sha256::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update(STAGE_OUTPUTS_VERSION.as_bytes());
    for a in argv {
        h.update(b"\0");
        h.update(a.as_bytes());
    }
    for p in inputs {
        h.update(b"\x01");
        digest_path(&mut h, p)?;
    }
    Ok(hex(&h.finalize()))
}

fn digest_path(h: &mut Sha256, path: &Path) -> Result<()> {
    let meta = std::fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    if meta.is_file() {
        h.update(std::fs::read(path).with_context(|| format!("{}", path.display()))?);
        return Ok(());
    }
    let mut entries: Vec<_> = std::fs::read_dir(path)
        .with_context(|| format!("{}", path.display()))?
        .collect::<std::io::Result<_>>()
        .with_context(|| format!("{}", path.display()))?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let p = e.path();
        let name = e.file_name();
        h.update(name.as_encoded_bytes());
        let m = e.metadata().with_context(|| format!("{}", p.display()))?;
        let small_text = matches!(
            p.extension().and_then(|x| x.to_str()),
            Some("json" | "csv" | "txt" | "toml")
        );
        if m.is_dir() {
            digest_path(h, &p)?;
        } else if small_text {
            h.update(std::fs::read(&p).with_context(|| format!("{}", p.display()))?);
        } else {
            h.update(m.len().to_le_bytes());
        }
    }
    Ok(())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    Ok(write_file_atomic(path, text.as_bytes(), true)?)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

pub fn run(args: RunArgs, global: &GlobalArgs) -> Result<Outcome> {
    let plan = Plan::from_args(&args);
    plan.check()?;
    let quiet = global.quiet || args.json;
    let out = args.out.clone();
    // A given setup is read before anything is created, so a typo leaves nothing behind.
    if let Some(p) = &args.setup {
        Setup::from_file(p)?;
    }
    check_run_dir(&out)?;
    // The stamps directory first: it marks the directory as a run's, to resume.
    tandem::dataset::output::create_dir_all(&out.join(".stamps"))?;

    let setup_path = resolve_setup(&args, &out)?;
    let setup = Setup::from_file(&setup_path)?;
    let summary = grid_summary(&setup, Some(plan.step.to_radians())).context("grid")?;
    super::setup::print_summary(&setup, &summary, false, quiet)?;
    let demos = if args.no_ds {
        None
    } else {
        Some(resolve_demos(&args, &out)?)
    };
    let arms: Vec<String> = setup.arms.iter().map(|a| a.arm.name.clone()).collect();

    let sub_global = GlobalArgs {
        quiet,
        threads: global.threads,
    };
    let mut r = Runner {
        out: out.clone(),
        force: args.force,
        quiet,
        global: &sub_global,
        total: 5
            + usize::from(plan.train_points.is_some())
            + usize::from(plan.test_points.is_some())
            + if plan.random_pairs > 0 {
                3 + usize::from(plan.random_train_points.is_some())
            } else {
                0
            }
            + usize::from(plan.scenarios > 0)
            + 5 * arms.len()
            + if demos.is_some() { 4 } else { 0 },
        records: Vec::new(),
    };
    let started = Instant::now();
    let seed = |k: u64| args.seed.wrapping_mul(1000).wrapping_add(k).to_string();
    let data = out.join("datasets");
    let models = out.join("models");
    let export = out.join("export");
    let report = out.join("report");
    for d in [&data, &models, &export, &report] {
        std::fs::create_dir_all(d).with_context(|| format!("{}", d.display()))?;
    }

    // Self-collision boundary.
    let sca = data.join(format!("sca-{}deg", plan.step));
    let mut a = argv![
        "sample",
        "sca",
        s(&setup_path),
        "--step",
        plan.step,
        "--seed",
        seed(1),
        "-o",
        s(&sca),
        "--force"
    ];
    if let Some(n) = plan.max_per_label {
        a.extend(argv!["--max-per-label", n]);
    }
    r.stage("sca-dataset", a, &[&setup_path], &[&sca])?;
    let train_half = PathBuf::from(format!("{}-train", sca.display()));
    let test_half = PathBuf::from(format!("{}-test", sca.display()));
    r.stage(
        "sca-split",
        argv![
            "dataset",
            "split",
            s(&sca),
            "--test-fraction",
            plan.test_fraction,
            "--seed",
            seed(2),
            "-o",
            s(&sca),
            "--force"
        ],
        &[&sca],
        &[&train_half, &test_half],
    )?;
    let train = subsample(&mut r, "sca-train", &train_half, plan.train_points, seed(3))?;
    let test = subsample(&mut r, "sca-test", &test_half, plan.test_points, seed(4))?;
    // Off-grid pairs: random configurations within the grid's joint spans.
    let random = (plan.random_pairs > 0)
        .then(|| -> Result<[PathBuf; 2]> {
            let rnd = data.join("sca-random");
            r.stage(
                "sca-random",
                argv![
                    "sample",
                    "sca",
                    s(&setup_path),
                    "--random",
                    plan.random_pairs,
                    "--seed",
                    seed(9),
                    "-o",
                    s(&rnd),
                    "--force"
                ],
                &[&setup_path],
                &[&rnd],
            )?;
            let [rnd_train, rnd_test] = [
                PathBuf::from(format!("{}-train", rnd.display())),
                PathBuf::from(format!("{}-test", rnd.display())),
            ];
            r.stage(
                "sca-random-split",
                argv![
                    "dataset",
                    "split",
                    s(&rnd),
                    "--test-fraction",
                    plan.test_fraction,
                    "--seed",
                    seed(10),
                    "-o",
                    s(&rnd),
                    "--force"
                ],
                &[&rnd],
                &[&rnd_train, &rnd_test],
            )?;
            let rnd_train = subsample(
                &mut r,
                "sca-random-train",
                &rnd_train,
                plan.random_train_points,
                seed(11),
            )?;
            Ok([rnd_train, rnd_test])
        })
        .transpose()?;
    let boundary = models.join("boundary.tndm");
    let mut training = vec![train.clone()];
    training.extend(random.as_ref().map(|[t, _]| t.clone()));
    let mut a = argv!["train", "svm"];
    a.extend(training.iter().map(|p| s(p)));
    a.extend(argv![
        "--kmax",
        plan.kmax,
        "--gamma-offset",
        plan.gamma_offset,
        "--seed",
        seed(5),
        "-o",
        s(&boundary),
        "--force"
    ]);
    let inputs: Vec<&Path> = training.iter().map(PathBuf::as_path).collect();
    r.stage("boundary", a, &inputs, &[&boundary])?;
    let gates = argv!["--max-fpr", plan.max_fpr, "--min-tpr", plan.min_tpr];
    r.eval("boundary-eval", "boundary", &boundary, &test, gates.clone())?;
    if let Some([_, rnd_test]) = &random {
        r.eval(
            "boundary-offgrid-eval",
            "boundary-offgrid",
            &boundary,
            rnd_test,
            gates,
        )?;
    }
    if plan.scenarios > 0 {
        let mut a = argv![
            "verify",
            "sca",
            s(&setup_path),
            s(&boundary),
            "--scenarios",
            plan.scenarios,
            "--seed",
            seed(12),
            "--max-failures",
            plan.max_failures
        ];
        if !plan.fig14 {
            a.push("--no-fig14".into());
        }
        r.section_stage("verify", "verify", a, &[&setup_path, &boundary])?;
    }
    let svmgrad = export.join("boundary-svmgrad.txt");
    r.stage(
        "boundary-export",
        argv![
            "export",
            s(&boundary),
            "--format",
            "svmgrad",
            "-o",
            s(&svmgrad),
            "--force"
        ],
        &[&boundary],
        &[&svmgrad],
    )?;

    // Reachable workspace, one GMM per arm.
    let mut workspace_models: Vec<PathBuf> = Vec::new();
    for name in &arms {
        let ws = data.join(format!("workspace-{name}"));
        let heldout = data.join(format!("workspace-{name}-heldout"));
        for (stage, dir, values) in [
            ("dataset", &ws, plan.workspace_values),
            ("heldout", &heldout, plan.workspace_heldout_values),
        ] {
            r.stage(
                &format!("workspace-{name}-{stage}"),
                argv![
                    "sample",
                    "workspace",
                    s(&setup_path),
                    "--arm",
                    name,
                    "--values-per-joint",
                    values,
                    "-o",
                    s(dir),
                    "--force"
                ],
                &[&setup_path],
                &[dir],
            )?;
        }
        let model = models.join(format!("workspace-{name}.tndm"));
        let mut fit = argv![
            "train",
            "gmm",
            s(&ws),
            "--k",
            plan.gmm_k,
            "--restarts",
            plan.gmm_restarts,
            "--seed",
            seed(6),
            "-o",
            s(&model),
            "--force"
        ];
        let mut inputs = vec![ws.as_path()];
        // Identical arms on identical grids have bit-identical base-frame points: the
        // first arm's fit serves (train gmm checks the points and parameters).
        if let Some(first) = workspace_models.first() {
            fit.extend(argv!["--reuse-fit", s(first)]);
            inputs.push(first.as_path());
        }
        r.stage(&format!("workspace-{name}-gmm"), fit, &inputs, &[&model])?;
        let mut gates = argv!["--seed", seed(8)];
        if let Some(g) = plan.min_reachable_above {
            gates.extend(argv!["--min-reachable-above", g]);
        }
        r.eval(
            &format!("workspace-{name}-eval"),
            &format!("workspace-{name}"),
            &model,
            &heldout,
            gates,
        )?;
        let dir = export.join(format!("workspace-{name}"));
        r.stage(
            &format!("workspace-{name}-export"),
            argv![
                "export",
                s(&model),
                "--format",
                "multiarm-ds",
                "-o",
                s(&dir),
                "--force"
            ],
            &[&model],
            &[&dir],
        )?;
        workspace_models.push(model);
    }

    // The demonstration DS.
    let ds = models.join("ds.tndm");
    if let Some(demos) = &demos {
        r.stage(
            "ds",
            argv![
                "fit",
                "lpvds",
                s(demos),
                "--seed",
                seed(7),
                "-o",
                s(&ds),
                "--force"
            ],
            &[demos],
            &[&ds],
        )?;
        r.eval("ds-eval", "ds", &ds, demos, Vec::new())?;
        let ds_dir = export.join("ds");
        let ds_yaml = export.join("ds.yml");
        r.stage(
            "ds-export",
            argv![
                "export",
                s(&ds),
                "--format",
                "multiarm-ds",
                "-o",
                s(&ds_dir),
                "--force"
            ],
            &[&ds],
            &[&ds_dir],
        )?;
        r.stage(
            "ds-export-yaml",
            argv![
                "export",
                s(&ds),
                "--format",
                "lpvds-yaml",
                "-o",
                s(&ds_yaml),
                "--force"
            ],
            &[&ds],
            &[&ds_yaml],
        )?;
    }

    // One report of everything the run trained.
    let names: Vec<String> = std::iter::once("boundary".to_string())
        .chain(random.is_some().then(|| "boundary-offgrid".to_string()))
        .chain((plan.scenarios > 0).then(|| "verify".to_string()))
        .chain(arms.iter().map(|a| format!("workspace-{a}")))
        .chain(demos.is_some().then(|| "ds".to_string()))
        .collect();
    let sections: Vec<(&str, PathBuf, PathBuf, PathBuf)> = names
        .iter()
        .map(|n| {
            let [md, js, plots] = section_files(&report, n);
            (n.as_str(), md, js, plots)
        })
        .collect();
    let report_md = out.join("report.md");
    let passed = r.records.iter().all(|s| !s.gate_failed);
    let text = assemble_report(&setup, &plan, &r.records, &sections, &out, passed)?;
    write_text(&report_md, &text)?;

    let failed: Vec<&str> = r
        .records
        .iter()
        .filter(|s| s.gate_failed)
        .map(|s| s.name.as_str())
        .collect();
    if args.json {
        let v = serde_json::json!({
            "setup": setup.name,
            "setup_file": setup_path,
            "arms": summary.arms,
            "pairs": summary.pairs,
            "plan": plan,
            "stages": r.records,
            "passed": passed,
            "failed_gates": failed,
            "outputs": {
                "sca_dataset": sca,
                "train": training,
                "test": test,
                "offgrid_test": random.as_ref().map(|[_, t]| t),
                "boundary": boundary,
                "workspace_models": workspace_models,
                "ds_model": demos.is_some().then_some(&ds),
                "export": export,
                "report": report_md,
            },
            "seconds": started.elapsed().as_secs_f64(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else if !quiet {
        let ran = r.records.iter().filter(|s| !s.skipped).count();
        outln!(
            "\n{} stages ({ran} run, {} current) in {:.1} s; report: {}",
            r.records.len(),
            r.records.len() - ran,
            started.elapsed().as_secs_f64(),
            report_md.display()
        );
        if failed.is_empty() {
            outln!("every gate passed");
        } else {
            outln!("FAILED gates: {}", failed.join(", "));
            for hint in gate_hints(&failed) {
                outln!("  try: {hint}");
            }
        }
    }
    Ok(if passed {
        Outcome::Success
    } else {
        Outcome::GateFailed
    })
}

/// A stratified subsample of `n` pairs of `full` as its own stage, or `full` itself when
/// it has no more than `n` (or `n` is not set).
fn subsample(
    r: &mut Runner,
    name: &str,
    full: &Path,
    n: Option<u64>,
    seed: String,
) -> Result<PathBuf> {
    let Some(n) = n else {
        return Ok(full.to_path_buf());
    };
    let rows = tandem::dataset::ScaDataset::open(full)
        .with_context(|| format!("{}", full.display()))?
        .meta
        .rows;
    if rows <= n {
        r.not_needed(
            name,
            &format!("{} has {rows} <= {n} pairs, used whole", full.display()),
        )?;
        return Ok(full.to_path_buf());
    }
    let out = PathBuf::from(format!("{}-{n}", full.display()));
    r.stage(
        name,
        argv![
            "dataset",
            "subsample",
            s(full),
            "-n",
            n,
            "--seed",
            seed,
            "-o",
            s(&out),
            "--force"
        ],
        &[full],
        &[&out],
    )?;
    Ok(out)
}

/// The run's report: a verdict, the stages, then each evaluation's own section with
/// its plots linked (paths relative to the report). It is stitched from the files the
/// stamped `tandem eval` stages wrote, not rebuilt with `report::assemble` from
/// in-memory sections, so a resumed run reports stages it skipped without redoing them.
fn assemble_report(
    setup: &Setup,
    plan: &Plan,
    records: &[StageRecord],
    sections: &[(&str, PathBuf, PathBuf, PathBuf)],
    out: &Path,
    passed: bool,
) -> Result<String> {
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
    writeln!(t, "# tandem run: {}\n\n{verdict}\n", setup.name)?;
    let hints = gate_hints(&failed);
    if !hints.is_empty() {
        writeln!(t, "What to try:\n")?;
        for h in hints {
            writeln!(t, "- {h}")?;
        }
        writeln!(t)?;
    }
    writeln!(
        t,
        "SCA grid {} deg and {} random off-grid pairs drawn, boundary k_max {}, gates \
         FPR <= {} and TPR >= {}; closed loop: {} random scenarios{}, at most {} \
         failing; workspace grid {} values per joint, K in {}.\n",
        plan.step,
        plan.random_pairs,
        plan.kmax,
        plan.max_fpr,
        plan.min_tpr,
        plan.scenarios,
        if plan.fig14 { " + Fig. 14" } else { "" },
        plan.max_failures,
        plan.workspace_values,
        plan.gmm_k
    )?;
    writeln!(
        t,
        "## Stages\n\n| stage | status | seconds (last run) | command |\n|---|---|---|---|"
    )?;
    for s in records {
        let status = match (s.skipped, s.gate_failed) {
            (_, true) => "gate failed",
            (true, false) => "current",
            (false, false) => "ran",
        };
        writeln!(
            t,
            "| {} | {status} | {:.1} | `{}` |",
            s.name, s.seconds, s.command
        )?;
    }
    writeln!(t, "\n## Evaluations")?;
    for (name, md, _js, plots) in sections {
        let body = std::fs::read_to_string(md).with_context(|| format!("{}", md.display()))?;
        writeln!(t)?;
        // `tandem eval` writes its section at heading level 3, under the `##` above.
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
        let mut svgs: Vec<PathBuf> = std::fs::read_dir(plots)
            .with_context(|| format!("{}", plots.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "svg"))
            .collect();
        svgs.sort();
        if !svgs.is_empty() {
            writeln!(t)?;
        }
        for svg in svgs {
            let rel = svg.strip_prefix(out).unwrap_or(&svg);
            writeln!(t, "![{name}: {}]({})", stem(&svg), rel.display())?;
        }
    }
    Ok(t)
}

/// What to try when the named stages failed their gates, in the order a user would.
fn gate_hints(failed: &[&str]) -> Vec<&'static str> {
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
    }
    if failed.iter().any(|f| f.starts_with("workspace")) {
        hints.push("a denser workspace grid (`--workspace-values`) or a wider `--gmm-k` range");
    }
    if failed.iter().any(|f| f.starts_with("ds")) {
        hints.push("the cell's own demonstrations (`--demos DIR`), or `--no-ds` until they exist");
    }
    hints
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The setup file the stages read: `--setup`, `kinematics/dual-iiwa.toml` when run from
/// a checkout, else the embedded default written into the run directory.
/// A run writes into a new or empty directory, or resumes one that holds an earlier
/// run's stamps; anything else is somebody's directory, which it will not fill.
fn check_run_dir(out: &Path) -> Result<()> {
    let Ok(meta) = std::fs::symlink_metadata(out) else {
        return Ok(());
    };
    if !meta.is_dir() {
        anyhow::bail!(
            "{}: --out: exists and is not a directory; expected a run directory (new, empty, or an earlier run's)",
            out.display()
        );
    }
    let empty = std::fs::read_dir(out)
        .with_context(|| format!("{}", out.display()))?
        .next()
        .is_none();
    if !empty && !out.join(".stamps").is_dir() {
        anyhow::bail!(
            "{}: --out: holds files but no .stamps of an earlier tandem run; choose a new or empty directory",
            out.display()
        );
    }
    Ok(())
}

fn resolve_setup(args: &RunArgs, out: &Path) -> Result<PathBuf> {
    if let Some(p) = &args.setup {
        return Ok(p.clone());
    }
    let local = Path::new(DEFAULT_SETUP_NAME);
    if local.is_file() {
        return Ok(local.to_path_buf());
    }
    let setup = Setup::embedded_default().context("embedded default setup")?;
    let dir = out.join("kinematics");
    let path = dir.join(
        local
            .file_name()
            .expect("the default setup name has a file name"),
    );
    write_if_changed(&path, &setup.text)?;
    for arm in &setup.arms {
        let name = arm
            .robot_file
            .file_name()
            .context("embedded robot file without a name")?;
        write_if_changed(&dir.join(name), &arm.robot_text)?;
    }
    Ok(path)
}

/// The demonstrations the DS stage fits: `--demos`, the checkout's shipped set, or its
/// embedded copy written into the run directory.
fn resolve_demos(args: &RunArgs, out: &Path) -> Result<PathBuf> {
    if let Some(d) = &args.demos {
        return Ok(d.clone());
    }
    let local = Path::new("datasets/demos/synthetic-2d");
    if local.is_dir() {
        return Ok(local.to_path_buf());
    }
    let dir = out.join("datasets/demos/synthetic-2d");
    for (name, text) in EMBEDDED_DEMOS {
        write_if_changed(&dir.join(name), text)?;
    }
    Ok(dir)
}

/// Writes `text` unless the file already holds it (its stage digests stay current).
fn write_if_changed(path: &Path, text: &str) -> Result<()> {
    if std::fs::read_to_string(path).ok().as_deref() == Some(text) {
        return Ok(());
    }
    write_text(path, text)
}

/// The shipped demonstrations, embedded so `tandem run` works from any directory.
const EMBEDDED_DEMOS: [(&str, &str); 7] = [
    (
        "demo_0.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_0.csv"),
    ),
    (
        "demo_1.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_1.csv"),
    ),
    (
        "demo_2.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_2.csv"),
    ),
    (
        "demo_3.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_3.csv"),
    ),
    (
        "demo_4.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_4.csv"),
    ),
    (
        "demo_5.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_5.csv"),
    ),
    (
        "demo_6.csv",
        include_str!("../../datasets/demos/synthetic-2d/demo_6.csv"),
    ),
];
