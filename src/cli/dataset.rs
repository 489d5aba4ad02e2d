//! `tandem dataset info|split|subsample|export|merge`: work with SCA dataset directories.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::dataset::{self, ExportFormat, Sampling, ScaDataset};

use super::{table, GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Counts per label, rows, distinct rows and total multiplicity, dimensions and
    /// metadata.
    Info {
        /// Dataset directory.
        dataset: PathBuf,
        /// Print meta.json (file texts left out) with the row counts, as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Stratified, deterministic, disjoint train/test split into PREFIX-train and
    /// PREFIX-test; rows with equal features go to the same half.
    Split {
        /// Dataset directory to split.
        dataset: PathBuf,
        /// Share of each label's rows that goes to PREFIX-test, in (0, 1).
        #[arg(long, value_name = "F")]
        test_fraction: f64,
        /// Seed of the feature hashes that decide each row's half.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output prefix: writes PREFIX-train and PREFIX-test.
        #[arg(short, long, value_name = "PREFIX")]
        output: PathBuf,
        /// Replace existing PREFIX-train / PREFIX-test.
        #[arg(long)]
        force: bool,
    },
    /// A stratified subsample of N rows (rows with equal features are taken together).
    Subsample {
        /// Dataset directory to subsample.
        dataset: PathBuf,
        /// Rows to keep, split between the labels in the dataset's proportions.
        #[arg(short = 'n', value_name = "N")]
        n: u64,
        /// Seed of the feature hashes that decide which rows are kept.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output dataset directory.
        #[arg(short, long)]
        output: PathBuf,
        /// Replace an existing output.
        #[arg(long)]
        force: bool,
    },
    /// Text export: CSV with a header, or SVM-light (+1/-1 labels; libsvm, SVM-perf).
    Export {
        /// Dataset directory to export.
        dataset: PathBuf,
        /// csv (feature names then `label`) or svmlight (`+1 1:x 2:y ...`).
        #[arg(long, value_enum)]
        format: FormatArg,
        /// Output text file.
        #[arg(short, long)]
        output: PathBuf,
        /// Replace an existing output.
        #[arg(long)]
        force: bool,
    },
    /// Merge the shards of one `sample sca --shard` run (byte-identical to the unsharded run).
    Merge {
        /// Every shard directory of the run, in any order.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output dataset directory.
        #[arg(short, long)]
        output: PathBuf,
        /// Replace an existing output.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum FormatArg {
    Csv,
    Svmlight,
}

pub fn run(cmd: DatasetCommand, global: &GlobalArgs) -> Result<Outcome> {
    let say = |s: String| -> Result<()> {
        if !global.quiet {
            outln!("{s}");
        }
        Ok(())
    };
    match cmd {
        DatasetCommand::Info { dataset, json } => {
            let ds = ScaDataset::open(&dataset)?;
            let distinct = ds.distinct_rows()?;
            let multiplicity: u64 = ds.multiplicity()?.iter().sum();
            if json {
                let mut v = serde_json::to_value(&ds.meta)?;
                v["distinct_rows"] = distinct.into();
                v["total_multiplicity"] = multiplicity.into();
                // The embedded file texts are long; info shows their hashes.
                v["setup"]["text"] = serde_json::Value::Null;
                for r in v["robots"].as_array_mut().into_iter().flatten() {
                    r["text"] = serde_json::Value::Null;
                }
                outln!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                print_info(&ds)?;
                outln!(
                    "rows {}, distinct feature rows {distinct}, total multiplicity {multiplicity} (configuration pairs the rows stand for)",
                    ds.meta.rows
                );
            }
        }
        DatasetCommand::Split {
            dataset,
            test_fraction,
            seed,
            output,
            force,
        } => {
            let ds = ScaDataset::open(&dataset)?;
            let [a, b] = dataset::split(&ds, test_fraction, seed, &output, force)?;
            for half in [&a, &b] {
                let rows = ScaDataset::open(half)?.meta.rows;
                if rows == 0 && !global.quiet {
                    eprintln!(
                        "warning: {}: the split left this half empty ({} rows in all, test fraction {test_fraction})",
                        half.display(),
                        ds.meta.rows
                    );
                }
            }
            say(format!("{} and {}", a.display(), b.display()))?;
        }
        DatasetCommand::Subsample {
            dataset,
            n,
            seed,
            output,
            force,
        } => {
            let ds = ScaDataset::open(&dataset)?;
            say(dataset::subsample(&ds, n, seed, &output, force)?
                .display()
                .to_string())?;
        }
        DatasetCommand::Export {
            dataset,
            format,
            output,
            force,
        } => {
            let ds = ScaDataset::open(&dataset)?;
            let f = match format {
                FormatArg::Csv => ExportFormat::Csv,
                FormatArg::Svmlight => ExportFormat::SvmLight,
            };
            say(dataset::export(&ds, f, &output, force)?
                .display()
                .to_string())?;
        }
        DatasetCommand::Merge {
            shards,
            output,
            force,
        } => {
            let sets = shards
                .iter()
                .map(|p| ScaDataset::open(p))
                .collect::<Result<Vec<_>, _>>()?;
            say(dataset::merge(&sets, &output, force)?.display().to_string())?;
        }
    }
    Ok(Outcome::Success)
}

fn print_info(ds: &ScaDataset) -> Result<()> {
    let m = &ds.meta;
    outln!(
        "{}: SCA dataset of setup {} ({}), arms {} / {}",
        ds.dir.display(),
        m.setup_name,
        &m.setup.sha256[..12],
        m.arms[0],
        m.arms[1]
    );
    let sampling = match &m.sampling {
        Sampling::Grid {
            step_deg,
            subsample,
            seed,
            grids,
            rows,
        } => format!(
            "grid (step {}, {} x {} values), {} rows, subsample: {subsample}, seed {seed}",
            step_deg
                .map(|s| format!("{} deg", super::fmt_angle_deg(s)))
                .unwrap_or_else(|| "as in the setup".into()),
            grids[0]
                .iter()
                .map(|a| a.len().to_string())
                .collect::<Vec<_>>()
                .join("x"),
            grids[1]
                .iter()
                .map(|a| a.len().to_string())
                .collect::<Vec<_>>()
                .join("x"),
            match rows {
                tandem::sca::RowSelection::Distinct => "distinct",
                tandem::sca::RowSelection::All => "all",
            },
        ),
        Sampling::Random {
            drawn,
            drawn_passing_filters,
            seed,
        } => {
            format!("random: {drawn} pairs drawn, {drawn_passing_filters} passed the filters, seed {seed}")
        }
    };
    outln!("sampling: {sampling}");
    outln!(
        "labels: rule {}, band [{}, {}] m{}",
        m.rule,
        m.boundary[0],
        m.boundary[1],
        m.shard
            .map(|s| format!(", shard {}/{}", s.index, s.count))
            .unwrap_or_default()
    );
    let c = &m.counts;
    let rows = vec![
        vec![
            "collided (-1)".to_string(),
            c.labelled.collided.to_string(),
            c.kept.collided.to_string(),
        ],
        vec![
            "boundary (+1)".to_string(),
            c.labelled.boundary.to_string(),
            c.kept.boundary.to_string(),
        ],
        vec![
            "total".to_string(),
            c.labelled.total().to_string(),
            c.kept.total().to_string(),
        ],
    ];
    out!("\n{}", table(&["label", "labelled", "rows"], &rows));
    let configurations = match &m.sampling {
        Sampling::Random { drawn, .. } => format!(
            "configurations passing each arm's filters {} / {} of {drawn} drawn",
            c.accepted_configurations[0], c.accepted_configurations[1]
        ),
        Sampling::Grid { .. } => format!(
            "configurations per arm {} / {} (of {} / {} on the grid)",
            c.accepted_configurations[0],
            c.accepted_configurations[1],
            c.grid_configurations[0],
            c.grid_configurations[1]
        ),
    };
    outln!(
        "\nrows {}, features {} (f32), joints {}, {configurations}, pairs decided {}",
        m.rows,
        m.feature_dim(),
        m.joint_names
            .as_ref()
            .map(|j| j.len().to_string())
            .unwrap_or_else(|| "not stored".into()),
        c.decided
    );
    for d in &m.derived_from {
        outln!(
            "derived: {} of {} rows (seed {}, parameter {})",
            d.operation,
            d.source_rows,
            d.seed,
            d.parameter
        );
    }
    if ds.verify()? {
        outln!("checksums: every array matches its CRC-32 in meta.json");
    } else {
        outln!("checksums: none recorded (written by an earlier tandem); labels match the counts");
    }
    Ok(())
}
