//! tandem: learns the models a coordinated multi-arm robot controller needs.
pub mod kinematics;
pub mod svm;
