//! Finding a quadruped's parts without a mapping file: from the kinematic tree, not from names.
//!
//! The base is the body with the (one) free joint. Each direct child subtree of the base that
//! holds hinge joints is a leg candidate; a leg has exactly three hinges along one path (abduction,
//! hip, knee, in that order from the base). The four legs are told apart by where their first
//! hinge sits in the base frame at the zero pose (x > 0 front, y > 0 left). The foot is the
//! colliding geom of the knee's subtree that sits lowest at the zero pose (a sphere if there is
//! one). A keyframe
//! named `home` is the start pose if the model has one. Anything else gets one line saying what
//! was found, and `--robot MAP` names the parts instead.

use mujoco_rs::mujoco_c::mjtJoint;
use mujoco_rs::prelude::*;

use super::bind::{geom_collides, LegNames, RobotMap, LEGS};
use crate::error::{Error, Result};

/// A mapping found from the kinematic tree of `model` (see the module docs).
pub fn discover(model: &MjModel) -> Result<RobotMap> {
    let name = |t: MjtObjBase, id: usize| model.id_to_name(t, id).map(str::to_string);
    let jtype = model.jnt_type();
    let free: Vec<usize> = (0..model.njnt() as usize).filter(|&j| jtype[j] == mjtJoint::mjJNT_FREE).collect();
    if free.len() != 1 {
        return Err(Error::input(format!(
            "cannot find the robot's parts: {} free joints (need exactly one, on the base); name them with --robot MAP",
            free.len()
        )));
    }
    let base = model.jnt_bodyid()[free[0]] as usize;
    let base_name = name(MjtObjBase::mjOBJ_BODY, base)
        .ok_or_else(|| Error::input("cannot find the robot's parts: the base body has no name; name the parts with --robot MAP"))?;
    let parent = model.body_parentid();
    let nbody = model.nbody() as usize;
    let is_under = |mut b: usize, top: usize| loop {
        if b == top {
            return true;
        }
        if b == 0 {
            return false;
        }
        b = parent[b] as usize;
    };
    // Zero pose: base at the origin, every hinge at 0.
    let mut data = MjData::new(model);
    {
        let adr = model.jnt_qposadr()[free[0]] as usize;
        let q = data.qpos_mut();
        for (j, &t) in jtype.iter().enumerate() {
            if t == mjtJoint::mjJNT_HINGE || t == mjtJoint::mjJNT_SLIDE {
                q[model.jnt_qposadr()[j] as usize] = 0.0;
            }
        }
        q[adr..adr + 7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    }
    data.forward_kinematics();
    // Direct children of the base with hinges below them.
    let hinges_under = |top: usize| -> Vec<usize> {
        let mut js: Vec<usize> = (0..model.njnt() as usize)
            .filter(|&j| jtype[j] == mjtJoint::mjJNT_HINGE && is_under(model.jnt_bodyid()[j] as usize, top))
            .collect();
        // From the base outwards: by depth of the joint's body.
        let depth = |mut b: usize| {
            let mut d = 0;
            while b != top {
                b = parent[b] as usize;
                d += 1;
            }
            d
        };
        js.sort_by_key(|&j| (depth(model.jnt_bodyid()[j] as usize), j));
        js
    };
    let mut legs: Vec<(usize, Vec<usize>)> = Vec::new();
    for c in (1..nbody).filter(|&b| parent[b] as usize == base) {
        let js = hinges_under(c);
        if !js.is_empty() {
            legs.push((c, js));
        }
    }
    let found = || legs.iter().map(|(c, js)| format!("{} ({} hinges)", name(MjtObjBase::mjOBJ_BODY, *c).unwrap_or_else(|| format!("body {c}")), js.len())).collect::<Vec<_>>().join(", ");
    if legs.len() != 4 || legs.iter().any(|(_, js)| js.len() != 3) {
        return Err(Error::input(format!(
            "cannot find four legs of three hinges below base '{base_name}' (found {}); name the parts with --robot MAP",
            if legs.is_empty() { "none".to_string() } else { found() }
        )));
    }
    // Each leg's three hinges must lie on one path (each joint's body below the previous one's).
    for (c, js) in &legs {
        let b: Vec<usize> = js.iter().map(|&j| model.jnt_bodyid()[j] as usize).collect();
        if !(is_under(b[1], b[0]) && is_under(b[2], b[1])) {
            return Err(Error::input(format!(
                "cannot tell the leg below '{}' apart: its hinges are not on one path; name the parts with --robot MAP",
                name(MjtObjBase::mjOBJ_BODY, *c).unwrap_or_default()
            )));
        }
    }
    // Which leg is which: the first hinge's anchor in the base frame (the base sits at the origin
    // with identity orientation here, so world = base frame).
    let mut slots: [Option<LegNames>; 4] = Default::default();
    for (_, js) in &legs {
        let anchor = data.xanchor()[js[0]];
        let (front, left) = (anchor[0] > 0.0, anchor[1] > 0.0);
        let slot = match (front, left) {
            (true, true) => 0,
            (true, false) => 1,
            (false, true) => 2,
            (false, false) => 3,
        };
        let mut joints: [String; 3] = Default::default();
        for (k, &j) in js.iter().enumerate() {
            joints[k] = name(MjtObjBase::mjOBJ_JOINT, j).ok_or_else(|| {
                Error::input(format!("cannot name the {} leg's joints: joint {j} has no name; name the parts with --robot MAP", LEGS[slot]))
            })?;
        }
        // The foot: the lowest geom below the knee's body at the zero pose, spheres first.
        let knee_body = model.jnt_bodyid()[js[2]] as usize;
        // Only geoms that can touch anything: a visual copy of the foot (contype = conaffinity
        // = 0) sits at the same place and would never report a contact.
        let geoms: Vec<usize> =
            (0..model.ngeom() as usize).filter(|&g| geom_collides(model, g) && is_under(model.geom_bodyid()[g] as usize, knee_body)).collect();
        let sphere = |g: usize| model.geom_type()[g] == MjtGeomBase::mjGEOM_SPHERE;
        let lowest = |gs: &mut dyn Iterator<Item = usize>| gs.min_by(|&a, &b| data.geom_xpos()[a][2].total_cmp(&data.geom_xpos()[b][2]));
        let foot = lowest(&mut geoms.iter().copied().filter(|&g| sphere(g))).or_else(|| lowest(&mut geoms.iter().copied()));
        let Some(foot) = foot else {
            return Err(Error::input(format!("cannot find the {} foot: no geom below joint '{}'; name it with --robot MAP", LEGS[slot], joints[2])));
        };
        let foot = name(MjtObjBase::mjOBJ_GEOM, foot).or_else(|| name(MjtObjBase::mjOBJ_BODY, model.geom_bodyid()[foot] as usize)).ok_or_else(|| {
            Error::input(format!("cannot name the {} foot (neither its geom nor its body has a name); name it with --robot MAP", LEGS[slot]))
        })?;
        if slots[slot].is_some() {
            return Err(Error::input(format!(
                "cannot tell the legs apart: two legs' first hinges sit on the {} side; name the parts with --robot MAP",
                LEGS[slot]
            )));
        }
        slots[slot] = Some(LegNames { joints, actuators: None, foot, signs: None, offsets: None });
    }
    let [Some(lf), Some(rf), Some(lh), Some(rh)] = slots else {
        return Err(Error::input("cannot tell the legs apart by where they sit; name the parts with --robot MAP"));
    };
    // The keyframe to start from: `home`, else the model's only keyframe (named: the mapping
    // names it), else none (the runner stands the robot on its feet at the stance pose).
    let home_key = model.name_to_id(MjtObjBase::mjOBJ_KEY, "home").map(|_| "home".to_string()).or_else(|| match model.nkey() {
        1 => model.id_to_name(MjtObjBase::mjOBJ_KEY, 0).filter(|n| !n.is_empty()).map(str::to_string),
        _ => None,
    });
    Ok(RobotMap { base: base_name, home_key, lf, rf, lh, rh })
}
