//! `tandem dataset info|split|subsample|export|merge`: work with SCA dataset directories.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use tandem::dataset::{self, ExportFormat, ScaDataset};
use tandem::pipeline::{Silent, SplitJob, SplitOutput, SubsampleJob};

use super::{GlobalArgs, Outcome};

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
            if json {
                let v = tandem::report::text::dataset_info_json(&ds)?;
                outln!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                out!("{}", tandem::report::text::dataset_info(&ds)?);
            }
        }
        DatasetCommand::Split {
            dataset,
            test_fraction,
            seed,
            output,
            force,
        } => {
            let job = SplitJob {
                dataset,
                test_fraction,
                seed,
                prefix: output,
                force,
            };
            let out = job.run(&mut Silent)?;
            print_split(&out, global.quiet)?;
        }
        DatasetCommand::Subsample {
            dataset,
            n,
            seed,
            output,
            force,
        } => {
            let job = SubsampleJob {
                dataset,
                n,
                seed,
                output,
                force,
            };
            say(job.run(&mut Silent)?.display().to_string())?;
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

/// A split's halves and its warnings.
pub fn print_split(out: &SplitOutput, quiet: bool) -> Result<()> {
    if quiet {
        return Ok(());
    }
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    let [a, b] = &out.halves;
    outln!("{} and {}", a.display(), b.display());
    Ok(())
}
