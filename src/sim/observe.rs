//! Observation and divergence checks: functions of the model and data, read after the physics
//! steps of a control tick (stage 4 of [`crate::sim`]). They allocate nothing.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

use crate::error::{Error, Result};
use crate::record::FootFrame;
use crate::robot::Robot;

/// Joint speed beyond which the built-in model is considered diverged, rad/s (other robots:
/// [`crate::robot::RobotDesc::max_joint_speed`]).
pub const MAX_JOINT_SPEED: f64 = crate::robot::reference::MAX_JOINT_SPEED;

/// MuJoCo's warnings that mean the simulation is unstable; any of them ends the run. A NaN or
/// huge control (`mjWARN_BADCTRL`, e.g. from a CPG driven too fast for the control rate) would
/// otherwise be zeroed by MuJoCo and the run would go on, silently wrong.
pub const UNSTABLE_WARNINGS: [(MjtWarning, &str); 4] = [
    (MjtWarning::mjWARN_BADQACC, "bad accelerations"),
    (MjtWarning::mjWARN_BADQVEL, "a bad velocity"),
    (MjtWarning::mjWARN_BADQPOS, "a bad position"),
    (MjtWarning::mjWARN_BADCTRL, "a NaN, infinite or huge control"),
];

/// MuJoCo's counts of the [`UNSTABLE_WARNINGS`] now (compare later ones against them).
pub fn warning_counts(data: &MjData<impl ModelType>) -> [i32; 4] {
    UNSTABLE_WARNINGS.map(|(w, _)| data.warning()[w as usize].number)
}

/// An [`Error::Physics`] when MuJoCo warned of instability since `warnings0`, the state is not
/// finite, or a leg joint moves faster than `max_joint_speed` (rad/s).
pub fn check_divergence(data: &MjData<impl ModelType>, robot: &Robot, warnings0: &[i32; 4], max_joint_speed: f64) -> Result<()> {
    let t = data.time();
    for ((w, what), n0) in UNSTABLE_WARNINGS.iter().zip(warnings0) {
        if data.warning()[*w as usize].number > *n0 {
            return Err(Error::Physics { t, reason: format!("MuJoCo reported {what} ({w:?})") });
        }
    }
    if data.qpos().iter().any(|v| !v.is_finite()) || data.qvel().iter().any(|v| !v.is_finite()) {
        return Err(Error::Physics { t, reason: "the state became NaN or infinite".into() });
    }
    let qvel = data.qvel();
    if let Some(i) = (0..12).find(|&i| qvel[robot.dof_adr[i]].abs() > max_joint_speed) {
        return Err(Error::Physics {
            t,
            reason: format!("joint '{}' moved at {:.0} rad/s (limit {max_joint_speed:.0})", robot.joint_names[i], qvel[robot.dof_adr[i]]),
        });
    }
    Ok(())
}

/// Foot contacts: fills `feet` (contact point and the ground's force on each foot, world frame)
/// and returns the normal force per foot (N) and whether a non-foot part of the base touches the
/// ground (a fall).
pub fn foot_contacts(model: &MjModel, data: &MjData<impl ModelType>, robot: &Robot, feet: &mut [FootFrame; 4]) -> ([f64; 4], bool) {
    let mut normal = [0.0; 4];
    let mut body_contact = false;
    for f in feet.iter_mut() {
        f.contact = false;
        f.force = [0.0; 3];
    }
    let ncon = data.ncon() as usize;
    for c in 0..ncon {
        let con = &data.contact()[c];
        let (g1, g2) = (con.geom[0] as usize, con.geom[1] as usize);
        let leg1 = robot.foot_geom.iter().position(|&g| g == g1);
        let leg2 = robot.foot_geom.iter().position(|&g| g == g2);
        let own1 = robot.owns_geom(model, g1);
        let own2 = robot.owns_geom(model, g2);
        let (leg, sign) = match (leg1, leg2, own1, own2) {
            (Some(l), _, _, false) => (l, -1.0),
            (_, Some(l), false, _) => (l, 1.0),
            _ => {
                // A non-foot part of the base touching the ground is a fall.
                let base = robot.base_body as i32;
                if own1 != own2 && (model.geom_bodyid()[g1] == base || model.geom_bodyid()[g2] == base) {
                    body_contact = true;
                }
                continue;
            }
        };
        let f = data.contact_force(c);
        let fr = con.frame;
        // Contact frame rows: normal, tangent 1, tangent 2; the force acts on geom2.
        let world = [
            sign * (fr[0] * f[0] + fr[3] * f[1] + fr[6] * f[2]),
            sign * (fr[1] * f[0] + fr[4] * f[1] + fr[7] * f[2]),
            sign * (fr[2] * f[0] + fr[5] * f[1] + fr[8] * f[2]),
        ];
        normal[leg] += f[0];
        let foot = &mut feet[leg];
        foot.contact = true;
        foot.pos = con.pos;
        for k in 0..3 {
            foot.force[k] += world[k];
        }
    }
    (normal, body_contact)
}

/// Base position (m) and orientation (w, x, y, z) from `qpos`.
pub fn base_pose(data: &MjData<impl ModelType>, robot: &Robot) -> ([f64; 3], [f64; 4]) {
    let q = data.qpos();
    let b = robot.base_qpos;
    ([q[b], q[b + 1], q[b + 2]], [q[b + 3], q[b + 4], q[b + 5], q[b + 6]])
}

/// Base velocity along and across (left positive) the heading `yaw` (rad), m/s.
pub fn planar_velocity(data: &MjData<impl ModelType>, robot: &Robot, yaw: f64) -> (f64, f64) {
    let d = robot.base_dof;
    let (vx, vy) = (data.qvel()[d], data.qvel()[d + 1]);
    let (s, c) = yaw.sin_cos();
    (vx * c + vy * s, -vx * s + vy * c)
}

/// Angular velocity of the base, world axes, rad/s.
pub fn angular_velocity(data: &MjData<impl ModelType>, robot: &Robot) -> [f64; 3] {
    // A free joint's angular velocity is in the body's own frame: turn it into the world's.
    let d = robot.base_dof;
    let w = &data.qvel()[d + 3..d + 6];
    let r = data.xmat()[robot.base_body];
    std::array::from_fn(|k| r[3 * k] * w[0] + r[3 * k + 1] * w[1] + r[3 * k + 2] * w[2])
}

/// Yaw rate of the base (world z component of its angular velocity), rad/s.
pub fn yaw_rate(data: &MjData<impl ModelType>, robot: &Robot) -> f64 {
    angular_velocity(data, robot)[2]
}

/// Mechanical power of the leg joints, W: Σ|τ_i q̇_i| (absolute: negative work costs too) and
/// Σ max(τ_i q̇_i, 0) (positive work only: negative work is not paid for, nor recovered).
pub fn joint_power(data: &MjData<impl ModelType>, robot: &Robot, tau: &[f64; 12]) -> (f64, f64, f64) {
    let qvel = data.qvel();
    let (mut power, mut positive, mut tau_sq) = (0.0, 0.0, 0.0);
    for i in 0..12 {
        let p = tau[i] * qvel[robot.dof_adr[i]];
        power += p.abs();
        positive += p.max(0.0);
        tau_sq += tau[i] * tau[i];
    }
    (power, positive, tau_sq)
}

/// World height (m) of a point at `p` in the base frame, the base at `base_pos` with orientation
/// `quat` (w, x, y, z): the third row of the rotation matrix.
pub fn height_of(base_pos: [f64; 3], quat: [f64; 4], p: [f64; 3]) -> f64 {
    let [w, x, y, z] = quat;
    base_pos[2] + 2.0 * (x * z - w * y) * p[0] + 2.0 * (y * z + w * x) * p[1] + (1.0 - 2.0 * (x * x + y * y)) * p[2]
}
