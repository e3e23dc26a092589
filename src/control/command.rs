//! Following a velocity command (`--cmd`, `--cmd-schedule`): the command in force, the heading
//! its yaw rate integrates to, and integral trims of the forward and sideways speed after the
//! soft start. A gait whose leg mapping follows ω₁ (the trot's speed anchors) goes faster than
//! its preset's nominal speed by ω₁, at the anchors' ω₁ for that speed (slower: by the stroke
//! alone, at the design's ω₁); ω₁ moves at most [`CMD_OMEGA_RATE`].

use std::f64::consts::TAU;

use super::rhythm::RhythmDriver;
use super::Observation;
use crate::world::command::{Command, CommandTimeline};
use crate::cpg::Network;

/// Integral gain of the forward and sideways speed trims, 1/s.
pub const CMD_TRIM_GAIN: f64 = 0.5;
/// The trims' limit, m/s.
pub const CMD_TRIM_MAX: f64 = 0.3;
/// The trims wait this long for the soft start, s.
pub const CMD_TRIM_HOLD_S: f64 = 2.0;
/// The yaw-rate correction from the heading error is limited to this, rad/s.
pub const CMD_YAW_CORRECTION_MAX: f64 = 1.0;
/// The fastest change of ω₁ when a gait's leg mapping follows it, rad/s².
pub const CMD_OMEGA_RATE: f64 = 3.0;

/// The command stage's state.
#[derive(Clone, Debug)]
pub struct CommandFollower {
    timeline: CommandTimeline,
    /// The command in force.
    pub now: Command,
    /// The heading the yaw-rate command integrates to, rad.
    pub yaw_ref: f64,
    /// Integral trims of the forward and sideways speed, m/s.
    pub trim: [f64; 2],
    /// ω₁ of the design (the commanded path's floor), rad/s, and the nominal speed there, m/s.
    omega_base: f64,
    v_base: f64,
}

impl CommandFollower {
    /// Follow `timeline` from heading `yaw0` (rad), the design at ω₁ = `omega1` with a stroke of
    /// `step_length` m, duty `duty_factor` and locked rhythm `rhythm` rad/s.
    pub fn new(timeline: CommandTimeline, yaw0: f64, omega1: f64, step_length: f64, rhythm: f64, duty_factor: f64) -> Self {
        CommandFollower { now: timeline.at(0.0), timeline, yaw_ref: yaw0, trim: [0.0; 2], omega_base: omega1, v_base: step_length * rhythm / (TAU * duty_factor) }
    }

    /// The timeline followed (a drive adds its rows as it goes).
    pub fn timeline_mut(&mut self) -> &mut CommandTimeline {
        &mut self.timeline
    }

    /// The command in force at `obs.t`, the heading it integrates to, the speed trims, and ω₁
    /// (with the mapping there) for a gait whose mapping follows it.
    pub fn step(&mut self, obs: &Observation<'_>, dt: f64, rhythm: &mut RhythmDriver, net: &mut Network, mu: f64, b: f64) {
        let c = self.timeline.at(obs.t);
        self.now = c;
        if let Some(sch) = &rhythm.preset_schedule {
            let v = c.vx_mps.abs();
            let rhythm0 = self.omega_base + rhythm.blend.rhythm_offset;
            let want = if v > self.v_base {
                let (lo, hi) = crate::control::schedule::omega1_band(rhythm0);
                sch.omega1_for_nominal_speed(v, lo, hi)
            } else {
                self.omega_base
            };
            let step = CMD_OMEGA_RATE * dt;
            let w = rhythm.omega1 + (want - rhythm.omega1).clamp(-step, step);
            if w != rhythm.omega1 {
                rhythm.omega1 = w;
                let r = rhythm.blend.preset.rhythm;
                rhythm.blend.preset = sch.at(w);
                rhythm.blend.preset.rhythm = r;
                net.set_params(rhythm.blend.params(mu, b, w));
            }
        }
        self.yaw_ref += c.yaw_rate_radps * dt;
        if obs.t >= CMD_TRIM_HOLD_S {
            let e = [c.vx_mps - obs.forward_speed, c.vy_mps - obs.lateral_speed];
            for k in 0..2 {
                self.trim[k] = (self.trim[k] + CMD_TRIM_GAIN * e[k] * dt).clamp(-CMD_TRIM_MAX, CMD_TRIM_MAX);
            }
        }
    }
}
