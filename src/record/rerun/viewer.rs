//! A viewer connection that never holds up the run: a [`LogSink`] in front of Rerun's gRPC sink.
//!
//! Rerun's `GrpcSink` applies back-pressure (its queue holds 100 messages and `send` blocks when
//! it is full, e.g. while it is still connecting or when the viewer stops reading), and inside a
//! `MultiSink` that would also stall the `.rrd` file written beside it. This sink hands messages
//! to its own forwarding thread through a bounded queue and drops them when the queue is full,
//! so a viewer that is slow, frozen or gone costs the run nothing but its own data.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use ::rerun::log::LogMsg;
use ::rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

/// Messages (chunks) queued for the viewer before new ones are dropped.
const QUEUE: usize = 512;

/// Longest a flush waits for a connected viewer.
const MAX_FLUSH: Duration = Duration::from_secs(5);

enum Cmd {
    Msg(LogMsg),
    Flush(Duration, SyncSender<Result<(), SinkFlushError>>),
}

/// A non-blocking gRPC sink for a live viewer.
pub struct ViewerSink {
    tx: SyncSender<Cmd>,
    dropped: Arc<AtomicU64>,
}

/// What the recorder keeps to report on a viewer after the sink went into the stream.
#[derive(Clone)]
pub struct ViewerHandle {
    grpc: Arc<GrpcSink>,
    dropped: Arc<AtomicU64>,
    /// The viewer's URL, for messages.
    pub url: String,
}

impl ViewerSink {
    /// Stream to the viewer at `uri`.
    pub fn new(uri: ::rerun::external::re_uri::ProxyUri) -> (Self, ViewerHandle) {
        let url = uri.to_string();
        let grpc = Arc::new(GrpcSink::new(uri));
        let (tx, rx) = mpsc::sync_channel(QUEUE);
        let fwd = Arc::clone(&grpc);
        // Detached on purpose: a viewer that stopped reading must not block our exit.
        let _ = std::thread::Builder::new().name("quadcpg-rerun-viewer".into()).spawn(move || forward(&fwd, &rx));
        let dropped = Arc::new(AtomicU64::new(0));
        (ViewerSink { tx, dropped: Arc::clone(&dropped) }, ViewerHandle { grpc, dropped, url })
    }
}

impl ViewerHandle {
    /// Messages dropped because the viewer did not keep up (or was gone).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Connection state of the underlying gRPC client.
    pub fn status(&self) -> GrpcSinkConnectionState {
        self.grpc.status()
    }
}

fn forward(grpc: &GrpcSink, rx: &Receiver<Cmd>) {
    for cmd in rx {
        match cmd {
            Cmd::Msg(msg) => {
                // Once disconnected the gRPC client's queue is closed and `send` returns at once.
                grpc.send(msg);
            }
            Cmd::Flush(timeout, done) => {
                let res = match grpc.status() {
                    GrpcSinkConnectionState::Connected => grpc.flush_blocking(timeout),
                    // Never connected, or gone: there is nothing to wait for.
                    GrpcSinkConnectionState::Connecting { .. } => Err(SinkFlushError::failed("the viewer never connected")),
                    GrpcSinkConnectionState::Disconnected(_) => Err(SinkFlushError::failed("the viewer went away")),
                };
                let _ = done.try_send(res);
            }
        }
    }
}

impl LogSink for ViewerSink {
    fn send(&self, msg: LogMsg) {
        match self.tx.try_send(Cmd::Msg(msg)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Never fails: a viewer's troubles are reported through its [`ViewerHandle`], and must not
    /// fail the flush of the file recorded beside it. Waits at most [`MAX_FLUSH`], and not at all
    /// when the queue is full (the viewer is not keeping up).
    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        let timeout = timeout.min(MAX_FLUSH);
        let (done_tx, done_rx) = mpsc::sync_channel(1);
        if self.tx.try_send(Cmd::Flush(timeout, done_tx)).is_ok() {
            let _ = done_rx.recv_timeout(timeout + Duration::from_millis(100));
        }
        Ok(())
    }

    fn default_batcher_config(&self) -> ::rerun::log::ChunkBatcherConfig {
        ::rerun::log::ChunkBatcherConfig::LOW_LATENCY
    }
}
