//! Model files and the runtime library: everything that hands a learned model to a
//! controller exactly.
//!
//! - Native files ([`ModelFile`], [`ModelKind`], [`ModelMeta`]): header, postcard payload,
//!   CRC-32 trailer; loading checks every byte (layout in `docs/FORMATS.md`).
//! - Runtime types: [`RbfBoundary`] (`Gamma` and `dGamma/dx`, allocation-free, on an f64
//!   or f32 path), [`PairBoundaryEvaluator`] (`Gamma` and `dGamma/dq` of an arm pair),
//!   [`WorkspaceModel`] and [`joint_feasibility`], [`LpvDsModel`].
//! - Exports to the authors' C++ runtimes (REFERENCE.md §4), with strict readers:
//!   SVMGrad model and test data ([`svmgrad`]), `readMatrix` files ([`matrix`]), lpvDS
//!   YAML ([`yaml`]).
//!
//! The learning modules' models (`svm`, `lpvds`) convert into these plain types through
//! the `TryFrom` impls of [`convert`]; nothing else here depends on them.
//! The GMM (`gmm`) is shared: [`fit_workspace_model`] fits a workspace model from points.

pub mod boundary;
pub mod convert;
pub mod error;
pub mod file;
pub mod lpv;
pub mod matrix;
pub mod svmgrad;
pub mod text;
pub mod workspace;
pub mod yaml;

pub use boundary::{
    check_pair_gradients, check_pair_joints, BasisPrecision, PairBoundaryEvaluator, PairOptions,
    RbfBoundary, F32_EXP_ULPS, F32_MAX_DIM, LANES,
};
pub use error::{ModelError, ValidationError};
pub use file::{
    Model, ModelFile, ModelInfo, ModelKind, ModelMeta, FORMAT_VERSION, HEADER_LEN, MAGIC,
    TRAILER_LEN,
};
pub use lpv::{lyapunov_certificates, LpvDsModel, Lyapunov};
pub use matrix::{
    export_lpvds_matrices, export_workspace_gmm, format_matrix, lpvds_matrix_files, parse_matrix,
    read_matrix, workspace_gmm_files, write_matrix, LPVDS_FILES, MAX_MATRIX_NUMBERS,
    WORKSPACE_FILES,
};
pub use svmgrad::{
    compare_with_test_data, format_svmgrad, format_svmgrad_test_data, parse_svmgrad,
    parse_svmgrad_test_data, read_svmgrad, read_svmgrad_test_data, write_svmgrad,
    write_svmgrad_test_data, SvmGradTestData, TestDataComparison,
};
pub use text::{format_number, write_number};
pub use workspace::{
    fit_workspace_model, joint_feasibility, JointFeasibility, WorkspaceFit, WorkspaceModel,
    DEFAULT_THRESHOLD_QUANTILE,
};
pub use yaml::{format_lpvds_yaml, java_double, lpvds_model_yaml, write_lpvds_yaml, LpvDsYaml};
