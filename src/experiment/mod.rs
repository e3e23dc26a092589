//! Experiments built from run specifications: one [`trial`], a parallel [`sweep`] over ω₁, the
//! [`tune`] root finder for a wanted speed, and the [`bench`] harness. Each takes a spec and
//! returns a report; none prints, parses flags or draws a progress bar: progress goes through
//! the [`Progress`] trait (`&()` for none), and SIGINT is the caller's `stop` flag.

pub mod bench;
pub mod map;
pub mod optimize;
pub mod plot;
pub mod robustness;
pub mod shard;
pub mod sweep;
pub mod trial;
pub mod tune;

pub use bench::{bench, BenchReport, BenchSpec};
pub use sweep::{monotone_ranges, monotone_runs, sweep, MonotoneRun, SweepPlan, SweepReport, SweepSpec};
pub use trial::{run_trial, SweepRow};
pub use tune::{tune, TuneReport, TuneSpec};

use crate::error::{Error, Result};

/// Progress of a long experiment, called from worker threads (hence `Sync`). Every method has a
/// no-op default; `()` reports nothing.
pub trait Progress: Sync {
    /// The experiment has `total` units of work (trials, repetitions).
    fn start(&self, _total: u64) {}
    /// `n` more units are done.
    fn advance(&self, _n: u64) {}
    /// A line worth showing (e.g. one repetition's figures).
    fn note(&self, _text: &str) {}
}

impl Progress for () {}

/// Most worker threads a pool takes: each holds a simulation and a thread stack; a million
/// (`--jobs 1000000`) once aborted the process for want of address space.
pub const MAX_JOBS: usize = 1024;

/// Worker threads for `jobs` (`None`: the number of available cores); 0 or more than
/// [`MAX_JOBS`] is an error.
pub fn resolve_jobs(jobs: Option<usize>) -> Result<usize> {
    match jobs {
        Some(0) => Err(Error::input("--jobs must be at least 1")),
        Some(n) if n > MAX_JOBS => Err(Error::input(format!("--jobs must be at most {MAX_JOBS}, got {n}"))),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}
