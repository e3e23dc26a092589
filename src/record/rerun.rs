//! Rerun sink: streams a run to the Rerun viewer (`--spawn`, `--connect`) and/or saves it as an
//! `.rrd` recording (`--rrd`), on a `sim_time` timeline; the last stage of the pipeline
//! (observe ─► recorders).
//!
//! Like the MCAP sink, it runs on its own thread ([`Threaded`]): the simulation thread only
//! copies each frame and hands batches over a bounded channel. On that thread a [`RerunWriter`]
//! gathers [`BATCH_FRAMES`] frames (or, with a live viewer, [`BATCH_WALL`] of wall time) and
//! sends one chunk per entity with `send_columns` (see [`worker`] for the entity paths). Memory
//! stays flat in run length: the channel is bounded, the file sink streams to disk, and a viewer that stalls or goes away only loses its
//! own messages ([`viewer`]). The `.rrd` is written under a temporary name and renamed when the
//! recording is complete. Files are reproducible: no wall-clock timeline unless asked for, and
//! a fixed recording id with `--recording-id`.

pub mod viewer;
pub mod worker;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ::rerun::external::re_uri::{ProxyUri, RedapUri};
use ::rerun::sink::{FileSink, FileSinkOptions, GrpcSinkConnectionState, LogSink, MemorySinkStorage};
use ::rerun::{RecordingStream, RecordingStreamBuilder};

use super::{Frame, Recorder, RunMeta, Scene, Threaded};
use crate::error::{Error, Result};
use crate::record::output;
use viewer::{ViewerHandle, ViewerSink};
use worker::Batch;

pub use super::rerun_sinks::{find_on_path, RerunSinks, APP_ID, DEFAULT_CONNECT_URL, NOT_BUILT, VIEWER_MISSING};

/// Frames per batch handed to the worker (5 s of sim time at the default 50 Hz). Each batch
/// becomes one chunk per entity; fewer, larger chunks make smaller files and cost less.
pub const BATCH_FRAMES: usize = 250;
/// With a live viewer, a batch is also handed over once it is this old (wall time).
pub const BATCH_WALL: Duration = Duration::from_millis(50);

/// How the stream is set up, independent of where it goes.
#[derive(Clone, Debug)]
pub struct RerunOptions {
    pub recording_id: Option<String>,
    pub log_wall_time: bool,
    /// Frames per batch (≥ 1).
    pub batch_frames: usize,
}

impl Default for RerunOptions {
    fn default() -> Self {
        RerunOptions { recording_id: None, log_wall_time: false, batch_frames: BATCH_FRAMES }
    }
}

impl RerunSinks {
    pub fn options(&self) -> RerunOptions {
        RerunOptions { recording_id: self.recording_id.clone(), log_wall_time: self.log_wall_time, ..RerunOptions::default() }
    }

    /// Check paths and URLs before the simulation starts (errors are bad input, exit code 2).
    pub fn validate(&self, force: bool) -> Result<()> {
        if let Some(id) = &self.recording_id {
            if id.trim().is_empty() {
                return Err(Error::input("--recording-id must not be empty"));
            }
        }
        if let Some(url) = &self.connect {
            let uri = parse_proxy_url(url)?;
            // Streaming to nobody would cost the run seconds at the end (the stream waits for the
            // viewer): say so now, within the connect timeout.
            if !reachable(&uri) {
                return Err(Error::input(format!(
                    "--connect: no Rerun viewer is listening there (start one with `rerun`, or use --spawn): {url}"
                )));
            }
        }
        if self.spawn && find_on_path("rerun").is_none() {
            return Err(Error::input(VIEWER_MISSING));
        }
        if let Some(p) = &self.rrd {
            output::not_stdout("--rrd", p)?;
            output::check_writable("--rrd", p, force)?;
        }
        Ok(())
    }

    /// Build the sink; `default_rrd` is where to save when no flag was given. What the caller
    /// should tell the user (a viewer that did not start, one not listening yet) goes to `warnings`.
    pub fn recorder(&self, default_rrd: Option<&Path>, warnings: &mut Vec<String>) -> Result<Option<Box<dyn Recorder>>> {
        let rrd = self.rrd.as_deref().or(default_rrd);
        if rrd.is_none() && !self.spawn && self.connect.is_none() {
            return Ok(None);
        }
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        let mut viewers = Vec::new();
        if self.spawn {
            match spawn_viewer(self.viewer_log.as_deref())? {
                Some(uri) => {
                    let (s, h) = ViewerSink::new(uri);
                    sinks.push(Box::new(s));
                    viewers.push(h);
                }
                None => warnings.push("the Rerun viewer did not start (no display?); the run goes on without it".into()),
            }
        }
        if let Some(url) = &self.connect {
            let uri = parse_proxy_url(url)?;
            let (s, h) = ViewerSink::new(uri);
            sinks.push(Box::new(s));
            viewers.push(h);
        }
        let mut file = None;
        if let Some(path) = rrd {
            let tmp = output::partial_path(path);
            // The footer (a chunk manifest, so that Rerun's tools accept the file as it is) grows
            // in memory with the run's length; `no_footer` leaves it out for very long runs.
            let sink = FileSink::with_options(&tmp, FileSinkOptions { write_footer: !self.no_footer }).map_err(|e| match e {
                ::rerun::sink::FileSinkError::CreateFile { source, .. } => Error::io("cannot create the recording", path, source),
                e => Error::runtime(format!("cannot create the recording ({e}): {}", path.display())),
            })?;
            sinks.push(Box::new(sink));
            file = Some((tmp, path.to_path_buf()));
        }
        if sinks.is_empty() {
            return Ok(None);
        }
        let opts = self.options();
        let rec = builder(&opts).set_sinks(sinks).map_err(|e| Error::runtime(format!("cannot start the Rerun recording: {e}")))?;
        Ok(Some(Box::new(start(rec, &opts, file, viewers)?)))
    }
}

fn builder(opts: &RerunOptions) -> RecordingStreamBuilder {
    // `enabled(true)`: the user asked for this sink, so the RERUN environment variable does not turn it off.
    let mut b = RecordingStreamBuilder::new(APP_ID).enabled(true);
    if let Some(id) = &opts.recording_id {
        b = b.recording_id(id.clone());
    }
    b
}

/// Parse a `--connect` URL: it must name a viewer's proxy endpoint (`rerun+http://HOST:PORT/proxy`).
pub fn parse_proxy_url(url: &str) -> Result<ProxyUri> {
    match url.parse::<RedapUri>() {
        Ok(RedapUri::Proxy(uri)) => Ok(uri),
        Ok(_) => Err(Error::input(format!("--connect: not a viewer URL (expected rerun+http://HOST:PORT/proxy): {url}"))),
        Err(e) => Err(Error::input(format!("--connect: invalid URL ({e}; expected rerun+http://HOST:PORT/proxy): {url}"))),
    }
}

/// Whether something accepts TCP connections at the URL's host and port (a quick hint only).
fn reachable(uri: &ProxyUri) -> bool {
    use std::net::ToSocketAddrs;
    let host = uri.origin.host.to_string();
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let Ok(addrs) = (host, uri.origin.port).to_socket_addrs() else { return false };
    addrs.into_iter().any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_millis(300)).is_ok())
}


/// Start the viewer (or find one already listening on its default port) and return its
/// address; `None` when it did not come up (e.g. no display): we stop waiting as soon as the
/// viewer process has exited. Spawned here rather than by `rerun::spawn` so that the viewer's
/// own log lines go to `log` instead of flooding the terminal; it runs in its own process group,
/// so Ctrl-C on the run leaves it open.
fn spawn_viewer(log: Option<&Path>) -> Result<Option<ProxyUri>> {
    use std::os::unix::process::CommandExt;
    let opts = ::rerun::SpawnOptions::default();
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], opts.port));
    let uri = || parse_proxy_url(&format!("rerun+http://127.0.0.1:{}/proxy", opts.port)).map(Some);
    if std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(300)).is_ok() {
        return uri();
    }
    let exe = find_on_path(&opts.executable_name).ok_or_else(|| Error::input(VIEWER_MISSING))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.stdin(std::process::Stdio::null())
        .arg(format!("--port={}", opts.port))
        .arg(format!("--memory-limit={}", opts.memory_limit))
        .arg(format!("--server-memory-limit={}", opts.server_memory_limit))
        .arg("--expect-data-soon")
        .arg("--hide-welcome-screen")
        .process_group(0);
    if let Some(log) = log {
        let f = std::fs::File::create(log).map_err(|e| Error::io("cannot create the viewer's log", log, e))?;
        let g = f.try_clone().map_err(|e| Error::io("cannot create the viewer's log", log, e))?;
        cmd.stdout(f).stderr(g);
    }
    let mut child = cmd.spawn().map_err(|e| Error::runtime(format!("cannot start the Rerun viewer: {e}")))?;
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        if std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
            return uri();
        }
        if !matches!(child.try_wait(), Ok(None)) || Instant::now() > deadline {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}


/// Start the Rerun sink on an existing stream (its sinks already set): a [`RerunWriter`] on its
/// own thread ([`Threaded`]). `file` is the (temporary, final) path of an `.rrd`, renamed when
/// the recording is complete; `viewers` are the live viewers streamed to.
pub fn start(rec: RecordingStream, opts: &RerunOptions, file: Option<(PathBuf, PathBuf)>, viewers: Vec<ViewerHandle>) -> Result<Threaded> {
    // Nothing but sim time by default: files depend only on the run.
    rec.set_log_time_enabled(opts.log_wall_time);
    rec.set_log_tick_enabled(false);
    let live = !viewers.is_empty();
    let writer = RerunWriter {
        worker: Some(worker::Worker::new(rec, opts.log_wall_time)),
        batch: Batch::with_capacity(opts.batch_frames.max(1)),
        batch_frames: opts.batch_frames.max(1),
        batch_started: Instant::now(),
        log_wall_time: opts.log_wall_time,
        file,
        live,
        viewers,
        finished: false,
        warnings: Vec::new(),
    };
    // Whole chunks at a time: a batch of `batch_frames` frames crosses the thread at once.
    let threaded = Threaded::new("rerun", writer)?.with_batches(f64::INFINITY, opts.batch_frames.max(1));
    Ok(if live { threaded.with_wall_flush(BATCH_WALL) } else { threaded })
}

/// A Rerun sink into memory (for tests): the storage holds every message once finished.
pub fn memory(opts: &RerunOptions) -> Result<(Threaded, MemorySinkStorage)> {
    let (rec, storage) = builder(opts).memory().map_err(|e| Error::runtime(format!("cannot start the Rerun recording: {e}")))?;
    Ok((start(rec, opts, None, Vec::new())?, storage))
}

/// The Rerun sink's inner side, on its own thread: gathers frames into batches of
/// `batch_frames` (or, with a live viewer, of [`BATCH_WALL`] of wall time) and turns each into
/// one `send_columns` chunk per entity ([`worker::Worker`]).
pub struct RerunWriter {
    worker: Option<worker::Worker>,
    batch: Batch,
    batch_frames: usize,
    batch_started: Instant,
    log_wall_time: bool,
    /// (temporary, final) path of the `.rrd`.
    file: Option<(PathBuf, PathBuf)>,
    viewers: Vec<ViewerHandle>,
    /// A viewer is attached: hand batches over by wall time too.
    live: bool,
    finished: bool,
    /// For the caller to print ([`Recorder::take_warnings`]).
    warnings: Vec<String>,
}

fn rerun_err(e: impl std::fmt::Display) -> Error {
    Error::runtime(format!("rerun: {e}"))
}

impl RerunWriter {
    fn send_batch(&mut self) -> Result<()> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let w = self.worker.as_mut().ok_or_else(|| rerun_err("recording already finished"))?;
        let res = w.batch(&self.batch).map_err(rerun_err);
        self.batch.clear();
        res
    }

    /// What went wrong with the viewers, for the caller to tell the user.
    fn report_viewers(&mut self) {
        for v in &self.viewers {
            let gone = matches!(v.status(), GrpcSinkConnectionState::Disconnected(_));
            let never = matches!(v.status(), GrpcSinkConnectionState::Connecting { .. });
            if never {
                self.warnings.push(format!("the Rerun viewer never connected; nothing was streamed to it: {}", v.url));
            } else if gone {
                self.warnings.push(format!("the Rerun viewer went away during the run; the run and its files are complete: {}", v.url));
            } else if v.dropped() > 0 {
                self.warnings.push(format!(
                    "the Rerun viewer did not keep up ({} messages not delivered); the run and its files are complete: {}",
                    v.dropped(),
                    v.url
                ));
            }
        }
    }
}

impl Recorder for RerunWriter {
    fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
        let w = self.worker.as_mut().ok_or_else(|| rerun_err("recording already finished"))?;
        w.begin(scene, meta).map_err(rerun_err)
    }

    fn record(&mut self, f: &Frame<'_>) -> Result<()> {
        if self.live && self.batch.is_empty() {
            self.batch_started = Instant::now();
        }
        let wall_ns = if self.log_wall_time {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
        } else {
            0
        };
        self.batch.frames.push(f.into());
        self.batch.wall_ns.push(wall_ns);
        if self.batch.len() >= self.batch_frames || (self.live && self.batch_started.elapsed() >= BATCH_WALL) {
            self.send_batch()?;
        }
        Ok(())
    }

    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let sent = self.send_batch();
        let worked = match self.worker.take() {
            Some(w) => sent.and(w.finish(summary).map_err(rerun_err)),
            None => sent,
        };
        self.report_viewers();
        let Some((tmp, path)) = self.file.take() else { return worked };
        match worked {
            // The recording is complete: give it its name.
            Ok(()) => std::fs::rename(&tmp, &path).map_err(|e| Error::io("cannot rename the recording", &path, e)),
            Err(e) => Err(Error::runtime(format!("{e}; the incomplete recording is left at {}", tmp.display()))),
        }
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }
}

// Dropped without `finish` (an error upstream): the worker and its stream go with it, which
// flushes the file; it stays under its temporary name.
