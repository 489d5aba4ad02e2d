//! A structure-of-arrays copy of a 3-D mixture's evaluation caches, in blocks of
//! [`LANES`] components, so that the weighted log-densities of one point for all K
//! components run on f64 vector lanes (the toolchain's E-step, workspace models).
//!
//! Each lane performs exactly the operations of the scalar [`Gmm::weighted_log_terms`]
//! in the same order (no fused multiply-add: Rust never contracts), so the terms, and
//! the log-sum-exp over them, have the same bits as the scalar path: EM's recorded
//! log-likelihood is the runtime's `log_pdf`.

// Lane loops index several arrays by the lane: the index form is what vectorises plainly.
#![allow(clippy::needless_range_loop)]

use super::Gmm;

/// Components per block: 4 f64 lanes of an AVX2 register.
pub const LANES: usize = 4;

/// One block of [`LANES`] components: means, the lower triangle of `L^{-1}` (row-major:
/// (0,0), (1,0), (1,1), (2,0), (2,1), (2,2)), log normalisers and log weights.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    mean: [[f64; LANES]; 3],
    inv_l: [[f64; LANES]; 6],
    log_norm: [f64; LANES],
    log_weight: [f64; LANES],
}

/// A 3-D [`Gmm`]'s caches, component-minor in blocks of [`LANES`]; K is padded up to a
/// multiple of [`LANES`] with components of log weight `-inf`, whose terms are `-inf`
/// (they add exactly nothing to a log-sum-exp and get responsibility 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Packed3 {
    n_components: usize,
    blocks: Vec<Block>,
}

impl Gmm {
    /// The packed copy of a 3-D mixture's caches; `None` in other dimensions.
    pub fn packed3(&self) -> Option<Packed3> {
        if self.dim != 3 {
            return None;
        }
        let k = self.n_components();
        let pad = Block {
            mean: [[0.0; LANES]; 3],
            inv_l: [[0.0; LANES]; 6],
            log_norm: [0.0; LANES],
            log_weight: [f64::NEG_INFINITY; LANES],
        };
        let mut blocks = vec![pad; k.div_ceil(LANES)];
        for c in 0..k {
            let b = &mut blocks[c / LANES];
            let l = c % LANES;
            for i in 0..3 {
                b.mean[i][l] = self.means[c * 3 + i];
            }
            let inv_l = &self.inv_chol[c * 9..(c + 1) * 9];
            for (slot, ij) in [0, 3, 4, 6, 7, 8].into_iter().enumerate() {
                b.inv_l[slot][l] = inv_l[ij];
            }
            b.log_norm[l] = self.log_norm[c];
            b.log_weight[l] = self.log_weights[c];
        }
        Some(Packed3 {
            n_components: k,
            blocks,
        })
    }
}

impl Packed3 {
    /// Number of (real) components K.
    pub fn n_components(&self) -> usize {
        self.n_components
    }

    /// K rounded up to a multiple of [`LANES`]: the length of a term buffer.
    pub fn padded_len(&self) -> usize {
        self.blocks.len() * LANES
    }

    /// `ln w_k + log N(x; mu_k, Sigma_k)` for every component into `out[..K]` (the bits
    /// of [`Gmm::weighted_log_terms`]) and `-inf` into the padding up to
    /// [`padded_len`](Self::padded_len). Always inlined, so that a caller compiled for
    /// AVX2 runs it on 4 lanes.
    ///
    /// Panics if `out` is shorter than `padded_len()`.
    #[inline(always)]
    pub fn weighted_log_terms(&self, x: [f64; 3], out: &mut [f64]) {
        let out = &mut out[..self.blocks.len() * LANES];
        for (b, o) in self.blocks.iter().zip(out.chunks_exact_mut(LANES)) {
            for l in 0..LANES {
                let d0 = x[0] - b.mean[0][l];
                let d1 = x[1] - b.mean[1][l];
                let d2 = x[2] - b.mean[2][l];
                let z0 = b.inv_l[0][l] * d0;
                let z1 = b.inv_l[1][l] * d0 + b.inv_l[2][l] * d1;
                let z2 = b.inv_l[3][l] * d0 + b.inv_l[4][l] * d1 + b.inv_l[5][l] * d2;
                let mahalanobis_sq = z0 * z0 + z1 * z1 + z2 * z2;
                o[l] = b.log_weight[l] + (b.log_norm[l] - 0.5 * mahalanobis_sq);
            }
        }
    }

    /// [`weighted_log_terms`](Self::weighted_log_terms) of `N` points at once,
    /// point-minor: `x[i][p]` is coordinate `i` of point `p`, and `out[c][p]` becomes the
    /// term of component `c` at point `p` (the same bits), for the K real components.
    ///
    /// Panics if `out` is shorter than K.
    #[inline(always)]
    pub fn weighted_log_terms_points<const N: usize>(
        &self,
        x: &[[f64; N]; 3],
        out: &mut [[f64; N]],
    ) {
        for (c, o) in out[..self.n_components].iter_mut().enumerate() {
            let (b, l) = (&self.blocks[c / LANES], c % LANES);
            let mean = [b.mean[0][l], b.mean[1][l], b.mean[2][l]];
            let a = [
                b.inv_l[0][l],
                b.inv_l[1][l],
                b.inv_l[2][l],
                b.inv_l[3][l],
                b.inv_l[4][l],
                b.inv_l[5][l],
            ];
            let (log_norm, log_weight) = (b.log_norm[l], b.log_weight[l]);
            for p in 0..N {
                let d0 = x[0][p] - mean[0];
                let d1 = x[1][p] - mean[1];
                let d2 = x[2][p] - mean[2];
                let z0 = a[0] * d0;
                let z1 = a[1] * d0 + a[2] * d1;
                let z2 = a[3] * d0 + a[4] * d1 + a[5] * d2;
                let mahalanobis_sq = z0 * z0 + z1 * z1 + z2 * z2;
                o[p] = log_weight + (log_norm - 0.5 * mahalanobis_sq);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3-D mixture with `k` distinct full covariances.
    pub(crate) fn mixture(k: usize) -> Gmm {
        let mut means = Vec::new();
        let mut covariances = Vec::new();
        for c in 0..k {
            let s = c as f64;
            means.extend([0.3 * s, -0.2 * s + 0.1, 0.05 * s * s]);
            let l = [
                [0.4 + 0.01 * s, 0.0, 0.0],
                [0.1 - 0.02 * s, 0.3, 0.0],
                [0.05, -0.1 + 0.01 * s, 0.35],
            ];
            for i in 0..3 {
                for j in 0..3 {
                    covariances.push((0..3).map(|m| l[i][m] * l[j][m]).sum::<f64>());
                }
            }
        }
        let weights = (0..k).map(|c| (c + 1) as f64).collect::<Vec<_>>();
        let total: f64 = weights.iter().sum();
        let weights = weights.iter().map(|w| w / total).collect();
        Gmm::from_flat(3, weights, means, covariances).unwrap()
    }

    #[test]
    fn packed_terms_have_the_scalar_bits_and_pad_with_minus_infinity() {
        for k in [1, 3, 4, 5, 8, 20] {
            let g = mixture(k);
            let p = g.packed3().unwrap();
            assert_eq!(p.n_components(), k);
            assert_eq!(p.padded_len(), k.div_ceil(LANES) * LANES);
            let mut scalar = vec![0.0; k];
            let mut packed = vec![0.0; p.padded_len()];
            for i in 0..300 {
                let t = i as f64;
                let x = [(t * 0.37).sin() * 2.0, (t * 0.11).cos(), 1e-3 * t - 0.1];
                g.weighted_log_terms(&x, &mut scalar);
                p.weighted_log_terms(x, &mut packed);
                for c in 0..k {
                    assert_eq!(scalar[c].to_bits(), packed[c].to_bits(), "k {k} c {c}");
                }
                assert!(packed[k..].iter().all(|t| *t == f64::NEG_INFINITY));
                // The same point in every lane of the point-minor variant.
                let mut lanes = vec![[0.0; 8]; k];
                p.weighted_log_terms_points(&[[x[0]; 8], [x[1]; 8], [x[2]; 8]], &mut lanes);
                for c in 0..k {
                    assert!(lanes[c].iter().all(|t| t.to_bits() == scalar[c].to_bits()));
                }
                let lse = super::super::linalg::log_sum_exp_scaled(&mut packed).0;
                assert_eq!(lse.to_bits(), g.log_pdf(&x).unwrap().to_bits(), "k {k}");
            }
        }
        assert!(Gmm::from_flat(1, vec![1.0], vec![0.0], vec![1.0])
            .unwrap()
            .packed3()
            .is_none());
    }
}
