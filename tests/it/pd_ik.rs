//! PD and inverse kinematics against closed forms, on inline MJCF models.

use mujoco_rs::prelude::*;
use quadcpg::control::leg::TwoLink;
use quadcpg::control::pd::JointCommand;

/// A hinge with known inertia, no gravity, no damping, driven by PD through a motor:
/// I q̈ = kp (q* − q) − kd q̇, whose solution from rest at 0 is the damped second-order step.
#[test]
fn pd_matches_second_order_closed_form() {
    let inertia = 0.02;
    let xml = format!(
        r#"<mujoco><option timestep="0.00001" gravity="0 0 0" integrator="RK4"/>
        <worldbody><body><joint name="j" type="hinge" axis="0 0 1" damping="0" armature="0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 {inertia}"/></body></worldbody>
        <actuator><motor joint="j" ctrlrange="-1000 1000"/></actuator></mujoco>"#
    );
    let model = MjModel::from_xml_string(&xml).unwrap();
    let mut data = MjData::new(&model);
    let (kp, kd, target) = (8.0, 0.1, 0.7);
    let cmd = JointCommand { q_des: target, qd_des: 0.0, kp, kd, tau_ff: 0.0 };
    let wn = (kp / inertia).sqrt();
    let zeta = kd / (2.0 * (kp * inertia).sqrt());
    assert!(zeta < 1.0);
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let mut max_err: f64 = 0.0;
    for _ in 0..200000 {
        let (q, qd) = (data.qpos()[0], data.qvel()[0]);
        data.ctrl_mut()[0] = cmd.torque(q, qd, [-1000.0, 1000.0]);
        data.step();
        let t = data.time();
        let exact = target * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()));
        max_err = max_err.max((data.qpos()[0] - exact).abs());
    }
    // The torque is held over each 10 µs step (zero-order hold), a delay of dt/2: the error is
    // about q̇max·dt/2 per unit of phase, ≈ 14 rad/s · 5 µs · ω_n t ≈ 3e-4 rad over 2 s; well
    // under the 0.7 rad step and any sign or factor error in the PD law.
    assert!(max_err < 5e-4, "max error {max_err}");
}

/// The planar IK of `leg.rs` put into a MuJoCo two-link leg lands its foot on the target.
#[test]
fn inverse_kinematics_lands_the_foot_in_mujoco() {
    let (l1, l2) = (0.21, 0.23);
    let xml = format!(
        r#"<mujoco><worldbody><body name="thigh"><joint name="hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" size="0.01" fromto="0 0 0 0 0 -{l1}"/>
        <body name="calf" pos="0 0 -{l1}"><joint name="knee" type="hinge" axis="0 1 0"/>
        <geom type="capsule" size="0.01" fromto="0 0 0 0 0 -{l2}"/><site name="foot" pos="0 0 -{l2}"/>
        </body></body></worldbody></mujoco>"#
    );
    let model = MjModel::from_xml_string(&xml).unwrap();
    let mut data = MjData::new(&model);
    let leg = TwoLink { thigh: l1, calf: l2 };
    let mut n = 0;
    for i in 0..21 {
        for j in 0..21 {
            let x = -0.2 + 0.4 * i as f64 / 20.0;
            let z = -0.1 - 0.33 * j as f64 / 20.0;
            let (q, clamped) = leg.inverse(x, z);
            if clamped {
                continue;
            }
            data.qpos_mut()[0] = q[0];
            data.qpos_mut()[1] = q[1];
            data.forward_kinematics();
            let p = data.site_xpos()[0];
            assert!((p[0] - x).abs() < 1e-9 && (p[2] - z).abs() < 1e-9 && p[1].abs() < 1e-12, "target ({x}, {z}) got {p:?}");
            n += 1;
        }
    }
    assert!(n > 200);
}

/// The weight feed-forward holds the robot up instead of the PD's deflection: on the built-in
/// model the trot's and the walk's hips sag below their commanded height under the PD alone
/// (the joints need an angle error to carry the weight); with the stance legs' share of the
/// weight fed forward through the foot Jacobians (w = 1), the sag shrinks to under a third, and
/// w = 0.5 lies in between.
#[test]
fn the_weight_feed_forward_takes_the_sag_out_of_the_stance() {
    use quadcpg::{prepare, simulate};
    use std::sync::atomic::AtomicBool;
    for gait in ["trot", "walk"] {
        let sag = |w: f64| {
            let mut spec = super::support::run_args(gait, 10.0);
            spec.overrides.gait.weight_feedforward = Some(w);
            // The feed-forward alone (the walk's balance would take its place).
            spec.overrides.gait.balance = Some(0.0);
            let p = prepare(&spec).unwrap();
            let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
            assert!(!s.metrics.fell, "{gait} w = {w}");
            p.plan.preset.body_height - s.metrics.mean_hip_height_m
        };
        let (s0, s5, s1) = (sag(0.0), sag(0.5), sag(1.0));
        assert!(s0 > 0.005, "{gait}: the PD alone sags {s0} m");
        assert!(s1.abs() < s0 / 3.0 && s5 < s0 && s5 > s1, "{gait}: sag {s0} / {s5} / {s1} m at w = 0 / 0.5 / 1");
    }
}
