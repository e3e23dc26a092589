//! Loading a robot's model: an MJCF file or the built-in model, edited at load (a floor, a
//! terrain, a payload), and prepared for the runner (timestep, divergence as an error).

use mujoco_rs::mujoco_c::mjtDisableBit;
use mujoco_rs::prelude::*;

use crate::error::{Error, Result};

/// The built-in model, `models/quadruped.xml`, embedded in the binary.
pub const BUILTIN_MODEL: &str = include_str!("../../models/quadruped.xml");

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
    pub ground: &'a crate::world::terrain::Ground,
    /// (base body, its centre of mass in its frame, kg).
    pub payload: Option<(&'a str, [f64; 3], f64)>,
    /// Torque motors to add: (joint, torque limit N·m), for leg joints without an actuator.
    pub motors: &'a [(String, f64)],
}

/// Name prefix of the torque motors quadcpg adds to leg joints that have no actuator.
pub const ADDED_MOTOR: &str = "quadcpg_motor_";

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
        crate::world::disturb::add_payload(&mut spec, base, ipos, kg)?;
    }
    for (joint, limit) in edits.motors {
        let a = spec.add_actuator().with_trntype(MjtTrn::mjTRN_JOINT).with_name(&format!("{ADDED_MOTOR}{joint}"));
        a.set_target(joint);
        a.set_to_motor();
        // Torques in N·m, unscaled: no control range (a default class may set ctrllimited).
        a.set_ctrllimited(mujoco_rs::mujoco_c::mjtLimited::mjLIMITED_FALSE);
        a.set_forcelimited(mujoco_rs::mujoco_c::mjtLimited::mjLIMITED_TRUE);
        *a.forcerange_mut() = [-limit, *limit];
    }
    let mut model = spec.compile().map_err(|e| fail(e.to_string()))?;
    if floor_off {
        crate::world::terrain::switch_off_floor(&mut model);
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

/// Set the physics timestep (s, `None` keeps the model's; the name of where it came from, for
/// the error) and make divergence an error instead of MuJoCo's silent reset. Call once before
/// sharing the model between [`crate::sim::Sim`]s.
pub fn prepare_model(model: &mut MjModel, timestep: Option<(f64, &str)>) -> Result<f64> {
    let opt = model.opt_mut();
    if let Some((dt, name)) = timestep {
        crate::error::positive(name, dt)?;
        opt.timestep = dt;
    }
    opt.disableflags |= mjtDisableBit::mjDSBL_AUTORESET as i32;
    Ok(opt.timestep)
}
