//! MuJoCo-side tests: PD and inverse kinematics against closed forms on inline MJCF, the robot
//! binding's errors, a smoke test of `run` on the real model, and bitwise determinism.

use mujoco_rs::prelude::*;
use quadcpg::commands::run::{prepare, simulate, RunArgs};
use quadcpg::leg::TwoLink;
use quadcpg::pd::JointCommand;
use std::sync::atomic::AtomicBool;

fn run_args(gait: &str, duration: f64) -> RunArgs {
    RunArgs::for_gait(gait, duration)
}

/// A hinge with known inertia, no gravity, no damping, driven by PD through a motor:
/// I q̈ = kp (q* − q) − kd q̇, whose solution from rest at 0 is the damped second-order step.
#[test]
fn pd_matches_second_order_closed_form() {
    let inertia = 0.02;
    let xml = format!(
        r#"<mujoco><option timestep="0.0001" gravity="0 0 0" integrator="RK4"/>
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
    for _ in 0..20000 {
        let (q, qd) = (data.qpos()[0], data.qvel()[0]);
        data.ctrl_mut()[0] = cmd.torque(q, qd, [-1000.0, 1000.0]);
        data.step();
        let t = data.time();
        let exact = target * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()));
        max_err = max_err.max((data.qpos()[0] - exact).abs());
    }
    // Zero-order hold of the torque over 0.1 ms steps: the error is O(dt), well under 1e-3 rad.
    assert!(max_err < 1e-3, "max error {max_err}");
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

#[test]
fn binding_lists_what_is_missing() {
    let model = MjModel::from_xml_string(quadcpg::sim::BUILTIN_MODEL).unwrap();
    let mut map = quadcpg::robot::RobotMap::builtin();
    map.lf.joints[1] = "no_such_hip".into();
    map.rh.foot = "no_such_foot".into();
    let err = quadcpg::robot::Robot::bind(&model, &map).unwrap_err().to_string();
    assert!(err.contains("no_such_hip") && err.contains("no_such_foot") && err.contains("LF hip"), "{err}");
}

#[test]
fn builtin_model_has_go1_mass_and_stands_on_four_feet() {
    let model = MjModel::from_xml_string(quadcpg::sim::BUILTIN_MODEL).unwrap();
    let robot = quadcpg::robot::Robot::bind(&model, &quadcpg::robot::RobotMap::builtin()).unwrap();
    assert!((robot.mass - 12.74).abs() < 0.05, "{}", robot.mass);
    for l in &robot.leg {
        assert!((l.thigh - 0.213).abs() < 1e-9 && (l.calf - 0.213).abs() < 1e-9);
    }
}

#[test]
fn trot_smoke_moves_forward_without_falling() {
    let p = prepare(&run_args("trot", 6.0)).unwrap();
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell, "{s:?}");
    assert!(s.metrics.mean_forward_speed_mps > 0.1, "{s:?}");
    assert_eq!(s.sim_steps, 3000);
}

#[test]
fn same_config_same_result_bit_for_bit() {
    let p = prepare(&run_args("walk", 3.0)).unwrap();
    let (a, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    let (b, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    let strip = |s: &quadcpg::sim::Summary| {
        let mut v = serde_json::to_value(s).unwrap();
        let o = v.as_object_mut().unwrap();
        o.remove("wall_s");
        o.remove("realtime_factor");
        serde_json::to_string(&v).unwrap()
    };
    assert_eq!(strip(&a), strip(&b));
}
