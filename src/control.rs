//! The controller: the pure part of a control tick. It maps what was measured ([`Observation`])
//! to twelve joint commands, with no MuJoCo access, in named stages:
//!
//! ```text
//! footfall feedback (last tick's touchdowns: the hind pair's time shift)
//!   ─► schedule / speed control (ω₁, blended gait; the trot's leg mapping follows ω₁)
//!   ─► CPG step (RK4; with load feedback, the measured foot loads in the phase equations)
//!   ─► heading and sway shaping ─► foot paths (with placement and posture: the touchdown
//!      point and the leg length moved) ─► IK (q*, q̇*) ─► commands
//! ```
//!
//! Everything that flows between stages is an argument or a return value; the controller's own
//! state (network, blended parameters, the hind pair's footfall shift, transitions) is what
//! carries over between ticks. [`crate::sim::Sim`] owns one, feeds it the observation of the
//! previous physics steps and applies the commands through PD. Every feedback term is off at
//! gain 0, and then the code path is the one without it (bit for bit the same trajectory).

use std::f64::consts::TAU;

use crate::analysis::Event;
use crate::command::{Command, CommandTimeline};
use crate::gait::{Gait, GaitPreset};
use crate::cpg::{self, Network};
use crate::leg::{Trajectory, TwoLink};
use crate::pd::JointCommand;
use crate::schedule::{Blend, Schedule, SpeedControl, Transition, LOCK_TOL};
use crate::plan::RunPlan;

/// Capacity of the lock window (control ticks): a stride of up to 4 s at 500 Hz.
const LOCK_WINDOW_TICKS: usize = 2048;
/// A phase difference whose unit vectors over the last stride average to less than this length
/// is still moving (a steady wobble of ±0.3 rad keeps 0.98): not locked.
const LOCK_MIN_RESULTANT: f64 = 0.9;

/// Footfall feedback starts after this many strides.
pub const FOOTFALL_SETTLE_STRIDES: f64 = 8.0;
/// Largest time shift of the hind pair's foot paths, cycles.
pub const MAX_HIND_SHIFT: f64 = 0.35;
/// Velocity commands: integral gain of the forward and sideways speed trims, 1/s.
pub const CMD_TRIM_GAIN: f64 = 0.5;
/// Velocity commands: the trims' limit, m/s.
pub const CMD_TRIM_MAX: f64 = 0.3;
/// Velocity commands: the trims wait this long for the soft start, s.
pub const CMD_TRIM_HOLD_S: f64 = 2.0;
/// Velocity commands: the yaw-rate correction from the heading error is limited to this, rad/s.
pub const CMD_YAW_CORRECTION_MAX: f64 = 1.0;
/// Velocity commands: the fastest change of ω₁ when a gait's leg mapping follows it, rad/s².
pub const CMD_OMEGA_RATE: f64 = 3.0;

/// What the controller sees at the start of a tick: measured after the previous physics steps.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a> {
    /// Sim time, s.
    pub t: f64,
    /// Unwrapped yaw of the base, rad.
    pub yaw: f64,
    /// Base velocity along `yaw`, m/s (read only when [`Controller::uses_speed`]).
    pub forward_speed: f64,
    /// Touchdowns and liftoffs found in the previous tick, per leg.
    pub events: &'a [Option<Event>; 4],
    /// LF's touchdown times so far, s (the stride count of a transition).
    pub lf_touchdowns: &'a [f64],
    /// Roll and pitch of the base, rad (read by posture control).
    pub attitude: [f64; 2],
    /// Base velocity across the heading (left positive), m/s (read by foot placement).
    pub lateral_speed: f64,
    /// Each foot's ground normal force over the robot's weight (read by load feedback).
    pub load: [f64; 4],
}

impl<'a> Observation<'a> {
    /// An observation with only time and yaw (the rest zero, no events).
    pub fn at(t: f64, yaw: f64, events: &'a [Option<Event>; 4], lf_touchdowns: &'a [f64]) -> Self {
        Observation { t, yaw, forward_speed: 0.0, events, lf_touchdowns, attitude: [0.0; 2], lateral_speed: 0.0, load: [0.0; 4] }
    }
}

/// The robot facts the controller needs (no MuJoCo types).
#[derive(Clone, Copy, Debug)]
pub struct LegGeometry {
    /// Planar thigh–calf geometry per leg, m.
    pub leg: [TwoLink; 4],
    /// Foot sphere radius per leg, m.
    pub foot_radius: [f64; 4],
    /// Hip (thigh joint) position per leg in the trunk frame, m (read by posture control).
    pub hip: [[f64; 3]; 4],
    /// Per leg, the straight leg's line relative to the abduction axis: the foot's lateral
    /// offset and the hip joint's height from the abduction joint, m (the commanded path's
    /// abduction IK).
    pub abd: [[f64; 2]; 4],
}

/// Twelve joint commands, binding order (per leg: abduction, hip, knee).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTargets {
    /// rad
    pub q_des: [f64; 12],
    /// rad/s
    pub qd_des: [f64; 12],
    /// N·m/rad
    pub kp: f64,
    /// N·m·s/rad
    pub kd: f64,
    /// Per joint class (abduction, hip, knee), the factor on `kp` (its square root on `kd`):
    /// [`GaitPreset::stiffness_scale`].
    pub scale: [f64; 3],
}

impl JointTargets {
    /// The PD command of joint `i`.
    pub fn joint(&self, i: usize) -> JointCommand {
        let k = self.scale[i % 3];
        JointCommand { q_des: self.q_des[i], qd_des: self.qd_des[i], kp: self.kp * k, kd: self.kd * k.sqrt(), tau_ff: 0.0 }
    }
}

/// The CPG, its schedule and the leg mapping, advanced once per control tick.
#[derive(Clone, Debug)]
pub struct Controller {
    net: Network,
    geometry: LegGeometry,
    /// μ and b of the design (constant during a run).
    mu: f64,
    b: f64,
    schedule: Option<Schedule>,
    speed_ctl: Option<SpeedControl>,
    /// The leg mapping as a function of ω₁, followed under speed control.
    preset_schedule: Option<crate::schedule::PresetSchedule>,
    /// Parameters in force (they move during gait transitions).
    blend: Blend,
    /// ω₁ in force, rad/s.
    omega1: f64,
    /// Stage of the schedule in force, and the gait's name.
    stage: usize,
    gait: Gait,
    transitions: Vec<Transition>,
    lock_since: Option<f64>,
    /// Yaw at the start, rad (the heading to hold).
    yaw0: f64,
    /// Footfall feedback: the hind pair's foot paths delayed by this many cycles.
    hind_shift: f64,
    /// LF's latest touchdown, s (the footfall reference).
    lf_touchdown: Option<f64>,
    ik_clamped: u64,
    out: JointTargets,
    /// Load feedback's phase-velocity term per oscillator at the last tick's start, rad/s.
    feedback: [f64; 4],
    /// The oscillator phases the last targets were made from, rad.
    phases: [f64; 4],
    /// Phase differences minus their target over the last stride, (t, error) per tick, and
    /// their sum: the lock test of a transition under load feedback (a boxcar over exactly one
    /// stride removes the feedback's within-stride wobble and forgets the transition after one
    /// stride). Preallocated; cleared at each transition.
    lock_window: std::collections::VecDeque<(f64, [[f64; 2]; 3])>,
    lock_sum: [[f64; 2]; 3],
    /// Velocity commands (`--cmd`, `--cmd-schedule`); `None`: straight ahead with the heading
    /// hold, today's code path.
    cmd: Option<CommandTimeline>,
    /// The command in force.
    cmd_now: Command,
    /// The heading the yaw-rate command integrates to, rad.
    yaw_ref: f64,
    /// Integral trims of the forward and sideways speed, m/s.
    trim: [f64; 2],
    /// ω₁ of the design (the commanded path's floor) and the nominal speed there, m/s.
    cmd_omega_base: f64,
    cmd_v_base: f64,
    /// Per-leg modulation of the oscillators (the learning environment's action); `None`: the
    /// designed network alone, today's code path.
    modulation: Option<Modulation>,
}

/// Per-leg modulation of the oscillators around the designed network (CPG-RL's action space):
/// oscillator i's amplitude is driven towards s_i = `amplitude[i]` × its designed (locked) value
/// r₀ᵢ, and its natural frequency moves by `d_omega[i]` rad/s. The amplitude acts through the
/// growth rate: μ_i = μ + r₀ᵢ² (s_i² − 1). With one s for every leg (and b = 0) the designed
/// locked state scaled by s is then exactly a locked state again: the coupling term
/// Σ k (z_j − z_i) / z_i does not change when every z is scaled alike, so each amplitude
/// equation μ_i − r_i² + Re(coupling) = 0 holds at r_i = s r₀ᵢ, and the phase equations are
/// untouched. The leg's stroke follows its oscillator's amplitude, up to `amplitude[i]` × the
/// designed stroke (above 1 only when asked for).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Modulation {
    pub amplitude: [f64; 4],
    pub d_omega: [f64; 4],
}

impl Modulation {
    /// No change: the designed network.
    pub const NONE: Modulation = Modulation { amplitude: [1.0; 4], d_omega: [0.0; 4] };
}

impl Controller {
    /// The controller of `plan` at its soft start: the target phase pattern, slightly perturbed
    /// (seeded), at `plan.initial_amplitude` of the locked amplitude. `yaw0` is the heading to
    /// hold, rad.
    pub fn new(plan: &RunPlan, geometry: LegGeometry, yaw0: f64) -> Self {
        let mut net = Network::new(&plan.design);
        let locked_amp = plan.design.amplitudes;
        let mut rng = cpg::SplitMix64::new(plan.seed);
        let locked = plan.design.locked_state();
        let state = std::array::from_fn(|i| {
            let th = locked[i].arg() + 0.2 * (rng.next_f64() - 0.5);
            let r = plan.initial_amplitude * locked_amp[i];
            cpg::C64::new(r * th.cos(), r * th.sin())
        });
        net.set_state(state);
        Controller {
            net,
            geometry,
            mu: plan.design.mu,
            b: plan.design.b,
            schedule: plan.schedule.clone(),
            speed_ctl: plan.speed,
            preset_schedule: plan.preset_schedule.clone(),
            blend: Blend::new(&plan.design, &plan.preset),
            omega1: plan.design.omega1,
            stage: 0,
            gait: plan.gait,
            transitions: Vec::with_capacity(64),
            lock_since: None,
            yaw0,
            hind_shift: 0.0,
            lf_touchdown: None,
            ik_clamped: 0,
            feedback: [0.0; 4],
            phases: [0.0; 4],
            lock_window: std::collections::VecDeque::with_capacity(LOCK_WINDOW_TICKS),
            lock_sum: [[0.0; 2]; 3],
            out: JointTargets::default(),
            cmd_now: plan.command.as_ref().map_or_else(Command::default, |c| c.at(0.0)),
            cmd: plan.command.clone(),
            yaw_ref: yaw0,
            trim: [0.0; 2],
            cmd_omega_base: plan.design.omega1,
            cmd_v_base: plan.preset.step_length * plan.design.locked_frequency / (TAU * plan.preset.duty_factor),
            modulation: None,
        }
    }

    /// The commands for the state the controller starts in (the standing pose of the first
    /// tick), without advancing anything.
    pub fn initial_targets(&mut self, yaw: f64) -> &JointTargets {
        self.map_legs(yaw, None);
        &self.out
    }

    /// One control tick of `dt` s: every stage, in order; returns the joint commands.
    pub fn tick(&mut self, obs: &Observation<'_>, dt: f64) -> &JointTargets {
        let gain = self.blend.preset.footfall_gain;
        if gain > 0.0 {
            self.footfall_feedback(obs.events, gain);
        }
        self.adapt(obs, dt);
        if self.cmd.is_some() {
            self.follow_command(obs, dt);
        }
        let lg = self.blend.preset.load_gain;
        if lg > 0.0 || self.modulation.is_some() {
            let omega = self.omega1 + self.blend.rhythm_offset;
            let sigma = if lg > 0.0 { obs.load.map(|n| lg * omega * n) } else { [0.0; 4] };
            let phi_c = std::f64::consts::PI * self.blend.preset.duty_factor;
            let phases = self.net.phases();
            self.feedback = std::array::from_fn(|l| -sigma[l] * (phases[l] - phi_c).sin());
            // The modulation's growth rates: μ + r₀ᵢ² (s_i² − 1) (see [`Modulation`]).
            let r0 = self.blend.amplitudes;
            let m = self.modulation.map(|m| (std::array::from_fn(|l| r0[l] * r0[l] * (m.amplitude[l] * m.amplitude[l] - 1.0)), m.d_omega));
            self.net.step_modulated(dt, m, sigma, phi_c);
        } else {
            self.net.step(dt);
        }
        let p = &self.blend.preset;
        let balance = (p.posture_gain > 0.0 || p.placement_gain > 0.0).then(|| self.balance(obs));
        self.map_legs(obs.yaw, balance);
        &self.out
    }

    /// Schedule and speed control: move ω₁ and the blended parameters, then the network's.
    fn adapt(&mut self, obs: &Observation<'_>, dt: f64) {
        if self.schedule.is_none() && self.speed_ctl.is_none() {
            return;
        }
        let t = obs.t;
        if let Some(sch) = &self.schedule {
            let (w, stage) = sch.target(t, self.stage);
            match sch.drive {
                // The speed drive's ω₁ jumps with the gait: it relaxes like the other parameters.
                Some(_) => self.omega1 += (w - self.omega1) * (dt / sch.tau_s).min(1.0),
                None => self.omega1 = w,
            }
            if stage != self.stage && self.transitions.len() < self.transitions.capacity() {
                self.lock_window.clear();
                self.lock_sum = [[0.0; 2]; 3];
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
                self.lock_since = None;
            }
            match &sch.stages[stage].anchors {
                // The trot's leg mapping at the ω₁ in force (as the map measured it).
                Some(a) if sch.drive.is_some() => {
                    let mut to = sch.stages[stage].blend;
                    to.preset = a.at(self.omega1);
                    to.preset.rhythm = sch.stages[stage].blend.preset.rhythm;
                    self.blend.relax(&to, dt / sch.tau_s);
                }
                _ => self.blend.relax(&sch.stages[stage].blend, dt / sch.tau_s),
            }
        }
        if let Some(ctl) = &mut self.speed_ctl {
            self.omega1 = ctl.update(self.omega1, obs.forward_speed, dt);
            if let Some(s) = &self.preset_schedule {
                // The leg mapping follows ω₁ (the trot's speed anchors).
                let rhythm = self.blend.preset.rhythm;
                self.blend.preset = s.at(self.omega1);
                self.blend.preset.rhythm = rhythm;
            }
        }
        self.net.set_params(self.blend.params(self.mu, self.b, self.omega1));
        // A transition ends when the phase differences stay within LOCK_TOL of the new target
        // for one stride.
        if let Some(tr) = self.transitions.last_mut().filter(|tr| tr.t_locked.is_none()) {
            let stride = TAU / (self.omega1 + self.blend.rhythm_offset).max(1e-6);
            let mut err = cpg::phase_error(self.net.phase_diffs(), self.blend.target);
            if self.blend.preset.load_gain > 0.0 {
                // Load feedback makes the phase differences wobble within each stride: the lock
                // is judged on their circular mean over the last stride (around the target), once
                // the window spans one; a pattern still drifting through the window has a short
                // mean resultant and is not locked.
                let d = self.net.phase_diffs();
                let x: [[f64; 2]; 3] = std::array::from_fn(|e| {
                    let (s, c) = (d[e] - self.blend.target[e]).sin_cos();
                    [s, c]
                });
                if self.lock_window.len() == self.lock_window.capacity() {
                    pop_lock_sample(&mut self.lock_window, &mut self.lock_sum);
                }
                self.lock_window.push_back((t, x));
                for e in 0..3 {
                    self.lock_sum[e][0] += x[e][0];
                    self.lock_sum[e][1] += x[e][1];
                }
                while self.lock_window.front().is_some_and(|f| f.0 <= t - stride) {
                    pop_lock_sample(&mut self.lock_window, &mut self.lock_sum);
                }
                let n = self.lock_window.len() as f64;
                let spans = self.lock_window.front().is_some_and(|f| t - f.0 >= stride - 2.0 * dt);
                err = f64::INFINITY;
                if spans {
                    err = 0.0;
                    for [sn, cs] in self.lock_sum {
                        let resultant = sn.hypot(cs) / n;
                        err = err.max(if resultant < LOCK_MIN_RESULTANT { f64::INFINITY } else { sn.atan2(cs).abs() });
                    }
                }
            }
            if err < LOCK_TOL {
                let since = *self.lock_since.get_or_insert(t);
                if t - since >= stride {
                    tr.t_locked = Some(since);
                    tr.strides = Some(obs.lf_touchdowns.iter().filter(|&&x| x >= tr.t_start && x < since).count());
                }
            } else {
                self.lock_since = None;
            }
        }
    }

    /// The posture and placement corrections of this tick, from what was measured (used by
    /// [`Controller::map_legs`] when `gait.posture_gain` or `gait.placement_gain` > 0).
    ///
    /// *Posture* (attitude by leg length): each foot target is moved down by `posture_gain` ×
    /// (x_i sin θ − y_i sin ψ), with (x_i, y_i) the hip in the trunk frame, θ the pitch (nose
    /// down positive) and ψ the roll (left side up positive): the legs under a low hip extend,
    /// those under a high hip shorten, so the stance legs level the trunk, and a swinging foot
    /// meets the ground at the phase its path says although the trunk is tilted. (Rotating the
    /// foot paths into the level frame instead, the obvious alternative, is positive feedback
    /// for stance legs: turning a grounded leg towards the vertical turns the trunk the other
    /// way. Measured: the trot falls.)
    ///
    /// *Placement* (Raibert): the touchdown point moves by `placement_gain` × √(h/g) × (v −
    /// v_nominal) forward and × the lateral velocity sideways; the offset grows through the
    /// swing and is held through the stance.
    fn balance(&self, obs: &Observation<'_>) -> Balance {
        let preset = &self.blend.preset;
        let omega = self.omega1 + self.blend.rhythm_offset;
        // Raibert: v_nominal = stance stroke / stance time; capture time √(h/g).
        let t_capture = (preset.body_height / crate::analysis::G).sqrt();
        // Under a velocity command the feet are placed against the commanded velocity instead
        // (the MIT Cheetah's k (v − v_cmd)).
        let (v_nominal, v_lateral) = match self.cmd {
            Some(_) => (self.cmd_now.vx_mps, self.cmd_now.vy_mps),
            None => (preset.step_length * omega / (TAU * preset.duty_factor), 0.0),
        };
        let k = preset.placement_gain * t_capture;
        Balance {
            sin_pitch: obs.attitude[1].sin(),
            sin_roll: obs.attitude[0].sin(),
            place_x: k * (obs.forward_speed - v_nominal),
            place_y: k * (obs.lateral_speed - v_lateral),
        }
    }

    /// Heading and sway shaping, foot paths and IK: joint targets from the CPG state, with the
    /// posture and placement corrections when given.
    fn map_legs(&mut self, yaw: f64, balance: Option<Balance>) {
        if self.cmd.is_some() {
            return self.map_legs_commanded(yaw, balance);
        }
        let phases = self.net.phases();
        self.phases = phases;
        let amps = self.net.amplitudes();
        let omega = self.omega1 + self.blend.rhythm_offset;
        let preset = self.blend.preset;
        let locked_amp = self.blend.amplitudes;
        // Heading correction: lengthen the steps on the side the robot turned towards.
        let turn = heading_turn(&preset, yaw - self.yaw0);
        let abduction = sway_abduction(&preset, phases, amps, locked_amp);
        let tan_abd = if balance.is_some() { abduction.tan() } else { 0.0 };
        for l in 0..4 {
            let a = (amps[l] / locked_amp[l]).clamp(0.0, self.stroke_cap(l));
            let left = l % 2 == 0;
            let side = if left { 1.0 + turn } else { 1.0 - turn };
            let traj = Trajectory {
                step_length: preset.step_length,
                step_height: preset.step_height,
                body_height: preset.body_height,
                duty_factor: preset.duty_factor,
                foot_radius: self.geometry.foot_radius[l],
                x_offset: preset.foot_x_offset,
            };
            let shift = if l >= 2 { self.hind_shift } else { 0.0 };
            let f = traj.foot(phases[l] - TAU * shift, a * side);
            let (x, z, abd) = match &balance {
                None => (f.x, f.z, abduction),
                Some(b) => {
                    // Placement moves the swing's end (growing through the swing, held through
                    // the stance); posture moves the foot down under a low hip.
                    let w = if f.stance { 1.0 } else { swing_progress(phases[l] - TAU * shift, preset.duty_factor) };
                    let hip = self.geometry.hip[l];
                    let dz = preset.posture_gain * (hip[0] * b.sin_pitch - hip[1] * b.sin_roll);
                    let (x, z) = (f.x + w * a * b.place_x, f.z - dz);
                    // The sway's angle as a lateral offset, plus the lateral placement.
                    let y = -f.z * tan_abd + w * a * b.place_y;
                    (x, -y.hypot(z), y.atan2(-z))
                }
            };
            let leg: TwoLink = self.geometry.leg[l];
            let (q, rates, clamped) = leg.inverse_with_rates(x, z, f.dx * omega, f.dz * omega);
            self.ik_clamped += clamped as u64;
            set_leg(&mut self.out, l, [abd, q[0], q[1]], [0.0, rates[0], rates[1]]);
        }
        self.out.kp = preset.kp;
        self.out.kd = preset.kd;
        self.out.scale = preset.stiffness_scale;
    }

    /// The command in force at `obs.t`, the heading it integrates to, and the speed trims
    /// (integral action on the measured forward and sideways speed, after the soft start).
    fn follow_command(&mut self, obs: &Observation<'_>, dt: f64) {
        let Some(tl) = &self.cmd else { return };
        let c = tl.at(obs.t);
        self.cmd_now = c;
        // A gait whose leg mapping follows ω₁ (the trot's speed anchors) goes faster than its
        // preset's nominal speed by ω₁, at the anchors' ω₁ for that speed (slower: by the
        // stroke alone, at the design's ω₁). ω₁ moves at most CMD_OMEGA_RATE.
        if let Some(sch) = &self.preset_schedule {
            let v = c.vx_mps.abs();
            let rhythm0 = self.cmd_omega_base + self.blend.rhythm_offset;
            let want = if v > self.cmd_v_base {
                let (lo, hi) = crate::schedule::omega1_band(rhythm0);
                sch.omega1_for_nominal_speed(v, lo, hi)
            } else {
                self.cmd_omega_base
            };
            let step = CMD_OMEGA_RATE * dt;
            let w = self.omega1 + (want - self.omega1).clamp(-step, step);
            if w != self.omega1 {
                self.omega1 = w;
                let rhythm = self.blend.preset.rhythm;
                self.blend.preset = sch.at(w);
                self.blend.preset.rhythm = rhythm;
                self.net.set_params(self.blend.params(self.mu, self.b, w));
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

    /// [`Controller::map_legs`] under a velocity command. Each foot's stance stroke is the
    /// commanded velocity of its hip over the ground times the stance time, the MIT Cheetah's
    /// rule: for a body velocity (vx, vy) and yaw rate r, the hip at (x_h, y_h) moves at
    /// (vx − r y_h, vy + r x_h), so the foot sweeps that × D·2π/Ω backwards (and sideways)
    /// under it. The yaw rate is the command's plus a correction towards the integrated heading,
    /// r = r_cmd + K (ψ_ref − ψ), with K the heading hold's strength: a yaw error of 1 rad makes
    /// the stride-length difference between the sides that `heading_gain` makes straight ahead,
    /// K = heading_gain · L / (ȳ_h · D·2π/Ω). The forward and sideways speeds get integral
    /// trims. Sway, placement, posture and the hind pair's shift act as in `map_legs`.
    fn map_legs_commanded(&mut self, yaw: f64, balance: Option<Balance>) {
        let phases = self.net.phases();
        self.phases = phases;
        let amps = self.net.amplitudes();
        let omega = self.omega1 + self.blend.rhythm_offset;
        let preset = self.blend.preset;
        let locked_amp = self.blend.amplitudes;
        let t_stance = preset.duty_factor * TAU / omega.max(1e-6);
        let y_mean = self.geometry.hip.iter().map(|h| h[1].abs()).sum::<f64>() / 4.0;
        let k_yaw = preset.heading_gain * preset.step_length / (y_mean.max(1e-3) * t_stance);
        let c = self.cmd_now;
        let r = c.yaw_rate_radps + (k_yaw * (self.yaw_ref - yaw)).clamp(-CMD_YAW_CORRECTION_MAX, CMD_YAW_CORRECTION_MAX);
        let (vx, vy) = (c.vx_mps + self.trim[0], c.vy_mps + self.trim[1]);
        let abduction = sway_abduction(&preset, phases, amps, locked_amp);
        for l in 0..4 {
            let a = (amps[l] / locked_amp[l]).clamp(0.0, self.stroke_cap(l));
            // A unit stroke: the foot path's fore-aft coordinate u runs +a/2 → −a/2 in stance.
            let traj = Trajectory {
                step_length: 1.0,
                step_height: preset.step_height,
                body_height: preset.body_height,
                duty_factor: preset.duty_factor,
                foot_radius: self.geometry.foot_radius[l],
                x_offset: 0.0,
            };
            let shift = if l >= 2 { self.hind_shift } else { 0.0 };
            let phi = phases[l] - TAU * shift;
            let f = traj.foot(phi, a);
            let hip = self.geometry.hip[l];
            let (sx, sy) = ((vx - r * hip[1]) * t_stance, (vy + r * hip[0]) * t_stance);
            // The sway stays an abduction angle added after the IK (as in `map_legs`: the walk's
            // sway was tuned as that angle, with the roll it brings).
            let (mut x, mut y, mut z) = (preset.foot_x_offset + sx * f.x, sy * f.x, f.z);
            let (dx, dy, dz) = (sx * f.dx, sy * f.dx, f.dz);
            if let Some(b) = &balance {
                let w = if f.stance { 1.0 } else { swing_progress(phi, preset.duty_factor) };
                x += w * a * b.place_x;
                y += w * a * b.place_y;
                z -= preset.posture_gain * (hip[0] * b.sin_pitch - hip[1] * b.sin_roll);
            }
            // Abduction IK with the leg's offset from the abduction axis: the straight leg's
            // line (o_y, o_z − L) turned by θ about +x must reach the foot target (y_f, z_f),
            // relative to the abduction joint. So L = o_z + √(r² − o_y²) with r = |(y_f, z_f)|,
            // θ = atan2(z_f, y_f) − atan2(o_z − L, o_y). (Turning about the hip joint instead,
            // as `map_legs` does, lifts or lowers a foot by o_y sin θ: a centimetre for a
            // 0.2 m/s sideways stroke, and the trailing side's feet scuff.)
            let [oy, oz] = self.geometry.abd[l];
            let (yf, zf) = (oy + y, oz + z);
            let r2 = yf * yf + zf * zf;
            let s = (r2 - oy * oy).max(1e-9).sqrt();
            let len = oz + s;
            let abd = zf.atan2(yf) - (oz - len).atan2(oy) + abduction;
            let dlen = (yf * dy + zf * dz) / s;
            let dabd = (yf * dz - zf * dy) / r2.max(1e-12) + oy * dlen / r2.max(1e-12);
            let (z_leg, dz_leg) = (-len, -dlen);
            let leg: TwoLink = self.geometry.leg[l];
            let (q, rates, clamped) = leg.inverse_with_rates(x, z_leg, dx * omega, dz_leg * omega);
            self.ik_clamped += clamped as u64;
            set_leg(&mut self.out, l, [abd, q[0], q[1]], [dabd * omega, rates[0], rates[1]]);
        }
        self.out.kp = preset.kp;
        self.out.kd = preset.kd;
        self.out.scale = preset.stiffness_scale;
    }

    /// Footfall feedback (off unless `gait.footfall_gain` > 0): the CPG locks the *commanded*
    /// phases, but body pitch and roll can make a leg meet the ground early or late in its
    /// swing, so the measured footfall pattern drifts from the gait table (a pace's hind pair a
    /// quarter cycle early). At each touchdown of a hind leg, its footfall phase (fraction of the
    /// stride after LF's latest touchdown) is compared with the target's, and the hind pair's
    /// foot paths are shifted in time by `gain` × the error (at most ±[`MAX_HIND_SHIFT`] cycle).
    /// Per-leg shifts were tried first: they break a trot (delaying one leg of a diagonal pair
    /// tips the body onto it, so it lands *earlier*). The oscillators are untouched: their phase
    /// differences stay the designed ones.
    fn footfall_feedback(&mut self, events: &[Option<Event>; 4], gain: f64) {
        for ev in events.iter().flatten().filter(|e| e.touchdown) {
            let l = ev.leg;
            if l == 0 {
                self.lf_touchdown = Some(ev.t);
                continue;
            }
            // One shift for the hind pair, against the front pair: what moves the footfalls off
            // the table is body pitch (the hind hips low or high at touchdown); shared by both
            // hind legs so that left-right symmetric gaits stay symmetric.
            let Some(t0) = self.lf_touchdown.filter(|_| l >= 2) else { continue };
            // Only once the oscillators have grown and the start-up transient is over: acting on
            // the first strides' large, transient errors can push the gait off its pattern.
            let stride = TAU / (self.omega1 + self.blend.rhythm_offset).max(1e-6);
            let grown = self.net.amplitudes()[l] >= 0.9 * self.blend.amplitudes[l];
            if !grown || ev.t < FOOTFALL_SETTLE_STRIDES * stride {
                continue;
            }
            let target = crate::gait::footfall_of(self.blend.target)[l];
            let mut err = ((ev.t - t0) / stride - target).rem_euclid(1.0);
            if err > 0.5 {
                err -= 1.0;
            }
            self.hind_shift = (self.hind_shift - gain * err).clamp(-MAX_HIND_SHIFT, MAX_HIND_SHIFT);
        }
    }

    /// The largest stroke of leg `l` as a fraction of the designed one: 1, or more when a
    /// modulation asks for a larger amplitude.
    #[inline]
    fn stroke_cap(&self, l: usize) -> f64 {
        match &self.modulation {
            Some(m) => m.amplitude[l].max(1.0),
            None => 1.0,
        }
    }

    /// Set (or clear, with `None`) the per-leg modulation of the oscillators, from the next tick.
    pub fn set_modulation(&mut self, m: Option<Modulation>) {
        self.modulation = m;
    }

    /// The modulation in force.
    pub fn modulation(&self) -> Option<Modulation> {
        self.modulation
    }

    /// Whether [`Observation::forward_speed`] is used (speed control or foot placement is on).
    pub fn uses_speed(&self) -> bool {
        self.speed_ctl.is_some() || self.blend.preset.placement_gain > 0.0 || self.cmd.is_some()
    }
    /// The velocity command in force (zero without one).
    pub fn command(&self) -> Command {
        self.cmd_now
    }
    /// The oscillator network.
    pub fn network(&self) -> &Network {
        &self.net
    }
    /// Parameters in force.
    pub fn blend(&self) -> &Blend {
        &self.blend
    }
    /// ω₁ in force, rad/s.
    pub fn omega1(&self) -> f64 {
        self.omega1
    }
    /// Locked rhythm in force Ω = ω₁ + (Ω − ω₁), rad/s.
    pub fn rhythm(&self) -> f64 {
        self.omega1 + self.blend.rhythm_offset
    }
    /// The gait in force.
    pub fn gait(&self) -> Gait {
        self.gait
    }
    /// Gait changes so far.
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }
    /// Ticks on which a foot target was out of the leg's reach (clamped by the IK).
    pub fn ik_clamped(&self) -> u64 {
        self.ik_clamped
    }
    /// The hind pair's footfall shift, cycles.
    pub fn hind_shift(&self) -> f64 {
        self.hind_shift
    }
    /// The last commands.
    pub fn targets(&self) -> &JointTargets {
        &self.out
    }
    /// The oscillator phases the last joint targets were made from (the network's now), rad.
    pub fn phases(&self) -> [f64; 4] {
        self.phases
    }
    /// Load feedback's term in each oscillator's phase velocity at the last tick, rad/s.
    pub fn feedback(&self) -> [f64; 4] {
        self.feedback
    }
}

/// Drop the oldest sample of a transition's lock window, and take it off the sums.
fn pop_lock_sample(window: &mut std::collections::VecDeque<(f64, [[f64; 2]; 3])>, sum: &mut [[f64; 2]; 3]) {
    if let Some((_, x)) = window.pop_front() {
        for e in 0..3 {
            sum[e][0] -= x[e][0];
            sum[e][1] -= x[e][1];
        }
    }
}

/// Leg `l`'s targets (abduction, hip, knee): angles, rad, and rates, rad/s.
fn set_leg(out: &mut JointTargets, l: usize, q: [f64; 3], qd: [f64; 3]) {
    out.q_des[3 * l..3 * l + 3].copy_from_slice(&q);
    out.qd_des[3 * l..3 * l + 3].copy_from_slice(&qd);
}

/// The posture and placement corrections of one tick (see [`Controller::map_legs`]).
#[derive(Clone, Copy, Debug)]
struct Balance {
    sin_pitch: f64,
    sin_roll: f64,
    /// Touchdown point offsets, forward and left, m.
    place_x: f64,
    place_y: f64,
}

/// How far a leg at phase `phi` is through its swing, in [0, 1] (smooth: 0 at liftoff, 1 at
/// touchdown).
fn swing_progress(phi: f64, duty: f64) -> f64 {
    let s = crate::cpg::network::rem_tau(phi) / TAU;
    let u = ((s - duty) / (1.0 - duty)).clamp(0.0, 1.0);
    0.5 * (1.0 - (std::f64::consts::PI * u).cos())
}

/// Heading correction: the relative step-length difference between the sides for a yaw error
/// `yaw_err` (rad), limited to ±0.5.
pub fn heading_turn(preset: &GaitPreset, yaw_err: f64) -> f64 {
    (preset.heading_gain * yaw_err).clamp(-0.5, 0.5)
}

/// Lateral sway as an abduction angle (rad): shift the body away from the legs in (or near)
/// swing. Each leg adds a raised cosine centred on its swing, signed by its side; legs of one
/// side swinging in antiphase (trot, bound) cancel, so only walks and pace sway. Scaled by the
/// smallest relative amplitude (the soft start).
pub fn sway_abduction(preset: &GaitPreset, phases: [f64; 4], amps: [f64; 4], locked_amp: [f64; 4]) -> f64 {
    let mut sway = 0.0;
    if preset.sway > 0.0 {
        let centre = 0.5 * (1.0 + preset.duty_factor);
        for (l, &phi) in phases.iter().enumerate() {
            let side = if l % 2 == 0 { 1.0 } else { -1.0 };
            let s = phi / TAU - centre;
            sway -= side * 0.5 * (1.0 + (TAU * s).cos());
        }
        sway *= preset.sway * amps.iter().zip(&locked_amp).map(|(a, r)| (a / r).min(1.0)).fold(1.0, f64::min);
    }
    (-sway / preset.body_height).clamp(-0.5, 0.5).asin()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotDesc;
    use std::f64::consts::PI;

    /// A bound plan without MuJoCo: the design and preset of `gait`, the built-in sizes.
    fn plan(gait: &str) -> RunPlan {
        let g: Gait = gait.parse().unwrap();
        let preset = g.preset();
        let mut spec = cpg::DesignSpec::for_gait(g);
        spec.rhythm = Some(preset.rhythm);
        let design = cpg::design(&spec).unwrap();
        let robot = RobotDesc::builtin_sized(0.426, 12.7);
        RunPlan {
            gait: g,
            robot,
            preset,
            design,
            timestep: 0.002,
            substeps: 1,
            duration: 10.0,
            seed: 1,
            initial_amplitude: 1.0,
            record_rate_hz: 50.0,
            settle_s: 3.0,
            schedule: None,
            speed: None,
            preset_schedule: None,
            command: None,
            ground: Default::default(),
            pushes: Vec::new(),
            payload_kg: None,
            friction: None,
        }
    }

    fn geometry() -> LegGeometry {
        LegGeometry {
            leg: [TwoLink { thigh: 0.213, calf: 0.213 }; 4],
            foot_radius: [0.023; 4],
            hip: [[0.19, 0.05, 0.0], [0.19, -0.05, 0.0], [-0.19, 0.05, 0.0], [-0.19, -0.05, 0.0]],
            abd: [[0.08, 0.0], [-0.08, 0.0], [0.08, 0.0], [-0.08, 0.0]],
        }
    }

    fn touchdown(leg: usize, t: f64) -> [Option<Event>; 4] {
        let mut e = [None; 4];
        e[leg] = Some(Event { leg, t, touchdown: true });
        e
    }

    /// Footfall feedback, without MuJoCo: hind touchdowns 0.1 cycle late against the bound's
    /// table move the hind pair's shift by −gain × 0.1 per touchdown (to the clamp), and only
    /// after the settling strides; touchdowns on the table leave it alone.
    #[test]
    fn footfall_feedback_shifts_the_hind_pair_against_the_measured_error() {
        let p = plan("bound");
        let gain = p.preset.footfall_gain;
        assert!(gain > 0.0);
        let mut c = Controller::new(&p, geometry(), 0.0);
        let stride = TAU / c.rhythm();
        let target = crate::gait::footfall_of(p.design.target);
        let lf: [f64; 0] = [];
        let tick = |c: &mut Controller, events: [Option<Event>; 4], t: f64| {
            let obs = Observation::at(t, 0.0, &events, &lf);
            c.tick(&obs, 0.002);
        };
        // Early in the run (before FOOTFALL_SETTLE_STRIDES): nothing moves.
        tick(&mut c, touchdown(0, stride), stride);
        tick(&mut c, touchdown(2, stride * (1.0 + target[2] + 0.1)), stride * 1.6);
        assert_eq!(c.hind_shift(), 0.0);
        // Later: each late hind touchdown takes out gain × 0.1 cycle.
        let mut expect = 0.0f64;
        for k in 0..40 {
            let t0 = stride * (20.0 + k as f64);
            tick(&mut c, touchdown(0, t0), t0);
            tick(&mut c, touchdown(2, t0 + stride * (target[2] + 0.1)), t0 + 0.6 * stride);
            expect = (expect - gain * 0.1).clamp(-MAX_HIND_SHIFT, MAX_HIND_SHIFT);
            assert!((c.hind_shift() - expect).abs() < 1e-9, "k = {k}: {} vs {expect}", c.hind_shift());
        }
        assert_eq!(c.hind_shift(), -MAX_HIND_SHIFT);
        // On the table: no change.
        let before = c.hind_shift();
        let t0 = stride * 80.0;
        tick(&mut c, touchdown(0, t0), t0);
        tick(&mut c, touchdown(3, t0 + stride * target[3]), t0 + 0.6 * stride);
        assert!((c.hind_shift() - before).abs() < 1e-9);
    }

    /// The heading hold lengthens the steps on the side the robot turned towards: with a yaw
    /// error of 0.2 rad (heading gain 1), every left foot's fore-aft target is 1.2 times, and
    /// every right foot's 0.8 times, what it is without the error (read back through the
    /// forward kinematics of the commanded angles).
    #[test]
    fn heading_correction_scales_each_side_by_one_plus_minus_the_turn() {
        let mut p = plan("pronk");
        // Foot placement off: it moves the touchdown points with the (here zero) speed.
        p.preset.placement_gain = 0.0;
        assert_eq!((p.preset.heading_gain, p.preset.foot_x_offset), (1.0, 0.0));
        let mut straight = Controller::new(&p, geometry(), 0.0);
        let mut turned = Controller::new(&p, geometry(), 0.0);
        let lf: [f64; 0] = [];
        let events = [None; 4];
        let g = geometry();
        let mut checked = 0;
        for k in 0..400 {
            let t = k as f64 * 0.002;
            let a = *straight.tick(&Observation::at(t, 0.0, &events, &lf), 0.002);
            let b = *turned.tick(&Observation::at(t, 0.2, &events, &lf), 0.002);
            for l in 0..4 {
                let x = |q: &JointTargets| g.leg[l].forward(q.q_des[3 * l + 1], q.q_des[3 * l + 2]).0;
                let (xa, xb) = (x(&a), x(&b));
                if xa.abs() > 0.01 {
                    let want = if l % 2 == 0 { 1.2 } else { 0.8 };
                    assert!((xb / xa - want).abs() < 1e-6, "leg {l} at t = {t}: {xb} / {xa}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 400, "{checked}");
    }

    fn preset(gait: &str) -> GaitPreset {
        gait.parse::<Gait>().unwrap().preset()
    }

    #[test]
    fn heading_turn_is_proportional_then_saturates() {
        let p = preset("trot");
        assert_eq!(heading_turn(&p, 0.1), p.heading_gain * 0.1);
        assert_eq!(heading_turn(&p, 10.0), 0.5);
        assert_eq!(heading_turn(&p, -10.0), -0.5);
    }

    /// Trot and bound phases: the legs of each side are in antiphase, so their raised cosines
    /// cancel exactly and the body does not sway, whatever the phase.
    #[test]
    fn antiphase_sides_cancel_the_sway() {
        let mut p = preset("walk");
        p.sway = 0.03;
        p.duty_factor = 0.5;
        for k in 0..16 {
            let th = k as f64 * TAU / 16.0;
            // Trot: LF = RH, RF = LH = LF + π.
            let trot = [th, th + PI, th + PI, th];
            assert!(sway_abduction(&p, trot, [1.0; 4], [1.0; 4]).abs() < 1e-12);
        }
    }

    /// The lateral walk's sway in closed form: with LF in mid-swing and the others a quarter
    /// cycle apart, the raised cosines sum to −1 (LF −1, LH −½, RH +½, RF 0), the shift is at
    /// most 2·sway, and it vanishes at zero amplitude.
    #[test]
    fn walk_sway_has_the_closed_form_size() {
        let p = preset("walk");
        let centre = 0.5 * (1.0 + p.duty_factor);
        // LF at the centre of its swing, the others a quarter, half, three quarters later.
        let lf = TAU * centre;
        let phases = [lf, lf - PI, lf - 1.5 * PI, lf - 0.5 * PI];
        let mut expect = 0.0;
        for (l, &phi) in phases.iter().enumerate() {
            let side = if l % 2 == 0 { 1.0 } else { -1.0 };
            expect -= side * 0.5 * (1.0 + (TAU * (phi / TAU - centre)).cos());
        }
        assert!((expect + 1.0).abs() < 1e-12, "{expect}");
        expect *= p.sway;
        let got = sway_abduction(&p, phases, [1.0; 4], [1.0; 4]);
        assert!((got - (-expect / p.body_height).asin()).abs() < 1e-15);
        assert!(expect.abs() <= 2.0 * p.sway);
        assert!(expect < 0.0, "the body shifts away from the swinging left front leg");
        assert_eq!(sway_abduction(&p, phases, [0.0; 4], [1.0; 4]), 0.0);
    }
}
