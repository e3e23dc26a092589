//! One recorder trait, many sinks: Rerun, MCAP, an in-memory sink for tests, or nothing (`()`).
//!
//! The simulation owner calls [`Recorder::begin`] once with the model's static [`Scene`], then
//! [`Recorder::record`] with a borrowed [`Frame`] at the recording rate (never inside physics
//! substeps), and [`Recorder::finish`] exactly once, also after an error or a signal, so that
//! files are finalized with what was recorded. Recorders never touch MuJoCo.

pub mod mcap;
#[cfg(feature = "live")]
pub mod live;
pub mod memory;
pub mod output;
#[cfg(feature = "rerun")]
pub mod rerun;
mod rerun_sinks;
#[cfg(not(feature = "rerun"))]
#[path = "rerun_off.rs"]
pub mod rerun;
pub mod scene;
pub mod threaded;

pub use memory::MemoryRecorder;
pub use threaded::Threaded;
pub use scene::{BodyInfo, GeomInfo, MeshData, Scene, Shape};

use crate::error::Result;

/// Contact state of one foot.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FootFrame {
    pub contact: bool,
    /// Contact point in the world, m (the foot centre when not in contact).
    pub pos: [f64; 3],
    /// Force of the ground on the foot in the world frame, N.
    pub force: [f64; 3],
}

/// Everything recorded at one instant, borrowed from the simulation owner.
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    /// Sim time, s.
    pub t: f64,
    /// World position of every body (index = MuJoCo body id), m.
    pub body_pos: &'a [[f64; 3]],
    /// World orientation of every body, quaternion (w, x, y, z).
    pub body_quat: &'a [[f64; 4]],
    /// CPG phases φ1..φ4, rad, wrapped to (−π, π].
    pub phases: [f64; 4],
    /// Phase differences d12, d23, d34 wrapped to (−π, π], rad.
    pub phase_diffs: [f64; 3],
    /// Their design targets, rad.
    pub target_diffs: [f64; 3],
    /// Oscillator states z_i = (Re, Im).
    pub osc: [[f64; 2]; 4],
    /// Joint targets, measured angles (rad), velocities (rad/s) and torques (N·m), in binding order.
    pub q_des: [f64; 12],
    pub q: [f64; 12],
    pub qd: [f64; 12],
    pub tau: [f64; 12],
    pub feet: [FootFrame; 4],
    /// Base velocity along its heading, m/s.
    pub forward_speed: f64,
    /// CPG base frequency ω₁ in force, rad/s.
    pub omega1: f64,
    /// Name of the gait in force (changes during transitions).
    pub gait: crate::gait::Gait,
    /// Load feedback's term in each oscillator's phase velocity, rad/s (0 when off).
    pub feedback: [f64; 4],
    /// Each leg's *measured* phase, cycles in [0, 1): the time since its latest measured
    /// touchdown at the CPG's frequency (NaN before the first). It equals the commanded φ/2π
    /// when the feet land as the CPG says.
    pub measured_phase: [f64; 4],
    /// Base velocity across its heading (left positive), m/s, and its yaw rate, rad/s.
    pub lateral_speed: f64,
    pub yaw_rate: f64,
    /// The velocity command in force (vx, vy m/s, yaw rate rad/s); NaN without one.
    pub cmd: [f64; 3],
    /// Force of the push acting on the base, world frame, N (zero between pushes).
    pub push_force: [f64; 3],
}

/// An owned copy of a [`Frame`]: the one shape in which frames are kept (the threaded sinks
/// hand these over, the memory sink stores them, replay reads them back).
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
    pub gait: crate::gait::Gait,
    pub feedback: [f64; 4],
    pub measured_phase: [f64; 4],
    pub lateral_speed: f64,
    pub yaw_rate: f64,
    pub cmd: [f64; 3],
    pub push_force: [f64; 3],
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
            gait: f.gait,
            feedback: f.feedback,
            measured_phase: f.measured_phase,
            lateral_speed: f.lateral_speed,
            yaw_rate: f.yaw_rate,
            cmd: f.cmd,
            push_force: f.push_force,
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
            gait: self.gait,
            feedback: self.feedback,
            measured_phase: self.measured_phase,
            lateral_speed: self.lateral_speed,
            yaw_rate: self.yaw_rate,
            cmd: self.cmd,
            push_force: self.push_force,
        }
    }
}

/// Static facts about a run, given to [`Recorder::begin`].
#[derive(Clone, Debug, Default)]
pub struct RunMeta {
    pub gait: crate::gait::Gait,
    pub model_path: String,
    /// The resolved run plan, as JSON.
    pub config: serde_json::Value,
    /// The CPG design, as JSON.
    pub design: serde_json::Value,
    /// Recording rate, frames per second of sim time.
    pub rate_hz: f64,
}

/// A sink for recorded runs. Every method has a no-op default.
pub trait Recorder {
    fn begin(&mut self, _scene: &Scene, _meta: &RunMeta) -> Result<()> {
        Ok(())
    }
    fn record(&mut self, _frame: &Frame<'_>) -> Result<()> {
        Ok(())
    }
    /// Finalize; `summary` is the run summary as JSON (partial if the run was interrupted).
    fn finish(&mut self, _summary: &serde_json::Value) -> Result<()> {
        Ok(())
    }
    /// Whether this sink wants frames at all (lets the owner skip building them).
    fn active(&self) -> bool {
        true
    }
    /// Problems worth telling the user that did not stop the recording (a viewer that never
    /// connected, say), taken once, after [`Recorder::finish`]. Recorders never print.
    fn take_warnings(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// A tee: a pair of recorders is a recorder. Both get every call; the first error is returned
/// after both have had the call (so `finish` finalizes both in every case).
impl<A: Recorder, B: Recorder> Recorder for (A, B) {
    fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
        let (a, b) = (self.0.begin(scene, meta), self.1.begin(scene, meta));
        a.and(b)
    }
    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        let (a, b) = (self.0.record(frame), self.1.record(frame));
        a.and(b)
    }
    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        let (a, b) = (self.0.finish(summary), self.1.finish(summary));
        a.and(b)
    }
    fn active(&self) -> bool {
        self.0.active() || self.1.active()
    }
    fn take_warnings(&mut self) -> Vec<String> {
        let mut w = self.0.take_warnings();
        w.extend(self.1.take_warnings());
        w
    }
}

/// A borrowed or boxed recorder is a recorder (so `(&mut a, &mut b)` is a tee).
macro_rules! forward_recorder {
    ($($t:ty),*) => {$(
        impl<R: Recorder + ?Sized> Recorder for $t {
            fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
                (**self).begin(scene, meta)
            }
            fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
                (**self).record(frame)
            }
            fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
                (**self).finish(summary)
            }
            fn active(&self) -> bool {
                (**self).active()
            }
            fn take_warnings(&mut self) -> Vec<String> {
                (**self).take_warnings()
            }
        }
    )*};
}
forward_recorder!(&mut R, Box<R>);

/// The null sink: recording off costs nothing.
impl Recorder for () {
    fn active(&self) -> bool {
        false
    }
}

/// Several sinks at once. A sink that fails is reported once and dropped; the others go on.
#[derive(Default)]
pub struct Recorders {
    sinks: Vec<(String, Box<dyn Recorder>)>,
    /// Errors of sinks that were dropped, and the sinks' warnings, for the caller to report at
    /// the end.
    pub errors: Vec<String>,
}

impl Recorders {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn push(&mut self, name: impl Into<String>, r: Box<dyn Recorder>) {
        self.sinks.push((name.into(), r));
    }
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }
}

impl Recorder for Recorders {
    fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
        for (_, s) in &mut self.sinks {
            s.begin(scene, meta)?;
        }
        Ok(())
    }
    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        let mut failed = None;
        for (i, (name, s)) in self.sinks.iter_mut().enumerate() {
            if let Err(e) = s.record(frame) {
                self.errors.push(format!("{name} recording stopped at t = {:.3} s: {e}", frame.t));
                failed = Some(i);
            }
        }
        if let Some(i) = failed {
            let (_, mut s) = self.sinks.remove(i);
            let _ = s.finish(&serde_json::Value::Null);
        }
        Ok(())
    }
    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        let mut first_err = None;
        for (_, s) in &mut self.sinks {
            if let Err(e) = s.finish(summary) {
                first_err.get_or_insert(e);
            }
            self.errors.extend(s.take_warnings());
        }
        first_err.map_or(Ok(()), Err)
    }
    fn active(&self) -> bool {
        self.sinks.iter().any(|(_, s)| s.active())
    }
}
