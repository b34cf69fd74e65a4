//! Runs (and, later, sweeps and ensembles) on top of any [`crate::Stepper`].

pub mod aggregate;
pub mod bench;
pub mod checkpoint;
pub mod device;
pub mod estimate;
pub mod merge;
mod run;
pub mod summary;
pub mod sweep;
pub mod sweep_exec;
pub mod validate;

pub use run::{
    balance_threshold, batch_cap, run, run_warnings, start_state, Batch, Progress, RunMachine,
    RunOptions, RunOutcome, Status, PIECE_SECONDS,
};
