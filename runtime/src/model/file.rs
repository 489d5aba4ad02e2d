//! The native model file: a fixed header, a postcard payload and a CRC-32 trailer
//! (byte layout in `docs/FORMATS.md`). This module owns [`ModelKind`], the metadata
//! envelope [`ModelMeta`], [`ModelFile`] (load / save with every integrity check) and
//! the [`ModelInfo`] summary.
//!
//! ```text
//! offset  size  field
//! 0       4     magic "TNDM"
//! 4       2     format version, u16 LE (per kind: 1 boundary and workspace, 2 LPV-DS)
//! 6       1     model kind, u8 (1 boundary, 2 workspace GMM, 3 LPV-DS)
//! 7       8     payload length P, u64 LE
//! 15      P     payload: postcard encoding of (ModelMeta, model fields)
//! 15+P    4     CRC-32 (IEEE, as zlib) of bytes 0 .. 15+P, u32 LE
//! ```

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::gmm::Gmm;
use crate::output::{check_destination, write_file_atomic_as, Owned};

use super::boundary::RbfBoundary;
use super::error::{check_finite, ModelError, ValidationError};
use super::lpv::LpvDsModel;
use super::workspace::WorkspaceModel;

/// First four bytes of every native model file.
pub const MAGIC: [u8; 4] = *b"TNDM";

/// What `--force` may replace at a native model's path: a file with tandem's header.
const NATIVE_FILE: Owned<'static> =
    Owned::FileWithMagic(&MAGIC, "a tandem model file (TNDM header)");
/// The newest format version of any kind (LPV-DS). Each kind has its own
/// ([`ModelKind::format_version`]): a kind's version is bumped when its payload layout
/// changes, so files of the other kinds stay readable by older builds.
pub const FORMAT_VERSION: u16 = 2;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 15;
/// Bytes after the payload (the checksum).
pub const TRAILER_LEN: usize = 4;
/// Files above this size are refused before reading (no model comes near it).
pub const MAX_FILE_LEN: u64 = 1 << 32;

/// What a model file holds (header byte 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// Self-collision boundary `Gamma` (sparse RBF).
    Boundary = 1,
    /// Workspace GMM with its density threshold.
    WorkspaceGmm = 2,
    /// LPV dynamical system (first or second order).
    LpvDs = 3,
}

impl ModelKind {
    pub fn from_byte(b: u8) -> Option<Self> {
        match b {
            1 => Some(ModelKind::Boundary),
            2 => Some(ModelKind::WorkspaceGmm),
            3 => Some(ModelKind::LpvDs),
            _ => None,
        }
    }

    pub fn as_byte(self) -> u8 {
        self as u8
    }

    /// The version of this kind's layout, which this build writes and reads. Version 2
    /// of LPV-DS added the DS order and the Lyapunov data to the payload.
    pub fn format_version(self) -> u16 {
        match self {
            ModelKind::Boundary | ModelKind::WorkspaceGmm => 1,
            ModelKind::LpvDs => 2,
        }
    }

    /// What to do with a file of an older layout of this kind.
    pub fn upgrade_hint(self) -> &'static str {
        match self {
            ModelKind::LpvDs => {
                "version 1 has no DS order or Lyapunov data: re-fit it with `tandem fit lpvds`"
            }
            // Never outdated so far.
            ModelKind::Boundary | ModelKind::WorkspaceGmm => "re-create it with this tandem",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Boundary => "boundary",
            ModelKind::WorkspaceGmm => "workspace GMM",
            ModelKind::LpvDs => "LPV-DS",
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a model came from. Serialised first in every payload, fields in this order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelMeta {
    /// The writing tool and its version, e.g. `tandem 0.1.0`.
    pub tool_version: String,
    /// Creation time, seconds since the Unix epoch (UTC).
    pub created_unix_seconds: u64,
    /// Wall-clock training time in seconds (0 when unknown).
    pub training_seconds: f64,
    /// Hash of the training data set as the data stage prints it (empty when unknown).
    pub dataset_hash: String,
    /// Creation parameters as key / value pairs, in the order given (values may be JSON).
    pub params: Vec<(String, String)>,
}

impl ModelMeta {
    /// Metadata stamped with this tool's version and the current time.
    pub fn now() -> Self {
        ModelMeta {
            tool_version: concat!("tandem ", env!("CARGO_PKG_VERSION")).into(),
            created_unix_seconds: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            ..ModelMeta::default()
        }
    }

    /// Appends a creation parameter.
    pub fn with_param(mut self, key: impl Into<String>, value: impl ToString) -> Self {
        self.params.push((key.into(), value.to_string()));
        self
    }

    /// The first value of parameter `key`.
    pub fn param(&self, key: &str) -> Option<&str> {
        self.params
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Whether a model with this metadata came from the same fit: trained on data with
    /// hash `dataset_hash` and with every parameter in `params` as given (the parameters
    /// that decide a deterministic fit). `Err` says the first difference.
    pub fn same_fit(&self, dataset_hash: &str, params: &[(&str, String)]) -> Result<(), String> {
        if self.dataset_hash != dataset_hash {
            return Err(format!(
                "it was fitted on other data ({}, not {dataset_hash})",
                if self.dataset_hash.is_empty() {
                    "unknown"
                } else {
                    &self.dataset_hash
                }
            ));
        }
        for (key, want) in params {
            match self.param(key) {
                Some(got) if got == want => {}
                Some(got) => return Err(format!("its {key} is {got}, not {want}")),
                None => return Err(format!("it records no {key}")),
            }
        }
        Ok(())
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if !(self.training_seconds.is_finite() && self.training_seconds >= 0.0) {
            return Err(ValidationError::new(
                "meta.training_seconds",
                format!("expected a finite time >= 0, got {}", self.training_seconds),
            ));
        }
        Ok(())
    }
}

/// A model of any kind.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    Boundary(RbfBoundary),
    WorkspaceGmm(WorkspaceModel),
    LpvDs(LpvDsModel),
}

impl Model {
    pub fn kind(&self) -> ModelKind {
        match self {
            Model::Boundary(_) => ModelKind::Boundary,
            Model::WorkspaceGmm(_) => ModelKind::WorkspaceGmm,
            Model::LpvDs(_) => ModelKind::LpvDs,
        }
    }
}

/// A model with its metadata: what a native file holds.
///
/// ```
/// use tandem_runtime::model::{Model, ModelFile, ModelKind, ModelMeta, RbfBoundary};
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("gamma.tndm");
/// let b = RbfBoundary::new(2, 0.5, 0.0, vec![0.0, 1.0], vec![1.0]).unwrap();
/// let file = ModelFile::new(ModelMeta::now().with_param("C", 10.0), Model::Boundary(b));
/// file.save(&path, false).unwrap();
/// let back = ModelFile::load_kind(&path, ModelKind::Boundary).unwrap();
/// assert_eq!(back, file);
/// assert!(file.save(&path, false).is_err()); // no overwrite without force
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    pub meta: ModelMeta,
    pub model: Model,
}

// Payload layouts. Field order is the wire order (postcard writes no names): keep it in
// step with docs/FORMATS.md.
#[derive(Serialize, Deserialize)]
struct Payload<T> {
    meta: ModelMeta,
    model: T,
}

#[derive(Serialize, Deserialize)]
struct BoundaryRepr {
    dim: u64,
    sigma: f64,
    bias: f64,
    weights: Vec<f64>,
    basis: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct GmmRepr {
    dim: u64,
    weights: Vec<f64>,
    means: Vec<f64>,
    covariances: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct WorkspaceRepr {
    gmm: GmmRepr,
    threshold: f64,
}

#[derive(Serialize, Deserialize)]
struct LpvDsRepr {
    gmm: GmmRepr,
    a: Vec<f64>,
    attractor: Vec<f64>,
    order: u8,
    lyapunov: Option<LyapunovRepr>,
}

/// P, eps and the certificate as written; on load the certificate is recomputed from A
/// and P and must agree with the stored one.
#[derive(Serialize, Deserialize)]
struct LyapunovRepr {
    p: Vec<f64>,
    eps: f64,
    certificate: f64,
}

impl GmmRepr {
    fn from_gmm(g: &Gmm) -> Self {
        GmmRepr {
            dim: g.dim() as u64,
            weights: g.weights().to_vec(),
            means: g.means_flat().to_vec(),
            covariances: g.covariances_flat().to_vec(),
        }
    }

    fn into_gmm(self, field: &str) -> Result<Gmm, ValidationError> {
        let dim = usize::try_from(self.dim)
            .map_err(|_| ValidationError::new(format!("{field}.dim"), "too large"))?;
        check_finite(&format!("{field}.weights"), &self.weights)?;
        check_finite(&format!("{field}.means"), &self.means)?;
        check_finite(&format!("{field}.covariances"), &self.covariances)?;
        Gmm::from_flat(dim, self.weights, self.means, self.covariances)
            .map_err(|e| ValidationError::new(field, e.to_string()))
    }
}

fn dim_from(d: u64) -> Result<usize, ValidationError> {
    usize::try_from(d).map_err(|_| ValidationError::new("dim", "too large"))
}

fn encode<T: Serialize>(meta: &ModelMeta, model: T) -> Vec<u8> {
    // postcard only fails on types it cannot represent (none here) or on a full
    // fixed-size buffer (a Vec grows).
    postcard::to_allocvec(&Payload {
        meta: meta.clone(),
        model,
    })
    .unwrap_or_default()
}

fn decode<'a, T: Deserialize<'a>>(
    bytes: &'a [u8],
    path: &Path,
    kind: ModelKind,
) -> Result<Payload<T>, ModelError> {
    let err = |message: String| ModelError::Decode {
        path: path.into(),
        kind,
        message,
    };
    let (payload, rest) =
        postcard::take_from_bytes::<Payload<T>>(bytes).map_err(|e| err(e.to_string()))?;
    if !rest.is_empty() {
        return Err(err(format!(
            "{} unused bytes at the end of the payload",
            rest.len()
        )));
    }
    Ok(payload)
}

impl ModelFile {
    pub fn new(meta: ModelMeta, model: Model) -> Self {
        ModelFile { meta, model }
    }

    pub fn kind(&self) -> ModelKind {
        self.model.kind()
    }

    /// The postcard payload (without header and checksum).
    fn payload(&self) -> Vec<u8> {
        match &self.model {
            Model::Boundary(b) => encode(
                &self.meta,
                BoundaryRepr {
                    dim: b.dim() as u64,
                    sigma: b.sigma(),
                    bias: b.bias(),
                    weights: b.weights().to_vec(),
                    basis: b.basis().to_vec(),
                },
            ),
            Model::WorkspaceGmm(w) => encode(
                &self.meta,
                WorkspaceRepr {
                    gmm: GmmRepr::from_gmm(w.gmm()),
                    threshold: w.threshold(),
                },
            ),
            Model::LpvDs(m) => encode(
                &self.meta,
                LpvDsRepr {
                    gmm: GmmRepr::from_gmm(m.gmm()),
                    a: m.a_flat().to_vec(),
                    attractor: m.attractor().to_vec(),
                    order: m.order() as u8,
                    lyapunov: m.lyapunov().map(|l| LyapunovRepr {
                        p: l.p.clone(),
                        eps: l.eps,
                        certificate: l.certificate,
                    }),
                },
            ),
        }
    }

    /// The complete file contents.
    pub fn to_bytes(&self) -> Vec<u8> {
        let payload = self.payload();
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + TRAILER_LEN);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&self.kind().format_version().to_le_bytes());
        out.push(self.kind().as_byte());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Parses and validates file contents; `path` only names the source in errors.
    /// Checks, in order: magic, version (known to this build), length (truncation,
    /// trailing bytes), checksum, kind, the kind's own version (older: written by an
    /// older tandem), payload decoding, model validation.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ModelError> {
        Self::parse(bytes, path, None)
    }

    /// [`from_bytes`](Self::from_bytes) that also requires the kind `expected`.
    pub fn from_bytes_kind(
        bytes: &[u8],
        path: &Path,
        expected: ModelKind,
    ) -> Result<Self, ModelError> {
        Self::parse(bytes, path, Some(expected))
    }

    fn parse(bytes: &[u8], path: &Path, expected: Option<ModelKind>) -> Result<Self, ModelError> {
        let actual = bytes.len() as u64;
        let prefix = &bytes[..bytes.len().min(4)];
        if prefix != &MAGIC[..prefix.len()] {
            return Err(ModelError::BadMagic {
                path: path.into(),
                found: prefix.to_vec(),
            });
        }
        let truncated = |what, needed: u64| ModelError::Truncated {
            path: path.into(),
            what,
            needed,
            actual,
        };
        if bytes.len() < HEADER_LEN {
            return Err(truncated("the header", HEADER_LEN as u64));
        }
        let version = u16::from_le_bytes([bytes[4], bytes[5]]);
        if !(1..=FORMAT_VERSION).contains(&version) {
            return Err(ModelError::UnsupportedVersion {
                path: path.into(),
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let kind_byte = bytes[6];
        let mut len = [0u8; 8];
        len.copy_from_slice(&bytes[7..15]);
        let payload_len = u64::from_le_bytes(len);
        let needed = payload_len
            .checked_add((HEADER_LEN + TRAILER_LEN) as u64)
            .ok_or_else(|| truncated("the payload length in the header", u64::MAX))?;
        if actual < needed {
            return Err(truncated("the payload and checksum", needed));
        }
        if actual > needed {
            return Err(ModelError::TrailingBytes {
                path: path.into(),
                extra: actual - needed,
            });
        }
        // `needed == actual` fits in usize.
        let end = needed as usize - TRAILER_LEN;
        let stored =
            u32::from_le_bytes([bytes[end], bytes[end + 1], bytes[end + 2], bytes[end + 3]]);
        let computed = crc32fast::hash(&bytes[..end]);
        if stored != computed {
            return Err(ModelError::Checksum {
                path: path.into(),
                stored,
                computed,
            });
        }
        let kind = ModelKind::from_byte(kind_byte).ok_or(ModelError::UnknownKind {
            path: path.into(),
            found: kind_byte,
        })?;
        if let Some(expected) = expected {
            if kind != expected {
                return Err(ModelError::WrongKind {
                    path: path.into(),
                    found: kind,
                    expected,
                });
            }
        }
        let current = kind.format_version();
        if version > current {
            return Err(ModelError::UnsupportedVersion {
                path: path.into(),
                found: version,
                supported: current,
            });
        }
        if version < current {
            return Err(ModelError::OutdatedVersion {
                path: path.into(),
                kind,
                found: version,
                current,
            });
        }
        let payload = &bytes[HEADER_LEN..end];
        let invalid = |e: ValidationError| e.in_file(path);
        let (meta, model) = match kind {
            ModelKind::Boundary => {
                let p: Payload<BoundaryRepr> = decode(payload, path, kind)?;
                let r = p.model;
                let dim = dim_from(r.dim).map_err(invalid)?;
                let b =
                    RbfBoundary::new(dim, r.sigma, r.bias, r.basis, r.weights).map_err(invalid)?;
                (p.meta, Model::Boundary(b))
            }
            ModelKind::WorkspaceGmm => {
                let p: Payload<WorkspaceRepr> = decode(payload, path, kind)?;
                let gmm = p.model.gmm.into_gmm("gmm").map_err(invalid)?;
                let w = WorkspaceModel::new(gmm, p.model.threshold).map_err(invalid)?;
                (p.meta, Model::WorkspaceGmm(w))
            }
            ModelKind::LpvDs => {
                let p: Payload<LpvDsRepr> = decode(payload, path, kind)?;
                let gmm = p.model.gmm.into_gmm("gmm").map_err(invalid)?;
                let mut m =
                    LpvDsModel::with_order(p.model.order.into(), gmm, p.model.a, p.model.attractor)
                        .map_err(invalid)?;
                if let Some(l) = p.model.lyapunov {
                    m = m.with_lyapunov(l.p, l.eps).map_err(invalid)?;
                    let computed = m.certificate().unwrap_or(f64::NAN);
                    // False for a NaN on either side.
                    let agrees = (computed - l.certificate).abs() <= 1e-9 * computed.abs().max(1.0);
                    if !agrees {
                        return Err(invalid(ValidationError::new(
                            "lyapunov.certificate",
                            format!("stored {} but A and P give {computed}", l.certificate),
                        )));
                    }
                }
                (p.meta, Model::LpvDs(m))
            }
        };
        meta.validate().map_err(invalid)?;
        Ok(ModelFile { meta, model })
    }

    /// Reads and validates a model file of any kind.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        Self::parse(&read_limited(path)?, path, None)
    }

    /// Reads a model file that must hold a model of kind `expected`.
    pub fn load_kind(path: &Path, expected: ModelKind) -> Result<Self, ModelError> {
        Self::parse(&read_limited(path)?, path, Some(expected))
    }

    /// Reads a boundary file (kind 1) and returns its boundary, as a controller wants it.
    pub fn load_boundary(path: &Path) -> Result<RbfBoundary, ModelError> {
        match Self::load_kind(path, ModelKind::Boundary)?.model {
            Model::Boundary(b) => Ok(b),
            other => Err(wrong_kind(path, &other, ModelKind::Boundary)),
        }
    }

    /// Reads a workspace GMM file (kind 2) and returns its model.
    pub fn load_workspace(path: &Path) -> Result<WorkspaceModel, ModelError> {
        match Self::load_kind(path, ModelKind::WorkspaceGmm)?.model {
            Model::WorkspaceGmm(w) => Ok(w),
            other => Err(wrong_kind(path, &other, ModelKind::WorkspaceGmm)),
        }
    }

    /// Reads an LPV-DS file (kind 3) and returns its model.
    pub fn load_lpvds(path: &Path) -> Result<LpvDsModel, ModelError> {
        match Self::load_kind(path, ModelKind::LpvDs)?.model {
            Model::LpvDs(m) => Ok(m),
            other => Err(wrong_kind(path, &other, ModelKind::LpvDs)),
        }
    }

    /// Refuses `path` as an output, before any work is done, when it exists and `force`
    /// is not given, or when it is anything but a native model file (which `--force`
    /// alone may replace).
    pub fn check_output(path: &Path, force: bool) -> Result<(), ModelError> {
        Ok(check_destination(path, force, NATIVE_FILE)?)
    }

    /// Writes the file atomically (temporary file in the same directory, then rename);
    /// refuses an existing `path` unless `force`. Metadata is validated first.
    pub fn save(&self, path: &Path, force: bool) -> Result<(), ModelError> {
        self.meta.validate().map_err(|e| e.in_file(path))?;
        Ok(write_file_atomic_as(
            path,
            &self.to_bytes(),
            force,
            NATIVE_FILE,
        )?)
    }

    /// The summary `tandem model info` prints.
    pub fn info(&self) -> ModelInfo {
        let (dim, count, count_name, details) = match &self.model {
            Model::Boundary(b) => (
                b.dim(),
                b.basis_count(),
                "basis vectors",
                vec![
                    ("sigma".to_string(), b.sigma().to_string()),
                    ("bias".to_string(), b.bias().to_string()),
                ],
            ),
            Model::WorkspaceGmm(w) => (
                w.dim(),
                w.gmm().n_components(),
                "components",
                vec![("threshold".to_string(), w.threshold().to_string())],
            ),
            Model::LpvDs(m) => (m.dim(), m.n_components(), "components", {
                let mut d = vec![
                    ("order".to_string(), m.order().to_string()),
                    ("attractor".to_string(), format!("{:?}", m.attractor())),
                ];
                match m.lyapunov() {
                    Some(l) => {
                        d.push(("eps".to_string(), l.eps.to_string()));
                        d.push(("certificate".to_string(), l.certificate.to_string()));
                        d.push(("certified".to_string(), (l.certificate < 0.0).to_string()));
                    }
                    None => d.push(("certificate".to_string(), "none (no P)".to_string())),
                }
                d
            }),
        };
        ModelInfo {
            kind: self.kind(),
            dim,
            count,
            count_name,
            details,
            meta: self.meta.clone(),
        }
    }
}

/// `load_kind` already refused any other kind; this names it all the same rather than
/// panicking, should the two ever disagree.
fn wrong_kind(path: &Path, found: &Model, expected: ModelKind) -> ModelError {
    ModelError::WrongKind {
        path: path.into(),
        found: found.kind(),
        expected,
    }
}

fn read_limited(path: &Path) -> Result<Vec<u8>, ModelError> {
    let len = std::fs::metadata(path)
        .map_err(|e| ModelError::io(path, "read", e))?
        .len();
    if len > MAX_FILE_LEN {
        return Err(ModelError::Export {
            path: path.into(),
            message: format!("{len} bytes is larger than any model ({MAX_FILE_LEN} at most)"),
        });
    }
    std::fs::read(path).map_err(|e| ModelError::io(path, "read", e))
}

/// A model's summary: kind, dimension, counts, key numbers and metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    pub kind: ModelKind,
    /// Features (boundary) or state dimension (GMM, LPV-DS).
    pub dim: usize,
    /// Basis vectors (boundary) or mixture components.
    pub count: usize,
    /// What `count` counts.
    pub count_name: &'static str,
    /// Kind-specific key numbers (sigma, bias, threshold, attractor).
    pub details: Vec<(String, String)>,
    pub meta: ModelMeta,
}

/// `YYYY-MM-DDTHH:MM:SSZ` of a Unix time (proleptic Gregorian calendar, UTC), by the
/// days-to-civil conversion of Howard Hinnant's date algorithms.
pub fn utc_timestamp(unix_seconds: u64) -> String {
    let days = (unix_seconds / 86_400) as i64;
    let secs = unix_seconds % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

impl fmt::Display for ModelInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "kind: {}", self.kind)?;
        writeln!(f, "dimension: {}", self.dim)?;
        writeln!(f, "{}: {}", self.count_name, self.count)?;
        for (k, v) in &self.details {
            writeln!(f, "{k}: {v}")?;
        }
        writeln!(f, "tool: {}", self.meta.tool_version)?;
        let t = self.meta.created_unix_seconds;
        writeln!(f, "created: {} (unix {t} s)", utc_timestamp(t))?;
        writeln!(f, "training time (s): {}", self.meta.training_seconds)?;
        writeln!(f, "dataset hash: {}", self.meta.dataset_hash)?;
        for (k, v) in &self.meta.params {
            writeln!(f, "param {k}: {v}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::utc_timestamp;

    #[test]
    fn timestamps_are_utc_calendar_dates() {
        // Expected values from Python's datetime.utcfromtimestamp.
        assert_eq!(utc_timestamp(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_timestamp(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_timestamp(1_797_434_876), "2026-12-16T15:27:56Z");
        assert_eq!(utc_timestamp(4_102_444_799), "2099-12-31T23:59:59Z");
    }
}
