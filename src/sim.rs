//! The runner: one [`Sim`] owns the MuJoCo data, the robot binding, the [`Controller`], the gait
//! analyzer and every buffer, and calls the stages in a fixed order once per control tick:
//!
//! ```text
//! observation (last tick's) ─► Controller::tick (pure: CPG, schedule, shaping, IK) ─► q*, q̇*
//!   ─► PD τ = kp (q* − q) + kd (q̇* − q̇), clamped ─► mj_step × substeps (+ optional step hook)
//!   ─► divergence check ─► contacts, pose, power (crate::observe) ─► analyzer
//!   ─► recorder (at its own rate)
//! ```
//!
//! [`Sim::run`] owns the loop: termination, falls (half a second more is recorded), recording
//! decimation and the summary. The control tick allocates nothing. MuJoCo's automatic reset on
//! bad accelerations is disabled: a warning, a NaN or a runaway joint speed ends the run with
//! [`Error::Physics`].

use mujoco_rs::mujoco_c::mjtDisableBit;
use mujoco_rs::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::analysis::{Analyzer, Event, GaitMetrics, Sample, Thresholds};
use crate::config::GaitPreset;
use crate::control::{Controller, LegGeometry, Observation};
use crate::cpg::{self, Design};
use crate::error::{Error, Result};
use crate::observe;
use crate::record::{FootFrame, Frame, Recorder, RunMeta, Scene};
use crate::robot::{Robot, RobotDesc};
use crate::schedule::{Schedule, SpeedControl, Transition};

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
    /// The robot's size and what it implies (thresholds, preset scaling).
    pub robot: RobotDesc,
    /// The gait's parameters for this robot (a preset row, config applied).
    pub preset: GaitPreset,
    /// The CPG design for `gait` (its locked rhythm is `preset.rhythm`).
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
    /// The gait's leg mapping as a function of ω₁ (the trot's), config overrides included;
    /// `preset` is its value at the design's ω₁, and speed control follows it as ω₁ moves.
    pub preset_schedule: Option<crate::schedule::PresetSchedule>,
    /// Velocity commands (`--cmd`, `--cmd-schedule`); `None`: straight ahead, heading held.
    pub command: Option<crate::command::CommandTimeline>,
    /// The ground (`--terrain`), built once with the model: its height function feeds the hip
    /// height and the fall rule (serialized as its terrain).
    #[serde(rename = "terrain", serialize_with = "terrain_of")]
    pub ground: std::sync::Arc<crate::terrain::Ground>,
    /// Pushes on the base (`--push`), in time order.
    pub pushes: Vec<crate::disturb::Push>,
    /// `--payload` and `--friction`, as applied to the model (for the summary).
    pub payload_kg: Option<f64>,
    pub friction: Option<f64>,
}

fn terrain_of<S: serde::Serializer>(g: &std::sync::Arc<crate::terrain::Ground>, s: S) -> std::result::Result<S::Ok, S::Error> {
    g.terrain.serialize(s)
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
    /// Control ticks on which at least one joint's torque was at its limit.
    pub torque_limited_ticks: u64,
    /// That count over all control ticks, in [0, 1].
    pub torque_limited_fraction: f64,
    /// ω₁ at the start (differs from `omega1`, the final one, under a schedule or `--speed`).
    pub omega1_initial: f64,
    /// Gait changes of a schedule, with the strides each took.
    pub transitions: Vec<Transition>,
    /// The gait in force at the end (differs from `gait` after a transition).
    pub final_gait: String,
    /// The robot: its measured size and what it implies (see [`RobotDesc`]).
    pub robot: RobotDesc,
    /// Signed footfall error to `target_footfall_phase`, cycles, in [−0.5, 0.5).
    pub footfall_error_cycles: [f64; 4],
    /// Each gait's part of the run: the analysis window cut at every gait change, each part from
    /// the change's lock (or its switch, if it never locked) to the next switch. One segment
    /// without transitions.
    pub segments: Vec<Segment>,
    /// Commanded speed of `--speed`, m/s.
    pub speed_command_mps: Option<f64>,
    /// The feet walked the gait in force at the end, over its segment, and did not fall (see
    /// [`crate::analysis::gait_verdict`]).
    pub gait_ok: bool,
    /// Why not, one clause each (empty when `gait_ok`).
    pub gait_warnings: Vec<String>,
    /// Measured over the window in the robot's heading frame, stride by stride (LF touchdown to
    /// LF touchdown): forward and sideways speed (m/s), yaw rate (rad/s).
    pub forward_speed_heading_mps: f64,
    pub lateral_speed_mps: f64,
    pub yaw_rate_radps: f64,
    /// Planar speed over |yaw rate| when the robot turns (|yaw rate| > 0.02 rad/s), m.
    pub turn_radius_m: Option<f64>,
    /// The velocity command (`--cmd`, `--cmd-schedule`), and how well it was tracked.
    pub cmd: Option<CmdReport>,
    /// The terrain (`--terrain`), and the distance and speed along the ground over the window.
    pub terrain: crate::terrain::Terrain,
    pub ground_distance_m: f64,
    pub ground_speed_mps: f64,
    /// Pushes applied (`--push`), in order; `fall_after_push` names the last push before a fall.
    pub pushes: Vec<crate::disturb::Push>,
    pub pushes_applied: usize,
    pub fall_after_push: Option<FallAfterPush>,
    /// `--payload` kg and `--friction` (null when not given).
    pub payload_kg: Option<f64>,
    pub friction: Option<f64>,
}

/// The command of a run and its tracking (see [`Summary::cmd`]).
#[derive(Clone, Debug, Serialize)]
pub struct CmdReport {
    /// `--cmd` or the schedule's path.
    pub source: String,
    pub ramped: bool,
    /// Rows `[t, vx, vy, yaw_rate]` (s, m/s, m/s, rad/s).
    pub rows: Vec<[f64; 4]>,
    /// RMS over the window's strides of each stride's measured mean minus its commanded mean.
    pub tracking_rms: CmdTracking,
    /// The window's mean command.
    pub mean: crate::command::Command,
}

/// Tracking errors per commanded component.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CmdTracking {
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub yaw_rate_radps: f64,
}

/// The push before a fall (see [`Summary::fall_after_push`]).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FallAfterPush {
    /// Index into `pushes`.
    pub push: usize,
    pub push_t_s: f64,
    pub fell_at_s: f64,
}

/// One gait's part of a run (see [`Summary::segments`]).
#[derive(Clone, Debug, Serialize)]
pub struct Segment {
    pub gait: String,
    /// s
    pub t_start: f64,
    /// s
    pub t_end: f64,
    /// Measured over the segment (LF = 0); NaN (null) where a leg never landed in an LF stride.
    pub footfall_phase: [f64; 4],
    /// The gait's table footfall phases.
    pub target_footfall_phase: [f64; 4],
    /// Signed error of `footfall_phase` to the target, cycles, in [−0.5, 0.5).
    pub footfall_error_cycles: [f64; 4],
    /// Per leg, touchdowns per CPG cycle over the segment (1.0: a step every cycle).
    pub touchdowns_per_cycle: [f64; 4],
    /// LF's touchdowns per second over the segment, Hz.
    pub stride_frequency_hz: f64,
    /// The oscillators' frequency over the segment, Hz.
    pub cpg_frequency_hz: f64,
    /// Along the initial heading, m/s.
    pub mean_forward_speed_mps: f64,
}

/// Stride-by-stride motion over the window (see [`Sim::motion`]).
struct Motion {
    forward: f64,
    lateral: f64,
    yaw_rate: f64,
    tracking: CmdTracking,
}

/// A point of the run where a segment starts or ends: sim time and base position.
#[derive(Clone, Copy, Debug)]
struct Boundary {
    t: f64,
    base_pos: [f64; 3],
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    Completed,
    Fell,
    Interrupted,
}

/// A hook called before every physics step with the ctrl vector about to be applied (the
/// bench keeps them to replay through bare `mj_step`).
pub type StepHook<'a, 'h> = &'a mut (dyn FnMut(&[f64]) + 'h);

pub struct Sim<'m> {
    pub model: &'m MjModel,
    pub data: MjData<&'m MjModel>,
    pub robot: Robot,
    pub plan: RunPlan,
    /// The pure part of the tick.
    pub controller: Controller,
    /// Actuator gain (ctrl → torque) per joint.
    gain: [f64; 12],
    pub analyzer: Analyzer,
    pub tau: [f64; 12],
    feet: [FootFrame; 4],
    /// Touchdowns and liftoffs of the last tick (the controller's next observation).
    events: [Option<Event>; 4],
    steps: u64,
    /// MuJoCo's counts of the instability warnings at the start.
    warnings0: [i32; 4],
    next_record: f64,
    /// Control ticks with a joint torque at its limit.
    torque_limited: u64,
    /// Per transition: where it switched and where it locked (preallocated; segment ends).
    switches: Vec<Boundary>,
    locks: Vec<Option<Boundary>>,
    /// Mean hip (thigh joint) position in the base frame, m.
    hip_mean: [f64; 3],
    /// The robot's weight, N.
    weight: f64,
    /// The next push to start, and the one acting (index), if any.
    next_push: usize,
    /// LF's reported touchdowns: (t, base position, unwrapped yaw) at the tick each was reported
    /// (the stride-by-stride velocities of the summary).
    strides: Vec<(f64, [f64; 3], f64)>,
}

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
        plan.gait.parse::<cpg::Gait>()?;
        let mut data = MjData::new(model);
        match robot.home_key {
            Some(k) => data.reset_keyframe(k).map_err(|e| Error::runtime(format!("keyframe: {e}")))?,
            None => data.reset(),
        }
        // Start from the mapping's own stance pose so that the first tick does not jerk.
        data.forward();
        let yaw0 = rpy(observe::base_pose(&data, &robot).1)[2];
        let geometry = LegGeometry { leg: robot.leg, foot_radius: robot.foot_radius, hip: robot.hip_pos, abd: robot.abd_offset };
        let mut controller = Controller::new(&plan, geometry, yaw0);
        let gain = std::array::from_fn(|i| {
            let a = robot.actuator[i];
            model.actuator_gainprm()[a][0] * model.actuator_gear()[a][0]
        });
        let warnings0 = observe::warning_counts(&data);
        let analyzer = Analyzer::new(plan.settle_s, plan.preset.body_height, robot.mass, Thresholds::of(&plan.robot));
        // Put the joints at their first targets (a standing pose) before the first step.
        let first = *controller.initial_targets(analyzer.yaw());
        for i in 0..12 {
            data.qpos_mut()[robot.qpos_adr[i]] = robot.sign[i] * first.q_des[i] + robot.offset[i];
        }
        data.forward();
        let hip_mean = std::array::from_fn(|k| robot.hip_pos.iter().map(|h| h[k]).sum::<f64>() / 4.0);
        let weight = robot.mass * crate::analysis::G;
        let strides = Vec::with_capacity((plan.duration * 12.0) as usize + 16);
        Ok(Sim {
            model,
            data,
            robot,
            plan,
            controller,
            gain,
            analyzer,
            tau: [0.0; 12],
            feet: [FootFrame::default(); 4],
            events: [None; 4],
            steps: 0,
            warnings0,
            next_record: 0.0,
            torque_limited: 0,
            switches: Vec::with_capacity(64),
            locks: Vec::with_capacity(64),
            hip_mean,
            weight,
            next_push: 0,
            strides,
        })
    }

    /// Sim time, s.
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One control tick: controller, PD, `substeps` physics steps, observation.
    pub fn tick(&mut self) -> Result<()> {
        self.tick_with(None)
    }

    /// One control tick, calling `hook` before every physics step.
    pub fn tick_with(&mut self, mut hook: Option<StepHook<'_, '_>>) -> Result<()> {
        let dt_ctrl = self.plan.timestep * self.plan.substeps as f64;
        // 1. Controller, on what the previous tick measured.
        let yaw = self.analyzer.yaw();
        // The speed only matters to speed control (two trigonometric calls saved otherwise).
        let (forward_speed, lateral_speed) = if self.controller.uses_speed() { observe::planar_velocity(&self.data, &self.robot, yaw) } else { (0.0, 0.0) };
        let (attitude, load) = match self.analyzer.last_sample() {
            Some(s) => ([s.rpy[0], s.rpy[1]], s.foot_normal.map(|f| f / self.weight)),
            None => ([0.0; 2], [0.0; 4]),
        };
        let obs = Observation { t: self.data.time(), yaw, forward_speed, events: &self.events, lf_touchdowns: self.analyzer.touchdowns(0), attitude, lateral_speed, load };
        let cmd = self.controller.tick(&obs, dt_ctrl);
        // 2. PD, clamped to the actuator limits.
        {
            let qpos = self.data.qpos();
            let qvel = self.data.qvel();
            // In the controller's convention (joint axes along +x, +y): `sign` flips a joint whose
            // axis points the other way; `tau` is kept in the model's own direction.
            let mut limited = false;
            for i in 0..12 {
                let sg = self.robot.sign[i];
                let q = sg * (qpos[self.robot.qpos_adr[i]] - self.robot.offset[i]);
                let qd = sg * qvel[self.robot.dof_adr[i]];
                let range = self.robot.torque_range[i];
                let t = cmd.joint(i).torque(q, qd, range);
                limited |= t <= range[0] || t >= range[1];
                self.tau[i] = sg * t;
            }
            self.torque_limited += limited as u64;
        }
        {
            let ctrl = self.data.ctrl_mut();
            for i in 0..12 {
                ctrl[self.robot.actuator[i]] = self.tau[i] / self.gain[i];
            }
        }
        // Gait changes the controller made this tick: where each segment ends and starts.
        // (Only the newest transition can switch or lock on a given tick.)
        let trs = self.controller.transitions();
        let newly_locked = trs.last().is_some_and(|t| t.t_locked.is_some()) && self.locks.last().is_some_and(Option::is_none);
        if trs.len() > self.switches.len() || newly_locked {
            mark_boundaries(trs, self.analyzer.last_sample(), &mut self.switches, &mut self.locks);
        }
        // Pushes: a horizontal force on the base while one acts.
        if !self.plan.pushes.is_empty() {
            self.apply_push();
        }
        // 3. Physics.
        for _ in 0..self.plan.substeps {
            if let Some(h) = hook.as_mut() {
                h(self.data.ctrl());
            }
            self.data.step();
            self.steps += 1;
        }
        // 4. Divergence, then observation.
        observe::check_divergence(&self.data, &self.robot, &self.warnings0, self.plan.robot.max_joint_speed)?;
        self.observe();
        Ok(())
    }

    /// Set the base's applied force for the push acting now (zero between pushes).
    fn apply_push(&mut self) {
        let t = self.data.time();
        let pushes = &self.plan.pushes;
        while self.next_push < pushes.len() && pushes[self.next_push].t_s + pushes[self.next_push].duration_s <= t {
            self.next_push += 1;
        }
        let f = match pushes.get(self.next_push) {
            Some(p) if p.t_s <= t + 1e-9 => {
                let a = p.direction_deg.to_radians();
                let f = self.robot.mass * p.dv_mps / p.duration_s;
                [f * a.cos(), f * a.sin()]
            }
            _ => [0.0; 2],
        };
        let x = &mut self.data.xfrc_applied_mut()[self.robot.base_body];
        x[0] = f[0];
        x[1] = f[1];
    }

    /// Foot forces, body contact, posture and power, fed to the analyzer.
    fn observe(&mut self) {
        let (normal, body_contact) = observe::foot_contacts(self.model, &self.data, &self.robot, &mut self.feet);
        let (base_pos, quat) = observe::base_pose(&self.data, &self.robot);
        let (power, power_positive) = observe::joint_power(&self.data, &self.robot, &self.tau);
        let ground_z = self.plan.ground.height(base_pos[0], base_pos[1]);
        let hip_height = observe::height_of(base_pos, quat, self.hip_mean) - ground_z;
        let cpg_phase = self.controller.phases();
        let t = self.data.time();
        self.events = self.analyzer.push(Sample { t, foot_normal: normal, base_pos, rpy: rpy(quat), power, power_positive, body_contact, cpg_phase, hip_height, ground_z });
        if self.events[0].is_some_and(|e| e.touchdown) && self.strides.len() < self.strides.capacity() {
            self.strides.push((t, base_pos, self.analyzer.yaw()));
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
        let (forward_speed, lateral_speed) = observe::planar_velocity(&self.data, &self.robot, self.analyzer.yaw());
        let yaw_rate = observe::yaw_rate(&self.data, &self.robot);
        let cmd = if self.plan.command.is_some() { self.controller.command().as_array() } else { [f64::NAN; 3] };
        let push_force = {
            let x = self.data.xfrc_applied()[self.robot.base_body];
            [x[0], x[1], x[2]]
        };
        let net = self.controller.network();
        let frame = Frame {
            t: self.data.time(),
            body_pos: self.data.xpos(),
            body_quat: self.data.xquat(),
            phases: net.phases(),
            phase_diffs: net.phase_diffs(),
            target_diffs: self.controller.blend().target,
            osc: net.state().map(|z| [z.re, z.im]),
            // Targets in the model's own joint coordinates, like `q`.
            q_des: std::array::from_fn(|i| self.robot.sign[i] * self.controller.targets().q_des[i] + self.robot.offset[i]),
            q,
            qd,
            tau: self.tau,
            feet: self.feet,
            forward_speed,
            omega1: self.controller.omega1(),
            gait: self.controller.gait(),
            feedback: self.controller.feedback(),
            measured_phase: std::array::from_fn(|l| match self.analyzer.touchdowns(l).last() {
                Some(&td) => ((self.data.time() - td) * self.controller.rhythm() / std::f64::consts::TAU).rem_euclid(1.0),
                None => f64::NAN,
            }),
            lateral_speed,
            yaw_rate,
            cmd,
            push_force,
        };
        rec.record(&frame)
    }

    /// Run to `plan.duration` (or a fall, or `stop`), recording at `plan.record_rate_hz`.
    /// The recorder is finished in every case, also when physics diverges.
    pub fn run(&mut self, rec: &mut dyn Recorder, meta: &RunMeta, stop: &AtomicBool) -> Result<(Summary, Ending)> {
        self.run_with(rec, meta, stop, None)
    }

    /// [`Sim::run`] with a hook called before every physics step.
    pub fn run_with(&mut self, rec: &mut dyn Recorder, meta: &RunMeta, stop: &AtomicBool, mut hook: Option<StepHook<'_, '_>>) -> Result<(Summary, Ending)> {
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
            if let Err(e) = self.tick_with(hook.as_deref_mut()) {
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
        // Sim time as steps × timestep: MuJoCo's own clock has summed the step rounding
        // (4.999999999999671 for a 5 s run).
        let t = self.steps as f64 * self.plan.timestep;
        let metrics = self.analyzer.summary();
        let footfall_error_cycles = crate::analysis::footfall_error(metrics.footfall_phase, self.plan.design.footfall);
        let segments = self.segments(&metrics);
        let mut gait_warnings = Vec::new();
        if let Some(t) = metrics.fell_at_s {
            gait_warnings.push(format!("fell at {t:.2} s"));
        }
        match segments.last() {
            Some(seg) if seg.t_end > seg.t_start => gait_warnings.extend(crate::analysis::gait_verdict(&crate::analysis::GaitEvidence {
                footfall_error: seg.footfall_error_cycles,
                touchdowns_per_cycle: seg.touchdowns_per_cycle,
                stride_frequency_hz: seg.stride_frequency_hz,
                cpg_frequency_hz: seg.cpg_frequency_hz,
            })),
            _ => gait_warnings.push("no analysis window (the run was too short)".into()),
        }
        let motion = self.motion(&metrics);
        let mean_hip = metrics.mean_hip_height_m;
        let fall_after_push = metrics.fell_at_s.and_then(|tf| {
            let k = self.plan.pushes.iter().rposition(|p| p.t_s <= tf)?;
            Some(FallAfterPush { push: k, push_t_s: self.plan.pushes[k].t_s, fell_at_s: tf })
        });
        let pushes: Vec<_> = self.plan.pushes.iter().copied().filter(|p| p.t_s < t).collect();
        let (ground_distance_m, ground_speed_mps) = {
            let (w, e) = (self.analyzer.window_sample(), self.analyzer.last_sample());
            match (w, e) {
                (Some(w), Some(e)) => {
                    let rise = e.ground_z - w.ground_z;
                    let d = metrics.distance_m;
                    let g = d.signum() * d.hypot(rise);
                    let span = metrics.analysis_window_s[1] - metrics.analysis_window_s[0];
                    (g, if span > 0.0 { g / span } else { f64::NAN })
                }
                _ => (f64::NAN, f64::NAN),
            }
        };
        Summary {
            forward_speed_heading_mps: motion.forward,
            lateral_speed_mps: motion.lateral,
            yaw_rate_radps: motion.yaw_rate,
            turn_radius_m: (motion.yaw_rate.abs() > 0.02).then(|| motion.forward.hypot(motion.lateral) / motion.yaw_rate.abs()),
            cmd: self.plan.command.as_ref().map(|tl| CmdReport {
                source: tl.source.clone(),
                ramped: tl.ramped,
                rows: tl.rows.iter().map(|(t, c)| [*t, c.vx_mps, c.vy_mps, c.yaw_rate_radps]).collect(),
                tracking_rms: motion.tracking,
                mean: tl.mean(metrics.analysis_window_s[0], metrics.analysis_window_s[1]),
            }),
            terrain: self.plan.ground.terrain,
            ground_distance_m,
            ground_speed_mps,
            pushes_applied: pushes.len(),
            pushes,
            fall_after_push,
            payload_kg: self.plan.payload_kg,
            friction: self.plan.friction,
            gait_ok: gait_warnings.is_empty(),
            gait_warnings,
            gait: self.plan.gait.clone(),
            omega1: self.controller.omega1(),
            duration_s: t,
            interrupted,
            final_gait: self.controller.gait().to_string(),
            robot: self.plan.robot.clone(),
            footfall_error_cycles,
            segments,
            metrics,
            target_footfall_phase: self.plan.design.footfall,
            locked_frequency_hz: self.controller.rhythm() / std::f64::consts::TAU,
            sim_steps: self.steps,
            wall_s,
            realtime_factor: if wall_s > 0.0 { t / wall_s } else { 0.0 },
            ik_clamped_ticks: self.controller.ik_clamped(),
            torque_limited_ticks: self.torque_limited,
            torque_limited_fraction: self.torque_limited as f64 / (self.steps / self.plan.substeps as u64).max(1) as f64,
            omega1_initial: self.plan.design.omega1,
            transitions: {
                let h = mean_hip;
                let mut trs = self.controller.transitions().to_vec();
                for tr in &mut trs {
                    tr.froude = tr.speed_mps.map(|v| v * v / (crate::analysis::G * h));
                }
                trs
            },
            speed_command_mps: self.plan.speed.map(|c| c.target_mps),
        }
    }

    /// Stride-by-stride motion in the heading frame over the window (see
    /// [`Summary::forward_speed_heading_mps`]): each stride's displacement turned into the
    /// heading at its middle (a circle's chord is parallel to its tangent there) over its time.
    fn motion(&self, metrics: &GaitMetrics) -> Motion {
        let [w0, w1] = metrics.analysis_window_s;
        let s: Vec<_> = self.strides.iter().filter(|s| s.0 >= w0 && s.0 <= w1).collect();
        let (mut span, mut fwd, mut lat, mut turn) = (0.0, 0.0, 0.0, 0.0);
        let mut err = [0.0; 3];
        for p in s.windows(2) {
            let ((ta, pa, ya), (tb, pb, yb)) = (*p[0], *p[1]);
            let dt = tb - ta;
            let (sn, cs) = (0.5 * (ya + yb)).sin_cos();
            let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
            let m = [(dx * cs + dy * sn) / dt, (-dx * sn + dy * cs) / dt, (yb - ya) / dt];
            span += dt;
            fwd += m[0] * dt;
            lat += m[1] * dt;
            turn += m[2] * dt;
            if let Some(tl) = &self.plan.command {
                let c = tl.mean(ta, tb).as_array();
                for k in 0..3 {
                    err[k] += (m[k] - c[k]).powi(2) * dt;
                }
            }
        }
        let mean = |x: f64| if span > 0.0 { x / span } else { f64::NAN };
        let rms = |x: f64| mean(x).sqrt();
        Motion { forward: mean(fwd), lateral: mean(lat), yaw_rate: mean(turn), tracking: CmdTracking { vx_mps: rms(err[0]), vy_mps: rms(err[1]), yaw_rate_radps: rms(err[2]) } }
    }

    /// Each gait's part of the analysis window (see [`Summary::segments`]).
    fn segments(&self, metrics: &GaitMetrics) -> Vec<Segment> {
        let (Some(w), Some(end)) = (self.analyzer.window_sample(), self.analyzer.last_sample()) else { return Vec::new() };
        let end = if metrics.fell { metrics.analysis_window_s[1] } else { end.t };
        let end_pos = self.analyzer.last_sample().map_or([0.0; 3], |s| s.base_pos);
        let target_of = |gait: &str| -> [f64; 4] {
            match &self.plan.schedule {
                Some(sch) => sch.stages.iter().find(|st| st.gait == gait).map_or([f64::NAN; 4], |st| crate::cpg::gait::footfall_of(st.blend.target)),
                None => self.plan.design.footfall,
            }
        };
        let mut out = Vec::new();
        let mut start = Boundary { t: w.t, base_pos: w.base_pos };
        let mut gait = self.plan.gait.clone();
        let trs = self.controller.transitions();
        for (i, tr) in trs.iter().enumerate() {
            let Some(&switch) = self.switches.get(i) else { break };
            out.push(self.segment(&gait, target_of(&gait), start, switch, end));
            gait = tr.to.to_string();
            start = self.locks.get(i).copied().flatten().unwrap_or(switch);
        }
        out.push(self.segment(&gait, target_of(&gait), start, Boundary { t: end, base_pos: end_pos }, end));
        out
    }

    fn segment(&self, gait: &str, target: [f64; 4], a: Boundary, b: Boundary, run_end: f64) -> Segment {
        let (t0, t1) = (a.t, b.t.min(run_end));
        let footfall_phase = if t1 > t0 { self.analyzer.footfall_phase(t0, t1) } else { [f64::NAN; 4] };
        let (stride_frequency_hz, cpg_frequency_hz) = self.analyzer.stride_frequency(t0, t1);
        let speed = if t1 > t0 { self.analyzer.forward_distance(a.base_pos, b.base_pos) / (b.t - a.t) } else { f64::NAN };
        Segment {
            gait: gait.to_string(),
            t_start: t0,
            t_end: t1,
            footfall_phase,
            target_footfall_phase: target,
            footfall_error_cycles: crate::analysis::footfall_error(footfall_phase, target),
            touchdowns_per_cycle: self.analyzer.touchdowns_per_cycle(t0, t1),
            stride_frequency_hz,
            cpg_frequency_hz,
            mean_forward_speed_mps: speed,
        }
    }
}

/// Record where new switches and locks of `trs` happened: at `at`, the last sample (the state
/// the controller saw when it switched or confirmed the lock).
fn mark_boundaries(trs: &[Transition], at: Option<&Sample>, switches: &mut Vec<Boundary>, locks: &mut Vec<Option<Boundary>>) {
    let Some(s) = at else { return };
    let here = Boundary { t: s.t, base_pos: s.base_pos };
    for (i, tr) in trs.iter().enumerate() {
        if i >= switches.len() && switches.len() < switches.capacity() {
            switches.push(Boundary { t: tr.t_start, base_pos: s.base_pos });
            locks.push(None);
        }
        if let Some(l) = locks.get_mut(i) {
            if l.is_none() && tr.t_locked.is_some() {
                *l = Some(here);
            }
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

/// What to change in a model at load: a floor, a terrain, a payload on the base.
pub struct ModelEdits<'a> {
    pub floor: bool,
    pub ground: &'a crate::terrain::Ground,
    /// (base body, its centre of mass in its frame, kg).
    pub payload: Option<(&'a str, [f64; 3], f64)>,
}

/// Load the MJCF at `path` (the built-in model when `None`) through MuJoCo's model editing,
/// with `edits` applied.
pub fn load_model_edited(path: Option<&std::path::Path>, edits: &ModelEdits<'_>) -> Result<MjModel> {
    let what = path.map_or_else(|| "built-in model".to_string(), |p| p.display().to_string());
    let fail = |e: String| Error::input(format!("MJCF does not load ({}): {what}", e.replace('\n', " ").trim()));
    let mut spec = match path {
        Some(p) => MjSpec::from_xml(p),
        None => MjSpec::from_xml_string(BUILTIN_MODEL),
    }
    .map_err(|e| fail(e.to_string()))?;
    if edits.floor {
        add_floor(&mut spec);
    }
    let floor_off = edits.ground.build(&mut spec)?;
    if let Some((base, ipos, kg)) = edits.payload {
        crate::disturb::add_payload(&mut spec, base, ipos, kg)?;
    }
    let mut model = spec.compile().map_err(|e| fail(e.to_string()))?;
    if floor_off {
        crate::terrain::switch_off_floor(&mut model);
    }
    Ok(model)
}

/// Name of the ground plane quadcpg adds to a model without one.
pub const ADDED_FLOOR: &str = "quadcpg_floor";

/// Add quadcpg's ground plane ([`ADDED_FLOOR`]) to `spec`: an infinite plane at z = 0 on the
/// world body, for models that come without a floor. It collides with every geom that collides
/// with anything (all contype and conaffinity bits set: a model's default class may well give
/// new geoms conaffinity 0); friction and the rest come from the model's default class.
fn add_floor(spec: &mut MjSpec) {
    spec.world_body_mut()
        .add_geom()
        .with_type(MjtGeomBase::mjGEOM_PLANE)
        .with_size([0.0, 0.0, 0.05])
        .with_rgba([0.8, 0.8, 0.8, 1.0])
        .with_contype(i32::MAX)
        .with_conaffinity(i32::MAX)
        .with_name(ADDED_FLOOR);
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
