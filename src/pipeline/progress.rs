//! How long work reports progress: one trait the jobs call and the command line feeds
//! to indicatif (a bar with rate and ETA, or a spinner with a message), so the library
//! never prints.

/// Receives a job's progress. Every method has a default that ignores it. `Send`, so
/// that work spread over threads can report through a lock.
pub trait Progress: Send {
    /// A counted phase begins; counts are in `unit`s (`pairs decided`, `K fitted`).
    fn start(&mut self, _unit: &str) {}
    /// `done` of `total` units are finished.
    fn update(&mut self, _done: u64, _total: u64) {}
    /// What the job is doing now, for work that is not counted (a solver's iteration).
    fn message(&mut self, _text: &str) {}
    /// The phase is over: a bar is cleared.
    fn finish(&mut self) {}
}

/// Progress nobody watches.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {}
