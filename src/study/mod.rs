//! Runs (and, later, sweeps and ensembles) on top of any [`crate::Stepper`].

pub mod bench;
pub mod estimate;
pub mod fit;
mod run;
pub mod sweep;
pub mod sweep_exec;

pub use run::{
    balance_threshold, run, run_warnings, start_state, Batch, Progress, RunMachine, RunOptions,
    RunOutcome, Status,
};
