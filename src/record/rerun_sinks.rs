//! The Rerun flags as plain values, and what both builds share: the default build's sink
//! (`rerun.rs`) and the stand-in of a build without the `rerun` feature (`rerun_off.rs`) add
//! their own `validate` and `recorder` to [`RerunSinks`].

use std::path::PathBuf;

/// Rerun application id of every recording.
pub const APP_ID: &str = "quadcpg";
/// Default viewer address of `--connect` without a URL.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// What a Rerun flag gets in a build without the sink (`rerun_off.rs`).
pub const NOT_BUILT: &str = "this build of quadcpg has no Rerun sink (built without the `rerun` feature): use --mcap PATH, or the quadcpg binary of a default build";
/// The message when `--spawn` cannot find the viewer.
pub const VIEWER_MISSING: &str = "the Rerun viewer was not found on PATH; install it with `pip install rerun-sdk==0.36.3`";

/// Where a run's Rerun stream goes (the `run`/`replay` flags `--spawn`, `--connect`, `--rrd`,
/// `--recording-id`, `--log-wall-time`, as plain values).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RerunSinks {
    /// Open the Rerun viewer (the `rerun` binary on PATH) and stream the run to it.
    pub spawn: bool,
    /// Stream to a running Rerun viewer at this URL.
    pub connect: Option<String>,
    /// Save a Rerun recording (.rrd).
    pub rrd: Option<PathBuf>,
    /// Fixed recording id (reproducible files; the viewer merges recordings with the same id).
    pub recording_id: Option<String>,
    /// Also log a wall-clock `log_time` timeline.
    pub log_wall_time: bool,
    /// Where a spawned viewer's own output goes (`None`: this terminal).
    pub viewer_log: Option<PathBuf>,
    /// Leave the RRD footer out (memory stays flat for very long runs; Rerun's own tools then
    /// need `--check-footers false`).
    pub no_footer: bool,
}

impl RerunSinks {
    /// Whether any Rerun sink was asked for.
    pub fn any(&self) -> bool {
        self.spawn || self.connect.is_some() || self.rrd.is_some()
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
