//! The runner: one [`Sim`] owns the MuJoCo data, the robot binding, the [`Controller`], the gait
//! analyzer and every buffer, and calls the stages in a fixed order once per control tick:
//!
//! ```text
//! observation (last tick's) ─► Controller::tick (pure: CPG, schedule, shaping, IK) ─► q*, q̇*
//!   ─► PD τ = kp (q* − q) + kd (q̇* − q̇), clamped ─► mj_step × substeps (+ optional step hook)
//!   ─► divergence check ─► contacts, pose, power (crate::sim::observe) ─► analyzer
//!   ─► recorder (at its own rate)
//! ```
//!
//! [`Sim::run`] owns the loop: termination, falls (half a second more is recorded), recording
//! decimation and the summary. The control tick allocates nothing. MuJoCo's automatic reset on
//! bad accelerations is disabled: a warning, a NaN or a runaway joint speed ends the run with
//! [`Error::Physics`].

use mujoco_rs::mujoco_c::mjtDisableBit;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use std::sync::atomic::{AtomicBool, Ordering};

pub mod observe;
pub mod analysis;
pub mod env;
pub mod workers;
mod report;

pub use report::{CmdReport, CmdTracking, FallAfterPush, Segment, Summary};
use report::Boundary;

use crate::sim::analysis::{Analyzer, Event, Sample, Thresholds};
use crate::control::{stance, Controller, Observation};
pub use crate::plan::RunPlan;
use crate::plan::Prepared;
use crate::error::{Error, Result};
use crate::record::{FootFrame, Frame, Recorder, RunMeta, Scene};
use crate::robot::Robot;
use crate::control::schedule::Transition;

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
        // A warning MuJoCo repeats every step (one diverging run printed "Linesearch objective
        // is not convex" hundreds of times) is shown three times, then said to go on: keyed by
        // its text without digits (times and indices differ between repeats).
        static SEEN: std::sync::Mutex<Option<std::collections::HashMap<String, u32>>> = std::sync::Mutex::new(None);
        let key: String = text.chars().filter(|c| !c.is_ascii_digit()).collect();
        let count = {
            let mut seen = SEEN.lock().unwrap_or_else(|e| e.into_inner());
            let n = seen.get_or_insert_with(Default::default).entry(key).or_insert(0);
            *n += 1;
            *n
        };
        match count {
            1..=3 => eprintln!("quadcpg: {level}: mujoco: {text}"),
            4 => eprintln!("quadcpg: {level}: mujoco: {text} (repeated; further ones not shown)"),
            _ => {}
        }
    }
    // SAFETY: called first thing in `main`, before any other thread exists or MuJoCo is used.
    unsafe { mujoco_rs::prelude::set_log_handler(handler) };
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    Completed,
    Fell,
    Interrupted,
    /// At a drive's end (its timeline's `end` row, or [`LiveEvent::End`]).
    Ended,
}

/// What a live input (a drive's keyboard, a live client) asks at the start of a control tick.
/// [`Sim::apply_live`] turns each into a row of the drive's timeline, stamped with the tick's
/// time, so that the timeline replays the run bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LiveEvent {
    /// The velocity command from now on.
    Command(crate::world::command::Command),
    /// Change to this gait (through the designed transition).
    Gait(crate::gait::Gait),
    /// A push on the base now: velocity change (m/s), direction in the world frame
    /// (degrees counter-clockwise from +x), duration (s).
    Push { dv_mps: f64, direction_deg: f64, duration_s: f64 },
    /// End the run here.
    End,
}

/// A source of [`LiveEvent`]s, asked at the start of every control tick.
pub trait LiveInput {
    /// The next event to apply at sim time `t` (s), the robot heading `yaw` (rad), if any
    /// (called until it gives `None`).
    fn poll(&mut self, t: f64, yaw: f64) -> Option<LiveEvent>;
    /// Whether [`LiveInput::summary`] is wanted now (asked after every recorded frame).
    fn wants_summary(&mut self) -> bool {
        false
    }
    /// The summary so far (when [`LiveInput::wants_summary`] said so).
    fn summary(&mut self, _summary: &Summary) {}
}

/// A hook called before every physics step with the ctrl vector about to be applied (the
/// bench keeps them to replay through bare `mj_step`).
pub type StepHook<'a, 'h> = &'a mut (dyn FnMut(&[f64]) + 'h);

/// The runner, over a model held as `M`: borrowed (`&MjModel`, [`Sim::new`]: many runs of one
/// prepared model, one per thread) or shared (`Arc<MjModel>`, [`Sim::shared`]: a runner that
/// lives beside the model it runs, as the learning environment's).
pub struct Sim<M: ModelType> {
    pub data: MjData<M>,
    pub robot: Robot,
    pub plan: RunPlan,
    /// The pure part of the tick.
    pub controller: Controller,
    /// Actuator gain (ctrl → torque) per joint.
    gain: [f64; 12],
    /// Per joint, the gains an explicit PD at the control period can take (from the joint's
    /// inertia: [`crate::control::pd::PdLimit`]).
    pd_limit: [crate::control::pd::PdLimit; 12],
    /// The foot Jacobian's buffer (3 × nv, row-major) for the weight feed-forward and balance.
    jacp: Vec<f64>,
    /// The trunk the balance controller holds (mass, composite inertia at the standing pose).
    body: stance::Body,
    /// Per foot, the friction cone's coefficient the balance controller keeps inside.
    foot_mu: [f64; 4],
    /// Per foot, where it last touched the ground (its sphere's lowest point), m.
    ground_points: [[f64; 3]; 4],
    /// The ground's plane through `ground_points` (the balance controller's).
    ground: stance::Ground,
    /// The base's mean velocity over the last stride, world frame, m/s (the balance servo's
    /// target without a velocity command).
    mean_velocity: [f64; 3],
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

/// The composite inertia of the tree under `base` about its centre of mass, world axes, at
/// `data`'s pose (after a forward pass): Σ Rᵢ Iᵢ Rᵢᵀ + mᵢ (|dᵢ|² 1 − dᵢ dᵢᵀ); the diagonal,
/// kg·m².
fn composite_inertia(data: &MjData<impl ModelType>, base: usize) -> [f64; 3] {
    let model = data.model();
    let root = model.body_rootid()[base];
    let com = data.subtree_com()[base];
    let mut i = nalgebra::Matrix3::<f64>::zeros();
    for b in (0..model.nbody() as usize).filter(|&b| model.body_rootid()[b] == root) {
        let m = model.body_mass()[b];
        let x = data.ximat()[b];
        let r = nalgebra::Matrix3::from_row_slice(&x);
        let d = nalgebra::Vector3::from(data.xipos()[b]) - nalgebra::Vector3::from(com);
        let own = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(model.body_inertia()[b]));
        i += r * own * r.transpose() + m * (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose());
    }
    [i[(0, 0)], i[(1, 1)], i[(2, 2)]]
}

/// Roll, pitch, yaw of a (w, x, y, z) quaternion, rad.
pub fn rpy(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

impl<'m> Sim<&'m MjModel> {
    /// A run of `plan` on `model` (prepared by [`crate::robot::model::prepare_model`]).
    pub fn new(model: &'m MjModel, robot: Robot, plan: RunPlan) -> Result<Self> {
        Sim::with_model(model, robot, plan)
    }
}

impl Sim<std::sync::Arc<MjModel>> {
    /// [`Sim::new`] on a shared model.
    pub fn shared(model: std::sync::Arc<MjModel>, robot: Robot, plan: RunPlan) -> Result<Self> {
        Sim::with_model(model, robot, plan)
    }
}

impl<M: ModelType> Sim<M> {
    /// The model this runner runs.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    fn with_model(model: M, robot: Robot, plan: RunPlan) -> Result<Self> {
        if model.opt().timestep != plan.timestep || model.opt().disableflags & mjtDisableBit::mjDSBL_AUTORESET as i32 == 0 {
            return Err(Error::runtime("internal: prepare the model with robot::model::prepare_model before Sim::new"));
        }
        let mut data = MjData::new(model);
        match robot.home_key {
            Some(k) => data.reset_keyframe(k).map_err(|e| Error::runtime(format!("keyframe: {e}")))?,
            None => data.reset(),
        }
        // Start from the mapping's own stance pose so that the first tick does not jerk.
        data.forward();
        let yaw0 = rpy(observe::base_pose(&data, &robot).1)[2];
        let geometry = robot.leg_geometry(plan.robot.contact_on_n);
        let mut controller = Controller::new(&plan, geometry, yaw0);
        let gain = std::array::from_fn(|i| {
            let a = robot.actuator[i];
            let model = data.model();
            model.actuator_gainprm()[a][0] * model.actuator_gear()[a][0]
        });
        let warnings0 = observe::warning_counts(&data);
        let mut analyzer = Analyzer::new(plan.settle_s, plan.preset.body_height, robot.mass, Thresholds::of(&plan.robot));
        if let Some(m) = plan.motor {
            analyzer.set_copper(m.resistance / (m.torque_constant * m.torque_constant));
        }
        // Put the joints at their first targets (a standing pose) before the first step.
        let first = *controller.initial_targets(analyzer.yaw());
        for i in 0..12 {
            data.qpos_mut()[robot.qpos_adr[i]] = robot.sign[i] * first.q_des[i] + robot.offset[i];
        }
        data.forward();
        if robot.home_key.is_none() {
            // No keyframe to start from: stand the robot on its feet at the stance pose (the
            // lowest foot on the ground), not wherever the file put its base.
            let lowest = (0..4)
                .map(|l| {
                    let p = data.geom_xpos()[robot.foot_geom[l]];
                    p[2] - robot.foot_radius[l] - plan.ground.height(p[0], p[1])
                })
                .fold(f64::INFINITY, f64::min);
            if lowest.is_finite() {
                data.qpos_mut()[robot.base_qpos + 2] -= lowest;
                data.forward();
            }
        }
        let hip_mean = std::array::from_fn(|k| robot.hip_pos.iter().map(|h| h[k]).sum::<f64>() / 4.0);
        let ground_points = std::array::from_fn(|l| {
            let p = data.geom_xpos()[robot.foot_geom[l]];
            [p[0], p[1], p[2] - robot.foot_radius[l]]
        });
        let body = stance::Body { mass: robot.mass, inertia: composite_inertia(&data, robot.base_body) };
        // MuJoCo's default mixes a contact's friction by the maximum of the two geoms', so the
        // foot's own is a floor for the pair's; a fifth of it is kept in reserve.
        let foot_mu = std::array::from_fn(|l| 0.8 * data.model().geom_friction()[robot.foot_geom[l]][0]);
        let weight = robot.mass * crate::sim::analysis::G;
        // At most ten minutes' worth up front (a run until stopped asks for 1e6 s).
        let strides = Vec::with_capacity((plan.duration.min(600.0) * 12.0) as usize + 16);
        let pd_limit = robot.pd_limits(plan.timestep * plan.substeps as f64);
        let nv = data.model().nv() as usize;
        Ok(Sim {
            data,
            robot,
            plan,
            controller,
            gain,
            pd_limit,
            jacp: vec![0.0; 3 * nv],
            body,
            foot_mu,
            ground_points,
            ground: stance::Ground::LEVEL,
            mean_velocity: [0.0; 3],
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

    /// The ground plane's unit normal as the balance controller last estimated it from the
    /// feet's contact points (world frame; straight up until it is first asked for).
    pub fn ground_normal(&self) -> [f64; 3] {
        self.ground.normal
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
        // Stance forces read MuJoCo's kinematics, which after a physics step are those of the
        // step's start (unless a recorded frame refreshed them). Where the last tick's commands
        // used them, the tick's first physics step is split: `mj_step1` (position and velocity
        // stages: the kinematics of the state now) before the controller, `mj_step2` after it,
        // the same computation as `mj_step` (`mj_step2` integrates as `mj_step` does for the
        // Euler and implicit integrators; under the others the run keeps `mj_step` and refreshes
        // the kinematics instead). So a recorded run and an unrecorded one are the same.
        let split = {
            let last = self.controller.targets();
            (last.balance > 0.0 || last.weight_feedforward > 0.0) && {
                use mujoco_rs::mujoco_c::mjtIntegrator::*;
                [mjINT_EULER as i32, mjINT_IMPLICIT as i32, mjINT_IMPLICITFAST as i32].contains(&self.data.model().opt().integrator)
            }
        };
        if split {
            self.data.step1();
        }
        // 1. Controller, on what the previous tick measured.
        let yaw = self.analyzer.yaw();
        // The speed only matters to speed control (two trigonometric calls saved otherwise).
        let (forward_speed, lateral_speed) = if self.controller.uses_speed() { observe::planar_velocity(&self.data, &self.robot, yaw) } else { (0.0, 0.0) };
        let (attitude, load) = match self.analyzer.last_sample() {
            Some(s) => ([s.rpy[0], s.rpy[1]], s.foot_normal.map(|f| f / self.weight)),
            None => ([0.0; 2], [0.0; 4]),
        };
        let foot_force = std::array::from_fn(|l| self.feet[l].force);
        let obs = Observation { t: self.data.time(), yaw, forward_speed, events: &self.events, lf_touchdowns: self.analyzer.touchdowns(0), attitude, lateral_speed, load, foot_force };
        let cmd = *self.controller.tick(&obs, dt_ctrl);
        // The base's mean velocity over the last stride (exponential, time constant one stride;
        // the balance servo's target), kept whether or not the balance is on, so that it is the
        // walk's own when a walk takes it up.
        {
            let a = (dt_ctrl / cmd.stride_time.max(dt_ctrl)).min(1.0);
            let d = self.robot.base_dof;
            let v = &self.data.qvel()[d..d + 3];
            for k in 0..3 {
                self.mean_velocity[k] += a * (v[k] - self.mean_velocity[k]);
            }
        }
        // Stance forces: the balance's, else the weight feed-forward's (each stance leg's share of
        // the weight, (0, 0, w m g / n)), through the feet's Jacobians.
        let mut ff = [0.0f64; 12];
        if (cmd.balance > 0.0 || cmd.weight_feedforward > 0.0) && !split {
            // Taken up this tick (or under RK4): the kinematics refreshed instead.
            self.data.forward_kinematics();
        }
        if cmd.balance > 0.0 {
            self.balance_torques(&cmd, dt_ctrl, &mut ff);
        } else if cmd.weight_feedforward > 0.0 {
            let n = cmd.stance.iter().filter(|&&s| s).count();
            if n > 0 {
                let fz = cmd.weight_feedforward * self.weight / n as f64;
                self.stance_torques(cmd.stance, &[[0.0, 0.0, fz]; 4], &mut ff);
            }
        }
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
                let mut c = self.pd_limit[i].apply(cmd.joint(i));
                c.tau_ff = ff[i];
                let t = c.torque(q, qd, range);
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
        for k in 0..self.plan.substeps {
            if let Some(h) = hook.as_mut() {
                h(self.data.ctrl());
            }
            if k == 0 && split {
                self.data.step2();
            } else {
                self.data.step();
            }
            self.steps += 1;
        }
        // 4. Divergence, then observation.
        observe::check_divergence(&self.data, &self.robot, &self.warnings0, self.plan.robot.max_joint_speed)?;
        self.observe();
        Ok(())
    }

    /// The balance controller's joint torques ([`crate::control::stance`]) into `ff`: the trunk's
    /// wrench from what MuJoCo measured at the tick's start, shared over the feet that are in
    /// stance by the CPG's phase, τ = −Jᵀ f per foot. (Not the feet that touch: a stance foot
    /// still above the ground is pushed down to it, as the weight feed-forward does, and one
    /// early foot does not take the whole weight. Measured on the built-in trot: sharing over the
    /// touching feet fell within 2 s.)
    fn balance_torques(&mut self, cmd: &crate::control::JointTargets, h: f64, ff: &mut [f64; 12]) {
        let on = cmd.stance;
        if !on.iter().any(|&o| o) {
            return;
        }
        let d = self.robot.base_dof;
        let qvel = self.data.qvel();
        let state = stance::BodyState {
            velocity: [qvel[d], qvel[d + 1], qvel[d + 2]],
            rpy: rpy(observe::base_pose(&self.data, &self.robot).1),
            omega: observe::angular_velocity(&self.data, &self.robot),
        };
        self.ground = stance::Ground::fit(&self.ground_points).unwrap_or(self.ground);
        let gains = stance::BodyGains::of(cmd.stance_time, h, cmd.balance);
        let v_des = match cmd.body_velocity {
            Some(v) => self.ground.velocity(state.rpy[2], v),
            None => self.mean_velocity,
        };
        let wrench = gains.wrench(&self.body, &state, v_des, &self.ground);
        let com = self.data.subtree_com()[self.robot.base_body];
        let feet: [[f64; 3]; 4] = std::array::from_fn(|l| {
            let p = self.data.geom_xpos()[self.robot.foot_geom[l]];
            [p[0] - com[0], p[1] - com[1], p[2] - self.robot.foot_radius[l] - com[2]]
        });
        let forces = stance::distribute(&feet, on, self.foot_mu, wrench, &self.ground);
        self.stance_torques(on, &forces, ff);
    }

    /// The joint torques into `ff` that make each foot `on[l]` push on the ground with `forces[l]`
    /// (the ground's force on the foot, world frame, N), τ = −Jᵀ f with J the Jacobian of the
    /// foot's lowest point (MuJoCo's `mj_jac`; its vertical row is the foot centre's, so a vertical
    /// force acts the same at either).
    fn stance_torques(&mut self, on: [bool; 4], forces: &[[f64; 3]; 4], ff: &mut [f64; 12]) {
        let nv = self.jacp.len() / 3;
        for l in (0..4).filter(|&l| on[l]) {
            let g = self.robot.foot_geom[l];
            let mut point = self.data.geom_xpos()[g];
            point[2] -= self.robot.foot_radius[l];
            let body = self.data.model().geom_bodyid()[g];
            // SAFETY: `jacp` holds 3 × nv numbers; `point` and the model and data are valid.
            unsafe { mujoco_rs::mujoco_c::mj_jac(self.data.model().ffi(), self.data.ffi(), self.jacp.as_mut_ptr(), std::ptr::null_mut(), &point, body) };
            let f = forces[l];
            for j in 0..3 {
                let i = 3 * l + j;
                let a = self.robot.dof_adr[i];
                ff[i] = -self.robot.sign[i] * (self.jacp[a] * f[0] + self.jacp[nv + a] * f[1] + self.jacp[2 * nv + a] * f[2]);
            }
        }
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

    /// Apply a live event now, at the start of the next tick: a row of the drive's timeline at
    /// this time (the plan's, which the summary reports, and the controller's). Returns whether
    /// the run is to end. Errors when the plan is not a drive's (its command timeline has no
    /// gait column: [`crate::world::command::CommandTimeline::drive_start`]).
    pub fn apply_live(&mut self, ev: LiveEvent) -> Result<bool> {
        let t = self.data.time();
        let tl = self.plan.command.as_mut().filter(|tl| tl.drive.is_some()).ok_or_else(|| Error::runtime("internal: a live event for a run that is not a drive"))?;
        let mut c = tl.rows.last().map(|r| r.1).unwrap_or_default();
        let mut g = tl.drive.as_ref().and_then(|d| d.gaits.last().copied()).unwrap_or(self.plan.gait);
        let mut push = None;
        if ev == LiveEvent::End {
            if let Some(d) = &mut tl.drive {
                d.end_s = Some(t);
            }
            return Ok(true);
        }
        match ev {
            LiveEvent::Command(x) => {
                x.check().map_err(Error::input)?;
                c = x;
            }
            LiveEvent::Gait(x) => g = x,
            LiveEvent::Push { dv_mps, direction_deg, duration_s } => push = Some(crate::world::disturb::Push { t_s: t, dv_mps, direction_deg, duration_s }),
            LiveEvent::End => {}
        }
        let pushed = tl.push_row(t, c, g, push);
        self.controller.drive_row(t, c, g).map_err(Error::runtime)?;
        if let (true, Some(p)) = (pushed, push) {
            self.plan.pushes.push(p);
        }
        Ok(false)
    }

    /// Foot forces, body contact, posture and power, fed to the analyzer.
    fn observe(&mut self) {
        let (normal, body_contact) = observe::foot_contacts(self.data.model(), &self.data, &self.robot, &mut self.feet);
        for l in (0..4).filter(|&l| normal[l] > 0.0) {
            let p = self.data.geom_xpos()[self.robot.foot_geom[l]];
            self.ground_points[l] = [p[0], p[1], p[2] - self.robot.foot_radius[l]];
        }
        let (base_pos, quat) = observe::base_pose(&self.data, &self.robot);
        let (power, power_positive, tau_sq) = observe::joint_power(&self.data, &self.robot, &self.tau);
        let ground_z = self.plan.ground.height(base_pos[0], base_pos[1]);
        let hip_height = observe::height_of(base_pos, quat, self.hip_mean) - ground_z;
        let cpg_phase = self.controller.phases();
        let t = self.data.time();
        self.events = self.analyzer.push(Sample { t, foot_normal: normal, base_pos, rpy: rpy(quat), power, power_positive, tau_sq, body_contact, cpg_phase, hip_height, ground_z });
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
    pub fn run_with(&mut self, rec: &mut dyn Recorder, meta: &RunMeta, stop: &AtomicBool, hook: Option<StepHook<'_, '_>>) -> Result<(Summary, Ending)> {
        self.run_loop(rec, meta, stop, hook, None)
    }

    /// [`Sim::run`] with a live input asked at the start of every tick (a drive: the plan's
    /// command timeline is a drive's, [`crate::world::command::CommandTimeline::drive_start`]).
    pub fn run_live(&mut self, rec: &mut dyn Recorder, meta: &RunMeta, stop: &AtomicBool, live: &mut dyn LiveInput) -> Result<(Summary, Ending)> {
        self.run_loop(rec, meta, stop, None, Some(live))
    }

    fn run_loop(&mut self, rec: &mut dyn Recorder, meta: &RunMeta, stop: &AtomicBool, mut hook: Option<StepHook<'_, '_>>, mut live: Option<&mut dyn LiveInput>) -> Result<(Summary, Ending)> {
        let recording = rec.active();
        if recording {
            rec.begin(&Scene::from_model(self.data.model(), &self.robot), meta)?;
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
        // A drive's timeline replayed ends at its `end` row.
        let end_at = if live.is_none() { self.plan.command.as_ref().and_then(|c| c.drive.as_ref()).and_then(|d| d.end_s) } else { None };
        'ticks: for tick in 0..n_ticks {
            if result.is_err() {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                ending = Ending::Interrupted;
                break;
            }
            if let Some(live) = live.as_deref_mut() {
                while let Some(ev) = live.poll(self.data.time(), self.analyzer.yaw()) {
                    match self.apply_live(ev) {
                        Ok(false) => {}
                        Ok(true) => {
                            ending = Ending::Ended;
                            break 'ticks;
                        }
                        Err(e) => {
                            result = Err(e);
                            break 'ticks;
                        }
                    }
                }
            } else if end_at.is_some_and(|e| self.data.time() >= e) {
                ending = Ending::Ended;
                break;
            }
            if let Err(e) = self.tick_with(hook.as_deref_mut()) {
                result = Err(e);
                break;
            }
            if recording && self.data.time() + 1e-9 >= self.next_record {
                result = self.record(rec);
                self.next_record += period;
                if let Some(live) = live.as_deref_mut() {
                    if live.wants_summary() {
                        live.summary(&self.summary(wall.elapsed().as_secs_f64(), false));
                    }
                }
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
            ending = if matches!(ending, Ending::Interrupted | Ending::Ended) { ending } else { Ending::Fell };
        }
        let summary = self.summary(wall.elapsed().as_secs_f64(), ending == Ending::Interrupted);
        let json = serde_json::to_value(&summary).unwrap_or_default();
        let fin = if recording { rec.finish(&json) } else { Ok(()) };
        result?;
        fin?;
        Ok((summary, ending))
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

impl Prepared {
    /// Simulate this plan into `rec` (`&mut ()` records nothing); `stop` ends it early.
    pub fn simulate(&self, rec: &mut dyn Recorder, stop: &AtomicBool) -> Result<(Summary, Ending)> {
        simulate(self, rec, stop)
    }
}

/// Run a prepared plan into `rec`.
pub fn simulate(p: &Prepared, rec: &mut dyn Recorder, stop: &AtomicBool) -> Result<(Summary, Ending)> {
    let mut sim = Sim::new(&p.model, p.robot.clone(), p.plan.clone())?;
    sim.run(rec, &p.meta, stop)
}
