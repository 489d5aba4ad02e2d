//! Native model files: round trips of every kind, the exact byte layout of a small file,
//! and a rejection (with a typed, file-naming error) of every kind of damage.

use std::path::Path;

use tandem::dataset::OutputError;

use ndarray::{arr1, arr2, arr3};
use tandem::gmm::GaussianMixture;
use tandem::model::{
    LpvDsModel, Model, ModelError, ModelFile, ModelKind, ModelMeta, RbfBoundary, WorkspaceModel,
    FORMAT_VERSION, HEADER_LEN,
};

fn gmm2() -> GaussianMixture {
    GaussianMixture::new(
        arr1(&[0.25, 0.75]).view(),
        arr2(&[[0.5, -1.0], [2.0, 0.125]]).view(),
        arr3(&[[[1.0, 0.5], [0.5, 2.0]], [[0.25, 0.0], [0.0, 4.0]]]).view(),
    )
    .unwrap()
}

fn boundary_file() -> ModelFile {
    let b = RbfBoundary::new(
        3,
        0.7,
        -0.25,
        vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
        vec![1.5, -2.0],
    )
    .unwrap();
    let meta = ModelMeta {
        tool_version: "tandem test".into(),
        created_unix_seconds: 1_700_000_000,
        training_seconds: 12.5,
        dataset_hash: "abc123".into(),
        params: vec![
            ("C".into(), "16.681".into()),
            ("json".into(), "{\"k\":3000}".into()),
        ],
    };
    ModelFile::new(meta, Model::Boundary(b))
}

fn all_kinds() -> Vec<ModelFile> {
    vec![
        boundary_file(),
        ModelFile::new(
            ModelMeta::now().with_param("K", 2),
            Model::WorkspaceGmm(WorkspaceModel::new(gmm2(), 0.0125).unwrap()),
        ),
        ModelFile::new(
            ModelMeta::now(),
            Model::LpvDs(
                LpvDsModel::new(
                    gmm2(),
                    vec![-1.0, 0.5, 0.0, -2.0, -0.5, 0.0, 0.25, -1.0],
                    vec![0.0, 0.1],
                )
                .unwrap(),
            ),
        ),
    ]
}

fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    let end = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

fn load(bytes: &[u8]) -> Result<ModelFile, ModelError> {
    ModelFile::from_bytes(bytes, Path::new("m.tndm"))
}

#[test]
fn every_kind_round_trips_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    for (i, f) in all_kinds().into_iter().enumerate() {
        let p = dir.path().join(format!("{i}.tndm"));
        f.save(&p, false).unwrap();
        assert_eq!(ModelFile::load(&p).unwrap(), f);
        assert_eq!(ModelFile::load_kind(&p, f.kind()).unwrap(), f);
        let info = f.info().to_string();
        assert!(info.starts_with(&format!("kind: {}\n", f.kind())), "{info}");
    }
    // No temporary files are left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
}

#[test]
fn small_boundary_has_the_documented_bytes() {
    let b = RbfBoundary::new(2, 0.5, 0.0, vec![0.0, 1.0], vec![1.0]).unwrap();
    let bytes = ModelFile::new(ModelMeta::default(), Model::Boundary(b)).to_bytes();
    let mut expected: Vec<u8> = b"TNDM".to_vec();
    expected.extend([1, 0]); // version 1, u16 LE
    expected.push(1); // kind: boundary
    expected.extend(55u64.to_le_bytes()); // payload length
                                          // ModelMeta: "" (len 0), 0 s (varint), 0.0 (f64 LE), "" , [] (len 0)
    expected.extend([0, 0]);
    expected.extend(0.0f64.to_le_bytes());
    expected.extend([0, 0]);
    // dim 2 (varint), sigma, bias, weights [1.0], basis [0.0, 1.0]
    expected.push(2);
    expected.extend(0.5f64.to_le_bytes());
    expected.extend(0.0f64.to_le_bytes());
    expected.push(1);
    expected.extend(1.0f64.to_le_bytes());
    expected.push(2);
    expected.extend(0.0f64.to_le_bytes());
    expected.extend(1.0f64.to_le_bytes());
    assert_eq!(expected.len(), HEADER_LEN + 55);
    expected.extend(crc32fast::hash(&expected).to_le_bytes());
    assert_eq!(bytes, expected);
}

#[test]
fn a_flipped_byte_is_a_checksum_error() {
    let good = boundary_file().to_bytes();
    for pos in [HEADER_LEN, HEADER_LEN + 20, good.len() - 5, good.len() - 1] {
        let mut bad = good.clone();
        bad[pos] ^= 0x10;
        let e = load(&bad).unwrap_err();
        assert!(matches!(e, ModelError::Checksum { .. }), "byte {pos}: {e}");
        assert!(
            e.to_string().starts_with("m.tndm: checksum mismatch"),
            "{e}"
        );
    }
}

#[test]
fn truncation_is_reported_as_such() {
    let good = boundary_file().to_bytes();
    for len in [0, 2, 4, 10, HEADER_LEN, good.len() / 2, good.len() - 1] {
        let e = load(&good[..len]).unwrap_err();
        assert!(
            matches!(e, ModelError::Truncated { .. }),
            "{len} bytes: {e}"
        );
        assert!(e.to_string().starts_with("m.tndm: truncated"), "{e}");
    }
}

#[test]
fn trailing_bytes_are_rejected() {
    let mut bytes = boundary_file().to_bytes();
    bytes.push(0);
    let e = load(&bytes).unwrap_err();
    assert!(
        matches!(e, ModelError::TrailingBytes { extra: 1, .. }),
        "{e}"
    );
}

#[test]
fn wrong_magic_future_version_and_unknown_kind() {
    let good = boundary_file().to_bytes();
    let mut bad = good.clone();
    bad[0] = b'X';
    let e = load(&bad).unwrap_err();
    assert!(matches!(e, ModelError::BadMagic { .. }), "{e}");
    assert!(load(b"{\"dim\": 3}").is_err_and(|e| matches!(e, ModelError::BadMagic { .. })));

    let mut future = good.clone();
    future[4] = 2;
    let e = load(&with_crc(future)).unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::UnsupportedVersion {
                found: 2,
                supported: 1,
                ..
            }
        ),
        "{e}"
    );

    let mut unknown = good.clone();
    unknown[6] = 9;
    let e = load(&with_crc(unknown)).unwrap_err();
    assert!(matches!(e, ModelError::UnknownKind { found: 9, .. }), "{e}");
}

/// Each kind carries its own layout version: LPV-DS is at 2 (the DS order and the
/// Lyapunov data joined its payload), the others still at 1.
#[test]
fn versions_are_per_kind_and_old_lpv_files_are_refused_clearly() {
    let files = all_kinds();
    for f in &files {
        let bytes = f.to_bytes();
        let v = u16::from_le_bytes([bytes[4], bytes[5]]);
        assert_eq!(v, f.kind().format_version(), "{}", f.kind());
        assert_eq!(load(&bytes).unwrap(), *f);
    }
    assert_eq!(ModelKind::LpvDs.format_version(), FORMAT_VERSION);
    assert_eq!(ModelKind::Boundary.format_version(), 1);
    assert_eq!(ModelKind::WorkspaceGmm.format_version(), 1);

    // A version-1 LPV-DS file as the first tandem wrote it: the same payload without
    // the trailing `order` (u8) and `lyapunov` (an empty option) fields.
    let lpv = files[2].to_bytes();
    let payload_len = lpv.len() - HEADER_LEN - 4;
    assert_eq!(
        &lpv[HEADER_LEN + payload_len - 2..HEADER_LEN + payload_len],
        [1, 0]
    );
    let mut old = lpv[..HEADER_LEN + payload_len - 2].to_vec();
    old[4..6].copy_from_slice(&1u16.to_le_bytes());
    old[7..15].copy_from_slice(&((payload_len - 2) as u64).to_le_bytes());
    old.extend([0; 4]);
    let old = with_crc(old);
    let e = load(&old).unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::OutdatedVersion {
                kind: ModelKind::LpvDs,
                found: 1,
                current: 2,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with("m.tndm: LPV-DS model of format version 1"),
        "{msg}"
    );
    assert!(
        msg.contains("older tandem") && msg.contains("tandem fit lpvds"),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
    // Even with the new layout behind a version-1 header: the version decides.
    let mut relabelled = lpv.clone();
    relabelled[4] = 1;
    assert!(matches!(
        load(&with_crc(relabelled)).unwrap_err(),
        ModelError::OutdatedVersion { found: 1, .. }
    ));

    // A version no kind has yet.
    let mut future = lpv.clone();
    future[4..6].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    assert!(matches!(
        load(&with_crc(future)).unwrap_err(),
        ModelError::UnsupportedVersion {
            found: 3,
            supported: 2,
            ..
        }
    ));
    let mut zero = lpv;
    zero[4..6].copy_from_slice(&0u16.to_le_bytes());
    assert!(matches!(
        load(&with_crc(zero)).unwrap_err(),
        ModelError::UnsupportedVersion { found: 0, .. }
    ));
}

#[test]
fn wrong_kind_is_rejected_when_a_kind_is_expected() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("gamma.tndm");
    boundary_file().save(&p, false).unwrap();
    let e = ModelFile::load_kind(&p, ModelKind::WorkspaceGmm).unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::WrongKind {
                found: ModelKind::Boundary,
                expected: ModelKind::WorkspaceGmm,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("gamma.tndm") && msg.contains("expected a workspace GMM model"),
        "{msg}"
    );
}

#[test]
fn undecodable_and_invalid_payloads() {
    // Kind (and its version) say LPV-DS, payload is a boundary: the checksum is fine,
    // decoding (or validation) must fail, never panic.
    let mut other = boundary_file().to_bytes();
    other[6] = ModelKind::LpvDs.as_byte();
    other[4..6].copy_from_slice(&ModelKind::LpvDs.format_version().to_le_bytes());
    let e = load(&with_crc(other)).unwrap_err();
    assert!(
        matches!(e, ModelError::Decode { .. } | ModelError::Invalid { .. }),
        "{e}"
    );

    // Payload cut short inside a valid frame.
    let good = boundary_file().to_bytes();
    let payload = &good[HEADER_LEN..good.len() - 4];
    let mut short = good[..HEADER_LEN].to_vec();
    short[7..15].copy_from_slice(&((payload.len() - 3) as u64).to_le_bytes());
    short.extend(&payload[..payload.len() - 3]);
    short.extend([0; 4]);
    let e = load(&with_crc(short)).unwrap_err();
    assert!(matches!(e, ModelError::Decode { .. }), "{e}");

    // Semantic failures: with an empty ModelMeta (12 bytes) and dim < 128, sigma sits at
    // payload offset 13 and bias at 21.
    let b = RbfBoundary::new(2, 0.5, 0.0, vec![0.0, 1.0], vec![1.0]).unwrap();
    let small = ModelFile::new(ModelMeta::default(), Model::Boundary(b)).to_bytes();
    let at = |off: usize| HEADER_LEN + off;
    let mut neg = small.clone();
    neg[at(13)..at(21)].copy_from_slice(&(-1.0f64).to_le_bytes());
    let e = load(&with_crc(neg)).unwrap_err();
    assert!(matches!(e, ModelError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("sigma"), "{e}");
    let mut nan = small.clone();
    nan[at(21)..at(29)].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = load(&with_crc(nan)).unwrap_err();
    assert!(e.to_string().contains("bias"), "{e}");
    // dim 3 with 2 basis values: inconsistent dimensions.
    let mut dim = small.clone();
    dim[at(12)] = 3;
    let e = load(&with_crc(dim)).unwrap_err();
    assert!(
        matches!(e, ModelError::Invalid { .. }) && e.to_string().contains("basis"),
        "{e}"
    );
}

#[test]
fn existing_files_are_kept_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.tndm");
    std::fs::write(&p, b"precious").unwrap();
    // Not a model file: refused with or without force, and left as it was.
    for force in [false, true] {
        let e = boundary_file().save(&p, force).unwrap_err();
        assert!(
            matches!(e, ModelError::Output(OutputError::NotOurs { .. })),
            "{e}"
        );
        assert!(e.to_string().contains("a tandem model file"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"precious");
    }
    // A model file: kept unless forced, then replaced.
    std::fs::remove_file(&p).unwrap();
    boundary_file().save(&p, false).unwrap();
    let e = boundary_file().save(&p, false).unwrap_err();
    assert!(
        matches!(e, ModelError::Output(OutputError::Exists(_))),
        "{e}"
    );
    boundary_file().save(&p, true).unwrap();
    assert_eq!(ModelFile::load(&p).unwrap(), boundary_file());
    let e = ModelFile::load(&dir.path().join("missing.tndm")).unwrap_err();
    assert!(e.to_string().contains("missing.tndm: cannot read"), "{e}");
}

/// Found by fuzzing the loader (`fuzz/`, native_model; the fixture is its input with the
/// length and checksum made to match): an LPV-DS file whose A and P are so large that
/// `A_k^T P + P A_k` overflows loaded (its stored certificate "agreed" with the infinite
/// computed one within a tolerance scaled by infinity), then its own re-encoding failed
/// to load. Such models are refused on construction now.
#[test]
fn overflowing_lyapunov_certificates_are_refused() {
    let bytes = include_bytes!("../fixtures/fuzz-lpv-certificate-overflow.tndm");
    let e = load(bytes).unwrap_err();
    assert!(matches!(e, ModelError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("lyapunov.certificate"), "{e}");

    let p = vec![1e10, 0.0, 0.0, 1e10];
    for big in [-1.7e308, 1.7e308] {
        // The first component overflows to an infinite or NaN certificate.
        let a = vec![big, 0.0, 0.0, -1.0, -1.0, 0.0, 0.0, -1.0];
        let m = LpvDsModel::new(gmm2(), a, vec![0.0, 0.1]).unwrap();
        let e = m.with_lyapunov(p.clone(), 1e-3).unwrap_err();
        assert_eq!(e.field, "lyapunov.certificate", "{e}");
    }
    // The same shapes at sane sizes are fine.
    let a = vec![-2.0, 0.0, 0.0, -1.0, -1.0, 0.0, 0.0, -1.0];
    let m = LpvDsModel::new(gmm2(), a, vec![0.0, 0.1]).unwrap();
    let m = m.with_lyapunov(p, 1e-3).unwrap();
    assert!(m.certificate().unwrap() < 0.0);
}
