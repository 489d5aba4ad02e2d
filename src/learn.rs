//! The learner interface every learning module implements (`svm`, `gmm`, `lpvds`), in
//! the linfa manner: hyper-parameters are a plain struct built with chained setters;
//! [`Params::check`] validates them into [`Checked`] parameters, the only kind that
//! fits; [`Fit::fit`] takes the data and a [`Progress`] and gives the model.
//!
//! ```
//! use tandem::learn::{Fit, Params, Silent};
//! use tandem::gmm::GmmParams;
//! let points = ndarray::array![[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [5.1, 5.0]];
//! let checked = GmmParams::new(2).seed(1).check().unwrap();
//! let fit = checked.fit(&points.view(), &mut Silent).unwrap();
//! assert_eq!(fit.model.n_components(), 2);
//! assert!(GmmParams::new(0).check().is_err());
//! ```
//!
//! [`Progress`] is also how the pipeline's jobs report: one trait, fed to indicatif by
//! the command line.

use std::ops::Deref;

/// Receives the progress of long work. Every method has a default that ignores it.
/// `Send`, so that work spread over threads can report through a lock.
pub trait Progress: Send {
    /// A counted phase begins; counts are in `unit`s (`pairs decided`, `K fitted`).
    fn start(&mut self, _unit: &str) {}
    /// `done` of `total` units are finished.
    fn update(&mut self, _done: u64, _total: u64) {}
    /// What the work is doing now, for work that is not counted (a solver's iteration).
    fn message(&mut self, _text: &str) {}
    /// The phase is over: a bar is cleared.
    fn finish(&mut self) {}
}

/// Progress nobody watches.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {}

/// Hyper-parameters of a learner.
pub trait Params: Clone + Sized {
    type Error;

    /// Validates the parameters on their own (checks against the data happen in the
    /// fit), giving the checked set that can fit.
    fn check(&self) -> Result<Checked<Self>, Self::Error>;
}

/// Parameters that passed [`Params::check`]. Read them through `Deref`; change them only
/// by checking a modified copy again.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked<P>(P);

impl<P> Checked<P> {
    /// Only a `Params::check` implementation vouches for its parameters.
    pub(crate) fn vouched(params: P) -> Self {
        Checked(params)
    }

    pub fn into_inner(self) -> P {
        self.0
    }
}

impl<P> Deref for Checked<P> {
    type Target = P;

    fn deref(&self) -> &P {
        &self.0
    }
}

/// A learner fitting a model to data of type `D`.
pub trait Fit<D: ?Sized> {
    type Model;
    type Error;

    fn fit(&self, data: &D, progress: &mut dyn Progress) -> Result<Self::Model, Self::Error>;
}
