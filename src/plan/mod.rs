//! From a [`RunSpec`] to one validated, runnable plan: the spec passes the gate
//! ([`RunSpec::check`]: every field and combination checked, errors naming the field), the
//! config and the gait's preset are merged under it, the CPG is designed and the model loaded
//! and bound ([`robot`]), the rhythm's schedule built ([`rhythm`], [`auto_gait`]). Nothing is simulated here; [`simulate`] runs a
//! [`Prepared`] plan. Used by every experiment (`trial`, `sweep`, `tune`, `bench`) and the CLI.

use mujoco_rs::prelude::MjModel;
use serde::Serialize;

use crate::control::schedule::{omega1_band, Schedule, SpeedControl, SPEED_START_HOLD_S};
use crate::cpg;
use crate::cpg::Design;
use crate::error::{Error, Result};
use crate::gait::{Gait, GaitPreset};
use crate::record::RunMeta;
use crate::robot::{Robot, RobotDesc};
use crate::spec::gate::{Checked, Drive, SpeedTarget};
use crate::spec::RunSpec;

mod auto_gait;
mod rhythm;
mod robot;

pub use auto_gait::read_gait_map;
pub use rhythm::{drive_gaits, max_rhythm, MIN_TICKS_PER_STRIDE};

/// A validated plan with its loaded model and bound robot; one model can serve many runs.
pub struct Prepared {
    /// The compiled model, shared by every run of the plan (threads, environments).
    pub model: std::sync::Arc<MjModel>,
    pub robot: Robot,
    pub plan: RunPlan,
    pub meta: RunMeta,
    /// What preparing changed or noticed that the user should hear (one line each): a floor
    /// added, actuators converted.
    pub notes: Vec<String>,
}

impl Prepared {
    /// The same plan at another ω₁ (rad/s): the design shifted exactly (Ω − ω₁ is a constant of
    /// the design), everything else unchanged. Errors if Ω would not be positive.
    pub fn plan_with_omega1(&self, omega1: f64) -> Result<RunPlan> {
        let mut plan = self.plan.clone();
        plan.design = plan.design.with_omega1(omega1)?;
        // The same bound as the gate's: at least 10 control ticks a stride.
        rhythm::check_rhythm("omega1", plan.design.locked_frequency, plan.timestep * plan.substeps as f64)?;
        if let Some(s) = &plan.preset_schedule {
            // A gait whose leg mapping follows ω₁ (the trot's speed anchors).
            plan.preset = s.at(omega1);
            plan.preset.validate()?;
        }
        plan.preset.rhythm = plan.design.locked_frequency;
        Ok(plan)
    }
}

/// Everything a run needs, validated.
#[derive(Clone, Debug, Serialize)]
pub struct RunPlan {
    pub gait: Gait,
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
    pub preset_schedule: Option<crate::control::schedule::PresetSchedule>,
    /// Velocity commands (`--cmd`, `--cmd-schedule`); `None`: straight ahead, heading held.
    pub command: Option<crate::world::command::CommandTimeline>,
    /// The ground (`--terrain`), built once with the model: its height function feeds the hip
    /// height and the fall rule (serialized as its terrain).
    #[serde(rename = "terrain", serialize_with = "terrain_of")]
    pub ground: std::sync::Arc<crate::world::terrain::Ground>,
    /// Pushes on the base (`--push`), in time order.
    pub pushes: Vec<crate::world::disturb::Push>,
    /// The joints' motor constants (`[motor]`), for the copper losses.
    pub motor: Option<Motor>,
    /// `--payload` and `--friction`, as applied to the model (for the summary).
    pub payload_kg: Option<f64>,
    pub friction: Option<f64>,
    /// What the plan asks that it cannot do (a speed beyond the energy map's fastest gait):
    /// the summary repeats them in `request_warnings`.
    pub warnings: Vec<String>,
}

/// The joints' motors: torque constant at the joint (N·m/A, gear included) and winding
/// resistance (Ω).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Motor {
    pub torque_constant: f64,
    pub resistance: f64,
}

/// The `[motor]` section, both values or neither, each > 0.
fn motor_of(cfg: &crate::spec::config::ConfigFile) -> Result<Option<Motor>> {
    match (cfg.motor.torque_constant, cfg.motor.resistance) {
        (None, None) => Ok(None),
        (Some(k), Some(r)) => Ok(Some(Motor { torque_constant: crate::error::positive("motor.torque_constant", k)?, resistance: crate::error::positive("motor.resistance", r)? })),
        (Some(_), None) => Err(Error::field("motor.resistance", "is needed with motor.torque_constant (the copper losses need both)")),
        (None, Some(_)) => Err(Error::field("motor.torque_constant", "is needed with motor.resistance (the copper losses need both)")),
    }
}

/// Elastic legs (`[springs]`): each hip (thigh pitch) and knee joint gets MuJoCo's joint
/// stiffness, with its spring at rest (`qpos_spring`) at the joint's angle in the stance pose the
/// run starts in (the controller's first targets): τ = −k (q − q_stance) from the physics, beside
/// the motors' PD.
fn set_springs(model: &mut MjModel, robot: &Robot, plan: &RunPlan, cfg: &crate::spec::config::ConfigFile) -> Result<()> {
    let k = |name: &str, v: Option<f64>| -> Result<f64> {
        match v {
            None => Ok(0.0),
            Some(x) if x.is_finite() && (0.0..=1e4).contains(&x) => Ok(x),
            Some(x) => Err(Error::field(name, format!("must be in [0, 1e4] N·m/rad, got {x}"))),
        }
    };
    let (hip, knee) = (k("springs.hip", cfg.springs.hip)?, k("springs.knee", cfg.springs.knee)?);
    if hip == 0.0 && knee == 0.0 {
        return Ok(());
    }
    let geometry = robot.leg_geometry(plan.robot.contact_on_n);
    let mut controller = crate::control::Controller::new(plan, geometry, 0.0);
    let first = controller.initial_targets(0.0).q_des;
    for l in 0..4 {
        for (j, stiffness) in [(1, hip), (2, knee)] {
            let i = 3 * l + j;
            model.jnt_stiffness_mut()[robot.joint_id[i]] = stiffness;
            model.qpos_spring_mut()[robot.qpos_adr[i]] = robot.sign[i] * first[i] + robot.offset[i];
        }
    }
    Ok(())
}

fn terrain_of<S: serde::Serializer>(g: &std::sync::Arc<crate::world::terrain::Ground>, s: S) -> std::result::Result<S::Ok, S::Error> {
    g.terrain.serialize(s)
}

/// Pass the spec through the gate, merge it with its config and the presets, load and bind the
/// model. No simulation yet.
pub fn prepare(spec: &RunSpec) -> Result<Prepared> {
    spec.check().and_then(|c| prepare_checked(&c)).map_err(|e| match &spec.config {
        Some(path) => crate::spec::config::locate_in(e, path),
        None => e,
    })
}

/// [`prepare`] for a spec that passed the gate.
pub fn prepare_checked(c: &Checked) -> Result<Prepared> {
    if let Drive::AutoGait { by, map, hysteresis } = &c.drive {
        return auto_gait::prepare_auto_gait(c, by, map, *hysteresis);
    }
    let cfg = &c.cfg;
    let gait = c.gait;
    let (duration, substeps, seed, rate, initial_amplitude) = (c.duration, c.substeps, c.seed, c.rate_hz, c.initial_amplitude);
    let robot::LoadedRobot { mut model, robot, timestep, mut notes, ground } = robot::load_robot(c)?;
    let desc = robot::describe(c, &model, &robot)?;

    let mut preset = desc.preset(gait);
    preset.apply(&cfg.gait);
    preset.apply_feedback(&cfg.feedback);
    preset.validate()?;
    // The model's own timestep, unless the gait's gains are past what an explicit PD holds at
    // it and nobody chose the timestep: then a fraction of it that holds them.
    // The rhythm's bound (ticks per stride) stays the one of the timestep the user sees (the
    // model's or the one given): the gate's rule, whatever the gains then need.
    let rhythm_period = timestep * substeps as f64;
    let divided = if c.timestep.is_none() { robot::pd_timestep(&robot, &preset, timestep, substeps) } else { None };
    let timestep = match divided {
        Some((h, note)) => {
            model.opt_mut().timestep = h;
            notes.push(note);
            h
        }
        _ => timestep,
    };
    let control_period = timestep * substeps as f64;
    notes.extend(robot::pd_limit_note(&robot, &preset, control_period));
    // The hip stands at most a straight leg above the foot.
    if preset.body_height >= desc.leg_length_m {
        return Err(Error::field(
            "gait.body_height",
            format!("must be below the leg's reach ({:.4} m, thigh + shank), got {} m: {}", desc.leg_length_m, preset.body_height, desc.name),
        ));
    }
    let mut preset_schedule = rhythm::preset_schedule(&desc, gait, cfg)?;
    // Terrain with steps or relief (stairs, rough ground): the swing clears twice its height
    // unless the config sets the step height.
    let relief = c.terrain.relief_m();
    if relief > 0.0 && cfg.gait.step_height.is_none() {
        preset.step_height = preset.step_height.max(2.0 * relief);
        if let Some(s) = &mut preset_schedule {
            for p in s.presets_mut() {
                p.step_height = p.step_height.max(2.0 * relief);
            }
        }
    }
    let mut dspec = rhythm::design_spec(gait, cfg)?;
    // Under --speed, a gait whose leg mapping follows ω₁ starts where its nominal speed (stance
    // stroke / stance time) is the one asked for; speed control then trims ω₁. Starting at the
    // preset's ω₁ instead, the integrator sweeps ω₁ through the anchors in a few seconds, and
    // the feet can be left in another pattern (a trot at 1.4-1.5 m/s on two seeds of three).
    let preset_rhythm = preset.rhythm;
    // `--speed-ramp A:B` (one gait) is `--speed` whose target ramps from A to B.
    let speed_target = match &c.drive {
        Drive::Speed(t) => Some(*t),
        _ => None,
    };
    let speed_cmd = speed_target.map(|t| t.start());
    let speed_start = match (c.omega1, speed_cmd, &preset_schedule) {
        (None, Some(v), Some(s)) if v.is_finite() && v > 0.0 => Some({
            let (lo, hi) = omega1_band(preset_rhythm);
            s.omega1_for_nominal_speed(v, lo, hi)
        }),
        _ => None,
    };
    let omega1_user = c.omega1.or(speed_start);
    match omega1_user {
        // The user's knob is ω₁ itself; the locked rhythm Ω follows from the design.
        Some(w) => {
            dspec.omega1 = w;
            dspec.rhythm = None;
        }
        // Preset: step at the preset's rhythm (Ω = ω₁ except for the gallops, where Ω − ω₁ ≠ 0).
        None => dspec.rhythm = Some(preset.rhythm),
    }
    // The presets at the default μ, kmax and method pass the basin check (tests, 200 starts);
    // a changed [cpg] section gets it here (and the best gains that pass it).
    if cfg.cpg.mu.is_some() || cfg.cpg.kmax.is_some() || cfg.cpg.method.is_some() {
        dspec.certify_starts = cpg::design::DEFAULT_CERTIFY_STARTS;
    }
    let design = cpg::design(&dspec)?;
    let rhythm_field = match (c.omega1, speed_start) {
        (Some(_), _) => c.omega1_field,
        (None, Some(_)) => {
            if matches!(speed_target, Some(SpeedTarget::Ramp(_))) {
                "speed_ramp"
            } else {
                "speed"
            }
        }
        (None, None) => "gait",
    };
    rhythm::check_rhythm(rhythm_field, design.locked_frequency, rhythm_period)?;
    if let Some(s) = &preset_schedule {
        preset = s.at(design.omega1);
    }
    // From here on the preset's rhythm is the designed one.
    preset.rhythm = design.locked_frequency;
    let schedule = match &c.drive {
        Drive::Ramp { ramp, transitions } => {
            Some(rhythm::schedule(*ramp, transitions, c.transition_tau, duration, gait, &design, &preset, cfg, &dspec, &desc, rhythm_period)?)
        }
        // A drive's timeline (`quadcpg drive`, or its file replayed): gait changes at its rows.
        Drive::Command(t) if t.drive.is_some() => {
            // The drive's schedule sets ω₁: the trot's mapping does not follow the command's speed.
            preset_schedule = None;
            Some(rhythm::drive_schedule(t, c.transition_tau, duration, gait, &design, &preset, cfg, &dspec, &desc, rhythm_period)?)
        }
        _ => None,
    };
    let speed = speed_target.map(|target| {
        let v = target.start();
        let w = design.omega1;
        let mut ctl = SpeedControl::new(v, omega1_band(w));
        if speed_start.is_some() {
            // Started at the commanded speed's ω₁: the band is the preset's, and the
            // integrator waits out the soft start.
            ctl = SpeedControl::new(v, omega1_band(preset_rhythm));
            ctl.hold_s = SPEED_START_HOLD_S;
        }
        if let SpeedTarget::Ramp(r) = target {
            ctl.ramp = Some((r.start, r.end, duration));
        }
        ctl
    });
    let command = match &c.drive {
        Drive::Command(t) => Some(t.clone()),
        _ => None,
    };
    let pushes = match (&command, c.push) {
        (Some(t), _) if t.drive.is_some() => t.drive.as_ref().map_or_else(Vec::new, |d| d.pushes.clone()),
        (_, p) => p.map_or_else(Vec::new, |p| p.pushes(duration, seed)),
    };
    let settle_s = crate::sim::analysis::settle_s(duration, speed.is_some());
    let plan = RunPlan {
        gait,
        robot: desc,
        preset,
        design: design.clone(),
        timestep,
        substeps,
        duration,
        seed,
        initial_amplitude,
        record_rate_hz: rate,
        settle_s,
        schedule,
        speed,
        preset_schedule,
        command,
        ground,
        pushes,
        motor: motor_of(cfg)?,
        payload_kg: c.payload,
        friction: c.friction,
        warnings: Vec::new(),
    };
    set_springs(&mut model, &robot, &plan, cfg)?;
    let model_path = c.model_path().map_or_else(|| "models/quadruped.xml (built-in)".to_string(), |p| p.display().to_string());
    let meta = RunMeta {
        gait,
        model_path,
        config: serde_json::to_value(&plan).unwrap_or_default(),
        design: serde_json::to_value(&design).unwrap_or_default(),
        rate_hz: rate,
    };
    Ok(Prepared { model: std::sync::Arc::new(model), robot, plan, meta, notes })
}
