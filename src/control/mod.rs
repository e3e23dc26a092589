//! The controller: the pure part of a control tick. It maps what was measured ([`Observation`])
//! to twelve joint commands, with no MuJoCo access, in stages that each own their state and
//! have a `step` (in the manner of a physics pipeline's stages):
//!
//! ```text
//! footfall::FootfallFeedback (last tick's touchdowns: the hind pair's time shift)
//!   ─► rhythm::RhythmDriver (schedule / speed control: ω₁, the blended gait, transitions,
//!      lock::LockDetector; the trot's leg mapping follows ω₁)
//!   ─► command::CommandFollower (the velocity command in force, heading, speed trims)
//!   ─► the CPG step (RK4; load feedback and the environment's modulation in the equations)
//!   ─► legs::LegMapping (heading and sway shaping, foot paths, legs::Balance: placement and
//!      posture, IK) ─► commands
//! ```
//!
//! Everything that flows between stages is an argument; what carries over between ticks is each
//! stage's own state. [`crate::sim::Sim`] owns one, feeds it the observation of the
//! previous physics steps and applies the commands through PD. Every feedback term is off at
//! gain 0, and then the code path is the one without it (bit for bit the same trajectory).


mod command;
mod footfall;
mod legs;
pub mod leg;
pub mod pd;
pub mod schedule;
pub mod stance;
mod lock;
mod rhythm;

pub use command::{CMD_OMEGA_RATE, CMD_TRIM_GAIN, CMD_TRIM_HOLD_S, CMD_TRIM_MAX, CMD_YAW_CORRECTION_MAX};
pub use footfall::{FOOTFALL_SETTLE_STRIDES, MAX_HIND_SHIFT};
pub use legs::{heading_turn, sway_abduction};

use crate::sim::analysis::Event;
use crate::world::command::Command;
use crate::cpg::{self, Network};
use crate::gait::Gait;
use crate::control::leg::TwoLink;
use crate::control::pd::JointCommand;
use crate::plan::RunPlan;
use crate::control::schedule::{Blend, Transition};
use command::CommandFollower;
use footfall::FootfallFeedback;
use legs::{Balance, LegMapping};
use rhythm::RhythmDriver;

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
    /// Each foot's contact force (ground on foot, world frame), N, as a foot's three-axis force
    /// sensor gives it (read by the stumble reflex).
    pub foot_force: [[f64; 3]; 4],
}

impl<'a> Observation<'a> {
    /// An observation with only time and yaw (the rest zero, no events).
    pub fn at(t: f64, yaw: f64, events: &'a [Option<Event>; 4], lf_touchdowns: &'a [f64]) -> Self {
        Observation { t, yaw, forward_speed: 0.0, events, lf_touchdowns, attitude: [0.0; 2], lateral_speed: 0.0, load: [0.0; 4], foot_force: [[0.0; 3]; 4] }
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
    /// Per leg, whether the knee bends forward (q2 > 0 in the controller's convention; read
    /// from the knee's joint range), which picks the IK's branch.
    pub knee_forward: [bool; 4],
    /// The force above which a foot is in contact, N: the analyzer's contact-on threshold (read
    /// by the stumble reflex).
    pub contact_on_n: f64,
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
    /// Per leg, whether its foot path is in stance (by the CPG's phase).
    pub stance: [bool; 4],
    /// [`GaitPreset::weight_feedforward`].
    pub weight_feedforward: f64,
    /// [`GaitPreset::balance`].
    pub balance: f64,
    /// The stance time, s (the balance loop's time scale).
    pub stance_time: f64,
    /// The stride's period, s.
    pub stride_time: f64,
    /// The trunk's velocity the balance servo holds, forward and left of the heading, m/s: a
    /// velocity command's; `None`: its own mean over the last stride (so the servo rejects what
    /// pushes it off its pace, not the pace the foot paths make).
    pub body_velocity: Option<[f64; 2]>,
}

impl JointTargets {
    /// The PD command of joint `i`.
    pub fn joint(&self, i: usize) -> JointCommand {
        let k = self.scale[i % 3];
        JointCommand { q_des: self.q_des[i], qd_des: self.qd_des[i], kp: self.kp * k, kd: self.kd * k.sqrt(), tau_ff: 0.0 }
    }
}

/// The CPG and the stages around it, advanced once per control tick.
#[derive(Clone, Debug)]
pub struct Controller {
    net: Network,
    /// μ and b of the design (constant during a run).
    mu: f64,
    b: f64,
    /// Per-leg modulation of the oscillators (the learning environment's action); `None`: the
    /// designed network alone.
    modulation: Option<Modulation>,
    /// Load feedback's phase-velocity term per oscillator at the last tick's start, rad/s.
    feedback: [f64; 4],
    footfall: FootfallFeedback,
    rhythm: RhythmDriver,
    /// Velocity commands (`--cmd`, `--cmd-schedule`); `None`: straight ahead with the heading
    /// hold.
    command: Option<CommandFollower>,
    legs: LegMapping,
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
        let (d, p) = (&plan.design, &plan.preset);
        Controller {
            net,
            mu: d.mu,
            b: d.b,
            modulation: None,
            feedback: [0.0; 4],
            footfall: FootfallFeedback::default(),
            rhythm: RhythmDriver::new(Blend::new(d, p), d.omega1, plan.gait, plan.schedule.clone(), plan.speed, plan.preset_schedule.clone()),
            command: plan.command.clone().map(|tl| CommandFollower::new(tl, yaw0, d.omega1, p.step_length, d.locked_frequency, p.duty_factor)),
            legs: LegMapping { geometry, yaw0, ik_clamped: 0, out: JointTargets::default(), phases: [0.0; 4], stumble: [legs::Stumble::Down; 4], stumbles: [0; 4] },
        }
    }

    /// The commands for the state the controller starts in (the standing pose of the first
    /// tick), without advancing anything.
    pub fn initial_targets(&mut self, yaw: f64) -> &JointTargets {
        self.map_legs(yaw, None, None);
        &self.legs.out
    }

    /// One control tick of `dt` s: every stage, in order; returns the joint commands.
    pub fn tick(&mut self, obs: &Observation<'_>, dt: f64) -> &JointTargets {
        let gain = self.rhythm.blend.preset.footfall_gain;
        if gain > 0.0 {
            self.footfall.step(obs.events, gain, &self.net, &self.rhythm.blend, self.rhythm.omega1);
        }
        self.rhythm.step(obs, dt, &mut self.net, self.mu, self.b);
        if let Some(c) = &mut self.command {
            c.step(obs, dt, &mut self.rhythm, &mut self.net, self.mu, self.b);
        }
        self.step_cpg(obs, dt);
        let p = &self.rhythm.blend.preset;
        let balance = (p.posture_gain > 0.0 || p.placement_gain > 0.0).then(|| Balance::of(obs, p, self.rhythm.rhythm(), self.command.as_ref()));
        let stumble = (p.stumble_height > 0.0).then_some(&obs.foot_force);
        self.map_legs(obs.yaw, balance, stumble);
        &self.legs.out
    }

    /// The CPG step: RK4 of the network, with load feedback (the measured foot loads in the phase
    /// equations, off at gain 0) and the modulation when either is on.
    fn step_cpg(&mut self, obs: &Observation<'_>, dt: f64) {
        let blend = &self.rhythm.blend;
        let lg = blend.preset.load_gain;
        if lg > 0.0 || self.modulation.is_some() {
            let omega = self.rhythm.omega1 + blend.rhythm_offset;
            let sigma = if lg > 0.0 { obs.load.map(|n| lg * omega * n) } else { [0.0; 4] };
            let phi_c = std::f64::consts::PI * blend.preset.duty_factor;
            let phases = self.net.phases();
            self.feedback = std::array::from_fn(|l| -sigma[l] * (phases[l] - phi_c).sin());
            // The modulation's growth rates: μ + r₀ᵢ² (s_i² − 1) (see [`Modulation`]).
            let r0 = blend.amplitudes;
            let m = self.modulation.map(|m| (std::array::from_fn(|l| r0[l] * r0[l] * (m.amplitude[l] * m.amplitude[l] - 1.0)), m.d_omega));
            self.net.step_modulated(dt, m, sigma, phi_c);
        } else {
            self.net.step(dt);
        }
    }

    fn map_legs(&mut self, yaw: f64, balance: Option<Balance>, foot_force: Option<&[[f64; 3]; 4]>) {
        let r = &self.rhythm;
        self.legs.map(&self.net, &r.blend, r.omega1, self.footfall.hind_shift, self.command.as_ref(), self.modulation.as_ref(), yaw, balance, foot_force);
    }

    /// A drive's row at sim time `t` (s, at the start of the tick about to run): command `c`
    /// and gait `gait` from now on (a change of gait goes through the designed transition to
    /// that gait's stage of the drive's schedule). The same as a timeline holding the row from
    /// the start. Errors (as text) when the controller follows no drive.
    pub fn drive_row(&mut self, t: f64, c: Command, gait: Gait) -> std::result::Result<(), String> {
        let follower = self.command.as_mut().ok_or("no velocity command to drive")?;
        let tl = follower.timeline_mut();
        let before = tl.drive.as_ref().and_then(|d| d.gaits.last().copied()).ok_or("not a drive's timeline")?;
        let sch = self.rhythm.schedule.as_mut().ok_or("no drive schedule")?;
        let stage = sch.stages.iter().position(|s| s.gait == gait).ok_or_else(|| format!("the {gait} is not a gait of this drive"))?;
        let events = sch.events.as_mut().ok_or("no drive schedule")?;
        tl.push_row(t, c, gait, None);
        if gait != before {
            events.at.push((t, stage));
        }
        Ok(())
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
        self.rhythm.speed_ctl.is_some() || self.rhythm.blend.preset.placement_gain > 0.0 || self.command.is_some()
    }
    /// The velocity command in force (zero without one).
    pub fn command(&self) -> Command {
        self.command.as_ref().map_or_else(Command::default, |c| c.now)
    }
    /// The oscillator network.
    pub fn network(&self) -> &Network {
        &self.net
    }
    /// Parameters in force.
    pub fn blend(&self) -> &Blend {
        &self.rhythm.blend
    }
    /// ω₁ in force, rad/s.
    pub fn omega1(&self) -> f64 {
        self.rhythm.omega1
    }
    /// Locked rhythm in force Ω = ω₁ + (Ω − ω₁), rad/s.
    pub fn rhythm(&self) -> f64 {
        self.rhythm.rhythm()
    }
    /// The ceiling the speed control's step guard put on ω₁ (rad/s), if the legs missed steps
    /// ([`schedule::SpeedControl::guard`]).
    pub fn speed_ceiling(&self) -> Option<f64> {
        self.rhythm.speed_ctl.as_ref().and_then(|c| c.steps.ceiling)
    }
    /// The gait in force.
    pub fn gait(&self) -> Gait {
        self.rhythm.gait
    }
    /// Gait changes so far.
    pub fn transitions(&self) -> &[Transition] {
        &self.rhythm.transitions
    }
    /// Ticks on which a foot target was out of the leg's reach (clamped by the IK).
    pub fn ik_clamped(&self) -> u64 {
        self.legs.ik_clamped
    }
    /// How many times each leg's stumble reflex fired.
    pub fn stumbles(&self) -> [u64; 4] {
        self.legs.stumbles
    }
    /// The hind pair's footfall shift, cycles.
    pub fn hind_shift(&self) -> f64 {
        self.footfall.hind_shift
    }
    /// The last commands.
    pub fn targets(&self) -> &JointTargets {
        &self.legs.out
    }
    /// The oscillator phases the last joint targets were made from (the network's now), rad.
    pub fn phases(&self) -> [f64; 4] {
        self.legs.phases
    }
    /// Load feedback's term in each oscillator's phase velocity at the last tick, rad/s.
    pub fn feedback(&self) -> [f64; 4] {
        self.feedback
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitPreset;
    use std::f64::consts::TAU;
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
            motor: None,
            payload_kg: None,
            friction: None,
            warnings: Vec::new(),
        }
    }

    /// A Go1-class robot's leg geometry (also the leg mapping's tests').
    pub(super) fn geometry() -> LegGeometry {
        LegGeometry {
            leg: [TwoLink { thigh: 0.213, calf: 0.213 }; 4],
            foot_radius: [0.023; 4],
            hip: [[0.19, 0.05, 0.0], [0.19, -0.05, 0.0], [-0.19, 0.05, 0.0], [-0.19, -0.05, 0.0]],
            abd: [[0.08, 0.0], [-0.08, 0.0], [0.08, 0.0], [-0.08, 0.0]],
            knee_forward: [false; 4],
            contact_on_n: 5.0,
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
