//! The LASA benchmark under the ds-opt protocol (issue 20), driven by
//! `scripts/bench-lasa.sh`: for every shape directory of LASA_DIR (as
//! `scripts/fetch-lasa.sh` writes them: `train/` demonstrations 1-4, `test/` 5-7) and
//! every seed, the fit `tandem fit lpvds` runs (its job's parameters, with the
//! options below overriding them), then ds-opt's
//! RMSE, e_dot and DTWD on the test demonstrations ([`tandem::lpvds::dsopt`]) next to
//! tandem's own metrics (`tandem eval`'s), and the fit time. Writes OUT/results.tsv (a
//! row per shape and seed), OUT/summary.md (the table) and, for the first seed,
//! OUT/plots/<shape>.svg (streamlines, test demonstrations, reproductions).
//!
//! `cargo run --release --example lasa_bench -- LASA_DIR OUT [--seeds 0,1,2]
//! [--constraint o1|pqlf] [--k auto|K] [--k-max K] [--direction-weight W] [--shapes A,B]
//! [--label NAME]`

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use std::time::Instant;

use tandem::lpvds::dsopt::{score, SimulationOptions};
use tandem::lpvds::{fit_directory, load_demonstrations, ComponentCount, Demonstration};
use tandem::model::LpvDsModel;
use tandem::pipeline::{DsConstraint, FitDsJob};
use tandem::report::{evaluate_lpvds, plots, LpvEvalOptions};

type Error = Box<dyn std::error::Error>;

struct Args {
    lasa: PathBuf,
    out: PathBuf,
    seeds: Vec<u64>,
    constraint: Option<DsConstraint>,
    k: String,
    shapes: Option<Vec<String>>,
    label: String,
    direction_weight: Option<f64>,
    k_max: Option<usize>,
    select: Vec<(usize, f64)>,
    unconstrained: bool,
    p_search: Option<usize>,
    eps: Option<f64>,
}

fn parse_args() -> Result<Args, Error> {
    let mut it = std::env::args().skip(1);
    let usage = "usage: lasa_bench LASA_DIR OUT [--seeds 0,1,2] [--constraint o1|pqlf] [--k auto|K] [--shapes A,B] [--label NAME] [--direction-weight W] [--k-max K]";
    let lasa = PathBuf::from(it.next().ok_or(usage)?);
    let out = PathBuf::from(it.next().ok_or(usage)?);
    let mut args = Args {
        lasa,
        out,
        seeds: vec![0, 1, 2],
        constraint: None,
        k: "auto".into(),
        shapes: None,
        label: "tandem defaults".into(),
        direction_weight: None,
        k_max: None,
        select: Vec::new(),
        unconstrained: false,
        p_search: None,
        eps: None,
    };
    while let Some(flag) = it.next() {
        let value = it.next().ok_or(format!("{flag}: missing value; {usage}"))?;
        match flag.as_str() {
            "--seeds" => {
                args.seeds = value
                    .split(',')
                    .map(|s| s.trim().parse())
                    .collect::<Result<_, _>>()
                    .map_err(|e| format!("--seeds `{value}`: {e}"))?
            }
            "--constraint" => {
                args.constraint = Some(match value.as_str() {
                    "o1" => DsConstraint::O1,
                    "none" => {
                        args.unconstrained = true;
                        DsConstraint::O1
                    }
                    "pqlf" => DsConstraint::Pqlf,
                    _ => return Err(format!("--constraint: o1 or pqlf, got `{value}`").into()),
                })
            }
            "--k" => args.k = value,
            "--eps" => args.eps = Some(value.parse()?),
            "--shapes" => args.shapes = Some(value.split(',').map(str::to_string).collect()),
            "--label" => args.label = value,
            "--direction-weight" => args.direction_weight = Some(value.parse()?),
            "--k-max" => args.k_max = Some(value.parse()?),
            "--p-search" => args.p_search = Some(value.parse()?),
            "--select" => {
                for c in value.split(',') {
                    let (k, w) = c.split_once(':').unwrap_or((c, "0"));
                    args.select.push((k.parse()?, w.parse()?));
                }
            }
            _ => return Err(format!("unknown option `{flag}`; {usage}").into()),
        }
    }
    Ok(args)
}

/// One fit of one shape.
struct Row {
    shape: String,
    seed: u64,
    k: usize,
    fit_seconds: f64,
    rmse: f64,
    e_dot: f64,
    dtwd: f64,
    own_rmse: f64,
    own_e_dot: f64,
    own_dtw: f64,
    converged: usize,
    reproductions: usize,
    /// Length of ds-opt's joint Euler reproductions (steps of 0.01 s).
    sim_steps: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

fn run_one(
    args: &Args,
    shape: &str,
    dir: &Path,
    seed: u64,
    test: &[Demonstration],
) -> Result<Row, Error> {
    // `tandem fit lpvds`'s parameters for these options, then the bench's overrides.
    let mut job = FitDsJob::new(dir.join("train"), args.out.join("unused.tndm"));
    job.constraint = args.constraint;
    job.k = args.k.clone();
    job.seed = seed;
    job.eps = args.eps;
    let mut params = (*job.params()?).clone();
    if args.unconstrained {
        params.constraint = tandem::lpvds::Constraint::Unconstrained;
        params.allow_unstable = true;
    }
    if let Some(e) = args.p_search {
        params.pqlf_search_evals = e;
    }
    if let Some(w) = args.direction_weight {
        params.direction_weight = w;
    }
    if let (Some(max), ComponentCount::Auto { min, .. }) = (args.k_max, params.components) {
        params.components = ComponentCount::Auto { min, max };
    }
    let start = Instant::now();
    let fitted = if args.select.is_empty() {
        fit_directory(&dir.join("train"), &params, |_| {})?
    } else {
        let mut best: Option<(f64, tandem::lpvds::LpvDsFit)> = None;
        for &(k, w) in &args.select {
            let mut p = params.clone();
            p.components = ComponentCount::Fixed(k);
            p.direction_weight = w;
            let Ok(f) = fit_directory(&dir.join("train"), &p, |_| {}) else {
                continue;
            };
            let m = f.report.metrics.as_ref().expect("reproduce");
            let score = m.dtw_mean * if m.all_converged { 1.0 } else { 10.0 };
            if best.as_ref().is_none_or(|(b, _)| score < *b) {
                best = Some((score, f));
            }
        }
        best.ok_or("no candidate fitted")?.1
    };
    let fit_seconds = start.elapsed().as_secs_f64();
    let model = &fitted.model;
    let pairs: Vec<_> = test
        .iter()
        .map(|d| {
            let v = d.velocity.as_ref().ok_or_else(|| {
                format!(
                    "{}: the test demonstrations need v columns",
                    d.source.display()
                )
            })?;
            Ok((d.position.view(), v.view()))
        })
        .collect::<Result<_, Error>>()?;
    let s = score(model, &pairs, &SimulationOptions::default())?;
    let runtime = LpvDsModel::try_from(model)?;
    let own = evaluate_lpvds(
        &runtime,
        test,
        &LpvEvalOptions::default(),
        &dir.join("test"),
    )?;
    if seed == args.seeds[0] {
        let plots_dir = args.out.join("plots");
        std::fs::create_dir_all(&plots_dir)?;
        let title = format!("{shape} ({}, seed {seed}): test demonstrations", args.label);
        let svg = plots::lpv_reproductions(&own, Some(&runtime), &title)?;
        let path = plots_dir.join(format!("{shape}.svg"));
        let tmp = path.with_extension("svg.tmp");
        std::fs::write(&tmp, svg)?;
        std::fs::rename(&tmp, &path)?;
    }
    Ok(Row {
        shape: shape.to_string(),
        seed,
        k: model.n_components(),
        fit_seconds,
        rmse: s.rmse,
        e_dot: s.e_dot,
        dtwd: s.dtwd,
        own_rmse: own.rmse,
        own_e_dot: own.e_dot,
        own_dtw: own.dtw_mean,
        converged: own.converged,
        reproductions: own.reproductions.len(),
        sim_steps: s.reproductions.first().map_or(0, |r| r.nrows()),
    })
}

fn main() -> Result<(), Error> {
    let args = parse_args()?;
    // One thread, as the benchmarks run on a shared machine (`--threads 1`).
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()?;
    let mut shapes: Vec<(String, PathBuf)> = std::fs::read_dir(&args.lasa)
        .map_err(|e| format!("{}: {e} (run scripts/fetch-lasa.sh)", args.lasa.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("train").is_dir())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path()))
        .filter(|(n, _)| args.shapes.as_ref().is_none_or(|s| s.contains(n)))
        .collect();
    shapes.sort();
    if shapes.is_empty() {
        return Err(format!("{}: no shape directories", args.lasa.display()).into());
    }
    std::fs::create_dir_all(&args.out)?;
    let mut rows = Vec::new();
    for (shape, dir) in &shapes {
        let test = load_demonstrations(&dir.join("test"))?;
        for &seed in &args.seeds {
            let row = run_one(&args, shape, dir, seed, &test)?;
            eprintln!(
                "{shape} seed {seed}: K {} RMSE {:.3} e_dot {:.4} DTWD {:.0} fit {:.2} s",
                row.k, row.rmse, row.e_dot, row.dtwd, row.fit_seconds
            );
            rows.push(row);
        }
    }

    let mut tsv = String::from(
        "shape\tseed\tk\tfit_s\trmse\te_dot\tdtwd\town_rmse\town_e_dot\town_dtw\tconverged\tsim_steps\n",
    );
    for r in &rows {
        writeln!(
            tsv,
            "{}\t{}\t{}\t{:.4}\t{:.6}\t{:.6}\t{:.3}\t{:.6}\t{:.6}\t{:.3}\t{}/{}\t{}",
            r.shape,
            r.seed,
            r.k,
            r.fit_seconds,
            r.rmse,
            r.e_dot,
            r.dtwd,
            r.own_rmse,
            r.own_e_dot,
            r.own_dtw,
            r.converged,
            r.reproductions,
            r.sim_steps
        )?;
    }
    std::fs::write(args.out.join("results.tsv"), tsv)?;

    // Per seed: means over shapes (ds-opt averages over motions and repetitions).
    let mut md = format!(
        "| {} (seed) | RMSE (mm/s) | e_dot | DTWD (mm) | tandem RMSE | tandem e_dot | tandem DTW | converged | K median | fit s median / max |\n|---|---|---|---|---|---|---|---|---|---|\n",
        args.label
    );
    let (mut rmse, mut edot, mut dtwd) = (Vec::new(), Vec::new(), Vec::new());
    for &seed in &args.seeds {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.seed == seed).collect();
        let m = |f: fn(&Row) -> f64| mean(rs.iter().map(|r| f(r)));
        rmse.push(m(|r| r.rmse));
        edot.push(m(|r| r.e_dot));
        dtwd.push(m(|r| r.dtwd));
        writeln!(
            md,
            "| {seed} | {:.2} | {:.3} | {:.0} | {:.2} | {:.3} | {:.0} | {} of {} | {} | {:.2} / {:.2} |",
            m(|r| r.rmse),
            m(|r| r.e_dot),
            m(|r| r.dtwd),
            m(|r| r.own_rmse),
            m(|r| r.own_e_dot),
            m(|r| r.own_dtw),
            rs.iter().map(|r| r.converged).sum::<usize>(),
            rs.iter().map(|r| r.reproductions).sum::<usize>(),
            median(rs.iter().map(|r| r.k as f64).collect()),
            median(rs.iter().map(|r| r.fit_seconds).collect()),
            rs.iter().map(|r| r.fit_seconds).fold(0.0, f64::max),
        )?;
    }
    let range = |v: &[f64], p: usize| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        format!("{lo:.p$}-{hi:.p$}")
    };
    writeln!(
        md,
        "\n{}: RMSE {}, e_dot {}, DTWD {} (range over seeds; {} shapes)",
        args.label,
        range(&rmse, 2),
        range(&edot, 3),
        range(&dtwd, 0),
        shapes.len()
    )?;
    md.push_str("\n| shape | K | RMSE | e_dot | DTWD | fit s |\n|---|---|---|---|---|---|\n");
    for (shape, _) in &shapes {
        let rs: Vec<&Row> = rows.iter().filter(|r| &r.shape == shape).collect();
        let med = |f: fn(&Row) -> f64| median(rs.iter().map(|r| f(r)).collect());
        writeln!(
            md,
            "| {shape} | {} | {:.2} | {:.3} | {:.0} | {:.2} |",
            med(|r| r.k as f64),
            med(|r| r.rmse),
            med(|r| r.e_dot),
            med(|r| r.dtwd),
            med(|r| r.fit_seconds)
        )?;
    }
    std::fs::write(args.out.join("summary.md"), &md)?;
    print!("{md}");
    Ok(())
}
