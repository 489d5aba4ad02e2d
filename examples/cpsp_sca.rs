//! Trains CPSP (or the exact linfa baseline) on an SCA dataset directory and scores it on another.
//!
//! ```text
//! cargo run --release --example cpsp_sca -- TRAIN_DIR TEST_DIR [TEST_DIR2 ...]
//!     [--kmax K] [--c C] [--sigma S] [--epsilon E] [--seed S] [--cache-gib G] [--exact]
//!     [--drop-after N] [--per-iteration P] [--mu MU] [--no-line-search] [--progress]
//! ```
//!
//! Defaults are the published optimum on this data: C = 223, sigma = 0.733, k_max = 3000.
//! Metrics treat +1 (boundary, free) as the positive class: TPR = TP / (TP + FN),
//! FPR = FP / (FP + TN), where FP is a collided (-1) pair predicted +1.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use ndarray::{Array1, Array2};
use tandem::dataset::npy::{decode_f64, NpyReader};
use tandem::dataset::sca::ScaDataset;
use tandem::svm::{self, CpspParams, ExactParams, SparseRbfModel};

struct Args {
    train: PathBuf,
    tests: Vec<PathBuf>,
    k_max: usize,
    c: f64,
    sigma: f64,
    epsilon: Option<f64>,
    seed: u64,
    cache_gib: Option<f64>,
    exact: bool,
    progress: bool,
    drop_after: Option<usize>,
    per_iteration: Option<usize>,
    no_line_search: bool,
    mu: Option<f64>,
}

fn parse_args() -> Result<Args> {
    let mut positional = Vec::new();
    let mut args = Args {
        train: PathBuf::new(),
        tests: Vec::new(),
        k_max: 3000,
        c: 223.0,
        sigma: 0.733,
        epsilon: None,
        seed: 0,
        cache_gib: None,
        exact: false,
        progress: false,
        drop_after: None,
        per_iteration: None,
        no_line_search: false,
        mu: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--kmax" => args.k_max = value("--kmax")?.parse().context("--kmax")?,
            "--c" => args.c = value("--c")?.parse().context("--c")?,
            "--sigma" => args.sigma = value("--sigma")?.parse().context("--sigma")?,
            "--epsilon" => args.epsilon = Some(value("--epsilon")?.parse().context("--epsilon")?),
            "--seed" => args.seed = value("--seed")?.parse().context("--seed")?,
            "--cache-gib" => {
                args.cache_gib = Some(value("--cache-gib")?.parse().context("--cache-gib")?)
            }
            "--drop-after" => {
                args.drop_after = Some(value("--drop-after")?.parse().context("--drop-after")?)
            }
            "--per-iteration" => {
                args.per_iteration = Some(
                    value("--per-iteration")?
                        .parse()
                        .context("--per-iteration")?,
                )
            }
            "--mu" => args.mu = Some(value("--mu")?.parse().context("--mu")?),
            "--no-line-search" => args.no_line_search = true,
            "--exact" => args.exact = true,
            "--progress" => args.progress = true,
            "-h" | "--help" => {
                println!(
                    "usage: cpsp_sca TRAIN_DIR TEST_DIR [TEST_DIR ...] [--kmax K] [--c C] \
                     [--sigma S] [--epsilon E] [--seed S] [--cache-gib G] [--drop-after N] [--per-iteration P] [--mu MU] [--no-line-search] [--exact] [--progress]"
                );
                std::process::exit(0);
            }
            flag if flag.starts_with("--") => bail!("unknown option {flag}"),
            _ => positional.push(PathBuf::from(arg)),
        }
    }
    if positional.len() < 2 {
        bail!("expected TRAIN_DIR and at least one TEST_DIR (see --help)");
    }
    args.train = positional.remove(0);
    args.tests = positional;
    Ok(args)
}

/// Features (as f64, n x d) and labels (+1 / -1) of a dataset directory.
fn load(dir: &Path) -> Result<(Array2<f64>, Array1<f64>)> {
    let ds = ScaDataset::open(dir).with_context(|| format!("opening {}", dir.display()))?;
    let labels = ds.labels()?;
    let mut reader = NpyReader::open(&ds.features_path())?;
    let d = reader.cols.context("features.npy is not 2-D")?;
    let n = reader.rows as usize;
    let mut flat = Vec::with_capacity(n * d);
    let mut buf = vec![0u8; reader.row_len()];
    for _ in 0..n {
        reader.next_raw(&mut buf)?;
        decode_f64(reader.dtype, &buf, &mut flat);
    }
    let x = Array2::from_shape_vec((n, d), flat)?;
    let y = labels.iter().map(|&l| f64::from(l)).collect();
    Ok((x, y))
}

/// Peak resident set size in MiB (VmHWM), if /proc is available.
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// User + system CPU seconds of this process so far (/proc/self/stat fields 14 and 15), which
/// is less sensitive than wall time to other jobs on a shared machine.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may contain spaces; fields after it start past the last ')'.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on every Linux configuration tandem targets.
    Some(ticks / 100.0)
}

struct Scores {
    fpr: f64,
    tpr: f64,
    acc: f64,
    f1: f64,
}

fn score(model: &SparseRbfModel, x: &Array2<f64>, y: &Array1<f64>) -> Result<Scores> {
    let gamma = model.decision_batch(x.view())?;
    let (mut tp, mut fp, mut tn, mut fn_) = (0u64, 0u64, 0u64, 0u64);
    for (&g, &l) in gamma.iter().zip(y.iter()) {
        match (g >= 0.0, l > 0.0) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, false) => tn += 1,
            (false, true) => fn_ += 1,
        }
    }
    let ratio = |a: u64, b: u64| {
        if b == 0 {
            f64::NAN
        } else {
            a as f64 / b as f64
        }
    };
    Ok(Scores {
        fpr: ratio(fp, fp + tn),
        tpr: ratio(tp, tp + fn_),
        acc: ratio(tp + tn, tp + tn + fp + fn_),
        f1: ratio(2 * tp, 2 * tp + fp + fn_),
    })
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let (x, y) = load(&args.train)?;
    let n = x.nrows();
    println!(
        "train {}: n = {n}, d = {}, +1 fraction {:.4}",
        args.train.display(),
        x.ncols(),
        y.iter().filter(|&&l| l > 0.0).count() as f64 / n as f64
    );
    let start = Instant::now();
    let cpu_start = cpu_seconds();
    let (model, method, k_label, iterations) = if args.exact {
        let model =
            ExactParams::with_memory_budget(args.c, args.sigma, 8 << 30).fit(x.view(), y.view())?;
        (model, "exact", "-".to_string(), "-".to_string())
    } else {
        let mut params = CpspParams::new(args.k_max, args.c, args.sigma).seed(args.seed);
        if let Some(e) = args.epsilon {
            params = params.epsilon(e);
        }
        if let Some(a) = args.drop_after {
            params = params.drop_inactive_after(a);
        }
        if let Some(p) = args.per_iteration {
            params = params.basis_per_iteration(p);
        }
        if let Some(mu) = args.mu {
            params = params.cutting_point(mu);
        }
        params = params.line_search(!args.no_line_search);
        if let Some(g) = args.cache_gib {
            params = params.cache_bytes((g * (1u64 << 30) as f64) as usize);
        }
        let progress = args.progress;
        let (model, report) = svm::fit_with_progress(&params, x.view(), y.view(), |info| {
            if progress && (info.iteration % 25 == 0 || info.iteration < 5) {
                eprintln!(
                    "it {:5} k {:5} viol {:.3e} primal {:.4e} dual {:.4e} ws {:3} viol.frac {:.4} fill {} {:.1}s",
                    info.iteration,
                    info.basis_size,
                    info.max_violation,
                    info.primal_objective,
                    info.dual_objective,
                    info.working_set_size,
                    info.margin_violator_fraction,
                    info.filling,
                    info.elapsed.as_secs_f64()
                );
            }
        })?;
        println!("report: {report:?}");
        let iterations = report.iterations.to_string();
        (model, "cpsp", args.k_max.to_string(), iterations)
    };
    let wall = start.elapsed().as_secs_f64();
    let cpu = match (cpu_start, cpu_seconds()) {
        (Some(a), Some(b)) => format!("{:.1}", b - a),
        _ => "?".to_string(),
    };
    let rss = peak_rss_mib().map_or("?".to_string(), |m| format!("{m:.0}"));
    println!(
        "trained {method}: n {n}, k_max {k_label}, iterations {iterations}, wall {wall:.1} s, \
         CPU {cpu} s, peak RSS {rss} MiB, N_sv {}",
        model.n_basis()
    );
    println!("| n | k_max | method | wall s | CPU s | peak RSS MiB | iterations | test set | FPR % | TPR % | ACC % | F1 | N_sv |");
    for test in &args.tests {
        let (xt, yt) = load(test)?;
        let s = score(&model, &xt, &yt)?;
        let name = test.file_name().map_or_else(
            || test.display().to_string(),
            |f| f.to_string_lossy().into_owned(),
        );
        println!(
            "| {n} | {k_label} | {method} | {wall:.1} | {cpu} | {rss} | {iterations} | {name} ({}) | {:.3} | {:.3} | {:.3} | {:.4} | {} |",
            xt.nrows(),
            100.0 * s.fpr,
            100.0 * s.tpr,
            100.0 * s.acc,
            s.f1,
            model.n_basis()
        );
    }
    Ok(())
}
