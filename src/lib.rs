//! tandem: learns the models a coordinated multi-arm robot controller needs.
pub mod gmm;
pub mod kinematics;
pub mod model;
pub mod sca;
