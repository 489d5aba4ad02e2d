//! Model files, exports and runtime evaluation: everything that hands a learned model to
//! a controller exactly.
//!
//! - Native files ([`ModelFile`], [`ModelKind`], [`ModelMeta`]) and the runtime types
//!   ([`RbfBoundary`], [`PairBoundaryEvaluator`], [`WorkspaceModel`] and
//!   [`joint_feasibility`], [`LpvDsModel`]) are the runtime crate's
//!   (`tandem_runtime::model`, which a controller links without the toolchain), re-exported
//!   here under the toolchain's paths.
//! - Exports to the authors' C++ runtimes (docs/FORMATS.md), with strict readers:
//!   SVMGrad model and test data ([`svmgrad`]), `readMatrix` files ([`matrix`]), lpvDS
//!   YAML ([`yaml`]). These stay here: their API is in `ndarray` arrays. Next to an
//!   SVMGrad file, [`svmgrad_arms`] says which arm's spheres are which features.
//!
//! The learning modules' models (`svm`, `lpvds`) convert into the plain types through
//! the `TryFrom` impls of [`convert`]. [`fit_workspace_model`] is the learner
//! `gmm::fit_workspace_model`, re-exported at its former path.

pub mod convert;
pub mod matrix;
pub mod svmgrad;
pub mod svmgrad_arms;
pub mod text;
pub mod yaml;

pub use tandem_runtime::model::{boundary, error, file, lpv, workspace};

pub use boundary::{
    check_pair_gradients, check_pair_joints, BasisPrecision, PairBoundaryEvaluator, PairOptions,
    RbfBoundary, F32_EXP_ULPS, F32_MAX_DIM, LANES,
};
pub use convert::lpvds_a_view;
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
pub use svmgrad_arms::{arms_sidecar_path, ArmFeatures, SvmgradArms};
pub use text::{format_number, write_number};
pub use workspace::{joint_feasibility, JointFeasibility, WorkspaceModel};
pub use yaml::{format_lpvds_yaml, java_double, lpvds_model_yaml, write_lpvds_yaml, LpvDsYaml};

pub use crate::gmm::{fit_workspace_model, WorkspaceFit, DEFAULT_THRESHOLD_QUANTILE};
