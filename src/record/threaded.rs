//! Run any [`Recorder`] on a worker thread: the simulation thread only copies each frame into an
//! owned buffer and hands it over a bounded channel; encoding, compression and writing happen on
//! the other core. The channel is bounded, so a slow sink slows the run instead of growing
//! memory. Errors of the inner sink come back at the next call and at `finish`.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use super::memory::OwnedFrame;
use super::{Frame, Recorder, RunMeta, Scene};
use crate::error::{Error, Result};

enum Msg {
    Begin(Box<Scene>, Box<RunMeta>),
    Frame(Box<OwnedFrame>),
    Finish(serde_json::Value),
}

/// Frames in flight at most (about 2 s of sim time at 50 Hz).
const QUEUE: usize = 100;

pub struct Threaded {
    tx: Option<SyncSender<Msg>>,
    errors: Option<Receiver<Error>>,
    worker: Option<JoinHandle<()>>,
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
                        Msg::Frame(f) => inner.record(&f.as_frame()),
                        Msg::Finish(summary) => {
                            let r = inner.finish(&summary);
                            if let Err(e) = r {
                                let _ = etx.send(e);
                            }
                            return;
                        }
                    };
                    if let Err(e) = res {
                        failed = true;
                        let _ = etx.try_send(e);
                    }
                }
                // Channel closed without Finish: dropping `inner` here lets it clean up.
            })
            .map_err(|e| Error::runtime(format!("cannot start the {name} recording thread: {e}")))?;
        Ok(Threaded { tx: Some(tx), errors: Some(erx), worker: Some(worker) })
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
        self.send(Msg::Frame(Box::new(frame.into())))
    }
    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        let sent = self.send(Msg::Finish(summary.clone()));
        self.tx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
        if let Some(e) = self.errors.take().and_then(|r| r.try_recv().ok()) {
            return Err(e);
        }
        sent
    }
}

impl Drop for Threaded {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}
