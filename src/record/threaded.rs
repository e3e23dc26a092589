//! Run any [`Recorder`] on a worker thread (both sinks, Rerun and MCAP, run this way): the simulation thread only copies each frame into an
//! owned buffer and hands batches of them over a bounded channel; encoding, compression and
//! writing happen on the other core. The channel is bounded, so a slow sink slows the run instead
//! of growing memory. Errors of the inner sink come back at the next call and at `finish`.
//!
//! Frames go over in batches spanning [`BATCH_SPAN_S`] of sim time, not one by one: handing over
//! a frame wakes the sleeping worker (a futex call and a context switch on each side), and at
//! 50 Hz that wake-up, not the copy, was most of what recording cost the simulation thread
//! (a 200 s trot with `--mcap`: 8,400 context switches, the loop 12–24 % slower; batched: see
//! BENCHMARKS.md). A killed process loses the frames of the batch being filled, at most
//! `BATCH_SPAN_S` of sim time, on top of what the inner sink has not yet written.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{Frame, OwnedFrame, Recorder, RunMeta, Scene};
use crate::error::{Error, Result};

enum Msg {
    Begin(Box<Scene>, Box<RunMeta>),
    Frames(Vec<OwnedFrame>),
    Finish(serde_json::Value),
}

/// A batch is handed to the worker once it spans this much sim time, s.
pub const BATCH_SPAN_S: f64 = 0.2;
/// … or holds this many frames (a very high recording rate).
const BATCH_MAX: usize = 64;
/// Batches in flight at most (about 2 s of sim time).
const QUEUE: usize = 10;

/// A [`Recorder`] run on its own thread (see the module docs). Every sink is one of these.
pub struct Threaded {
    tx: Option<SyncSender<Msg>>,
    errors: Option<Receiver<Error>>,
    /// The worker hands back the inner sink's warnings when it ends.
    worker: Option<JoinHandle<Vec<String>>>,
    batch: Vec<OwnedFrame>,
    /// Also hand a batch over once it is this old in wall time (a live viewer), if set.
    wall_flush: Option<Duration>,
    /// A batch is handed over once it spans this much sim time (s) or holds this many frames.
    batch_span_s: f64,
    batch_max: usize,
    batch_started: Instant,
    warnings: Vec<String>,
}

impl Threaded {
    /// Move `inner` to a new thread named `name`.
    pub fn new<R: Recorder + Send + 'static>(name: &str, mut inner: R) -> Result<Self> {
        let (tx, rx) = sync_channel::<Msg>(QUEUE);
        let (etx, erx) = sync_channel::<Error>(1);
        let worker = std::thread::Builder::new()
            .name(format!("quadcpg-{name}"))
            .spawn(move || {
                let mut failed = false;
                for msg in rx {
                    if failed {
                        continue;
                    }
                    let res = match msg {
                        Msg::Begin(scene, meta) => inner.begin(&scene, &meta),
                        Msg::Frames(frames) => frames.iter().try_for_each(|f| inner.record(&f.as_frame())),
                        Msg::Finish(summary) => {
                            let r = inner.finish(&summary);
                            if let Err(e) = r {
                                let _ = etx.send(e);
                            }
                            return inner.take_warnings();
                        }
                    };
                    if let Err(e) = res {
                        failed = true;
                        let _ = etx.try_send(e);
                    }
                }
                // Channel closed without Finish: dropping `inner` here lets it clean up.
                inner.take_warnings()
            })
            .map_err(|e| Error::runtime(format!("cannot start the {name} recording thread: {e}")))?;
        Ok(Threaded {
            tx: Some(tx),
            errors: Some(erx),
            worker: Some(worker),
            batch: Vec::with_capacity(BATCH_MAX),
            wall_flush: None,
            batch_span_s: BATCH_SPAN_S,
            batch_max: BATCH_MAX,
            batch_started: Instant::now(),
            warnings: Vec::new(),
        })
    }

    /// Also hand frames over once the oldest waiting one is `age` old in wall time: for a live
    /// viewer, which should not wait for [`BATCH_SPAN_S`] of sim time when the run is slow.
    pub fn with_wall_flush(mut self, age: Duration) -> Self {
        self.wall_flush = Some(age);
        self
    }

    /// Hand frames over in batches spanning `span_s` of sim time or holding `max_frames`
    /// (default [`BATCH_SPAN_S`], 64): larger batches for a sink that buffers anyway (Rerun
    /// turns each batch into one chunk per entity), fewer wake-ups of its thread.
    pub fn with_batches(mut self, span_s: f64, max_frames: usize) -> Self {
        self.batch_span_s = span_s;
        self.batch_max = max_frames.max(1);
        self.batch = Vec::with_capacity(self.batch_max);
        self
    }

    fn join(&mut self) {
        if let Some(w) = self.worker.take() {
            match w.join() {
                Ok(w) => self.warnings.extend(w),
                Err(_) => self.warnings.push("the recording thread panicked".into()),
            }
        }
    }

    /// Hand the frames gathered so far to the worker.
    fn send_batch(&mut self) -> Result<()> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let frames = std::mem::replace(&mut self.batch, Vec::with_capacity(self.batch_max));
        self.send(Msg::Frames(frames))
    }

    fn send(&mut self, msg: Msg) -> Result<()> {
        if let Some(e) = self.errors.as_ref().and_then(|r| r.try_recv().ok()) {
            return Err(e);
        }
        match &self.tx {
            Some(tx) => tx.send(msg).map_err(|_| Error::runtime("the recording thread stopped")),
            None => Err(Error::runtime("recording already finished")),
        }
    }
}

impl Recorder for Threaded {
    fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
        self.send(Msg::Begin(Box::new(scene.clone()), Box::new(meta.clone())))
    }
    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        if self.batch.is_empty() && self.wall_flush.is_some() {
            self.batch_started = Instant::now();
        }
        self.batch.push(frame.into());
        let span = frame.t - self.batch[0].t;
        let old = self.wall_flush.is_some_and(|age| self.batch_started.elapsed() >= age);
        if span >= self.batch_span_s - 1e-9 || self.batch.len() >= self.batch_max || old {
            self.send_batch()?;
        }
        Ok(())
    }
    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        let sent = self.send_batch().and_then(|()| self.send(Msg::Finish(summary.clone())));
        self.tx = None;
        self.join();
        if let Some(e) = self.errors.take().and_then(|r| r.try_recv().ok()) {
            return Err(e);
        }
        sent
    }
    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }
}

impl Drop for Threaded {
    fn drop(&mut self) {
        // Dropped without `finish` (an error elsewhere): the inner sink still gets what was
        // recorded, and its own drop decides what to keep.
        let _ = self.send_batch();
        self.tx = None;
        self.join();
    }
}
