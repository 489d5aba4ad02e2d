//! Conversions from the learners' models to the runtime types (and back where useful).
//! The model module sits after the learners in the data flow, so the conversions live
//! here: [`svm::SparseRbfModel`] <-> [`RbfBoundary`], [`lpvds::LpvDs`] <-> [`LpvDsModel`]
//! (back, so a saved model is evaluated with the learner's metrics).
//!
//! An [`lpvds::LpvDs`] schedules on the state relative to the attractor; the runtime
//! model (like ds-opt and the readMatrix consumer) on the absolute state, so the GMM
//! means' position part is shifted by the attractor. P, eps and the order are kept; the
//! certificate is recomputed by [`LpvDsModel::with_lyapunov`].
//!
//! Also the ndarray view of a runtime model's matrices ([`lpvds_a_view`]; the GMM's are
//! `gmm::means_view` and `gmm::covariances_view`): the runtime crate has no ndarray.

use ndarray::{Array2, Array3, ArrayView3};

use crate::gmm::{covariances_view, means_view, GaussianMixture};
use crate::lpvds;
use crate::svm;

use super::boundary::RbfBoundary;
use super::error::ValidationError;
use super::lpv::LpvDsModel;

impl TryFrom<&svm::SparseRbfModel> for RbfBoundary {
    type Error = ValidationError;

    fn try_from(m: &svm::SparseRbfModel) -> Result<Self, ValidationError> {
        // `iter` walks the k x d basis in logical (row-major) order whatever its layout.
        RbfBoundary::new(
            m.dim(),
            m.sigma,
            m.bias,
            m.basis.iter().copied().collect(),
            m.weights.to_vec(),
        )
    }
}

impl TryFrom<&RbfBoundary> for svm::SparseRbfModel {
    type Error = ValidationError;

    fn try_from(b: &RbfBoundary) -> Result<Self, ValidationError> {
        let basis = Array2::from_shape_vec((b.basis_count(), b.dim()), b.basis().to_vec())
            .map_err(|e| ValidationError::new("basis", e.to_string()))?;
        svm::SparseRbfModel::new(b.sigma(), b.bias(), basis, b.weights().to_vec().into())
            .map_err(|e| ValidationError::new("boundary", e.to_string()))
    }
}

impl TryFrom<&lpvds::LpvDs> for LpvDsModel {
    type Error = ValidationError;

    fn try_from(m: &lpvds::LpvDs) -> Result<Self, ValidationError> {
        let g = m.gmm();
        let d = m.dim();
        let mut means = g.means().to_owned();
        for mut row in means.outer_iter_mut() {
            for (v, t) in row.iter_mut().zip(m.attractor()) {
                *v += t;
            }
        }
        let covs: Array3<f64> = g.covariances().to_owned();
        let weights = ndarray::ArrayView1::from(g.weights());
        let gmm = GaussianMixture::new(weights, means.view(), covs.view())
            .map_err(|e| ValidationError::new("gmm", e.to_string()))?;
        let n = m.state_dim();
        let a: Vec<f64> = m
            .a_matrices()
            .iter()
            .flat_map(|ak| (0..n * n).map(move |i| ak[(i / n, i % n)]))
            .collect();
        let p = m.p_matrix();
        let p: Vec<f64> = (0..n * n).map(|i| p[(i / n, i % n)]).collect();
        debug_assert_eq!(n, d * m.order().as_usize());
        LpvDsModel::with_order(m.order().as_usize(), gmm, a, m.attractor().to_vec())?
            .with_lyapunov(p, m.eps())
    }
}

/// Back to the learner's type, for its reproduction metrics. The model must carry P
/// (every saved fit does); the learner's constraint is not stored in a runtime model,
/// so it is recorded as [`lpvds::ConstraintKind::GivenP`] (the model's own P).
impl TryFrom<&LpvDsModel> for lpvds::LpvDs {
    type Error = ValidationError;

    fn try_from(m: &LpvDsModel) -> Result<Self, ValidationError> {
        let l = m
            .lyapunov()
            .ok_or_else(|| ValidationError::new("p", "the model carries no Lyapunov matrix"))?;
        let g = m.gmm();
        let mut means = means_view(g).to_owned();
        for mut row in means.outer_iter_mut() {
            for (v, t) in row.iter_mut().zip(m.attractor()) {
                *v -= t;
            }
        }
        let gmm = GaussianMixture::new(
            ndarray::ArrayView1::from(g.weights()),
            means.view(),
            covariances_view(g),
        )
        .map_err(|e| ValidationError::new("gmm", e.to_string()))?;
        let order = if m.order() == 2 {
            lpvds::Order::Second
        } else {
            lpvds::Order::First
        };
        lpvds::LpvDs::new(
            order,
            gmm,
            m.a_flat().to_vec(),
            l.p.clone(),
            m.attractor().to_vec(),
            l.eps,
            lpvds::ConstraintKind::GivenP,
        )
        .map_err(|e| ValidationError::new("lpvds", e.to_string()))
    }
}

/// The matrices `A_k` of a runtime LPV-DS as a `K x N x N` array.
pub fn lpvds_a_view(m: &LpvDsModel) -> ArrayView3<'_, f64> {
    let n = m.state_dim();
    ArrayView3::from_shape((m.n_components(), n, n), m.a_flat())
        .expect("shape validated on construction")
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{arr1, arr2};

    fn sparse() -> svm::SparseRbfModel {
        svm::SparseRbfModel::new(
            0.7,
            -0.3,
            arr2(&[[0.0, 1.0, 2.0], [0.5, -0.5, 0.25], [1.0, 1.0, -1.0]]),
            arr1(&[1.5, -2.0, 0.75]),
        )
        .unwrap()
    }

    #[test]
    fn sparse_rbf_to_boundary_keeps_gamma_and_gradient() {
        let s = sparse();
        let b = RbfBoundary::try_from(&s).unwrap();
        let mut g = [0.0; 3];
        let mut gs = ndarray::Array1::zeros(3);
        for x in [[0.1, 0.2, 0.3], [1.0, -1.0, 0.5], [0.0, 1.0, 2.0]] {
            let gamma = b.gamma(&x).unwrap();
            assert!((gamma - s.decision(arr1(&x).view()).unwrap()).abs() <= 1e-12);
            let gamma2 = b.gamma_gradient(&x, &mut g).unwrap();
            let gamma_s = s.gradient(arr1(&x).view(), gs.view_mut()).unwrap();
            assert!((gamma2 - gamma_s).abs() <= 1e-12);
            for (a, e) in g.iter().zip(gs.iter()) {
                assert!((a - e).abs() <= 1e-12, "{a} vs {e}");
            }
        }
        let back = svm::SparseRbfModel::try_from(&b).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn transposed_basis_is_read_logically() {
        let s = sparse();
        let t = svm::SparseRbfModel {
            basis: s.basis.t().to_owned().reversed_axes(),
            ..s.clone()
        };
        assert_eq!(
            RbfBoundary::try_from(&t).unwrap(),
            RbfBoundary::try_from(&s).unwrap()
        );
    }

    fn two_component_gmm(n: usize) -> GaussianMixture {
        let mut means = Array2::zeros((2, n));
        means[(0, 0)] = 1.0;
        means[(1, 1)] = -1.0;
        let mut covs = Array3::zeros((2, n, n));
        for k in 0..2 {
            for i in 0..n {
                covs[(k, i, i)] = 0.5 + k as f64;
            }
        }
        GaussianMixture::new(arr1(&[0.4, 0.6]).view(), means.view(), covs.view()).unwrap()
    }

    #[test]
    fn first_order_lpvds_converts_with_equal_velocity() {
        let a = vec![-1.0, 0.5, -0.5, -2.0, -3.0, 0.0, 0.2, -1.0];
        let p = vec![1.0, 0.0, 0.0, 1.0];
        let m = lpvds::LpvDs::new(
            lpvds::Order::First,
            two_component_gmm(2),
            a,
            p,
            vec![0.3, -0.2],
            1e-3,
            lpvds::ConstraintKind::O1,
        )
        .unwrap();
        let r = LpvDsModel::try_from(&m).unwrap();
        assert_eq!(r.order(), 1);
        let cert = r.certificate().unwrap();
        assert!((cert - m.certificate()).abs() <= 1e-12);
        assert!(r.is_certified());
        let mut ev = m.evaluator();
        let (mut theta, mut v, mut w) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for x in [[0.0, 0.0], [1.5, -0.7], [-2.0, 3.0], [0.3, -0.2]] {
            ev.velocity(&x, &mut v).unwrap();
            r.velocity(&x, &mut theta, &mut w).unwrap();
            for (a, e) in v.iter().zip(&w) {
                assert!((a - e).abs() <= 1e-12 * (1.0 + e.abs()), "{v:?} vs {w:?}");
            }
        }
    }

    #[test]
    fn second_order_lpvds_keeps_order_p_and_acceleration() {
        // A_k = [[0, I], [A1, A2]] with d = 1.
        let a = vec![0.0, 1.0, -2.0, -3.0, 0.0, 1.0, -1.0, -2.0];
        let p = vec![3.0, 0.5, 0.5, 1.0];
        let m = lpvds::LpvDs::new(
            lpvds::Order::Second,
            two_component_gmm(2),
            a,
            p.clone(),
            vec![0.25],
            1e-4,
            lpvds::ConstraintKind::GivenP,
        )
        .unwrap();
        let r = LpvDsModel::try_from(&m).unwrap();
        assert_eq!(r.order(), 2);
        assert_eq!(r.lyapunov().unwrap().p, p);
        assert_eq!(r.lyapunov().unwrap().eps, 1e-4);
        assert!((r.certificate().unwrap() - m.certificate()).abs() <= 1e-12);
        let mut ev = m.evaluator();
        let (mut theta, mut z, mut acc, mut acc2) = ([0.0; 2], [0.0; 2], [0.0; 1], [0.0; 1]);
        for (x, v) in [(0.0, 0.0), (1.0, -0.5), (-2.0, 0.7)] {
            ev.acceleration(&[x], &[v], &mut acc).unwrap();
            r.acceleration(&[x], &[v], &mut theta, &mut z, &mut acc2)
                .unwrap();
            assert!((acc[0] - acc2[0]).abs() <= 1e-12 * (1.0 + acc[0].abs()));
        }
        let mut vel = [0.0; 1];
        assert!(r.velocity(&[0.0], &mut theta, &mut vel).is_err());
        // And back: the same accelerations, P and certificate.
        let back = lpvds::LpvDs::try_from(&r).unwrap();
        assert_eq!(back.order(), lpvds::Order::Second);
        assert!((back.certificate() - m.certificate()).abs() <= 1e-12);
        let mut eb = back.evaluator();
        for (x, v) in [(0.0, 0.0), (1.0, -0.5), (-2.0, 0.7)] {
            ev.acceleration(&[x], &[v], &mut acc).unwrap();
            eb.acceleration(&[x], &[v], &mut acc2).unwrap();
            assert!((acc[0] - acc2[0]).abs() <= 1e-12 * (1.0 + acc[0].abs()));
        }
        let bare =
            LpvDsModel::with_order(2, r.gmm().clone(), r.a_flat().to_vec(), vec![0.25]).unwrap();
        assert_eq!(lpvds::LpvDs::try_from(&bare).unwrap_err().field, "p");
    }

    #[test]
    fn certificate_is_recomputed_and_checked_on_load() {
        use crate::model::{Model, ModelError, ModelFile, ModelMeta};
        let a = vec![-1.0, 0.5, -0.5, -2.0, -3.0, 0.0, 0.2, -1.0];
        let r = LpvDsModel::new(two_component_gmm(2), a, vec![0.3, -0.2])
            .unwrap()
            .with_lyapunov(vec![1.0, 0.0, 0.0, 1.0], 1e-3)
            .unwrap();
        let file = ModelFile::new(ModelMeta::default(), Model::LpvDs(r));
        let mut bytes = file.to_bytes();
        let path = std::path::Path::new("ds.tndm");
        assert_eq!(ModelFile::from_bytes(&bytes, path).unwrap(), file);
        // Change A_1[0][0] (-3.0 -> -3.5) and re-seal the checksum: the stored
        // certificate no longer matches A and P.
        let needle = (-3.0f64).to_le_bytes();
        let at = bytes.windows(8).position(|w| w == needle).unwrap();
        bytes[at..at + 8].copy_from_slice(&(-0.25f64).to_le_bytes());
        let end = bytes.len() - 4;
        let crc = crc32fast::hash(&bytes[..end]);
        bytes[end..].copy_from_slice(&crc.to_le_bytes());
        let err = ModelFile::from_bytes(&bytes, path).unwrap_err();
        assert!(matches!(err, ModelError::Invalid { .. }), "{err}");
        assert!(err.to_string().contains("certificate"), "{err}");
    }
}
