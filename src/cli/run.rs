//! `tandem run`: the main job. It validates the setup, prints its kinematic summary,
//! samples the SCA dataset (30 deg grid by default, skipped when current), and fits the
//! demonstration DS with its runtime exports; later stages extend it. Each stage is the
//! subcommand of the same name run on the run's own output directory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tandem::dataset::grid_dataset_is_current;
use tandem::kinematics::Setup;
use tandem::sca::{grid_summary, GridSampleParams, PairingMode, Subsample};

use super::{GlobalArgs, Outcome};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Setup description (default: the embedded kinematics/dual-iiwa.toml).
    #[arg(long)]
    setup: Option<PathBuf>,
    /// Output directory of the run.
    #[arg(long, default_value = "tandem-run")]
    out: PathBuf,
    /// Grid step of the SCA dataset (degrees).
    #[arg(long, default_value_t = 30.0, value_name = "DEG")]
    step: f64,
    /// Demonstrations for the DS stage (default: datasets/demos/synthetic-2d if present,
    /// else the copy embedded in tandem).
    #[arg(long, value_name = "DIR")]
    demos: Option<PathBuf>,
    /// Redo stages whose outputs are already current.
    #[arg(long)]
    force: bool,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RunArgs, global: &GlobalArgs) -> Result<Outcome> {
    let setup = match &args.setup {
        Some(p) => Setup::from_file(p)?,
        None => Setup::embedded_default().context("embedded default setup")?,
    };
    let quiet = global.quiet || args.json;
    let summary = grid_summary(&setup, Some(args.step.to_radians())).context("grid")?;
    super::setup::print_summary(&setup, &summary, false, quiet)?;

    let params = GridSampleParams {
        step: Some(args.step.to_radians()),
        mode: PairingMode::Pruned,
        keep_joints: false,
        shard: None,
        subsample: Subsample::All,
        seed: 0,
    };
    let sca_dir = args
        .out
        .join("datasets")
        .join(format!("sca-{}deg", args.step));
    let sampled = if !args.force && grid_dataset_is_current(&setup, &params, &sca_dir) {
        if !quiet {
            println!("\nsca dataset: {} is current, skipped", sca_dir.display());
        }
        false
    } else {
        if !quiet {
            println!("\nsampling the SCA dataset ({} deg grid)", args.step);
        }
        let written = super::sample::sample_grid(&setup, &params, &sca_dir, true, quiet)?;
        super::sample::print_written(&written, false, quiet)?;
        true
    };
    let ds_model = fit_demonstration_ds(&args, quiet)?;

    if args.json {
        let out = serde_json::json!({
            "ds_model": ds_model,
            "setup": setup.name,
            "arms": summary.arms,
            "pairs": summary.pairs,
            "sca_dataset": sca_dir,
            "sca_sampled": sampled,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(Outcome::Success)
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

/// Parses a subcommand's arguments as the CLI would.
fn subcommand<T: clap::Subcommand>(argv: &[&str]) -> Result<T> {
    #[derive(clap::Parser)]
    struct Wrap<S: clap::Subcommand> {
        #[command(subcommand)]
        command: S,
    }
    use clap::Parser;
    let mut full = vec!["tandem"];
    full.extend_from_slice(argv);
    Ok(Wrap::<T>::try_parse_from(full)
        .map_err(|e| anyhow::anyhow!("internal: {argv:?}: {e}"))?
        .command)
}

/// Fits the first-order LPV-DS of the demonstrations and writes its native model and
/// the C++ runtime's files (readMatrix directory, lpvDS YAML) under `--out`.
fn fit_demonstration_ds(args: &RunArgs, quiet: bool) -> Result<PathBuf> {
    let demos = match &args.demos {
        Some(d) => d.clone(),
        None if std::path::Path::new("datasets/demos/synthetic-2d").is_dir() => {
            PathBuf::from("datasets/demos/synthetic-2d")
        }
        None => {
            let dir = args.out.join("datasets/demos/synthetic-2d");
            std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
            for (name, text) in EMBEDDED_DEMOS {
                std::fs::write(dir.join(name), text)
                    .with_context(|| format!("{}", dir.join(name).display()))?;
            }
            dir
        }
    };
    if !quiet {
        println!(
            "
fitting the demonstration DS ({})",
            demos.display()
        );
    }
    let model = args.out.join("models/ds.tndm");
    let export = args.out.join("export");
    std::fs::create_dir_all(model.parent().expect("has a parent"))
        .with_context(|| format!("{}", model.display()))?;
    let s = |p: &std::path::Path| p.display().to_string();
    let global = GlobalArgs {
        quiet,
        threads: None,
    };
    let cmd: super::fit::FitCommand =
        subcommand(&["lpvds", &s(&demos), "-o", &s(&model), "--force"])?;
    if let Outcome::GateFailed = super::fit::run(cmd, &global)? {
        anyhow::bail!("the demonstration DS is not certified stable; nothing was exported");
    }
    for (format, path) in [
        ("multiarm-ds", export.join("ds")),
        ("lpvds-yaml", export.join("ds.yml")),
    ] {
        let argv = [
            "export",
            &s(&model),
            "--format",
            format,
            "-o",
            &s(&path),
            "--force",
        ];
        let a: ExportWrap = subcommand(&argv)?;
        let ExportWrap::Export(a) = a;
        super::export::run(a, &global)?;
    }
    Ok(model)
}

#[derive(Debug, clap::Subcommand)]
enum ExportWrap {
    Export(super::export::ExportArgs),
}
