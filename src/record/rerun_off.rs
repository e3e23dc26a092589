//! The Rerun sink's stand-in for builds without the `rerun` feature (the Python package's, so that
//! `pip install ./python` does not build the Rerun SDK's ~400 crates): the same flags and types,
//! and a one-line input error when a Rerun sink is asked for. The main job's default recording
//! (an `.rrd` under `runs/` when no sink is given) is skipped with a warning (in `cli::run`).

use std::path::Path;

use super::Recorder;
use crate::error::{Error, Result};

pub use super::rerun_sinks::{find_on_path, RerunSinks, APP_ID, DEFAULT_CONNECT_URL, NOT_BUILT, VIEWER_MISSING};

impl RerunSinks {
    /// A Rerun sink asked for is bad input here (exit code 2).
    pub fn validate(&self, _force: bool) -> Result<()> {
        if self.any() {
            return Err(Error::input(NOT_BUILT));
        }
        Ok(())
    }

    /// No sink: an error if one was asked for (the CLI asks for no default recording here).
    pub fn recorder(&self, _default_rrd: Option<&Path>, _warnings: &mut Vec<String>) -> Result<Option<Box<dyn Recorder>>> {
        self.validate(true)?;
        Ok(None)
    }
}
