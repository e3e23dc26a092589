//! Robot binding: resolve the base body, the 12 leg joints, their actuators and the 4 feet of an
//! MJCF quadruped by name, once, before the step loop (order LF, RF, LH, RH; per leg abduction,
//! hip, knee). The built-in model needs no mapping; another quadruped with three hinge joints per
//! leg is bound through a small TOML file (`--robot PATH`, see [`RobotMap`]).
//!
//! Leg geometry for the inverse kinematics (thigh and calf lengths, hip position) is measured from
//! the compiled model, not configured, and the joint conventions of [`crate::control::leg`] are checked.

use mujoco_rs::mujoco_c::{mjtBias, mjtDyn, mjtGain, mjtJoint, mjtTrn};
use mujoco_rs::prelude::*;
use serde::Deserialize;
use std::path::Path;

use crate::error::{Error, Result};
use crate::control::leg::TwoLink;

/// Leg names in the paper's order (1 = LF, 2 = RF, 3 = LH, 4 = RH).
pub const LEGS: [&str; 4] = ["LF", "RF", "LH", "RH"];
/// Joint names within a leg.
pub const JOINTS: [&str; 3] = ["abduction", "hip", "knee"];

/// Names of one leg's parts.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LegNames {
    /// Hinge joints: abduction, hip (thigh pitch), knee.
    pub joints: [String; 3],
    /// Actuators driving those joints; found through their transmission when omitted.
    #[serde(default)]
    pub actuators: Option<[String; 3]>,
    /// The foot: a geom name, or a body name whose first sphere (or any) geom is the foot.
    pub foot: String,
    /// Optional: +1 or −1 per joint, overriding the sign read from the joint axes (−1: the
    /// model's angle, rate and torque are the controller's negated).
    #[serde(default)]
    pub signs: Option<[f64; 3]>,
    /// Optional: the model's angle of each joint (rad) where the controller's zero is (the leg
    /// straight and pointing down); 0 when omitted. The model's angle is sign × the
    /// controller's + offset.
    #[serde(default)]
    pub offsets: Option<[f64; 3]>,
}

/// Name mapping of a quadruped MJCF (the `--robot` TOML file).
///
/// ```toml
/// base = "trunk"          # the floating base body
/// home_key = "home"       # optional keyframe to start from
/// [LF]
/// joints = ["FL_hip_joint", "FL_thigh_joint", "FL_calf_joint"]
/// foot = "FL"             # geom or body
/// # RF, LH, RH likewise
/// ```
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotMap {
    pub base: String,
    #[serde(default)]
    pub home_key: Option<String>,
    #[serde(rename = "LF")]
    pub lf: LegNames,
    #[serde(rename = "RF")]
    pub rf: LegNames,
    #[serde(rename = "LH")]
    pub lh: LegNames,
    #[serde(rename = "RH")]
    pub rh: LegNames,
}

impl RobotMap {
    /// The mapping of the built-in `models/quadruped.xml`.
    pub fn builtin() -> Self {
        let leg = |l: &str| LegNames {
            joints: [format!("{l}_abd"), format!("{l}_hip"), format!("{l}_knee")],
            actuators: None,
            foot: format!("{l}_foot"),
            signs: None,
            offsets: None,
        };
        RobotMap { base: "trunk".into(), home_key: Some("home".into()), lf: leg("LF"), rf: leg("RF"), lh: leg("LH"), rh: leg("RH") }
    }

    /// Read a mapping file; errors name the file, and the line and column for bad TOML.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("cannot read robot mapping: {e}: {}", path.display())))?;
        crate::spec::config::parse_toml(&text, path)
    }

    fn legs(&self) -> [&LegNames; 4] {
        [&self.lf, &self.rf, &self.lh, &self.rh]
    }
}

/// Everything the step loop needs, resolved once.
#[derive(Clone, Debug)]
pub struct Robot {
    pub base_body: usize,
    /// qpos address of the free joint (position 3, quaternion 4).
    pub base_qpos: usize,
    /// dof address of the free joint (linear 3 world frame, angular 3 body frame).
    pub base_dof: usize,
    pub joint_id: [usize; 12],
    pub qpos_adr: [usize; 12],
    pub dof_adr: [usize; 12],
    pub actuator: [usize; 12],
    /// Torque limits per joint, N·m: (min, max), in the controller's convention (see `sign`).
    pub torque_range: [[f64; 2]; 12],
    /// Per joint, +1 or −1: the model's joint axis along the convention's (abduction +x, hip and
    /// knee +y) or against it. Angles, rates and torques change sign between the two.
    pub sign: [f64; 12],
    /// Per joint, the model's angle at the controller's zero, rad (the mapping's `offsets`; 0
    /// otherwise): model angle = sign × controller angle + offset.
    pub offset: [f64; 12],
    pub joint_range: [[f64; 2]; 12],
    pub foot_geom: [usize; 4],
    pub foot_radius: [f64; 4],
    /// Planar leg geometry per leg, m.
    pub leg: [TwoLink; 4],
    /// Per leg, whether the knee bends forward in the controller's convention (its joint range
    /// lies above zero): the IK takes that branch.
    pub knee_forward: [bool; 4],
    /// The legs whose zero offsets were computed from the chain (bent at their zero, no
    /// mapping's `offsets`).
    pub offsets_from_chain: Vec<String>,
    /// Hip (thigh joint) position in the base frame, m.
    pub hip_pos: [[f64; 3]; 4],
    /// Per leg, in the base frame's y–z plane, the straight leg's line relative to the abduction
    /// axis: (the foot's lateral offset, the hip joint's height) from the abduction joint, m.
    pub abd_offset: [[f64; 2]; 4],
    /// Total mass, kg.
    pub mass: f64,
    /// Per joint, the effective inertia the joint sees at the start pose (the home keyframe,
    /// else the model's zero), kg·m²: 1 / (M⁻¹)ᵢᵢ of the joint-space mass matrix (armature
    /// included), the inertia of the joint's motion with every other degree of freedom free,
    /// the base's too: the smallest it can be, what bounds the gains of an explicit PD
    /// ([`crate::control::pd::PdLimit`]). Infinite where it could not be computed.
    pub inertia: [f64; 12],
    /// Root body id of the robot's kinematic tree (geoms of other roots are ground).
    pub root_body: usize,
    pub home_key: Option<usize>,
    /// Names for recorders and reports, in binding order.
    pub joint_names: [String; 12],
}

/// Whether actuator `a` is a plain torque motor: fixed gain, no bias, no dynamics.
fn is_motor(model: &MjModel, a: usize) -> bool {
    model.actuator_gaintype()[a] == mjtGain::mjGAIN_FIXED
        && model.actuator_biastype()[a] == mjtBias::mjBIAS_NONE
        && model.actuator_dyntype()[a] == mjtDyn::mjDYN_NONE
}

/// The first actuator whose transmission is joint `joint`.
fn actuator_on(model: &MjModel, joint: usize) -> Option<usize> {
    let (trn, trntype) = (model.actuator_trnid(), model.actuator_trntype());
    (0..model.nu() as usize).find(|&a| trntype[a] == mjtTrn::mjTRN_JOINT && trn[a][0] as usize == joint)
}

/// The leg joints of `map` that have no actuator, with the torque limit a motor on each gets
/// (N·m): the joint's `actuatorfrcrange` when the model limits it, else the torque that holds
/// the whole robot's weight at the joint's distance from the foot (m g r at the model's
/// initial pose: for a Go1-class robot 26 N·m at the knee against its motors' 35.5), and one
/// line for the user saying which and what was assumed. Learning frameworks ship models with no
/// actuators at all (they add their own).
pub fn missing_motors(model: &MjModel, map: &RobotMap) -> (Vec<(String, f64)>, Option<String>) {
    let mut data = MjData::new(model);
    data.forward();
    let mass: f64 = model.body_mass().iter().sum();
    let (mut motors, mut assumed) = (Vec::new(), Vec::new());
    for names in map.legs() {
        let foot = model
            .name_to_id(MjtObjBase::mjOBJ_GEOM, &names.foot)
            .map(|g| data.geom_xpos()[g])
            .or_else(|| model.name_to_id(MjtObjBase::mjOBJ_BODY, &names.foot).map(|b| data.xpos()[b]));
        for j in 0..3 {
            let Some(joint) = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &names.joints[j]) else { continue };
            let has = match &names.actuators {
                Some(acts) => model.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, &acts[j]).is_some(),
                None => actuator_on(model, joint).is_some(),
            };
            if has {
                continue;
            }
            let given = model.jnt_actfrclimited()[joint].then(|| {
                let r = model.jnt_actfrcrange()[joint];
                r[0].abs().max(r[1].abs())
            });
            // A URDF's `effort="0"` (no limit given) arrives as a zero range.
            let limit = if let Some(l) = given.filter(|l| *l > 0.0) {
                l
            } else {
                let a = data.xanchor()[joint];
                let r = foot.map_or(0.0, |f| ((f[0] - a[0]).powi(2) + (f[1] - a[1]).powi(2) + (f[2] - a[2]).powi(2)).sqrt());
                assumed.push(names.joints[j].clone());
                mass * 9.81 * r
            };
            if limit.is_finite() && limit > 0.0 {
                motors.push((names.joints[j].clone(), limit));
            }
        }
    }
    if motors.is_empty() {
        return (motors, None);
    }
    let mut note = format!("{} leg joints have no actuator: added torque motors", motors.len());
    if !assumed.is_empty() {
        note.push_str(&format!(
            " (limits from actuatorfrcrange where set; assumed m g r, the robot's weight at the joint's distance from the foot, for {})",
            if assumed.len() == motors.len() { "all".to_string() } else { assumed.join(", ") }
        ));
    }
    (motors, Some(note))
}

/// Whether geom `g` can touch anything (a visual-only geom has contype = conaffinity = 0).
pub fn geom_collides(model: &MjModel, g: usize) -> bool {
    model.geom_contype()[g] != 0 || model.geom_conaffinity()[g] != 0
}

/// Turn the actuators of `map`'s leg joints that are not plain torque motors (position, velocity,
/// or general actuators with a gain or bias of their own) into torque motors, in place: gain 1,
/// no bias, no dynamics, no control range (a position actuator's ctrlrange is in radians, not
/// N·m); their forcerange still limits the torque. quadcpg's PD is then the only controller.
/// Returns one note naming the converted actuators (none if all were motors already).
pub fn to_torque_motors(model: &mut MjModel, map: &RobotMap) -> Vec<String> {
    let mut converted = Vec::new();
    for names in map.legs() {
        for j in 0..3 {
            let Some(joint) = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &names.joints[j]) else { continue };
            let found = match &names.actuators {
                Some(acts) => model.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, &acts[j]),
                None => actuator_on(model, joint),
            };
            let Some(a) = found else { continue };
            if is_motor(model, a) || model.actuator_trntype()[a] != mjtTrn::mjTRN_JOINT {
                continue;
            }
            converted.push(model.id_to_name(MjtObjBase::mjOBJ_ACTUATOR, a).unwrap_or("?").to_string());
            // SAFETY: `a` < nu; the arrays hold nu entries (gainprm/biasprm mjNGAIN/mjNBIAS
            // each); the model is not shared with any data yet.
            unsafe {
                let m = model.ffi_mut();
                *m.actuator_gaintype.add(a) = mjtGain::mjGAIN_FIXED as i32;
                *m.actuator_biastype.add(a) = mjtBias::mjBIAS_NONE as i32;
                *m.actuator_dyntype.add(a) = mjtDyn::mjDYN_NONE as i32;
                let (ng, nb) = (mujoco_rs::mujoco_c::mjNGAIN as usize, mujoco_rs::mujoco_c::mjNBIAS as usize);
                for k in 0..ng {
                    *m.actuator_gainprm.add(a * ng + k) = if k == 0 { 1.0 } else { 0.0 };
                }
                for k in 0..nb {
                    *m.actuator_biasprm.add(a * nb + k) = 0.0;
                }
                *m.actuator_ctrllimited.add(a) = false;
            }
        }
    }
    if converted.is_empty() {
        return Vec::new();
    }
    vec![format!(
        "actuators {} were not torque motors (position, velocity or general with a bias); turned into torque motors so that quadcpg's PD is the only controller (their forcerange still limits the torque)",
        converted.join(", ")
    )]
}

impl Robot {
    /// The leg facts the controller needs, with the contact-on threshold `contact_on_n` (N).
    pub fn leg_geometry(&self, contact_on_n: f64) -> crate::control::LegGeometry {
        crate::control::LegGeometry { leg: self.leg, foot_radius: self.foot_radius, hip: self.hip_pos, abd: self.abd_offset, knee_forward: self.knee_forward, contact_on_n }
    }

    /// Bind `map` to `model`; the error lists everything that is missing or unusable.
    pub fn bind(model: &MjModel, map: &RobotMap) -> Result<Self> {
        let mut missing: Vec<String> = Vec::new();
        let base_body = model.name_to_id(MjtObjBase::mjOBJ_BODY, &map.base);
        if base_body.is_none() {
            missing.push(format!("base body '{}'", map.base));
        }
        let mut joint_id = [0usize; 12];
        let mut actuator = [usize::MAX; 12];
        let mut foot_geom = [0usize; 4];
        let mut joint_names: [String; 12] = Default::default();
        let trn = model.actuator_trnid();
        let trntype = model.actuator_trntype();
        for (l, names) in map.legs().iter().enumerate() {
            for j in 0..3 {
                let name = &names.joints[j];
                joint_names[3 * l + j] = name.clone();
                match model.name_to_id(MjtObjBase::mjOBJ_JOINT, name) {
                    None => missing.push(format!("{} {} joint '{name}'", LEGS[l], JOINTS[j])),
                    Some(id) => {
                        joint_id[3 * l + j] = id;
                        if model.jnt_type()[id] != mjtJoint::mjJNT_HINGE {
                            missing.push(format!("{} {} joint '{name}' is not a hinge", LEGS[l], JOINTS[j]));
                        }
                        let found = match &names.actuators {
                            Some(acts) => match model.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, &acts[j]) {
                                None => {
                                    missing.push(format!("{} {} actuator '{}'", LEGS[l], JOINTS[j], acts[j]));
                                    continue;
                                }
                                Some(a) => Some(a),
                            },
                            None => actuator_on(model, id),
                        };
                        match found {
                            None => missing.push(format!("an actuator for {} {} joint '{name}'", LEGS[l], JOINTS[j])),
                            Some(a) => actuator[3 * l + j] = a,
                        }
                    }
                }
            }
            let foot = &names.foot;
            let geom = model.name_to_id(MjtObjBase::mjOBJ_GEOM, foot).or_else(|| {
                let body = model.name_to_id(MjtObjBase::mjOBJ_BODY, foot)?;
                // Colliding geoms first (a visual copy of the foot never touches the ground).
                let mut geoms: Vec<usize> = (0..model.ngeom() as usize).filter(|&g| model.geom_bodyid()[g] as usize == body).collect();
                geoms.sort_by_key(|&g| !geom_collides(model, g));
                geoms.iter().copied().find(|&g| model.geom_type()[g] == MjtGeomBase::mjGEOM_SPHERE && geom_collides(model, g)).or(geoms.first().copied())
            });
            match geom {
                None => missing.push(format!("{} foot geom or body '{foot}'", LEGS[l])),
                Some(g) => foot_geom[l] = g,
            }
        }
        if !missing.is_empty() {
            return Err(Error::input(format!("the model cannot be used: missing {}", missing.join(", "))));
        }
        let base_body = base_body.unwrap_or(0);

        // The base must float on a free joint.
        let jadr = model.body_jntadr()[base_body];
        if jadr < 0 || model.jnt_type()[jadr as usize] != mjtJoint::mjJNT_FREE {
            return Err(Error::input(format!("the model cannot be used: base body '{}' has no free joint", map.base)));
        }
        let base_qpos = model.jnt_qposadr()[jadr as usize] as usize;
        let base_dof = model.jnt_dofadr()[jadr as usize] as usize;

        // Actuators must be plain torque motors on their joint (gain fixed, no bias, no dynamics).
        let mut bad = Vec::new();
        let mut torque_range = [[f64::NEG_INFINITY, f64::INFINITY]; 12];
        for i in 0..12 {
            let a = actuator[i];
            let name = model.id_to_name(MjtObjBase::mjOBJ_ACTUATOR, a).unwrap_or("?").to_string();
            let motor = is_motor(model, a) && trntype[a] == mjtTrn::mjTRN_JOINT && trn[a][0] as usize == joint_id[i];
            if !motor {
                bad.push(name);
                continue;
            }
            let gain = model.actuator_gainprm()[a][0] * model.actuator_gear()[a][0];
            if gain == 0.0 {
                bad.push(name);
                continue;
            }
            // The tightest of: ctrlrange × gain, forcerange × gear, the joint's actuatorfrcrange.
            let clip = |range: &mut [f64; 2], lo: f64, hi: f64| *range = [range[0].max(lo.min(hi)), range[1].min(lo.max(hi))];
            if model.actuator_ctrllimited()[a] {
                let r = model.actuator_ctrlrange()[a];
                let (lo, hi) = (r[0] * gain, r[1] * gain);
                torque_range[i] = [lo.min(hi), lo.max(hi)];
            }
            if model.actuator_forcelimited()[a] {
                let (r, g) = (model.actuator_forcerange()[a], model.actuator_gear()[a][0]);
                clip(&mut torque_range[i], r[0] * g, r[1] * g);
            }
            let j = joint_id[i];
            if model.jnt_actfrclimited()[j] {
                let r = model.jnt_actfrcrange()[j];
                clip(&mut torque_range[i], r[0], r[1]);
            }
        }
        if !bad.is_empty() {
            return Err(Error::input(format!(
                "the model cannot be used: actuators {} are not torque motors on their joint (quadcpg computes torques itself; \
                 replace position/velocity actuators by <motor>)",
                bad.join(", ")
            )));
        }

        let qpos_adr = joint_id.map(|j| model.jnt_qposadr()[j] as usize);
        let dof_adr = joint_id.map(|j| model.jnt_dofadr()[j] as usize);
        let joint_range = std::array::from_fn(|i| {
            let j = joint_id[i];
            if model.jnt_limited()[j] { model.jnt_range()[j] } else { [f64::NEG_INFINITY, f64::INFINITY] }
        });
        let foot_radius = foot_geom.map(|g| model.geom_size()[g][0]);
        // Mapping overrides: signs (each ±1) and zero offsets (rad).
        let mut offset = [0.0; 12];
        let mut sign_given = [None; 12];
        for (l, names) in map.legs().iter().enumerate() {
            for j in 0..3 {
                if let Some(s) = names.signs.map(|s| s[j]) {
                    if s != 1.0 && s != -1.0 {
                        return Err(Error::input(format!("robot mapping: {}.signs[{j}] must be 1 or -1, got {s}", LEGS[l])));
                    }
                    sign_given[3 * l + j] = Some(s);
                }
                if let Some(o) = names.offsets.map(|o| o[j]) {
                    crate::error::finite(&format!("robot mapping: {}.offsets[{j}]", LEGS[l]), o)?;
                    offset[3 * l + j] = o;
                }
            }
        }
        let mut auto_offsets: Vec<&str> = Vec::new();
        let root_body = model.body_rootid()[base_body] as usize;
        let mass = model.body_subtreemass()[root_body];

        // Measure the legs with all leg joints at the controller's zero (the model's zero plus
        // any mapping offset) and the base at the origin.
        let mut data = MjData::new(model);
        let qpos = data.qpos_mut();
        qpos[base_qpos..base_qpos + 7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        for (i, &a) in qpos_adr.iter().enumerate() {
            qpos[a] = offset[i];
        }
        data.forward_kinematics();
        let mut leg = [TwoLink { thigh: 0.0, calf: 0.0 }; 4];
        let mut sign = [1.0; 12];
        let mut hip_pos = [[0.0; 3]; 4];
        let mut abd_offset = [[0.0; 2]; 4];
        for l in 0..4 {
            let hip = data.xanchor()[joint_id[3 * l + 1]];
            let abd = data.xanchor()[joint_id[3 * l]];
            abd_offset[l] = [data.geom_xpos()[foot_geom[l]][1] - abd[1], hip[2] - abd[2]];
            let knee = data.xanchor()[joint_id[3 * l + 2]];
            let foot = data.geom_xpos()[foot_geom[l]];
            let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            let (t, c) = (sub(knee, hip), sub(foot, knee));
            let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            leg[l] = TwoLink { thigh: norm(t), calf: norm(c) };
            hip_pos[l] = hip;
            // The IK assumes a straight leg pointing down at zero angles and pitch joints about
            // ±y (the sign then flips angles, rates and torques); abduction about ±x.
            let straight = t[2] < 0.0 && c[2] < 0.0 && t[0].abs() < 0.2 * norm(t) && c[0].abs() < 0.2 * norm(c);
            let abd_axis = data.xaxis()[joint_id[3 * l]];
            let hip_axis = data.xaxis()[joint_id[3 * l + 1]];
            let knee_axis = data.xaxis()[joint_id[3 * l + 2]];
            let axes_ok = hip_axis[1].abs() >= 0.9 && knee_axis[1].abs() >= 0.9 && abd_axis[0].abs() >= 0.9;
            let given = map.legs()[l].offsets.is_some();
            // A leg bent at its zero (ANYmal's, Laikago's): the offsets come from the chain. In
            // the controller's convention a hip angle q1 points the thigh at (−sin q1, −cos q1)
            // and the calf at q1 + q2; the model's zero is where the thigh and calf point now,
            // and the model's angle is sign × the controller's + offset.
            let bent = !straight && axes_ok && !given && t[2] < 0.0;
            if bent {
                let (th, ca) = ((-t[0]).atan2(-t[2]), (-c[0]).atan2(-c[2]));
                let (sh, sk) = (sign_given[3 * l + 1].unwrap_or(hip_axis[1].signum()), sign_given[3 * l + 2].unwrap_or(knee_axis[1].signum()));
                offset[3 * l + 1] = -sh * th;
                offset[3 * l + 2] = -sk * (ca - th);
                auto_offsets.push(LEGS[l]);
            }
            if !(straight || bent) || !axes_ok {
                return Err(Error::input(format!(
                    "the model cannot be used: {} leg does not follow the convention (zero angles = straight leg pointing down, \
                     abduction axis along ±x, hip and knee axes along ±y; a mapping's `offsets` can say where its zero is)",
                    LEGS[l]
                )));
            }
            sign[3 * l] = sign_given[3 * l].unwrap_or(abd_axis[0].signum());
            sign[3 * l + 1] = sign_given[3 * l + 1].unwrap_or(hip_axis[1].signum());
            sign[3 * l + 2] = sign_given[3 * l + 2].unwrap_or(knee_axis[1].signum());
        }
        // Torque limits in the convention's direction.
        for i in 0..12 {
            if sign[i] < 0.0 {
                torque_range[i] = [-torque_range[i][1], -torque_range[i][0]];
            }
        }
        // The knee's direction: its range in the controller's convention, (q − offset) / sign.
        let knee_forward = std::array::from_fn(|l| {
            let i = 3 * l + 2;
            let [lo, hi] = joint_range[i];
            let mid = if lo.is_finite() && hi.is_finite() { 0.5 * (lo + hi) } else { return false };
            (mid - offset[i]) * sign[i] > 0.0
        });
        let home_key = match &map.home_key {
            None => None,
            Some(k) => Some(
                model
                    .name_to_id(MjtObjBase::mjOBJ_KEY, k)
                    .ok_or_else(|| Error::input(format!("the model cannot be used: missing keyframe '{k}'")))?,
            ),
        };
        let inertia = effective_inertia(model, home_key, &dof_adr);
        Ok(Robot {
            inertia,
            base_body,
            base_qpos,
            base_dof,
            joint_id,
            qpos_adr,
            dof_adr,
            actuator,
            torque_range,
            sign,
            offset,
            joint_range,
            foot_geom,
            foot_radius,
            leg,
            knee_forward,
            offsets_from_chain: auto_offsets.iter().map(|s| s.to_string()).collect(),
            hip_pos,
            abd_offset,
            mass,
            root_body,
            home_key,
            joint_names,
        })
    }

    /// The twelve leg joints' PD limits at control period `h` (s), from their inertia.
    pub fn pd_limits(&self, h: f64) -> [crate::control::pd::PdLimit; 12] {
        std::array::from_fn(|i| if self.inertia[i].is_finite() { crate::control::pd::PdLimit::new(self.inertia[i], h) } else { crate::control::pd::PdLimit::NONE })
    }

    /// Whether geom `g` belongs to the robot (anything else that touches a foot is ground).
    pub fn owns_geom(&self, model: &MjModel, g: usize) -> bool {
        model.body_rootid()[model.geom_bodyid()[g] as usize] as usize == self.root_body
    }
}

/// [`Robot::inertia`]: 1 / (M⁻¹)ᵢᵢ at the home keyframe (else the model's zero) for the dofs
/// `dof_adr`; infinite where the mass matrix cannot be inverted.
fn effective_inertia(model: &MjModel, home_key: Option<usize>, dof_adr: &[usize; 12]) -> [f64; 12] {
    let mut data = MjData::new(model);
    match home_key {
        Some(k) if data.reset_keyframe(k).is_ok() => {}
        _ => data.reset(),
    }
    data.forward();
    let nv = model.nv() as usize;
    let mut m = vec![0.0; nv * nv];
    if data.full_m(&mut m).is_err() {
        return [f64::INFINITY; 12];
    }
    let m = nalgebra::DMatrix::from_row_slice(nv, nv, &m);
    match m.cholesky() {
        Some(c) => {
            let inv = c.inverse();
            std::array::from_fn(|i| {
                let x = inv[(dof_adr[i], dof_adr[i])];
                if x > 0.0 && x.is_finite() { 1.0 / x } else { f64::INFINITY }
            })
        }
        None => [f64::INFINITY; 12],
    }
}
