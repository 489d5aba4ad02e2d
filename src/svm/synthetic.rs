//! A synthetic training problem for benchmarks and examples: uniform points in
//! [-2, 2)^d labelled by a curved (sine) surface. One definition, so the benchmark
//! and `examples/cpsp_synth.rs` time the same problem.

use ndarray::{Array1, Array2};

use crate::util::hash::SplitMix64;

/// `n` points in `d` dimensions (seeded), +1 above the surface `x0 = sin(1.5 s)` with
/// `s` the scaled sum of the other coordinates, -1 below.
pub fn sine_surface(n: usize, d: usize, seed: u64) -> (Array2<f64>, Array1<f64>) {
    let mut rng = SplitMix64::new(seed);
    let x = Array2::from_shape_fn((n, d), |_| {
        (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    });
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
