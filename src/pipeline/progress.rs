//! How jobs report progress: the learners' [`crate::learn::Progress`] trait (a bar with
//! rate and ETA, or a spinner with a message, on the command line), so the library
//! never prints.

pub use crate::learn::{Progress, Silent};
