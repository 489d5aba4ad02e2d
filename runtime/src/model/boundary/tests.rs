//! Unit tests of the boundary kernels, paths and pair evaluator.

use super::kernels::*;
use super::*;
#[cfg(test)]
#[test]
fn exp_matches_std() {
    let mut worst: f64 = 0.0;
    let mut v: f64 = 0.0;
    while v > -700.0 {
        let e = v.exp();
        let (mut a, mut b) = ([v; LANES], [v; LANES]);
        exp_lanes::<Separate>(&mut a);
        exp_lanes::<Fused>(&mut b);
        worst = worst
            .max(((a[3] - e) / e).abs())
            .max(((b[5] - e) / e).abs());
        v -= 0.0137;
    }
    assert!(worst < 1e-15, "worst relative error {worst}");
    let mut a = [-800.0, 0.0, -0.0, -708.5, -707.9, -1e300, -1.0, -2.0];
    exp_lanes::<Separate>(&mut a);
    assert_eq!(&a[..4], &[0.0, 1.0, 1.0, 0.0]);
    assert!((a[4] / (-707.9f64).exp() - 1.0).abs() < 1e-15 && a[5] == 0.0);
}

#[test]
fn blocked_matches_naive() {
    let (d, k) = (5, 19);
    let basis: Vec<f64> = (0..k * d)
        .map(|i| ((i * 37) % 11) as f64 * 0.1 - 0.5)
        .collect();
    let weights: Vec<f64> = (0..k).map(|i| (i as f64 - 9.0) * 0.3).collect();
    let b = RbfBoundary::new(d, 0.7, 0.2, basis.clone(), weights.clone()).unwrap();
    let x = [0.1, -0.2, 0.3, 0.05, 0.0];
    let mut naive = 0.2;
    let mut ng = [0.0; 5];
    for s in 0..k {
        let bs = &basis[s * d..(s + 1) * d];
        let r2: f64 = x.iter().zip(bs).map(|(a, b)| (a - b) * (a - b)).sum();
        let kv = (-r2 / (2.0 * 0.49)).exp();
        naive += weights[s] * kv;
        for j in 0..d {
            ng[j] += weights[s] * (-1.0 / 0.49) * kv * (x[j] - bs[j]);
        }
    }
    for p in [BasisPrecision::F64, BasisPrecision::F32] {
        let b = b.clone().with_precision(p).unwrap();
        let mut g = [0.0; 5];
        let gamma = b.gamma_gradient(&x, &mut g).unwrap();
        let tol = if p == BasisPrecision::F64 {
            1e-14
        } else {
            1e-6
        };
        assert!((gamma - naive).abs() < tol, "{p:?}: {gamma} vs {naive}");
        assert!((b.gamma(&x).unwrap() - gamma).abs() < 1e-15);
        for j in 0..d {
            assert!((g[j] - ng[j]).abs() < tol, "{p:?} grad {j}");
        }
    }
}

/// Runs `f` on the portable kernels and, where the CPU has them, on the AVX2 ones.
fn both_paths(mut f: impl FnMut(&str, &dyn Fn(&[f64], &F32Basis, f64, Option<&mut [f64]>) -> f64)) {
    f("portable", &|x, k, s, g| kernel32::<Portable>(x, k, s, g));
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: checked just above.
        f("avx2", &|x, k, s, g| unsafe { kernel_avx2_f32(x, k, s, g) });
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp32_avx2(v: &mut [f32; LANES]) {
    let mut row = Row32(*v);
    exp32(Avx2::load(&row)).store(&mut row);
    *v = row.0;
}

fn exp32_portable(v: &mut [f32; LANES]) {
    *v = exp32(Portable(*v)).0;
}

#[test]
fn exp_f32_error_is_bounded() {
    let u = f64::from(f32::EPSILON) / 2.0;
    let mut worst = [0.0f64; 2];
    let mut v = 0.0f32;
    let mut count = 0;
    while v > F32_EXP_FLOOR {
        let mut lanes = [0.0f32; LANES];
        for (l, x) in lanes.iter_mut().enumerate() {
            // Neighbouring f32 values too, not only the grid.
            *x = f32::from_bits(v.to_bits() + l as u32).max(F32_EXP_FLOOR);
        }
        let exact = lanes.map(|x| f64::from(x).exp());
        let mut a = lanes;
        exp32_portable(&mut a);
        let mut paths = vec![(0, a)];
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() {
            let mut b = lanes;
            // SAFETY: checked just above.
            unsafe { exp32_avx2(&mut b) };
            paths.push((1, b));
        }
        for (p, out) in paths {
            for l in 0..LANES {
                let rel = (f64::from(out[l]) - exact[l]).abs() / exact[l] / u;
                worst[p] = worst[p].max(rel);
            }
        }
        v -= 0.000_731;
        count += 1;
    }
    assert!(count > 100_000);
    assert!(
        worst.iter().all(|w| *w <= F32_EXP_ULPS),
        "worst relative error {worst:?} ulps (bound {F32_EXP_ULPS})"
    );
    let mut a = [-87.5, 0.0, -0.0, -1e30, -86.99, -1.0, f32::MIN, -87.0];
    exp32_portable(&mut a);
    assert_eq!([a[0], a[1], a[2], a[3], a[6]], [0.0, 1.0, 1.0, 0.0, 0.0]);
    assert!(a[4] > 0.0 && a[7] > 0.0 && a[7].is_normal());
}

/// A 36-D boundary at the scale of an arm pair: basis vectors around a point away
/// from the origin, some far from the rest.
fn wide_boundary(k: usize, sigma: f64) -> RbfBoundary {
    let d = 36;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let basis: Vec<f64> = (0..k * d)
        .map(|i| 0.8 * (i % 3) as f64 - 0.6 + 0.9 * next())
        .collect();
    let weights = (0..k).map(|_| 20.0 * next() - 10.0).collect();
    RbfBoundary::new(d, sigma, 0.25, basis, weights).unwrap()
}

#[test]
fn f32_kernels_stay_within_their_bound() {
    for (k, sigma) in [(300, 0.7333), (100, 0.3), (70, 2.0)] {
        let b64 = wide_boundary(k, sigma);
        let b32 = b64.clone().with_precision(BasisPrecision::F32).unwrap();
        let Blocks::F32(f32b) = &b32.blocks else {
            panic!("f32 layout expected")
        };
        let mut checked = 0;
        both_paths(|name, run| {
            for t in 0..40 {
                // Near a basis vector, between them, and out of reach of all.
                let s = (t * 7) % k;
                let shift = [0.0, 0.05, 0.3, 1.0, 50.0][t % 5];
                let x: Vec<f64> = b64
                    .basis_vector(s)
                    .unwrap()
                    .iter()
                    .enumerate()
                    .map(|(j, v)| v + shift * ((j % 5) as f64 - 2.0) / 2.0)
                    .collect();
                let (mut g64, mut g32, mut gb) = ([0.0; 36], [0.0; 36], [0.0; 36]);
                // The f64 kernel sum without the bias, whose rounding would hide
                // sums far below it.
                let exact = b64.run_kernel(&x, Some(&mut g64));
                let fast = run(&x, f32b, b64.exponent_scale, Some(&mut g32));
                let bound = b64.f32_error_bound(&x, &mut gb).unwrap();
                // The bound is at least 3e-7 A(x); the factor covers the f64
                // reference's own rounding (about 1e-15 A(x)).
                assert!(
                    (fast - exact).abs() <= bound * (1.0 + 1e-6),
                    "{name} k {k} sigma {sigma} x {t}: {fast} vs {exact}, bound {bound}"
                );
                for j in 0..36 {
                    assert!(
                        (g32[j] - g64[j]).abs() <= gb[j] * (1.0 + 1e-6),
                        "{name} k {k} x {t} grad {j}: {} vs {}, bound {}",
                        g32[j],
                        g64[j],
                        gb[j]
                    );
                }
                assert_eq!(run(&x, f32b, b64.exponent_scale, None), fast);
                checked += 1;
            }
        });
        assert!(checked >= 40);
    }
}

#[test]
fn f32_rejects_what_it_cannot_hold() {
    let big = RbfBoundary::new(
        F32_MAX_DIM + 1,
        1.0,
        0.0,
        vec![0.0; F32_MAX_DIM + 1],
        vec![1.0],
    );
    assert!(big.unwrap().with_precision(BasisPrecision::F32).is_err());
    let narrow = RbfBoundary::new(1, 1e-30, 0.0, vec![0.0], vec![1.0]).unwrap();
    assert!(narrow.with_precision(BasisPrecision::F32).is_err());
    let spread = RbfBoundary::new(1, 1.0, 0.0, vec![0.0, 1e20], vec![1.0, 1.0]).unwrap();
    assert!(spread.with_precision(BasisPrecision::F32).is_err());
    let heavy = RbfBoundary::new(1, 1.0, 0.0, vec![0.0], vec![1e39]).unwrap();
    let err = heavy.with_precision(BasisPrecision::F32).unwrap_err();
    assert_eq!(err.field, "weights");
}
