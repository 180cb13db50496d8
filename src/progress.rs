//! How the library tells the user what it is doing without printing: the command
//! passes a [`Progress`] down, and the library calls it. The command decides where it
//! goes (bars on a terminal, one line per stage in a log, nothing at all).

/// Progress of a long job. Implementations must be cheap to call from worker threads.
pub trait Progress: Sync {
    /// A stage of the job begins (`ingest data/raw/demo`, `fit: folds and bootstrap`).
    fn stage(&self, what: &str);
    /// `len` steps of work begin under the current stage; `step` is called once for
    /// each, from any thread, then `done`.
    fn start(&self, what: &str, len: u64);
    fn step(&self);
    fn done(&self);
}

/// Progress that goes nowhere: for tests, benchmarks and library callers.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {
    fn stage(&self, _: &str) {}
    fn start(&self, _: &str, _: u64) {}
    fn step(&self) {}
    fn done(&self) {}
}
