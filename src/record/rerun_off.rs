//! The Rerun sink's stand-in for builds without the `rerun` feature (the Python package's, so that
//! `pip install ./python` does not build the Rerun SDK's ~400 crates): the same flags and types,
//! and a one-line input error when a Rerun sink is asked for. The main job's default recording
//! (an `.rrd` under `runs/` when no sink is given) is skipped with a warning (in `cli::run`).

use std::path::{Path, PathBuf};

use super::Recorder;
use crate::error::{Error, Result};

/// Rerun application id of every recording.
pub const APP_ID: &str = "quadcpg";
/// Default viewer address of `--connect` without a URL.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// The message when `--spawn` cannot find the viewer.
pub const VIEWER_MISSING: &str = "the Rerun viewer was not found on PATH; install it with `pip install rerun-sdk==0.36.3`";
/// What a Rerun flag gets in this build.
pub const NOT_BUILT: &str = "this build of quadcpg has no Rerun sink (built without the `rerun` feature): use --mcap PATH, or the quadcpg binary of a default build";

/// Where a run's Rerun stream would go (the flags, as in a default build).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RerunSinks {
    pub spawn: bool,
    pub connect: Option<String>,
    pub rrd: Option<PathBuf>,
    pub recording_id: Option<String>,
    pub log_wall_time: bool,
    pub viewer_log: Option<PathBuf>,
    pub no_footer: bool,
}

impl RerunSinks {
    /// Whether any Rerun sink was asked for.
    pub fn any(&self) -> bool {
        self.spawn || self.connect.is_some() || self.rrd.is_some()
    }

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

/// The first executable called `name` on PATH.
pub fn find_on_path(name: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.metadata().map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0).unwrap_or(false))
}
