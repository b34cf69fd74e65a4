//! Runs (and, later, sweeps and ensembles) on top of any [`crate::Stepper`].

pub mod bench;
pub mod fit;
mod run;

pub use run::{run, start_state, Progress, RunOptions, RunOutcome, Status};
