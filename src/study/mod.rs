//! Runs (and, later, sweeps and ensembles) on top of any [`crate::Stepper`].

pub mod bench;
pub mod fit;
mod run;
pub mod sweep;
pub mod sweep_exec;

pub use run::{run, start_state, Batch, Progress, RunMachine, RunOptions, RunOutcome, Status};
