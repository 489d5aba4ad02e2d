//! tandem: learns the models a coordinated multi-arm robot controller needs.
//!
//! Modules follow the data flow: [`kinematics`] (robots, setups, FK, Jacobians) ->
//! [`sca`] (grids, labels, pairing) -> [`dataset`] (files, splits) -> learners
//! ([`svm`], [`gmm`], [`lpvds`]) -> [`model`] (files, exports, runtime evaluation) ->
//! [`verify`] (closed-loop check of a boundary under the paper's QP controller) ->
//! [`report`] (metrics, gates, plots) -> [`pipeline`] (every stage as a typed job, and
//! `tandem run`). [`learn`] is the interface the learners share; below them all,
//! [`util`] holds the seeded hashes and generator that several stages share.
pub mod dataset;
pub mod gmm;
pub mod kinematics;
pub mod learn;
pub mod lpvds;
pub mod model;
pub mod pipeline;
pub mod report;
pub mod sca;
pub mod svm;
pub mod util;
pub mod verify;
