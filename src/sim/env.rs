//! A learning environment around one run: an agent modulates the designed CPG, leg by leg, every
//! control period, as in CPG-RL (Bellegarda & Ijspeert, "CPG-RL: Learning Central Pattern
//! Generators for Quadruped Locomotion", RA-L 2022). The Gymnasium classes of the Python package
//! (`quadcpg.CpgEnv`, `quadcpg.CpgVecEnv`) are thin shells over [`Env`] and [`VecEnv`].
//!
//! **Action** (`ACTION_DIM` = 8 numbers in [−1, 1], clipped): for each leg (LF, RF, LH, RH),
//! first the four amplitudes, then the four frequencies:
//! - `a_i` drives oscillator i's amplitude to s_i = `1 + amplitude_range · a_i` times its designed
//!   value r₀ᵢ (its growth rate becomes μ + r₀ᵢ²(s_i² − 1): for one s on every leg the locked
//!   state scaled by s exactly, see [`Modulation`]); the leg's stroke follows the oscillator's
//!   amplitude, up to s_i × the gait's step length;
//! - `f_i` moves oscillator i's natural frequency by `frequency_range · f_i` × the gait's locked
//!   rhythm Ω (rad/s).
//!
//! The coupling is the designed one, so the phase locking of the gait acts all along; the zero
//! action is the designed network exactly (the trajectory of a plain run, bit for bit).
//!
//! **Observation** (`OBS_DIM` numbers, names in [`OBS_NAMES`]): gravity in the base frame (3),
//! the base's velocity in its heading frame (forward, left, up; 3) and angular velocity in the
//! base frame (3), the twelve joint angles and rates in the controller's convention (24), the
//! four feet's contact (0/1, the gait analyzer's touchdown/liftoff state with hysteresis), each
//! oscillator's amplitude over its designed value (4) and phase as cos, sin (8), and the
//! commanded forward speed (1).
//!
//! **Reward** per step: `exp(−((v − v_cmd)/speed_tolerance)²) − energy_weight · P̄ / (m g
//! max(v_cmd, 0.1 m/s))`, with v the mean forward speed over the step (heading frame), P̄ the
//! mean mechanical power Σ|τ·q̇| over the step and m g the robot's weight: speed tracking in
//! (0, 1] minus the energy weight × the step's cost of transport at the commanded speed.
//!
//! **Termination** on a fall (the analyzer's fall rule: body contact, or the base below its
//! fraction of the standing height) or diverged physics (said in [`StepInfo::physics_error`]);
//! **truncation** when the episode's duration (the run's `duration`) is reached.

use mujoco_rs::prelude::MjModel;
use std::sync::Arc;

use rayon::prelude::*;

use crate::control::Modulation;
use crate::error::{Error, Result};
use crate::sim::observe;
use crate::sim::workers::Worker;
use crate::plan::Prepared;
use crate::sim::Sim;
use crate::spec::RunSpec;

/// Numbers in an action.
pub const ACTION_DIM: usize = 8;
/// Numbers in an observation.
pub const OBS_DIM: usize = 50;

/// How far an observed joint angle may pass its joint's range, rad, in
/// [`Env::observation_bounds`]: MuJoCo's joint limits are soft constraints (a joint driven into
/// its limit penetrates it by an amount set by the constraint's stiffness and the torque). A
/// test drives random actions through whole episodes and checks every observation against the
/// bounds.
pub const JOINT_LIMIT_MARGIN: f64 = 0.2;

/// The observation's entries, in order.
pub const OBS_NAMES: [&str; OBS_DIM] = [
    "gravity_x", "gravity_y", "gravity_z",
    "vel_forward", "vel_left", "vel_up",
    "ang_vel_x", "ang_vel_y", "ang_vel_z",
    "q_LF_abd", "q_LF_hip", "q_LF_knee", "q_RF_abd", "q_RF_hip", "q_RF_knee",
    "q_LH_abd", "q_LH_hip", "q_LH_knee", "q_RH_abd", "q_RH_hip", "q_RH_knee",
    "qd_LF_abd", "qd_LF_hip", "qd_LF_knee", "qd_RF_abd", "qd_RF_hip", "qd_RF_knee",
    "qd_LH_abd", "qd_LH_hip", "qd_LH_knee", "qd_RH_abd", "qd_RH_hip", "qd_RH_knee",
    "contact_LF", "contact_RF", "contact_LH", "contact_RH",
    "amp_LF", "amp_RF", "amp_LH", "amp_RH",
    "cos_phase_LF", "sin_phase_LF", "cos_phase_RF", "sin_phase_RF",
    "cos_phase_LH", "sin_phase_LH", "cos_phase_RH", "sin_phase_RH",
    "cmd_forward_speed",
];

/// The environment's own settings (the run's are in its [`RunSpec`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvConfig {
    /// Control period: one action holds this long, s (rounded to whole control ticks).
    pub control_dt: f64,
    /// Commanded forward speed, m/s.
    pub target_speed_mps: f64,
    /// Width of the speed-tracking term, m/s.
    pub speed_tolerance_mps: f64,
    /// Weight of the cost-of-transport term.
    pub energy_weight: f64,
    /// Largest relative change of an oscillator's amplitude (action ±1).
    pub amplitude_range: f64,
    /// Largest change of an oscillator's frequency, as a fraction of the locked rhythm.
    pub frequency_range: f64,
    /// Record every episode as an MCAP file in this folder (`episode-NNNNN-seed-S.mcap`, at the
    /// run's recording rate, 50 Hz by default; `quadcpg replay FILE --rrd` turns one into a
    /// Rerun recording). Each file is finalized when its episode ends, at the next reset, or
    /// when the environment is dropped.
    pub record_dir: Option<std::path::PathBuf>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig { control_dt: 0.02, target_speed_mps: 0.5, speed_tolerance_mps: 0.25, energy_weight: 0.1, amplitude_range: 0.5, frequency_range: 0.3, record_dir: None }
    }
}

impl EnvConfig {
    fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(Error::input(format!("{name} must be a positive number, got {v}"))) };
        pos("control_dt", self.control_dt)?;
        pos("speed_tolerance", self.speed_tolerance_mps)?;
        if !self.target_speed_mps.is_finite() {
            return Err(Error::input(format!("target_speed must be a finite number, got {}", self.target_speed_mps)));
        }
        if !(self.energy_weight.is_finite() && self.energy_weight >= 0.0) {
            return Err(Error::input(format!("energy_weight must be ≥ 0, got {}", self.energy_weight)));
        }
        if !(self.amplitude_range.is_finite() && (0.0..1.0).contains(&self.amplitude_range)) {
            return Err(Error::input(format!("amplitude_range must be in [0, 1), got {}", self.amplitude_range)));
        }
        if !(self.frequency_range.is_finite() && (0.0..1.0).contains(&self.frequency_range)) {
            return Err(Error::input(format!("frequency_range must be in [0, 1), got {}", self.frequency_range)));
        }
        Ok(())
    }
}

/// What a step measured besides the observation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// Sim time at the step's end, s.
    pub t: f64,
    /// Mean forward speed over the step (heading frame), m/s.
    pub forward_speed_mps: f64,
    /// Mean mechanical power Σ|τ·q̇| over the step, W.
    pub power_w: f64,
    /// The step's cost of transport at the commanded speed (the energy term before its weight).
    pub cost_of_transport: f64,
    /// The analyzer's fall rule fired.
    pub fell: bool,
    /// Physics diverged (MuJoCo warning, NaN, runaway joint speed): the message. The episode is
    /// terminated and the observation is the last finite one.
    pub physics_error: Option<String>,
}

/// The result of one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Step {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

/// One environment: a prepared run, simulated one control period at a time.
pub struct Env {
    /// The episode's recording (with `record_dir`): its path and the sink, and when the next
    /// frame is due, s. (In a `Mutex` only so that the environment is `Sync`, as Python classes
    /// must be; it is only ever reached through `&mut self`, with `get_mut`, which does not lock.)
    rec: Option<(std::path::PathBuf, std::sync::Mutex<Box<dyn crate::record::Recorder + Send>>)>,
    next_record: f64,
    /// Episodes started.
    episodes: u64,
    /// Recordings finished, and the first error finishing one (reported at the next reset).
    recorded: Vec<std::path::PathBuf>,
    record_error: Option<Error>,
    sim: Option<Sim<Arc<MjModel>>>,
    prepared: Arc<Prepared>,
    cfg: EnvConfig,
    ticks_per_step: u32,
    /// Steps per episode (the run's duration over the control period).
    max_steps: u64,
    step_count: u64,
    /// Seeds for resets without one (seeded by the first explicit seed, or the run's).
    seeds: crate::cpg::SplitMix64,
    done: bool,
    last_obs: [f64; OBS_DIM],
}

impl Env {
    /// An environment for the run `spec` (gait, robot, terrain, config, duration = episode
    /// length; its seed seeds the resets without one). Call [`Env::reset`] before stepping.
    pub fn new(spec: &RunSpec, cfg: EnvConfig) -> Result<Env> {
        cfg.validate()?;
        if spec.auto_gait || spec.omega1_ramp.is_some() || !spec.transitions.is_empty() || spec.speed.is_some() || spec.speed_ramp.is_some() {
            return Err(Error::input("the environment runs one gait at its designed ω₁: schedules, --speed, --speed-ramp and --auto-gait do not apply"));
        }
        let prepared = Arc::new(crate::prepare(spec)?);
        Self::with_prepared(prepared, cfg)
    }

    /// An environment over an already prepared run (shared by the copies of a [`VecEnv`]).
    pub fn with_prepared(prepared: Arc<Prepared>, cfg: EnvConfig) -> Result<Env> {
        cfg.validate()?;
        let plan = &prepared.plan;
        let dt_ctrl = plan.timestep * plan.substeps as f64;
        let ticks_per_step = (cfg.control_dt / dt_ctrl).round().max(1.0) as u32;
        let max_steps = ((plan.duration / (dt_ctrl * ticks_per_step as f64)).round() as u64).max(1);
        let seeds = crate::cpg::SplitMix64::new(plan.seed);
        if let Some(d) = &cfg.record_dir {
            std::fs::create_dir_all(d).map_err(|e| Error::io("record_dir: cannot create the folder", d, e))?;
        }
        Ok(Env {
            rec: None,
            next_record: 0.0,
            episodes: 0,
            recorded: Vec::new(),
            record_error: None,
            sim: None,
            prepared,
            cfg,
            ticks_per_step,
            max_steps,
            step_count: 0,
            seeds,
            done: true,
            last_obs: [0.0; OBS_DIM],
        })
    }

    /// The settings.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The prepared run (robot, plan).
    pub fn prepared(&self) -> &Arc<Prepared> {
        &self.prepared
    }

    /// Control ticks per step, and the control period they make, s.
    pub fn control_period(&self) -> (u32, f64) {
        let p = &self.prepared.plan;
        (self.ticks_per_step, self.ticks_per_step as f64 * p.timestep * p.substeps as f64)
    }

    /// Steps per episode.
    pub fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// The simulation of the episode in progress (`None` before the first reset).
    pub fn sim(&self) -> Option<&Sim<Arc<MjModel>>> {
        self.sim.as_ref()
    }

    /// Start an episode: the run from its standing pose, its CPG perturbed by `seed` (by the next
    /// seed of the environment's own sequence when `None`). Returns the first observation.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<[f64; OBS_DIM]> {
        self.close_recording();
        if let Some(e) = self.record_error.take() {
            return Err(e);
        }
        let seed = match seed {
            Some(s) => {
                self.seeds = crate::cpg::SplitMix64::new(s);
                s
            }
            None => self.seeds.next_u64(),
        };
        self.sim = None;
        let mut plan = self.prepared.plan.clone();
        plan.seed = seed;
        let mut sim = Sim::shared(Arc::clone(&self.prepared.model), self.prepared.robot.clone(), plan)?;
        sim.controller.set_modulation(Some(Modulation::NONE));
        self.sim = Some(sim);
        self.step_count = 0;
        self.done = false;
        self.episodes += 1;
        if let Some(dir) = &self.cfg.record_dir {
            let path = dir.join(format!("episode-{:05}-seed-{seed}.mcap", self.episodes));
            let sink = crate::record::mcap::McapSink { mcap: Some(path.clone()) };
            let mut rec = sink.recorder_send(true)?;
            let sim = self.sim.as_mut().expect("just set");
            rec.begin(&crate::record::Scene::from_model(sim.model(), &sim.robot), &self.prepared.meta)?;
            sim.record(rec.as_mut())?;
            self.next_record = 1.0 / self.prepared.plan.record_rate_hz;
            self.rec = Some((path, std::sync::Mutex::new(rec)));
        }
        self.last_obs = self.observe();
        Ok(self.last_obs)
    }

    /// Finish the episode's recording, if any, with the summary of the episode so far.
    fn close_recording(&mut self) {
        let Some((path, rec)) = self.rec.take() else { return };
        let mut rec = rec.into_inner().unwrap_or_else(|e| e.into_inner());
        let json = self.sim.as_ref().map(|s| serde_json::to_value(s.summary(0.0, false)).unwrap_or_default()).unwrap_or_default();
        match rec.finish(&json) {
            Ok(()) => self.recorded.push(path),
            Err(e) => {
                self.record_error.get_or_insert(e);
            }
        }
    }

    /// Finish the recording of the episode in progress now (the episode can go on unrecorded).
    pub fn close(&mut self) {
        self.close_recording();
    }

    /// The recordings finished so far (with `record_dir`), in order.
    pub fn recordings(&self) -> &[std::path::PathBuf] {
        &self.recorded
    }

    /// The recording of the episode in progress, if any.
    pub fn recording(&self) -> Option<&std::path::Path> {
        self.rec.as_ref().map(|r| r.0.as_path())
    }

    /// The modulation an action asks for (clipped to [−1, 1]; NaN counts as 0).
    pub fn modulation_of(&self, action: &[f64; ACTION_DIM]) -> Modulation {
        let a = action.map(|x| if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) });
        let rhythm = self.prepared.plan.preset.rhythm;
        Modulation {
            amplitude: std::array::from_fn(|l| 1.0 + self.cfg.amplitude_range * a[l]),
            d_omega: std::array::from_fn(|l| self.cfg.frequency_range * rhythm * a[4 + l]),
        }
    }

    /// Hold `action` for one control period. Errors if the episode is over (or never started):
    /// call [`Env::reset`].
    pub fn step(&mut self, action: &[f64; ACTION_DIM]) -> Result<([f64; OBS_DIM], Step)> {
        if self.done {
            return Err(Error::input("step() on an environment whose episode is over (or never started): call reset() first"));
        }
        let m = self.modulation_of(action);
        let ticks = self.ticks_per_step;
        let sim = self.sim.as_mut().expect("a started episode has a Sim");
        sim.controller.set_modulation(Some(m));
        let (mut speed, mut power) = (0.0, 0.0);
        let mut physics_error = None;
        let mut n = 0;
        for _ in 0..ticks {
            if let Err(e) = sim.tick() {
                physics_error = Some(e.to_string());
                break;
            }
            n += 1;
            if let Some((_, rec)) = self.rec.as_mut() {
                if sim.time() + 1e-9 >= self.next_record {
                    let rec = rec.get_mut().unwrap_or_else(|e| e.into_inner());
                    if let Err(e) = sim.record(rec.as_mut()) {
                        self.record_error.get_or_insert(e);
                    }
                    self.next_record += 1.0 / self.prepared.plan.record_rate_hz;
                }
            }
            let yaw = sim.analyzer.yaw();
            speed += observe::planar_velocity(&sim.data, &sim.robot, yaw).0;
            power += sim.analyzer.last_sample().map_or(0.0, |s| s.power);
            if sim.analyzer.fell() {
                break;
            }
        }
        let fell = sim.analyzer.fell();
        let t = sim.time();
        let weight = sim.robot.mass * crate::sim::analysis::G;
        let k = n.max(1) as f64;
        let (speed, power) = (speed / k, power / k);
        let cot = power / (weight * self.cfg.target_speed_mps.max(0.1));
        let e = (speed - self.cfg.target_speed_mps) / self.cfg.speed_tolerance_mps;
        let reward = (-e * e).exp() - self.cfg.energy_weight * cot;
        self.step_count += 1;
        let terminated = fell || physics_error.is_some();
        let truncated = !terminated && self.step_count >= self.max_steps;
        self.done = terminated || truncated;
        if physics_error.is_none() {
            self.last_obs = self.observe();
        }
        if self.done {
            self.close_recording();
        }
        let info = StepInfo { t, forward_speed_mps: speed, power_w: power, cost_of_transport: cot, fell, physics_error };
        // A diverged step earns nothing (its measurements are not to be trusted).
        let reward = if info.physics_error.is_some() { 0.0 } else { reward };
        Ok((self.last_obs, Step { reward, terminated, truncated, info }))
    }

    /// Bounds of each observation entry (low, high): gravity's direction and the phases' cos
    /// and sin in [−1, 1], contacts in [0, 1], amplitude ratios ≥ 0, the commanded speed v
    /// within ±|v|, and the joint angles of joints with limits within their range (in the
    /// controller's convention) widened by [`JOINT_LIMIT_MARGIN`]. Velocities, rates, angles
    /// of unlimited joints and the amplitude ratios' tops are unbounded (±∞): nothing in the
    /// physics bounds them.
    pub fn observation_bounds(&self) -> ([f64; OBS_DIM], [f64; OBS_DIM]) {
        let (mut lo, mut hi) = ([f64::NEG_INFINITY; OBS_DIM], [f64::INFINITY; OBS_DIM]);
        let mut set = |i: usize, a: f64, b: f64| {
            lo[i] = a;
            hi[i] = b;
        };
        for i in 0..3 {
            set(i, -1.0, 1.0);
        }
        let robot = &self.prepared.robot;
        for i in 0..12 {
            let [a, b] = robot.joint_range[i];
            if a.is_finite() && b.is_finite() {
                let (a, b) = (robot.sign[i] * (a - robot.offset[i]), robot.sign[i] * (b - robot.offset[i]));
                set(9 + i, a.min(b) - JOINT_LIMIT_MARGIN, a.max(b) + JOINT_LIMIT_MARGIN);
            }
        }
        for l in 0..4 {
            set(33 + l, 0.0, 1.0);
            set(37 + l, 0.0, f64::INFINITY);
        }
        for i in 41..49 {
            set(i, -1.0, 1.0);
        }
        // The commanded speed is a constant; a box whose low equals its high makes Gymnasium
        // warn, so it is bounded by ±|v| (or ±1 at 0), which holds it.
        let v = self.cfg.target_speed_mps.abs();
        let v = if v > 0.0 { v } else { 1.0 };
        set(49, -v, v);
        (lo, hi)
    }

    /// The observation of the current state (see the module's documentation).
    pub fn observe(&self) -> [f64; OBS_DIM] {
        let mut o = [0.0; OBS_DIM];
        let Some(sim) = self.sim.as_ref() else { return o };
        let robot = &sim.robot;
        let d = robot.base_dof;
        let qvel = sim.data.qvel();
        let qpos = sim.data.qpos();
        // Gravity's direction (0, 0, −1) in the base frame: −(third row of R), from the base's
        // quaternion in qpos (the state after the step; MuJoCo's xmat is the step's start's
        // until kinematics run again).
        let q = &qpos[robot.base_qpos + 3..robot.base_qpos + 7];
        let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
        o[0] = -2.0 * (x * z - w * y);
        o[1] = -2.0 * (y * z + w * x);
        o[2] = -(1.0 - 2.0 * (x * x + y * y));
        let (vf, vl) = observe::planar_velocity(&sim.data, robot, sim.analyzer.yaw());
        o[3] = vf;
        o[4] = vl;
        o[5] = qvel[d + 2];
        o[6..9].copy_from_slice(&qvel[d + 3..d + 6]);
        for i in 0..12 {
            let sg = robot.sign[i];
            o[9 + i] = sg * (qpos[robot.qpos_adr[i]] - robot.offset[i]);
            o[21 + i] = sg * qvel[robot.dof_adr[i]];
        }
        for l in 0..4 {
            o[33 + l] = sim.analyzer.in_stance(l) as u8 as f64;
        }
        let net = sim.controller.network();
        let amps = net.amplitudes();
        let phases = net.phases();
        let locked = sim.controller.blend().amplitudes;
        for l in 0..4 {
            o[37 + l] = amps[l] / locked[l];
            let (s, c) = phases[l].sin_cos();
            o[41 + 2 * l] = c;
            o[42 + 2 * l] = s;
        }
        o[49] = self.cfg.target_speed_mps;
        o
    }

    /// The episode is over (terminated or truncated), or never started.
    pub fn done(&self) -> bool {
        self.done
    }
}

impl Drop for Env {
    /// A recording in progress is finished (nothing recorded is lost).
    fn drop(&mut self) {
        self.close_recording();
    }
}

/// `n` copies of one environment (one model, prepared once), stepped in parallel. Episodes that
/// end are reset on the next step (Gymnasium's "next step" autoreset): that step returns the new
/// episode's first observation, reward 0, and neither terminated nor truncated.
pub struct VecEnv {
    /// Boxed: a step moves groups of copies to the workers and back, a pointer each.
    envs: Vec<Box<Env>>,
    needs_reset: Vec<bool>,
    /// One worker per group of copies but the first, which the calling thread steps itself
    /// (see [`crate::sim::workers`]): as many groups as the machine has cores, at most `n`.
    workers: Vec<Worker<Group>>,
    /// A worker's step panicked and its copies are gone: every later step is refused.
    broken: bool,
}

/// A group of copies on its way to a worker and back: the copies, their reset flags, their
/// actions, and their results.
type Group = (Vec<Box<Env>>, Vec<bool>, Vec<f64>, Vec<Result<([f64; OBS_DIM], Step)>>);

/// Step (or, where flagged, reset) each copy of a group with its row of actions.
fn step_group((mut envs, mut resets, actions, mut out): Group) -> Group {
    out.clear();
    for ((env, reset), a) in envs.iter_mut().zip(resets.iter_mut()).zip(actions.chunks(ACTION_DIM)) {
        out.push(if *reset {
            *reset = false;
            env.reset(None).map(|o| (o, Step::default()))
        } else {
            let a: [f64; ACTION_DIM] = a.try_into().expect("chunks of ACTION_DIM");
            env.step(&a).map(|(o, s)| {
                *reset = s.terminated || s.truncated;
                (o, s)
            })
        });
    }
    (envs, resets, actions, out)
}

/// The results of one step of every copy.
#[derive(Clone, Debug, Default)]
pub struct VecStep {
    /// `n × OBS_DIM`, row by row.
    pub obs: Vec<f64>,
    pub reward: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub forward_speed_mps: Vec<f64>,
    /// Each copy's step information, as [`Env::step`] gives it (a copy that was reset this step:
    /// the default, t = 0).
    pub info: Vec<StepInfo>,
}

impl VecEnv {
    pub fn new(spec: &RunSpec, cfg: EnvConfig, n: usize) -> Result<VecEnv> {
        if n == 0 {
            return Err(Error::input("num_envs must be at least 1"));
        }
        // With `record_dir`, copy i records into its own folder `copy-II`.
        let cfg_of = |i: usize| EnvConfig { record_dir: cfg.record_dir.as_ref().map(|d| d.join(format!("copy-{i:02}"))), ..cfg.clone() };
        let first = Env::new(spec, cfg_of(0))?;
        let prepared = first.prepared.clone();
        let mut envs = vec![Box::new(first)];
        for i in 1..n {
            envs.push(Box::new(Env::with_prepared(prepared.clone(), cfg_of(i))?));
        }
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        let workers = (1..cores.min(n))
            .map(|g| Worker::new(format!("quadcpg-vecenv-{g}")).map_err(|e| Error::runtime(format!("cannot start a worker thread: {e}"))))
            .collect::<Result<Vec<_>>>()?;
        Ok(VecEnv { needs_reset: vec![true; n], envs, workers, broken: false })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[Box<Env>] {
        &self.envs
    }

    /// Finish every copy's recording (see [`Env::close`]).
    pub fn close(&mut self) {
        self.envs.iter_mut().for_each(|e| e.close());
    }

    /// Reset every copy; copy i gets `seed + i` (its own sequence when `None`).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        let obs: Result<Vec<[f64; OBS_DIM]>> = self.envs.par_iter_mut().enumerate().map(|(i, e)| e.reset(seed.map(|s| s.wrapping_add(i as u64)))).collect();
        self.needs_reset.iter_mut().for_each(|r| *r = false);
        Ok(obs?.concat())
    }

    /// Reset now the copies whose episodes ended (each from its own seed sequence, as the next
    /// step would): their indices and first observations (`k × OBS_DIM`). For same-step
    /// autoreset on top of this type's next-step one (stable-baselines3's `VecEnv`).
    pub fn reset_done(&mut self) -> Result<(Vec<usize>, Vec<f64>)> {
        let (mut idx, mut obs) = (Vec::new(), Vec::new());
        for (i, (env, reset)) in self.envs.iter_mut().zip(self.needs_reset.iter_mut()).enumerate() {
            if *reset {
                obs.extend_from_slice(&env.reset(None)?);
                *reset = false;
                idx.push(i);
            }
        }
        Ok((idx, obs))
    }

    /// Step every copy with its row of `actions` (`n × ACTION_DIM`).
    pub fn step(&mut self, actions: &[f64]) -> Result<VecStep> {
        let n = self.envs.len();
        if actions.len() != n * ACTION_DIM {
            return Err(Error::input(format!("actions: expected {n} × {ACTION_DIM} = {} numbers, got {}", n * ACTION_DIM, actions.len())));
        }
        if self.broken {
            return Err(Error::runtime("this vector environment lost copies to a panic in an earlier step; make a new one"));
        }
        // Groups 1.. go to the workers (split off the end), group 0 is stepped here meanwhile;
        // then every group comes back and the copies are joined again in order.
        let size = n.div_ceil(self.workers.len() + 1);
        let (mut envs, mut resets) = (std::mem::take(&mut self.envs), std::mem::take(&mut self.needs_reset));
        let mut started = Vec::new();
        for g in (1..=self.workers.len()).rev() {
            let start = g * size;
            if start >= n {
                continue;
            }
            let (e, r) = (envs.split_off(start), resets.split_off(start));
            let a = actions[start * ACTION_DIM..(start + e.len()) * ACTION_DIM].to_vec();
            self.workers[g - 1].start((e, r, a, Vec::new()), step_group);
            started.push(g);
        }
        let k = envs.len();
        let (e0, r0, _, mut results) = step_group((envs, resets, actions[..k * ACTION_DIM].to_vec(), Vec::with_capacity(n)));
        let (mut envs, mut resets) = (e0, r0);
        let mut lost = false;
        for &g in started.iter().rev() {
            match self.workers[g - 1].wait() {
                Ok((e, r, _, out)) => {
                    envs.extend(e);
                    resets.extend(r);
                    results.extend(out);
                }
                Err(_) => lost = true,
            }
        }
        self.envs = envs;
        self.needs_reset = resets;
        if lost {
            self.broken = true;
            return Err(Error::runtime("internal: a copy's step panicked on a worker thread"));
        }
        let mut out = VecStep { obs: Vec::with_capacity(n * OBS_DIM), ..Default::default() };
        for r in results {
            let (o, s) = r?;
            out.obs.extend_from_slice(&o);
            out.reward.push(s.reward);
            out.terminated.push(s.terminated);
            out.truncated.push(s.truncated);
            out.forward_speed_mps.push(s.info.forward_speed_mps);
            out.info.push(s.info);
        }
        Ok(out)
    }
}
