//! One timed CPSP fit on the criterion bench's synthetic problem (20k x 36 sine surface, k_max
//! 1000, C 1, sigma 4), printing the per-phase report; a single run is what before/after
//! comparisons need when a fit takes tens of seconds.
//!
//! `cargo run --release --example cpsp_synth -- [N] [K_MAX] [BASIS_PER_ITERATION] [PREIMAGE_MEMBERS]`

use std::time::Instant;

use ndarray::{Array1, Array2};
use tandem::svm::{self, CpspParams};

/// The bench's SplitMix64-based uniform numbers in [-2, 2).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    }
}

fn sine_surface(n: usize, d: usize, seed: u64) -> (Array2<f64>, Array1<f64>) {
    let mut rng = Uniform(seed);
    let x = Array2::from_shape_fn((n, d), |_| rng.next());
    let y = x
        .outer_iter()
        .map(|row| {
            let s: f64 = row.iter().skip(1).sum::<f64>() / (d as f64).sqrt();
            if row[0] > (1.5 * s).sin() {
                1.0
            } else {
                -1.0
            }
        })
        .collect();
    (x, y)
}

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
