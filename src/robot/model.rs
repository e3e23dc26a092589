//! Loading a robot's model: an MJCF file or the built-in model, edited at load (a floor, a
//! terrain, a payload), and prepared for the runner (timestep, divergence as an error).

use mujoco_rs::mujoco_c::mjtDisableBit;
use mujoco_rs::prelude::*;

use crate::error::{Error, Result};

/// The built-in model, `models/quadruped.xml`, embedded in the binary.
pub const BUILTIN_MODEL: &str = include_str!("../../models/quadruped.xml");

/// Load an MJCF or URDF file (or the built-in model when `path` is `None`); errors name the file.
pub fn load_model(path: Option<&std::path::Path>) -> Result<MjModel> {
    match path {
        None => MjModel::from_xml_string(BUILTIN_MODEL).map_err(|e| Error::runtime(format!("built-in model: {e}"))),
        Some(p) if is_urdf(p) => {
            let mut spec = parse(Some(p))?;
            spec.compile().map_err(|e| load_error(p, &e.to_string()))
        }
        Some(p) => {
            if !p.is_file() {
                return Err(Error::input(format!("model file not found: {}", p.display())));
            }
            MjModel::from_xml(p).map_err(|e| load_error(p, &e.to_string()))
        }
    }
}

fn load_error(p: &std::path::Path, e: &str) -> Error {
    let kind = if is_urdf(p) { "URDF" } else { "MJCF" };
    Error::input(format!("{kind} does not load ({}): {}", e.replace('\n', " ").trim(), p.display()))
}

/// Whether `path` names a URDF file (by its extension, else its root element).
pub fn is_urdf(path: &std::path::Path) -> bool {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf")) {
        return true;
    }
    std::fs::read(path).is_ok_and(|b| {
        let head = String::from_utf8_lossy(&b[..b.len().min(4096)]).into_owned();
        head.contains("<robot") && !head.contains("<mujoco")
    })
}

/// The model at `path` (the built-in one for `None`) as an editable spec; a URDF gets what it
/// lacks for a simulation ([`urdf_intake`]).
fn parse(path: Option<&std::path::Path>) -> Result<MjSpec> {
    let Some(p) = path else { return MjSpec::from_xml_string(BUILTIN_MODEL).map_err(|e| Error::runtime(format!("built-in model: {e}"))) };
    if !p.is_file() {
        return Err(Error::input(format!("model file not found: {}", p.display())));
    }
    let mut spec = MjSpec::from_xml(p).map_err(|e| load_error(p, &e.to_string()))?;
    if is_urdf(p) {
        urdf_intake(&mut spec, p);
    }
    Ok(spec)
}

/// Mesh formats MuJoCo reads.
const MESH_FORMATS: [&str; 3] = ["stl", "obj", "msh"];

/// What a URDF lacks for a simulation, added to its parsed spec (MuJoCo's URDF compiler reads the
/// kinematic tree, inertias and geometry, not more):
/// - a free joint on the root link (a URDF's root is fixed to the world);
/// - mesh paths resolved: `package://NAME/…` against the URDF's folder and its parents, relative
///   paths against the URDF's folder (MuJoCo would strip them to the bare file name);
/// - meshes MuJoCo cannot read (COLLADA `.dae`) dropped with the geoms that use them;
/// - inertias made usable: `balanceinertia` (A + B ≥ C), a floor of 1 g and 1e-6 kg m² for
///   the massless links URDFs use as frames, and off-diagonal terms dropped from a full inertia
///   that is not positive definite;
/// - every geom named (`BODY_geomN`: the feet are found and named by their geoms);
/// - no self-collision (the robot's geoms touch the ground only, as in pybullet and Gazebo's
///   default for a URDF).
fn urdf_intake(spec: &mut MjSpec, path: &std::path::Path) {
    let dir = path.parent().map(std::path::Path::to_path_buf).unwrap_or_default();
    {
        let c = spec.compiler_mut();
        c.set_balanceinertia(true);
        c.set_boundmass(1e-3);
        c.set_boundinertia(1e-6);
    }
    spec.set_strippath(false);
    // Meshes: resolve or drop.
    let mut dropped_meshes: Vec<String> = Vec::new();
    for mesh in spec.mesh_iter_mut() {
        let file = mesh.file().to_string();
        let resolved = resolve_mesh(&dir, &file);
        let readable = resolved.as_ref().is_some_and(|p| p.extension().is_some_and(|e| MESH_FORMATS.iter().any(|f| e.eq_ignore_ascii_case(f))));
        match (resolved, readable) {
            (Some(p), true) => mesh.set_file(&p.display().to_string()),
            _ => dropped_meshes.push(mesh.name().to_string()),
        }
    }
    loop {
        let Some(g) = spec.geom_iter_mut().find(|g| dropped_meshes.iter().any(|m| m == g.meshname())) else { break };
        // SAFETY: the geom belongs to this spec and nothing holds it.
        if unsafe { g.delete() }.is_err() {
            break;
        }
    }
    loop {
        let Some(m) = spec.mesh_iter_mut().find(|m| dropped_meshes.iter().any(|d| d == m.name())) else { break };
        // SAFETY: as above; no geom refers to it any more.
        if unsafe { m.delete() }.is_err() {
            break;
        }
    }
    let has_free = spec.joint_iter_mut().any(|j| j.type_() == MjtJoint::mjJNT_FREE);
    if !has_free {
        // The world's first child is the URDF's root link.
        if let Some(root) = spec.world_body_mut().body_iter_mut().next() {
            root.add_free_joint();
        }
    }
    // Every body of the tree (a body's iterator yields its children only).
    for root in spec.world_body_mut().body_iter_mut() {
        fix_bodies(root);
    }
}

/// [`urdf_intake`]'s per-body part, for `body` and everything under it: a full inertia that is
/// not positive definite made diagonal, geoms named, no self-collision.
fn fix_bodies(body: &mut mujoco_rs::wrappers::mj_editing::MjsBody) {
    let fi = *body.fullinertia();
    // Sylvester's criterion on [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]] (an unset full
    // inertia is NaN).
    let (xx, yy, zz, xy, xz, yz) = (fi[0], fi[1], fi[2], fi[3], fi[4], fi[5]);
    let det2 = xx * yy - xy * xy;
    let det3 = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    if !xx.is_nan() && !(xx > 0.0 && det2 > 0.0 && det3 > 0.0) {
        let d = |v: f64| if v.is_finite() { v.abs().max(1e-6) } else { 1e-6 };
        *body.fullinertia_mut() = [d(xx), d(yy), d(zz), 0.0, 0.0, 0.0];
    }
    let name = body.name().to_string();
    for (n, g) in body.geom_iter_mut(false).enumerate() {
        if g.name().is_empty() {
            let _ = g.set_name(&format!("{name}_geom{}", n + 1));
        }
        g.set_contype(1);
        g.set_conaffinity(0);
    }
    for child in body.body_iter_mut() {
        fix_bodies(child);
    }
}

/// A URDF mesh path as a file: `package://NAME/REST` is REST (then NAME/REST) under the URDF's
/// folder or one of its parents; a relative path is under the URDF's folder.
fn resolve_mesh(dir: &std::path::Path, file: &str) -> Option<std::path::PathBuf> {
    let p = std::path::Path::new(file);
    if let Some(rest) = file.strip_prefix("package://") {
        let rest = std::path::Path::new(rest);
        let tail: std::path::PathBuf = rest.components().skip(1).collect();
        let mut at = Some(dir);
        while let Some(d) = at {
            for cand in [d.join(&tail), d.join(rest)] {
                if cand.is_file() {
                    return Some(cand);
                }
            }
            // `package://pkg/robots/x_description/meshes/m.stl`: also try the path's own tails.
            let comps: Vec<_> = rest.components().collect();
            for k in 1..comps.len() {
                let c: std::path::PathBuf = comps[k..].iter().collect();
                if d.join(&c).is_file() {
                    return Some(d.join(c));
                }
            }
            at = d.parent();
        }
        return None;
    }
    if p.is_absolute() {
        return p.is_file().then(|| p.to_path_buf());
    }
    let cand = dir.join(p);
    cand.is_file().then_some(cand)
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
    let mut spec = parse(path)?;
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
