//! The rhythm driver: what sets ω₁ and the blended gait parameters each tick. An ω₁ schedule
//! (a ramp with gait changes, or the auto gait's speed drive) moves ω₁ and relaxes the
//! parameters towards the stage in force, recording each change as a [`Transition`] until it
//! locks ([`super::lock`]); speed control trims ω₁ in closed loop, and a gait whose leg mapping
//! follows ω₁ (the trot's speed anchors) takes the mapping of the ω₁ in force. The network gets
//! the parameters in force.

use std::f64::consts::TAU;

use super::lock::LockDetector;
use super::Observation;
use crate::cpg::Network;
use crate::gait::Gait;
use crate::control::schedule::{Blend, PresetSchedule, Schedule, SpeedControl, Transition};

/// ω₁ and the parameters in force, and what moves them.
#[derive(Clone, Debug)]
pub struct RhythmDriver {
    /// Parameters in force (they move during gait transitions).
    pub blend: Blend,
    /// ω₁ in force, rad/s.
    pub omega1: f64,
    pub schedule: Option<Schedule>,
    pub speed_ctl: Option<SpeedControl>,
    /// The leg mapping as a function of ω₁, followed under speed control and velocity commands.
    pub preset_schedule: Option<PresetSchedule>,
    /// Stage of the schedule in force, and its gait.
    stage: usize,
    pub gait: Gait,
    pub transitions: Vec<Transition>,
    lock: LockDetector,
}

impl RhythmDriver {
    pub fn new(blend: Blend, omega1: f64, gait: Gait, schedule: Option<Schedule>, speed_ctl: Option<SpeedControl>, preset_schedule: Option<PresetSchedule>) -> Self {
        RhythmDriver { blend, omega1, schedule, speed_ctl, preset_schedule, stage: 0, gait, transitions: Vec::with_capacity(64), lock: LockDetector::default() }
    }

    /// Locked rhythm in force Ω = ω₁ + (Ω − ω₁), rad/s.
    pub fn rhythm(&self) -> f64 {
        self.omega1 + self.blend.rhythm_offset
    }

    /// Schedule and speed control: move ω₁ and the blended parameters, then the network's (μ and
    /// b of the design).
    pub fn step(&mut self, obs: &Observation<'_>, dt: f64, net: &mut Network, mu: f64, b: f64) {
        if self.schedule.is_none() && self.speed_ctl.is_none() {
            return;
        }
        let t = obs.t;
        if let Some(sch) = &self.schedule {
            let (w, stage) = sch.target(t, self.stage);
            if sch.drive.is_some() || sch.events.is_some() {
                // The speed drive's and a drive's ω₁ jump with the gait: they relax like the
                // other parameters.
                self.omega1 += (w - self.omega1) * (dt / sch.tau_s).min(1.0);
            } else {
                self.omega1 = w;
            }
            if stage != self.stage && self.transitions.len() < self.transitions.capacity() {
                self.lock.restart();
                self.transitions.push(Transition {
                    from: sch.stages[self.stage].gait,
                    to: sch.stages[stage].gait,
                    omega1: self.omega1,
                    t_start: t,
                    t_locked: None,
                    strides: None,
                    speed_mps: sch.drive.as_ref().map(|d| d.speed(t)),
                    froude: None,
                });
                self.stage = stage;
                self.gait = sch.stages[stage].gait;
            }
            let st = &sch.stages[stage];
            match &sch.drive {
                Some(drive) if st.anchors.is_some() || st.tuned.is_some() => {
                    let mut to = st.blend;
                    if let Some(a) = &st.anchors {
                        // The trot's leg mapping at the ω₁ in force (as the map measured it; held
                        // above the fastest ω₁ the map ran the gait at).
                        to.preset = a.at(self.omega1);
                        to.preset.rhythm = st.blend.preset.rhythm;
                    }
                    if let Some(tu) = &st.tuned {
                        // An optimized map's parameters at the commanded speed.
                        tu.apply(drive.speed(t), &mut to.preset);
                    }
                    self.blend.relax(&to, dt / sch.tau_s);
                }
                _ => self.blend.relax(&st.blend, dt / sch.tau_s),
            }
        }
        if let Some(ctl) = &mut self.speed_ctl {
            self.omega1 = ctl.update(self.omega1, obs.forward_speed, dt);
            self.omega1 = ctl.guard(self.omega1, self.omega1 + self.blend.rhythm_offset, obs.events, dt);
            if let Some(s) = &self.preset_schedule {
                // The leg mapping follows ω₁ (the trot's speed anchors).
                let rhythm = self.blend.preset.rhythm;
                self.blend.preset = s.at(self.omega1);
                self.blend.preset.rhythm = rhythm;
            }
        }
        net.set_params(self.blend.params(mu, b, self.omega1));
        if let Some(tr) = self.transitions.last_mut().filter(|tr| tr.t_locked.is_none()) {
            let stride = TAU / (self.omega1 + self.blend.rhythm_offset).max(1e-6);
            let wobbles = self.blend.preset.load_gain > 0.0;
            self.lock.step(tr, t, dt, stride, net.phase_diffs(), self.blend.target, wobbles, obs.lf_touchdowns);
        }
    }
}
