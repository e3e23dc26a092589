//! The simulation owner: one [`Sim`] holds the MuJoCo data, the robot binding, the CPG network,
//! the leg mapping, the PD gains, the gait analyzer and every buffer, and calls the stages in a
//! fixed order once per control tick:
//!
//! ```text
//! CPG step (RK4) ─► foot targets ─► IK (q*, q̇*) ─► PD τ = kp (q* − q) + kd (q̇* − q̇), clamped
//!   ─► mj_step × substeps ─► contacts, pose ─► analyzer ─► recorder (at its own rate)
//! ```
//!
//! The control tick allocates nothing. MuJoCo's automatic reset on bad accelerations is
//! disabled: a warning, a NaN or a runaway joint speed ends the run with [`Error::Physics`].

use mujoco_rs::mujoco_c::mjtDisableBit;
use mujoco_rs::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::analysis::{Analyzer, GaitMetrics, Sample};
use crate::config::GaitPreset;
use crate::cpg::{self, Design, Network};
use crate::error::{Error, Result};
use crate::leg::{Trajectory, TwoLink};
use crate::pd::JointCommand;
use crate::record::{FootFrame, Frame, Recorder, RunMeta, Scene};
use crate::schedule::{Blend, Schedule, SpeedControl, Transition, LOCK_TOL};
use crate::robot::Robot;

/// Joint speed beyond which the simulation is considered diverged, rad/s.
pub const MAX_JOINT_SPEED: f64 = 200.0;

/// MuJoCo's warnings that mean the simulation is unstable; any of them ends the run. A NaN or
/// huge control (`mjWARN_BADCTRL`, e.g. from a CPG driven too fast for the control rate) would
/// otherwise be zeroed by MuJoCo and the run would go on, silently wrong.
const UNSTABLE_WARNINGS: [(MjtWarning, &str); 4] = [
    (MjtWarning::mjWARN_BADQACC, "bad accelerations"),
    (MjtWarning::mjWARN_BADQVEL, "a bad velocity"),
    (MjtWarning::mjWARN_BADQPOS, "a bad position"),
    (MjtWarning::mjWARN_BADCTRL, "a NaN, infinite or huge control"),
];

/// Send MuJoCo's messages to stderr as one line each, `quadcpg: warning: mujoco: …`, instead of
/// MuJoCo's default of printing several lines and appending to `MUJOCO_LOG.TXT` in the current
/// folder. Warnings that mean divergence also end the run ([`Sim`] checks the counts).
/// Call once at the start of the program, before any thread uses MuJoCo.
pub fn forward_mujoco_log() {
    fn handler(m: &mujoco_rs::prelude::MjLogMessage) {
        use mujoco_rs::prelude::MjtLogLevel;
        let level = match m.level() {
            MjtLogLevel::mjLOG_WARNING => "warning",
            MjtLogLevel::mjLOG_ERROR => "error",
            _ => return,
        };
        let text = m.subject().split_whitespace().collect::<Vec<_>>().join(" ");
        eprintln!("quadcpg: {level}: mujoco: {text}");
    }
    // SAFETY: called first thing in `main`, before any other thread exists or MuJoCo is used.
    unsafe { mujoco_rs::prelude::set_log_handler(handler) };
}

/// Everything a run needs, validated.
#[derive(Clone, Debug, Serialize)]
pub struct RunPlan {
    pub gait: String,
    pub preset: GaitPreset,
    /// The CPG design for `gait` with `preset.omega1`.
    #[serde(skip)]
    pub design: Design,
    /// Physics timestep, s.
    pub timestep: f64,
    /// Physics steps per control tick.
    pub substeps: u32,
    /// Simulated duration, s.
    pub duration: f64,
    /// Seed of the CPG's initial phase perturbation.
    pub seed: u64,
    /// Initial oscillator amplitude as a fraction of the locked amplitude.
    pub initial_amplitude: f64,
    /// Recording rate, frames per second of sim time.
    pub record_rate_hz: f64,
    /// Analysis window start, s.
    pub settle_s: f64,
    /// ω₁ ramp with gait changes (`--omega1-ramp`, `--transition`).
    pub schedule: Option<Schedule>,
    /// Closed-loop ω₁ for a commanded speed (`--speed`).
    pub speed: Option<SpeedControl>,
}

/// The `run` summary (its field names are a contract; see README).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub gait: String,
    pub omega1: f64,
    pub duration_s: f64,
    pub interrupted: bool,
    #[serde(flatten)]
    pub metrics: GaitMetrics,
    pub target_footfall_phase: [f64; 4],
    pub locked_frequency_hz: f64,
    pub sim_steps: u64,
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub ik_clamped_ticks: u64,
    /// ω₁ at the start (differs from `omega1`, the final one, under a schedule or `--speed`).
    pub omega1_initial: f64,
    /// Gait changes of a schedule, with the strides each took.
    pub transitions: Vec<Transition>,
    /// Commanded speed of `--speed`, m/s.
    pub speed_command_mps: Option<f64>,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    Completed,
    Fell,
    Interrupted,
}

pub struct Sim<'m> {
    pub model: &'m MjModel,
    pub data: MjData<&'m MjModel>,
    pub robot: Robot,
    pub plan: RunPlan,
    pub net: Network,
    foot_radius: [f64; 4],
    /// Parameters in force (they move during gait transitions).
    blend: Blend,
    /// ω₁ in force, rad/s.
    omega1: f64,
    /// Stage of the schedule in force, and the gait's name.
    stage: usize,
    gait: &'static str,
    speed_ctl: Option<SpeedControl>,
    transitions: Vec<Transition>,
    lock_since: Option<f64>,
    /// Actuator gain (ctrl → torque) per joint.
    gain: [f64; 12],
    pub analyzer: Analyzer,
    pub q_des: [f64; 12],
    pub qd_des: [f64; 12],
    pub tau: [f64; 12],
    feet: [FootFrame; 4],
    body_contact: bool,
    yaw0: f64,
    steps: u64,
    ik_clamped: u64,
    /// Footfall feedback: the hind pair's foot paths delayed by this many cycles.
    hind_shift: f64,
    /// LF's latest touchdown, s (the footfall reference).
    lf_touchdown: Option<f64>,
    /// MuJoCo's counts of the instability warnings ([`UNSTABLE_WARNINGS`]) at the start.
    warnings0: [i32; 4],
    next_record: f64,
    /// When set, the ctrl of every physics step is appended here (preallocated; for `bench`).
    ctrl_log: Option<Vec<f64>>,
}

/// Footfall feedback starts after this many strides.
pub const FOOTFALL_SETTLE_STRIDES: f64 = 8.0;

/// Roll, pitch, yaw of a (w, x, y, z) quaternion, rad.
pub fn rpy(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

impl<'m> Sim<'m> {
    pub fn new(model: &'m MjModel, robot: Robot, plan: RunPlan) -> Result<Self> {
        if model.opt().timestep != plan.timestep || model.opt().disableflags & mjtDisableBit::mjDSBL_AUTORESET as i32 == 0 {
            return Err(Error::runtime("internal: prepare the model with sim::prepare_model before Sim::new"));
        }
        let mut data = MjData::new(model);
        match robot.home_key {
            Some(k) => data.reset_keyframe(k).map_err(|e| Error::runtime(format!("keyframe: {e}")))?,
            None => data.reset(),
        }
        // Start from the mapping's own stance pose so that the first tick does not jerk.
        data.forward();
        let yaw0 = rpy(quat_of(&data, &robot))[2];
        let preset = plan.preset;
        let mut net = Network::new(&plan.design);
        // Soft start: the target phase pattern, slightly perturbed, at a small amplitude.
        let locked_amp = plan.design.amplitudes;
        let mut rng = cpg::SplitMix64::new(plan.seed);
        let locked = plan.design.locked_state();
        let state = std::array::from_fn(|i| {
            let th = locked[i].arg() + 0.2 * (rng.next_f64() - 0.5);
            let r = plan.initial_amplitude * locked_amp[i];
            cpg::C64::new(r * th.cos(), r * th.sin())
        });
        net.set_state(state);
        let gain = std::array::from_fn(|i| {
            let a = robot.actuator[i];
            model.actuator_gainprm()[a][0] * model.actuator_gear()[a][0]
        });
        let warnings0 = UNSTABLE_WARNINGS.map(|(w, _)| data.warning()[w as usize].number);
        let analyzer = Analyzer::new(plan.settle_s, preset.body_height, robot.mass);
        let foot_radius = robot.foot_radius;
        let blend = Blend::new(&plan.design, &plan.preset);
        let gait: cpg::Gait = plan.gait.parse()?;
        let (omega1, gait, speed_ctl) = (plan.design.omega1, gait.name(), plan.speed);
        let mut sim = Sim {
            model,
            data,
            robot,
            plan,
            net,
            foot_radius,
            blend,
            omega1,
            stage: 0,
            gait,
            speed_ctl,
            transitions: Vec::with_capacity(64),
            lock_since: None,
            gain,
            analyzer,
            q_des: [0.0; 12],
            qd_des: [0.0; 12],
            tau: [0.0; 12],
            feet: [FootFrame::default(); 4],
            body_contact: false,
            yaw0,
            steps: 0,
            ik_clamped: 0,
            hind_shift: 0.0,
            lf_touchdown: None,
            warnings0,
            next_record: 0.0,
            ctrl_log: None,
        };
        sim.targets();
        // Put the joints at their first targets (a standing pose) before the first step.
        for i in 0..12 {
            let a = sim.robot.qpos_adr[i];
            sim.data.qpos_mut()[a] = sim.q_des[i];
        }
        sim.data.forward();
        Ok(sim)
    }

    /// Keep the ctrl vector of every physics step of the next `steps` steps (preallocated now).
    pub fn enable_ctrl_log(&mut self, steps: usize) {
        self.ctrl_log = Some(Vec::with_capacity(steps * self.model.nu() as usize));
    }

    /// The logged ctrl vectors, `nu` values per physics step.
    pub fn take_ctrl_log(&mut self) -> Vec<f64> {
        self.ctrl_log.take().unwrap_or_default()
    }

    /// Sim time, s.
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Joint targets from the CPG state.
    fn targets(&mut self) {
        let phases = self.net.phases();
        let amps = self.net.amplitudes();
        let omega = self.omega1 + self.blend.rhythm_offset;
        let preset = self.blend.preset;
        let locked_amp = self.blend.amplitudes;
        // Heading correction: lengthen the steps on the side the robot turned towards.
        let yaw = self.analyzer.yaw() - self.yaw0;
        let turn = (preset.heading_gain * yaw).clamp(-0.5, 0.5);
        // Lateral sway: shift the body away from the legs in (or near) swing. Each leg adds a
        // raised cosine centred on its swing, signed by its side; legs of one side swinging in
        // antiphase (trot, bound) cancel, so only walks and pace sway.
        let mut sway = 0.0;
        if preset.sway > 0.0 {
            let centre = 0.5 * (1.0 + preset.duty_factor);
            for (l, &phi) in phases.iter().enumerate() {
                let side = if l % 2 == 0 { 1.0 } else { -1.0 };
                let s = phi / std::f64::consts::TAU - centre;
                sway -= side * 0.5 * (1.0 + (std::f64::consts::TAU * s).cos());
            }
            sway *= preset.sway * amps.iter().zip(&locked_amp).map(|(a, r)| (a / r).min(1.0)).fold(1.0, f64::min);
        }
        let abduction = (-sway / preset.body_height).clamp(-0.5, 0.5).asin();
        for l in 0..4 {
            let a = (amps[l] / locked_amp[l]).clamp(0.0, 1.0);
            let left = l % 2 == 0;
            let side = if left { 1.0 + turn } else { 1.0 - turn };
            let traj = Trajectory {
                step_length: preset.step_length,
                step_height: preset.step_height,
                body_height: preset.body_height,
                duty_factor: preset.duty_factor,
                foot_radius: self.foot_radius[l],
                x_offset: preset.foot_x_offset,
            };
            let shift = if l >= 2 { self.hind_shift } else { 0.0 };
            let f = traj.foot(phases[l] - std::f64::consts::TAU * shift, a * side);
            let leg: TwoLink = self.robot.leg[l];
            let (q, rates, clamped) = leg.inverse_with_rates(f.x, f.z, f.dx * omega, f.dz * omega);
            self.ik_clamped += clamped as u64;
            let (i, j, k) = (3 * l, 3 * l + 1, 3 * l + 2);
            self.q_des[i] = abduction;
            self.qd_des[i] = 0.0;
            self.q_des[j] = q[0];
            self.q_des[k] = q[1];
            self.qd_des[j] = rates[0];
            self.qd_des[k] = rates[1];
        }
    }

    /// One control tick: CPG, mapping, PD, `substeps` physics steps, observation.
    pub fn tick(&mut self) -> Result<()> {
        let dt_ctrl = self.plan.timestep * self.plan.substeps as f64;
        self.adapt(dt_ctrl);
        self.net.step(dt_ctrl);
        self.targets();
        let p = self.blend.preset;
        {
            let qpos = self.data.qpos();
            let qvel = self.data.qvel();
            for i in 0..12 {
                let q = qpos[self.robot.qpos_adr[i]];
                let qd = qvel[self.robot.dof_adr[i]];
                let cmd = JointCommand { q_des: self.q_des[i], qd_des: self.qd_des[i], kp: p.kp, kd: p.kd, tau_ff: 0.0 };
                self.tau[i] = cmd.torque(q, qd, self.robot.torque_range[i]);
            }
        }
        {
            let ctrl = self.data.ctrl_mut();
            for i in 0..12 {
                ctrl[self.robot.actuator[i]] = self.tau[i] / self.gain[i];
            }
        }
        for _ in 0..self.plan.substeps {
            if let Some(log) = &mut self.ctrl_log {
                if log.len() + self.data.ctrl().len() <= log.capacity() {
                    log.extend_from_slice(self.data.ctrl());
                }
            }
            self.data.step();
            self.steps += 1;
        }
        self.check()?;
        self.observe();
        Ok(())
    }

    /// Schedule and speed control: move ω₁ and the blended parameters, then the network's.
    fn adapt(&mut self, dt: f64) {
        if self.plan.schedule.is_none() && self.speed_ctl.is_none() {
            return;
        }
        let t = self.data.time();
        if let Some(sch) = &self.plan.schedule {
            self.omega1 = sch.omega1(t);
            let stage = sch.stage_at(self.omega1);
            if stage != self.stage && self.transitions.len() < self.transitions.capacity() {
                self.transitions.push(Transition {
                    from: sch.stages[self.stage].gait,
                    to: sch.stages[stage].gait,
                    omega1: self.omega1,
                    t_start: t,
                    t_locked: None,
                    strides: None,
                });
                self.stage = stage;
                self.gait = sch.stages[stage].gait;
                self.lock_since = None;
            }
            self.blend.relax(&sch.stages[stage].blend, dt / sch.tau_s);
        }
        if let Some(ctl) = &mut self.speed_ctl {
            let d = self.robot.base_dof;
            let yaw = self.analyzer.yaw();
            let v = self.data.qvel()[d] * yaw.cos() + self.data.qvel()[d + 1] * yaw.sin();
            self.omega1 = ctl.update(self.omega1, v, dt);
        }
        let (mu, b) = (self.plan.design.mu, self.plan.design.b);
        self.net.set_params(self.blend.params(mu, b, self.omega1));
        // A transition ends when the phase differences stay within LOCK_TOL of the new target
        // for one stride.
        if let Some(tr) = self.transitions.last_mut().filter(|tr| tr.t_locked.is_none()) {
            let err = cpg::phase_error(self.net.phase_diffs(), self.blend.target);
            let stride = std::f64::consts::TAU / (self.omega1 + self.blend.rhythm_offset).max(1e-6);
            if err < LOCK_TOL {
                let since = *self.lock_since.get_or_insert(t);
                if t - since >= stride {
                    tr.t_locked = Some(since);
                    tr.strides = Some(self.analyzer.touchdowns(0).iter().filter(|&&x| x >= tr.t_start && x < since).count());
                }
            } else {
                self.lock_since = None;
            }
        }
    }

    fn check(&self) -> Result<()> {
        let t = self.data.time();
        for ((w, what), n0) in UNSTABLE_WARNINGS.iter().zip(self.warnings0) {
            if self.data.warning()[*w as usize].number > n0 {
                return Err(Error::Physics { t, reason: format!("MuJoCo reported {what} ({w:?})") });
            }
        }
        if self.data.qpos().iter().any(|v| !v.is_finite()) || self.data.qvel().iter().any(|v| !v.is_finite()) {
            return Err(Error::Physics { t, reason: "the state became NaN or infinite".into() });
        }
        let qvel = self.data.qvel();
        if let Some(i) = (0..12).find(|&i| qvel[self.robot.dof_adr[i]].abs() > MAX_JOINT_SPEED) {
            return Err(Error::Physics {
                t,
                reason: format!("joint '{}' moved at {:.0} rad/s (limit {MAX_JOINT_SPEED})", self.robot.joint_names[i], qvel[self.robot.dof_adr[i]]),
            });
        }
        Ok(())
    }

    /// Foot forces, body contact and posture, fed to the analyzer.
    fn observe(&mut self) {
        let mut normal = [0.0; 4];
        self.body_contact = false;
        for f in &mut self.feet {
            f.contact = false;
            f.force = [0.0; 3];
        }
        let ncon = self.data.ncon() as usize;
        for c in 0..ncon {
            let con = &self.data.contact()[c];
            let (g1, g2) = (con.geom[0] as usize, con.geom[1] as usize);
            let leg1 = self.robot.foot_geom.iter().position(|&g| g == g1);
            let leg2 = self.robot.foot_geom.iter().position(|&g| g == g2);
            let own1 = self.robot.owns_geom(self.model, g1);
            let own2 = self.robot.owns_geom(self.model, g2);
            let (leg, sign) = match (leg1, leg2, own1, own2) {
                (Some(l), _, _, false) => (l, -1.0),
                (_, Some(l), false, _) => (l, 1.0),
                _ => {
                    // A non-foot part of the base touching the ground is a fall.
                    let base = self.robot.base_body as i32;
                    if own1 != own2 && (self.model.geom_bodyid()[g1] == base || self.model.geom_bodyid()[g2] == base) {
                        self.body_contact = true;
                    }
                    continue;
                }
            };
            let f = self.data.contact_force(c);
            let fr = con.frame;
            // Contact frame rows: normal, tangent 1, tangent 2; the force acts on geom2.
            let world = [
                sign * (fr[0] * f[0] + fr[3] * f[1] + fr[6] * f[2]),
                sign * (fr[1] * f[0] + fr[4] * f[1] + fr[7] * f[2]),
                sign * (fr[2] * f[0] + fr[5] * f[1] + fr[8] * f[2]),
            ];
            normal[leg] += f[0];
            let foot = &mut self.feet[leg];
            foot.contact = true;
            foot.pos = con.pos;
            for k in 0..3 {
                foot.force[k] += world[k];
            }
        }
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let b = self.robot.base_qpos;
        let base_pos = [qpos[b], qpos[b + 1], qpos[b + 2]];
        let quat = [qpos[b + 3], qpos[b + 4], qpos[b + 5], qpos[b + 6]];
        let mut power = 0.0;
        for i in 0..12 {
            power += (self.tau[i] * qvel[self.robot.dof_adr[i]]).abs();
        }
        let events = self.analyzer.push(Sample { t: self.data.time(), foot_normal: normal, base_pos, rpy: rpy(quat), power, body_contact: self.body_contact });
        let gain = self.blend.preset.footfall_gain;
        if gain > 0.0 {
            self.footfall_feedback(&events, gain);
        }
    }

    /// Footfall feedback (off unless `gait.footfall_gain` > 0): the CPG locks the *commanded*
    /// phases, but body pitch and roll can make a leg meet the ground early or late in its
    /// swing, so the measured footfall pattern drifts from the gait table (a pace's hind pair a
    /// quarter cycle early). At each touchdown of a hind leg, its footfall phase (fraction of the
    /// stride after LF's latest touchdown) is compared with the target's, and the hind pair's
    /// foot paths are shifted in time by `gain` × the error (at most ±0.35 cycle). Per-leg
    /// shifts were tried first: they break a trot (delaying one leg of a diagonal pair tips the
    /// body onto it, so it lands *earlier*). The oscillators are untouched: their phase
    /// differences stay the designed ones.
    fn footfall_feedback(&mut self, events: &[Option<crate::analysis::Event>; 4], gain: f64) {
        use std::f64::consts::TAU;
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
            let target = cpg::gait::footfall_of(self.blend.target)[l];
            let mut err = ((ev.t - t0) / stride - target).rem_euclid(1.0);
            if err > 0.5 {
                err -= 1.0;
            }
            self.hind_shift = (self.hind_shift - gain * err).clamp(-0.35, 0.35);
        }
    }

    /// Build the current frame (body poses made consistent with qpos first) and hand it over.
    pub fn record(&mut self, rec: &mut dyn Recorder) -> Result<()> {
        self.data.forward_kinematics();
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let mut q = [0.0; 12];
        let mut qd = [0.0; 12];
        for i in 0..12 {
            q[i] = qpos[self.robot.qpos_adr[i]];
            qd[i] = qvel[self.robot.dof_adr[i]];
        }
        for (l, f) in self.feet.iter_mut().enumerate() {
            if !f.contact {
                f.pos = self.data.geom_xpos()[self.robot.foot_geom[l]];
            }
        }
        let d = self.robot.base_dof;
        let yaw = self.analyzer.yaw();
        let forward_speed = qvel[d] * yaw.cos() + qvel[d + 1] * yaw.sin();
        let osc = self.net.state().map(|z| [z.re, z.im]);
        let frame = Frame {
            t: self.data.time(),
            body_pos: self.data.xpos(),
            body_quat: self.data.xquat(),
            phases: self.net.phases(),
            phase_diffs: self.net.phase_diffs(),
            target_diffs: self.blend.target,
            osc,
            q_des: self.q_des,
            q,
            qd,
            tau: self.tau,
            feet: self.feet,
            forward_speed,
            omega1: self.omega1,
            gait: self.gait,
        };
        rec.record(&frame)
    }

    /// Run to `plan.duration` (or a fall, or `stop`), recording at `plan.record_rate_hz`.
    /// The recorder is finished in every case, also when physics diverges.
    pub fn run(&mut self, rec: &mut dyn Recorder, meta: &RunMeta, stop: &AtomicBool) -> Result<(Summary, Ending)> {
        let recording = rec.active();
        if recording {
            rec.begin(&Scene::from_model(self.model, &self.robot), meta)?;
        }
        // `wall_s` is the simulation loop's time (with its per-frame recording work), not the
        // recorders' one-off start-up and finalization (`finish` below: draining, fsync).
        let wall = std::time::Instant::now();
        let period = 1.0 / self.plan.record_rate_hz;
        let dt_ctrl = self.plan.timestep * self.plan.substeps as f64;
        let n_ticks = (self.plan.duration / dt_ctrl).round() as u64;
        let mut ending = Ending::Completed;
        let mut fell_tick = None;
        let mut result = Ok(());
        if recording {
            result = self.record(rec);
            self.next_record = period;
        }
        for tick in 0..n_ticks {
            if result.is_err() {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                ending = Ending::Interrupted;
                break;
            }
            if let Err(e) = self.tick() {
                result = Err(e);
                break;
            }
            if recording && self.data.time() + 1e-9 >= self.next_record {
                result = self.record(rec);
                self.next_record += period;
            }
            // Keep going half a second after a fall so that recordings show it, then stop.
            if self.analyzer.fell() {
                let ft = *fell_tick.get_or_insert(tick);
                if (tick - ft) as f64 * dt_ctrl > 0.5 {
                    ending = Ending::Fell;
                    break;
                }
            }
        }
        if self.analyzer.fell() {
            ending = if ending == Ending::Interrupted { ending } else { Ending::Fell };
        }
        let summary = self.summary(wall.elapsed().as_secs_f64(), ending == Ending::Interrupted);
        let json = serde_json::to_value(&summary).unwrap_or_default();
        let fin = if recording { rec.finish(&json) } else { Ok(()) };
        result?;
        fin?;
        Ok((summary, ending))
    }

    pub fn summary(&self, wall_s: f64, interrupted: bool) -> Summary {
        let t = self.data.time();
        Summary {
            gait: self.plan.gait.clone(),
            omega1: self.omega1,
            duration_s: t,
            interrupted,
            metrics: self.analyzer.summary(),
            target_footfall_phase: self.plan.design.footfall,
            locked_frequency_hz: (self.omega1 + self.blend.rhythm_offset) / std::f64::consts::TAU,
            sim_steps: self.steps,
            wall_s,
            realtime_factor: if wall_s > 0.0 { t / wall_s } else { 0.0 },
            ik_clamped_ticks: self.ik_clamped,
            omega1_initial: self.plan.design.omega1,
            transitions: self.transitions.clone(),
            speed_command_mps: self.plan.speed.map(|c| c.target_mps),
        }
    }
}

/// The built-in model, `models/quadruped.xml`, embedded in the binary.
pub const BUILTIN_MODEL: &str = include_str!("../models/quadruped.xml");

/// Load an MJCF file (or the built-in model when `path` is `None`); errors name the file.
pub fn load_model(path: Option<&std::path::Path>) -> Result<MjModel> {
    match path {
        None => MjModel::from_xml_string(BUILTIN_MODEL).map_err(|e| Error::runtime(format!("built-in model: {e}"))),
        Some(p) => {
            if !p.is_file() {
                return Err(Error::input(format!("model file not found: {}", p.display())));
            }
            MjModel::from_xml(p).map_err(|e| {
                let msg = e.to_string().replace('\n', " ");
                Error::input(format!("MJCF does not load ({}): {}", msg.trim(), p.display()))
            })
        }
    }
}

/// Set the physics timestep (s, `None` keeps the model's) and make divergence an error instead
/// of MuJoCo's silent reset. Call once before sharing the model between [`Sim`]s.
pub fn prepare_model(model: &mut MjModel, timestep: Option<f64>) -> Result<f64> {
    let opt = model.opt_mut();
    if let Some(dt) = timestep {
        crate::error::positive("sim.timestep", dt)?;
        opt.timestep = dt;
    }
    opt.disableflags |= mjtDisableBit::mjDSBL_AUTORESET as i32;
    Ok(opt.timestep)
}

fn quat_of(data: &MjData<&MjModel>, robot: &Robot) -> [f64; 4] {
    let q = data.qpos();
    let b = robot.base_qpos + 3;
    [q[b], q[b + 1], q[b + 2], q[b + 3]]
}
