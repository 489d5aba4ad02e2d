//! One timed CPSP fit on the criterion bench's synthetic problem (20k x 36 sine surface, k_max
//! 1000, C 1, sigma 4), printing the per-phase report; a single run is what before/after
//! comparisons need when a fit takes tens of seconds.
//!
//! `cargo run --release --example cpsp_synth -- [N] [K_MAX] [BASIS_PER_ITERATION] [PREIMAGE_MEMBERS]`

use std::time::Instant;

use tandem::svm::{self, CpspParams};

use tandem::svm::synthetic::sine_surface;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(20_000), |a| a.parse())?;
    let k_max: usize = args.next().map_or(Ok(1000), |a| a.parse())?;
    let (x, y) = sine_surface(n, 36, 1);
    let (xt, yt) = sine_surface(20_000, 36, 2);
    let mut params = CpspParams::new(k_max, 1.0, 4.0).seed(3);
    if let Some(a) = args.next() {
        params = params.basis_per_iteration(a.parse()?);
    }
    if let Some(a) = args.next() {
        params = params.preimage_members(a.parse()?);
    }
    let start = Instant::now();
    let (model, report) = svm::fit(&params, x.view(), y.view())?;
    let wall = start.elapsed().as_secs_f64();
    println!("{report:?}");
    println!(
        "n {n} k_max {k_max}: wall {wall:.2} s, iterations {}, basis {}, primal {:.6e}, test accuracy {:.4}",
        report.iterations,
        model.n_basis(),
        report.primal_objective,
        model.accuracy(xt.view(), yt.view())?
    );
    Ok(())
}
