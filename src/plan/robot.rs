//! The robot of a run: the model loaded, edited (floor, terrain, payload, timestep, friction) and
//! bound, and its description scaled against the reference robot.

use mujoco_rs::prelude::MjModel;

use crate::error::{Error, Result};
use crate::robot::model::{self as model_file, ModelEdits};
use crate::robot::{Robot, RobotDesc, RobotMap};
use crate::spec::gate::{Checked, RobotSource};

/// The robot of a run, loaded once and edited once: the model (the built-in one or the spec's
/// MJCF, with its floor, terrain and payload built in, the timestep set, friction applied), the
/// parts bound, the notes for the user and the ground.
pub(super) struct LoadedRobot {
    pub model: MjModel,
    pub robot: Robot,
    pub timestep: f64,
    pub notes: Vec<String>,
    pub ground: std::sync::Arc<crate::world::terrain::Ground>,
}

pub(super) fn load_robot(c: &Checked) -> Result<LoadedRobot> {
    let (model_path, map_path, no_floor) = match &c.robot {
        RobotSource::Builtin => (None, None, false),
        RobotSource::File { model, map, no_floor } => (Some(model.as_path()), map.as_deref(), *no_floor),
    };
    // The robot, bound before the presets: they depend on its size.
    let file_map = map_path.map(RobotMap::from_file).transpose()?;
    let mut model = model_file::load_model(model_path)?;
    // The parts: named by the mapping file, the built-in model's names, or found from the
    // kinematic tree of another model.
    let map = match (file_map, model_path) {
        (Some(m), _) => m,
        (None, None) => RobotMap::builtin(),
        (None, Some(p)) => crate::robot::discover::discover(&model).map_err(|e| Error::input(format!("{e}: {}", p.display())))?,
    };
    let timestep = model_file::prepare_model(&mut model, c.timestep)?;
    if c.timestep.is_none() && !(1e-6..=0.05).contains(&timestep) {
        let what = model_path.map_or_else(|| "the built-in model".to_string(), |p| p.display().to_string());
        return Err(Error::field("timestep", format!("is needed: the model's own ({timestep:?} s) is outside [1e-6, 0.05] s: {what}")));
    }
    let control_period = timestep * c.substeps as f64;
    if control_period > 0.05 {
        return Err(Error::field("substeps", format!("must keep the control period (timestep × substeps) at most 0.05 s, got {control_period} s")));
    }
    if c.duration < control_period {
        return Err(Error::field("duration", format!("must be at least one control period ({control_period} s), got {} s", c.duration)));
    }
    if let Some(p) = &c.push {
        p.check_against(c.duration, control_period).map_err(|m| Error::field("push", m))?;
    }
    let mut notes = Vec::new();
    // Leg joints without an actuator get torque motors, built into the model.
    let (motors, motors_note) = if model_path.is_some() { crate::robot::bind::missing_motors(&model, &map) } else { (Vec::new(), None) };
    let flat = crate::world::terrain::Terrain::Flat.ground();
    if !motors.is_empty() {
        model = model_file::load_model_edited(model_path, &ModelEdits { floor: false, ground: &flat, payload: None, motors: &motors })?;
        model_file::prepare_model(&mut model, Some((timestep, "timestep")))?;
    }
    notes.extend(motors_note);
    if model_path.is_some() {
        notes.extend(crate::robot::bind::to_torque_motors(&mut model, &map));
    }
    let bind = |model: &MjModel| {
        Robot::bind(model, &map).map_err(|e| match model_path {
            Some(p) => Error::input(format!("{e}: {}", p.display())),
            None => e,
        })
    };
    let mut robot = bind(&model)?;
    if !robot.offsets_from_chain.is_empty() {
        let legs: Vec<String> = (0..4)
            .filter(|&l| robot.offsets_from_chain.iter().any(|n| n == crate::robot::LEGS[l]))
            .map(|l| format!("{} hip {:+.3}, knee {:+.3} rad", crate::robot::LEGS[l], robot.offset[3 * l + 1], robot.offset[3 * l + 2]))
            .collect();
        notes.push(format!("legs bent at the model's zero: zero offsets computed from the kinematic chain ({})", legs.join("; ")));
    }
    if robot.knee_forward.iter().any(|&f| f) {
        let legs: Vec<&str> = (0..4).filter(|&l| robot.knee_forward[l]).map(|l| crate::robot::LEGS[l]).collect();
        notes.push(format!("knees that bend forward (from their joint ranges): {}", legs.join(", ")));
    }
    // A model without ground: the robot would fall through nothing (once seen: "fell at 0.17 s
    // to −1.94 m", exit 0). Add a plane unless asked not to.
    let has_ground = (0..model.ngeom() as usize).any(|g| !robot.owns_geom(&model, g));
    let mut add_floor = false;
    if let (false, Some(path)) = (has_ground, model_path) {
        if no_floor {
            notes.push(format!("the model has no ground and --no-floor keeps it so: the robot will fall: {}", path.display()));
        } else {
            add_floor = true;
            notes.push(format!("the model has no ground; added a plane at z = 0 (--no-floor keeps the model as it is): {}", path.display()));
        }
    }
    // The scene's edits: terrain and payload are built into the model; friction is
    // set on the compiled one.
    let ground = std::sync::Arc::new(c.terrain.ground());
    if add_floor || !c.terrain.is_flat() || c.payload.is_some() {
        let ipos = model.body_ipos()[robot.base_body];
        let edits = ModelEdits { floor: add_floor, ground: &ground, payload: c.payload.map(|kg| (map.base.as_str(), ipos, kg)), motors: &motors };
        model = model_file::load_model_edited(model_path, &edits)?;
        model_file::prepare_model(&mut model, Some((timestep, "timestep")))?;
        if model_path.is_some() {
            crate::robot::bind::to_torque_motors(&mut model, &map);
        }
        robot = bind(&model)?;
    }
    if let Some(mu) = c.friction {
        crate::world::disturb::set_friction(&mut model, mu);
    }
    Ok(LoadedRobot { model, robot, timestep, notes, ground })
}

/// The reference robot: the built-in model bound, its description, and how far its feet sink
/// under the sink-measuring PD ([`crate::robot::desc::foot_sink`]), m. Every other robot is scaled
/// from it; it is loaded and measured once per process (it depends on nothing but the built-in
/// model), not once per prepared run.
pub(crate) struct Reference {
    pub robot: Robot,
    pub desc: RobotDesc,
    pub foot_sink_m: f64,
}

pub(crate) fn reference() -> Result<&'static Reference> {
    static REFERENCE: std::sync::OnceLock<std::result::Result<Reference, String>> = std::sync::OnceLock::new();
    REFERENCE
        .get_or_init(|| {
            use crate::robot::reference::{FOOT_SINK_KD, FOOT_SINK_KP};
            let model = model_file::load_model(None).map_err(|e| e.to_string())?;
            let robot = Robot::bind(&model, &RobotMap::builtin()).map_err(|e| e.to_string())?;
            let desc = RobotDesc::builtin(&robot);
            let foot_sink_m = crate::robot::desc::foot_sink(&model, &robot, FOOT_SINK_KP, FOOT_SINK_KD);
            Ok(Reference { robot, desc, foot_sink_m })
        })
        .as_ref()
        .map_err(|e| Error::runtime(format!("the built-in reference model: {e}")))
}

/// The description of the bound robot: the built-in model's own, or another model's scaled
/// against the built-in one (bound once more here to measure it).
pub(super) fn describe(c: &Checked, model: &MjModel, robot: &Robot) -> Result<RobotDesc> {
    // A payload makes the built-in robot a heavier one: it is scaled like any other model
    // (M = its mass with the payload over the built-in one's, s = 1: stiffer legs, higher
    // contact thresholds).
    if c.model_path().is_none() && c.payload.is_none() {
        return Ok(RobotDesc::builtin(robot));
    }
    let Reference { robot: builtin_robot, desc: reference, foot_sink_m: builtin_sink } = reference()?;
    let mut name = match c.model_path() {
        Some(path) => path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned()),
        None => reference.name.clone(),
    };
    if let Some(kg) = c.payload {
        name.push_str(&format!(" + {kg} kg payload"));
    }
    let mut desc = RobotDesc::scaled(&name, robot, reference);
    if let Some(s) = desc.similarity {
        // Another model's walks get the stiffness margin; the built-in model with a payload
        // keeps its own rows', tuned on it (none).
        if c.model_path().is_some() {
            desc.walk_stiffness = crate::robot::desc::walk_stiffness(robot, builtin_robot, &s);
            desc.trot_stiffness = crate::robot::desc::trot_stiffness(robot, builtin_robot, &s);
            desc.walk_weight_feedforward = crate::robot::desc::WALK_WEIGHT_FEEDFORWARD;
            desc.walk_balance = Some(crate::robot::desc::WALK_BALANCE);
        }
        // Soft feet: the sink beyond the built-in model's, measured the same way, raises the swing.
        use crate::robot::desc::foot_sink;
        use crate::robot::reference::{FOOT_SINK_KD, FOOT_SINK_KP};
        desc.foot_sink_m = foot_sink(model, robot, s.stiffness(FOOT_SINK_KP), s.damping(FOOT_SINK_KD));
        desc.step_height_extra_m = (desc.foot_sink_m - s.length(*builtin_sink)).max(0.0);
    }
    Ok(desc)
}

/// The largest divisor of the model's timestep [`pd_timestep`] may take: the simulation then
/// costs up to this many times as much per simulated second.
pub const MAX_TIMESTEP_DIVISOR: u32 = 8;

/// The gait's gains on joint `i` (its row's kp and kd with the joint class's stiffness factor).
fn preset_gains(preset: &crate::gait::GaitPreset, i: usize) -> (f64, f64) {
    let k = preset.stiffness_scale[i % 3];
    (preset.kp * k, preset.kd * k.sqrt())
}

/// The joints on which the gait's gains are past what an explicit PD holds at control period
/// `h` ([`crate::control::pd::PdLimit`]), in binding order.
fn joints_past(robot: &Robot, preset: &crate::gait::GaitPreset, h: f64) -> Vec<usize> {
    let limits = robot.pd_limits(h);
    (0..12)
        .filter(|&i| {
            let (kp, kd) = preset_gains(preset, i);
            limits[i].limits(kp, kd)
        })
        .collect()
}

/// When the gait's gains are past what an explicit PD holds at the model's timestep `h` on some
/// joint: the largest h / k (k ≤ [`MAX_TIMESTEP_DIVISOR`]) at which every joint holds them, with
/// the line that says so. `None` when they hold at `h`, or when no such fraction does (the gains
/// are then scaled down, [`pd_limit_note`]).
pub(super) fn pd_timestep(robot: &Robot, preset: &crate::gait::GaitPreset, h: f64, substeps: u32) -> Option<(f64, String)> {
    let period = |h: f64| h * substeps as f64;
    let joints = joints_past(robot, preset, period(h));
    if joints.is_empty() {
        return None;
    }
    let k = (2..=MAX_TIMESTEP_DIVISOR).find(|&k| joints_past(robot, preset, period(h / k as f64)).is_empty())?;
    let i = joints[0];
    let (kp, kd) = preset_gains(preset, i);
    let names: Vec<&str> = joints.iter().map(|&j| robot.joint_names[j].as_str()).collect();
    Some((
        h / k as f64,
        format!(
            "timestep {:.4} ms → {:.4} ms (1/{k}): the gait's gains are past what an explicit PD holds at the model's on {} (e.g. {}: kp {kp:.3}, kd {kd:.4}, inertia {:.2e} kg·m²; kp + 2 kd / h ≤ 3 I / h²); --timestep keeps a timestep of your choice (the gains are then scaled down)",
            h * 1e3,
            h * 1e3 / k as f64,
            names.join(", "),
            robot.joint_names[i],
            robot.inertia[i]
        ),
    ))
}

/// One line when the gait's gains are past what an explicit PD at the control period can hold on
/// some joints (see [`crate::control::pd::PdLimit`]): which joints, the gains asked for and the
/// gains used, and the inertia that bounds them. Nothing when every joint is within its limit.
pub(super) fn pd_limit_note(robot: &Robot, preset: &crate::gait::GaitPreset, control_period: f64) -> Option<String> {
    use crate::control::pd::JointCommand;
    let limits = robot.pd_limits(control_period);
    let parts: Vec<String> = joints_past(robot, preset, control_period)
        .into_iter()
        .map(|i| {
            let (kp, kd) = preset_gains(preset, i);
            let used = limits[i].apply(JointCommand { kp, kd, ..Default::default() });
            format!("{} (inertia {:.2e} kg·m²): kp {kp:.3} → {:.3}, kd {kd:.4} → {:.4}", robot.joint_names[i], robot.inertia[i], used.kp, used.kd)
        })
        .collect();
    if parts.is_empty() {
        return None;
    }
    Some(format!(
        "the gait's joint gains are past what an explicit PD at the {:.4} s control period holds on {} joint(s) (kp + 2 kd / h ≤ 3 I / h², from each joint's inertia in the mass matrix): scaled down, damping ratio kept: {}",
        control_period,
        parts.len(),
        parts.join("; ")
    ))
}
