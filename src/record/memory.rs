//! An in-memory recorder for tests: keeps the scene, the metadata and an owned copy of each frame.

use super::{Frame, OwnedFrame, Recorder, RunMeta, Scene};
use crate::error::Result;


#[derive(Clone, Debug, Default)]
pub struct MemoryRecorder {
    pub scene: Option<Scene>,
    pub meta: Option<RunMeta>,
    pub frames: Vec<OwnedFrame>,
    pub summary: Option<serde_json::Value>,
    pub finished: usize,
}

impl Recorder for MemoryRecorder {
    fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
        self.scene = Some(scene.clone());
        self.meta = Some(meta.clone());
        Ok(())
    }
    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        self.frames.push(frame.into());
        Ok(())
    }
    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        self.summary = Some(summary.clone());
        self.finished += 1;
        Ok(())
    }
}
