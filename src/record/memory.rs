//! An in-memory recorder for tests: keeps the scene, the metadata and an owned copy of each frame.

use super::{FootFrame, Frame, Recorder, RunMeta, Scene};
use crate::error::Result;

/// An owned copy of a [`Frame`].
#[derive(Clone, Debug)]
pub struct OwnedFrame {
    pub t: f64,
    pub body_pos: Vec<[f64; 3]>,
    pub body_quat: Vec<[f64; 4]>,
    pub phases: [f64; 4],
    pub phase_diffs: [f64; 3],
    pub target_diffs: [f64; 3],
    pub osc: [[f64; 2]; 4],
    pub q_des: [f64; 12],
    pub q: [f64; 12],
    pub qd: [f64; 12],
    pub tau: [f64; 12],
    pub feet: [FootFrame; 4],
    pub forward_speed: f64,
    pub omega1: f64,
    pub gait: String,
}

impl From<&Frame<'_>> for OwnedFrame {
    fn from(f: &Frame<'_>) -> Self {
        OwnedFrame {
            t: f.t,
            body_pos: f.body_pos.to_vec(),
            body_quat: f.body_quat.to_vec(),
            phases: f.phases,
            phase_diffs: f.phase_diffs,
            target_diffs: f.target_diffs,
            osc: f.osc,
            q_des: f.q_des,
            q: f.q,
            qd: f.qd,
            tau: f.tau,
            feet: f.feet,
            forward_speed: f.forward_speed,
            omega1: f.omega1,
            gait: f.gait.to_string(),
        }
    }
}

impl OwnedFrame {
    /// Borrow as a [`Frame`] (to replay into another recorder).
    pub fn as_frame(&self) -> Frame<'_> {
        Frame {
            t: self.t,
            body_pos: &self.body_pos,
            body_quat: &self.body_quat,
            phases: self.phases,
            phase_diffs: self.phase_diffs,
            target_diffs: self.target_diffs,
            osc: self.osc,
            q_des: self.q_des,
            q: self.q,
            qd: self.qd,
            tau: self.tau,
            feet: self.feet,
            forward_speed: self.forward_speed,
            omega1: self.omega1,
            gait: &self.gait,
        }
    }
}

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
