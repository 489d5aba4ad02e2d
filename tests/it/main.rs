//! The integration tests, one module per former `tests/*.rs` file, in one test binary:
//! each test binary links the whole library and its dependencies, and the 29 separate
//! ones took three times as long to build (212 s against 68 s wall, 159 against 72
//! CPU-s, from a built library on the 2-core machine). One file's tests:
//! `cargo test --test it sca_cli::`; one test: its full name, e.g.
//! `cargo test --test it cli::fk_in_degrees_equals_fk_in_radians`.

mod common;

mod bad_inputs;
mod bad_meshes;
mod cli;
mod cv_grid_cli;
mod doc_commands;
mod eval_cli;
mod eval_kinds;
mod fender_setup;
mod fk_fixtures;
mod gmm;
mod kinematics_properties;
mod labels_baseline;
mod lasa;
mod lpvds;
mod mesh_distance;
mod model_exports;
mod model_files;
mod model_runtime;
mod models_cli;
mod pipeline_jobs;
mod query_cli;
mod runtime_crate;
mod sca;
mod sca_cli;
mod setup_cli;
mod shipped_models;
mod split_leak;
mod svm;
mod svmgrad_sidecar;
mod urdf_robots;
mod verify;
mod verify_cli;
mod verify_targets;
mod workspace_cli;
