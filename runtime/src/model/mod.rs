//! Model files and the model types a controller evaluates: everything that hands a
//! learned model from the toolchain to a controller exactly.
//!
//! - Native files ([`ModelFile`], [`ModelKind`], [`ModelMeta`]): header, postcard payload,
//!   CRC-32 trailer; loading checks every byte (layout in `docs/FORMATS.md`).
//! - Model types: [`RbfBoundary`] (`Gamma` and `dGamma/dx`, allocation-free, on an f64
//!   or f32 path), [`PairBoundaryEvaluator`] (`Gamma` and `dGamma/dq` of an arm pair),
//!   [`WorkspaceModel`] and [`joint_feasibility`], [`LpvDsModel`] (with the Lyapunov
//!   certificate, recomputed on load).
//!
//! Nothing here fits a model; the toolchain's learners convert into these types.
//! The consumer text formats (SVMGrad, `readMatrix`, lpvDS YAML) stay in the toolchain
//! (`tandem::model`): their API is in `ndarray` arrays, and a controller linked against
//! this crate reads the native file.

pub mod boundary;
pub mod error;
pub mod file;
pub mod lpv;
pub mod workspace;

pub use boundary::{
    check_pair_gradients, check_pair_joints, BasisPrecision, PairBoundaryEvaluator, PairOptions,
    RbfBoundary, F32_EXP_ULPS, F32_MAX_DIM, LANES,
};
pub use error::{check_finite, ModelError, ValidationError};
pub use file::{
    utc_timestamp, Model, ModelFile, ModelInfo, ModelKind, ModelMeta, FORMAT_VERSION, HEADER_LEN,
    MAGIC, MAX_FILE_LEN, TRAILER_LEN,
};
pub use lpv::{lyapunov_certificates, LpvDsModel, Lyapunov};
pub use workspace::{joint_feasibility, JointFeasibility, WorkspaceModel};
