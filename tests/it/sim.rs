//! MuJoCo-side tests: PD and inverse kinematics against closed forms on inline MJCF, the robot
//! binding's errors, a smoke test of `run` on the real model, and bitwise determinism.

use mujoco_rs::prelude::*;
use quadcpg::{prepare, simulate, RunSpec};
use quadcpg::leg::TwoLink;
use quadcpg::pd::JointCommand;
use std::sync::atomic::AtomicBool;

/// `text` (a model or a config) written to file `name` in a folder of its own (per test and process).
fn model_file(test: &str, name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("quadcpg-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn run_args(gait: &str, duration: f64) -> RunSpec {
    RunSpec::for_gait(gait, duration)
}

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

/// Circular distance between two stride fractions.
fn cycle_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(1.0);
    d.min(1.0 - d)
}

/// The issue's acceptance run: 60 s on flat ground, no fall, forward, footfalls as in the gait
/// table (NOTES §5) within 0.05 of a cycle, heading kept within 30°.
fn sixty_seconds(gait: &str, table: [f64; 4], min_speed: f64) {
    sixty_seconds_seeded(gait, table, min_speed, None)
}

fn sixty_seconds_seeded(gait: &str, table: [f64; 4], min_speed: f64, seed: Option<u64>) {
    let mut a = run_args(gait, 60.0);
    a.seed = seed;
    let p = prepare(&a).unwrap();
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    let m = &s.metrics;
    assert!(!m.fell, "{gait} fell: {s:?}");
    assert!(m.mean_forward_speed_mps >= min_speed, "{gait} speed {}", m.mean_forward_speed_mps);
    assert!(m.yaw_change_deg.abs() < 30.0, "{gait} yaw {}", m.yaw_change_deg);
    for leg in 0..4 {
        let d = cycle_dist(m.footfall_phase[leg], table[leg]);
        assert!(d <= 0.05, "{gait} leg {leg}: footfall {} vs {}", m.footfall_phase[leg], table[leg]);
    }
    assert!(m.strides > 50, "{gait}: only {} strides", m.strides);
}

#[test]
fn trot_sixty_seconds_matches_the_gait_table() {
    // NOTES §5: trot p = (0, .5, .5, 0); the default trot must reach 0.3 m/s.
    sixty_seconds("trot", [0.0, 0.5, 0.5, 0.0], 0.3);
}

#[test]
fn lateral_walk_sixty_seconds_matches_the_gait_table() {
    // NOTES §5: lateral-sequence walk p = (0, .5, .75, .25).
    sixty_seconds("walk", [0.0, 0.5, 0.75, 0.25], 0.05);
}

#[test]
fn bound_sixty_seconds_matches_the_gait_table_from_several_starts() {
    // NOTES §5: bound p = (0, 0, .5, .5). The preset's footfall feedback holds the hind pair
    // half a stride after the front pair (without it, 0.23–0.44 depending on the start).
    for seed in [1, 2, 3] {
        sixty_seconds_seeded("bound", [0.0, 0.0, 0.5, 0.5], 0.3, Some(seed));
    }
}

/// Issue 12's acceptance on one seed: every gait of the table runs 60 s without a fall, its
/// footfalls within 0.03 cycle of the table (NOTES §5, written out here), every leg stepping
/// once per CPG cycle (0.98-1.02), the heading within 10°, and the summary's verdict agrees.
#[test]
fn every_gait_walks_as_designed_for_sixty_seconds() {
    let table = [
        ("walk", [0.0, 0.5, 0.75, 0.25]),
        ("walk-diagonal", [0.0, 0.5, 0.25, 0.75]),
        ("trot", [0.0, 0.5, 0.5, 0.0]),
        ("pace", [0.0, 0.5, 0.0, 0.5]),
        ("bound", [0.0, 0.0, 0.5, 0.5]),
        ("gallop-transverse", [0.0, 0.1, 0.5, 0.6]),
        ("gallop-rotary", [0.0, 0.1, 0.6, 0.5]),
        ("pronk", [0.0, 0.0, 0.0, 0.0]),
    ];
    let failures: Vec<String> = std::thread::scope(|sc| {
        let handles: Vec<_> = table
            .iter()
            .map(|(gait, want)| {
                sc.spawn(move || {
                    let p = prepare(&run_args(gait, 60.0)).unwrap();
                    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
                    let m = &s.metrics;
                    let mut bad = Vec::new();
                    if m.fell {
                        bad.push(format!("fell at {:?}", m.fell_at_s));
                    }
                    for leg in 0..4 {
                        let d = cycle_dist(m.footfall_phase[leg], want[leg]);
                        if !(d <= 0.03) {
                            bad.push(format!("leg {leg} footfall {} vs {}", m.footfall_phase[leg], want[leg]));
                        }
                        let n = m.touchdowns_per_cycle[leg];
                        if !(0.98..=1.02).contains(&n) {
                            bad.push(format!("leg {leg} {n} touchdowns per cycle"));
                        }
                    }
                    if m.yaw_change_deg.abs() > 10.0 {
                        bad.push(format!("yaw {}", m.yaw_change_deg));
                    }
                    if bad.is_empty() != s.gait_ok {
                        bad.push(format!("verdict {} with {:?}", s.gait_ok, s.gait_warnings));
                    }
                    bad.iter().map(|b| format!("{gait}: {b}")).collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn pace_and_bound_run_without_error() {
    for g in ["pace", "bound"] {
        let p = prepare(&run_args(g, 10.0)).unwrap();
        let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
        assert!(s.metrics.distance_m > 0.5, "{g}: {s:?}");
    }
}

#[test]
fn walk_to_trot_transition_within_sixty_seconds_without_falling() {
    let mut a = run_args("walk", 60.0);
    a.omega1_ramp = Some(quadcpg::spec::OmegaPair { start: 11.0, end: 15.7 });
    a.transitions = vec!["trot@13.5".parse().unwrap()];
    let p = prepare(&a).unwrap();
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell, "{s:?}");
    assert_eq!(s.transitions.len(), 1);
    let t = &s.transitions[0];
    assert_eq!((t.from, t.to), ("walk", "trot"));
    // ω₁ crosses 13.5 at t = 60 (13.5 − 11) / 4.7 ≈ 31.9 s.
    assert!((t.t_start - 60.0 * 2.5 / 4.7).abs() < 0.01, "{t:?}");
    let strides = t.strides.expect("the trot locked");
    assert!(strides <= 10, "{t:?}");
    // The last tick samples the ramp one control step before its end.
    assert!((s.omega1 - 15.7).abs() < 1e-3, "{}", s.omega1);
    // Each gait's part, measured on its own: the walk before the switch, the trot after its
    // lock; footfalls against each gait's own table (lateral walk 0, .5, .75, .25; trot 0, .5,
    // .5, 0), not the initial gait's.
    assert_eq!(s.final_gait, "trot");
    assert_eq!(s.segments.len(), 2, "{:?}", s.segments);
    let (w, tr) = (&s.segments[0], &s.segments[1]);
    assert_eq!((w.gait.as_str(), tr.gait.as_str()), ("walk", "trot"));
    assert_eq!(w.target_footfall_phase, [0.0, 0.5, 0.75, 0.25]);
    assert_eq!(tr.target_footfall_phase, [0.0, 0.5, 0.5, 0.0]);
    assert!((w.t_end - t.t_start).abs() < 1e-9 && tr.t_start > t.t_locked.unwrap(), "{w:?} {tr:?} {t:?}");
    assert!((tr.t_end - 60.0).abs() < 1e-6);
    for g in [w, tr] {
        for l in 0..4 {
            // The signed error is the wrapped difference of the two numbers shown.
            let e = (g.footfall_phase[l] - g.target_footfall_phase[l]).rem_euclid(1.0);
            let e = if e >= 0.5 { e - 1.0 } else { e };
            assert!((g.footfall_error_cycles[l] - e).abs() < 1e-12);
            assert!(g.footfall_error_cycles[l].abs() < 0.06, "{} leg {l}: {g:?}", g.gait);
        }
        assert!(g.mean_forward_speed_mps > 0.2, "{g:?}");
    }
    // And the feet walk the trot after the change (the verdict over the trot's segment). (Not
    // faster than the walk: at 13.5-15.7 rad/s the trot takes the mapping of its speed anchors
    // there, a slow trot of duty 0.65: 0.575 m/s against the walk's 0.584 m/s at 11-13.5.)
    assert!(s.gait_ok, "{:?}", s.gait_warnings);
    assert!(s.segments.iter().all(|g| g.t_end > g.t_start));
}

/// The summary's sim time is steps × timestep (not MuJoCo's summed clock, which reads
/// 4.999999999999671 after 2500 steps of 2 ms); one segment without transitions, equal to the
/// whole window, with its footfall error to the target in [−0.5, 0.5).
#[test]
fn duration_is_exact_and_a_plain_run_is_one_segment() {
    let p = prepare(&run_args("trot", 5.0)).unwrap();
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert_eq!(s.duration_s, 5.0);
    assert_eq!(s.sim_steps, 2500);
    assert_eq!(s.segments.len(), 1);
    let g = &s.segments[0];
    assert_eq!(g.footfall_phase, s.metrics.footfall_phase);
    assert_eq!([g.t_start, g.t_end], s.metrics.analysis_window_s);
    assert_eq!(g.footfall_error_cycles, s.footfall_error_cycles);
    assert!(s.footfall_error_cycles.iter().all(|e| (-0.5..0.5).contains(e)));
    assert!((g.mean_forward_speed_mps - s.metrics.mean_forward_speed_mps).abs() < 1e-12);
}

#[test]
fn speed_command_is_held_in_closed_loop() {
    // From the slow trot to the fast one (issue 12): held within 2 % and still a trot.
    let runs: Vec<_> = std::thread::scope(|sc| {
        let hs: Vec<_> = [0.3, 0.9, 2.0]
            .map(|v| {
                sc.spawn(move || {
                    let mut a = run_args("trot", 40.0);
                    a.speed = Some(v);
                    let p = prepare(&a).unwrap();
                    (v, simulate(&p, &mut (), &AtomicBool::new(false)).unwrap().0)
                })
            })
            .into_iter()
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (v, s) in runs {
        assert!(!s.metrics.fell);
        let err = (s.metrics.mean_forward_speed_mps - v).abs() / v;
        assert!(err < 0.02, "commanded {v}, got {}", s.metrics.mean_forward_speed_mps);
        assert!(s.gait_ok, "{v} m/s: {:?}", s.gait_warnings);
    }
}

/// Another quadruped through a `--robot` mapping: the built-in model with every name changed
/// (Unitree-style names) binds through a TOML file and trots like the original.
#[test]
fn a_renamed_model_binds_through_a_mapping_file_and_trots() {
    let dir = std::env::temp_dir().join(format!("quadcpg-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut xml = quadcpg::sim::BUILTIN_MODEL.to_string();
    for (ours, theirs) in [("LF", "FL"), ("RF", "FR"), ("LH", "RL"), ("RH", "RR")] {
        for (a, b) in [("_abd\"", "_hip_joint\""), ("_hip\"", "_thigh_joint\""), ("_knee\"", "_calf_joint\"")] {
            xml = xml.replace(&format!("joint=\"{ours}{a}"), &format!("joint=\"{theirs}{b}"));
            xml = xml.replace(&format!("<joint name=\"{ours}{a}"), &format!("<joint name=\"{theirs}{b}"));
        }
        xml = xml.replace(&format!("\"{ours}_foot\""), &format!("\"{theirs}_toe\""));
    }
    xml = xml.replace("\"trunk\"", "\"base_link\"");
    assert!(!xml.contains("LF_abd\""), "renaming failed");
    let model_path = dir.join("renamed.xml");
    std::fs::write(&model_path, &xml).unwrap();
    let mut toml = String::from("base = \"base_link\"\nhome_key = \"home\"\n");
    for (ours, theirs) in [("LF", "FL"), ("RF", "FR"), ("LH", "RL"), ("RH", "RR")] {
        toml += &format!("[{ours}]\njoints = [\"{theirs}_hip_joint\", \"{theirs}_thigh_joint\", \"{theirs}_calf_joint\"]\nfoot = \"{theirs}_toe\"\n");
    }
    let map_path = dir.join("map.toml");
    std::fs::write(&map_path, &toml).unwrap();
    let mut a = run_args("trot", 6.0);
    a.model = Some(model_path.clone());
    a.robot = Some(map_path.clone());
    let p = prepare(&a).unwrap();
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    let (s0, _) = simulate(&prepare(&run_args("trot", 6.0)).unwrap(), &mut (), &AtomicBool::new(false)).unwrap();
    // Same physics, same names resolved to the same ids: the same run, bit for bit.
    assert_eq!(s.metrics.distance_m, s0.metrics.distance_m);

    // A mapping naming joints the model does not have: one error listing them all.
    std::fs::write(&map_path, toml.replace("FL_thigh_joint", "FL_nope").replace("RR_toe", "RR_nofoot")).unwrap();
    let err = prepare(&a).err().expect("must fail").to_string();
    assert!(err.contains("FL_nope") && err.contains("RR_nofoot") && !err.contains('\n'), "{err}");
    assert!(err.contains("renamed.xml"), "{err}");

    // A position actuator is turned into a torque motor, naming it in a note.
    let pos_xml = xml.replacen("<motor name=\"LF_hip_motor\"", "<position kp=\"50\" name=\"LF_hip_motor\"", 1);
    assert_ne!(pos_xml, xml);
    std::fs::write(&model_path, &pos_xml).unwrap();
    std::fs::write(&map_path, &toml).unwrap();
    let p = prepare(&a).unwrap();
    assert!(p.notes.iter().any(|n| n.contains("LF_hip_motor") && n.contains("turned into torque motors")), "{:?}", p.notes);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without a mapping, the parts of the built-in model are found from its kinematic tree alone:
/// the same names as its own mapping, and so the same run, bit for bit.
#[test]
fn the_built_in_models_parts_are_found_from_its_tree() {
    let model = quadcpg::sim::load_model(None).unwrap();
    let found = quadcpg::robot::discover::discover(&model).unwrap();
    assert_eq!(found, quadcpg::robot::RobotMap::builtin());
    let path = model_file("discover", "copy.xml", quadcpg::sim::BUILTIN_MODEL);
    let mut a = run_args("trot", 4.0);
    a.model = Some(path);
    let (s, _) = simulate(&prepare(&a).unwrap(), &mut (), &AtomicBool::new(false)).unwrap();
    let (s0, _) = simulate(&prepare(&run_args("trot", 4.0)).unwrap(), &mut (), &AtomicBool::new(false)).unwrap();
    assert_eq!(serde_json::to_string(&s.metrics).unwrap(), serde_json::to_string(&s0.metrics).unwrap());
}

/// A model without ground gets a plane at z = 0 (and a note saying so) instead of falling
/// through nothing; with `no_floor` it is kept as it is, and the note says it will fall.
#[test]
fn a_model_without_ground_gets_a_floor() {
    let xml = quadcpg::sim::BUILTIN_MODEL.lines().filter(|l| !l.contains("name=\"floor\"")).collect::<Vec<_>>().join("\n");
    assert_ne!(xml.len(), quadcpg::sim::BUILTIN_MODEL.len());
    let path = model_file("nofloor", "nofloor.xml", &xml);
    let mut a = run_args("trot", 6.0);
    a.model = Some(path.clone());
    let p = prepare(&a).unwrap();
    assert!(p.notes.iter().any(|n| n.contains("no ground") && n.contains("added a plane")), "{:?}", p.notes);
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell && s.metrics.mean_forward_speed_mps > 0.3, "{s:?}");
    a.no_floor = true;
    let p = prepare(&a).unwrap();
    assert!(p.notes.iter().any(|n| n.contains("--no-floor") && n.contains("will fall")), "{:?}", p.notes);
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert!(s.metrics.fell);
}

/// A model whose hip and knee axes point along −y (Mini Cheetah style) and whose abduction axes
/// point along −x is the same robot with its joint angles negated: quadcpg reads the signs from
/// the axes, and the run matches the built-in model's (same physics, up to rounding).
/// Joint zero offsets from the mapping (issue 13): the built-in model with every knee's zero
/// moved by 0.5 rad (MuJoCo's joint `ref`: the XML pose is now at knee angle 0.5, so at angle 0
/// the leg is bent) is rejected without a mapping, and with `offsets = [0, 0, 0.5]` per leg it is
/// the built-in robot again: the same speed and footfalls, targets recorded in the model's angles.
#[test]
fn joint_zero_offsets_from_the_mapping_give_the_same_robot() {
    let xml = quadcpg::sim::BUILTIN_MODEL
        .replace(r#"<joint axis="0 1 0" range="-2.818 -0.888"/>"#, r#"<joint axis="0 1 0" range="-2.318 -0.388" ref="0.5"/>"#)
        .replace("0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8", "0 0.9 -1.3 0 0.9 -1.3 0 0.9 -1.3 0 0.9 -1.3");
    assert!(xml.contains(r#"ref="0.5""#) && xml.contains("-1.3 0 0.9"), "the test's edits did not apply");
    let path = model_file("offsets", "offsets.xml", &xml);
    let mut a = run_args("trot", 6.0);
    a.model = Some(path.clone());
    let err = prepare(&a).err().expect("a bent zero pose must be rejected").to_string();
    assert!(err.contains("does not follow the convention") && err.contains("offsets"), "{err}");
    let mut toml = String::from("base = \"trunk\"\nhome_key = \"home\"\n");
    for l in ["LF", "RF", "LH", "RH"] {
        toml += &format!("[{l}]\njoints = [\"{l}_abd\", \"{l}_hip\", \"{l}_knee\"]\nfoot = \"{l}_foot\"\noffsets = [0.0, 0.0, 0.5]\n");
    }
    let map = model_file("offsets", "map.toml", &toml);
    a.robot = Some(map.clone());
    let p = prepare(&a).unwrap();
    assert_eq!(p.robot.offset, [0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5]);
    let p0 = prepare(&run_args("trot", 6.0)).unwrap();
    for l in 0..4 {
        assert!((p.robot.leg[l].thigh - p0.robot.leg[l].thigh).abs() < 1e-9 && (p.robot.leg[l].calf - p0.robot.leg[l].calf).abs() < 1e-9);
    }
    let mut mem = quadcpg::record::MemoryRecorder::default();
    let mut mem0 = quadcpg::record::MemoryRecorder::default();
    let (s, _) = simulate(&p, &mut mem, &AtomicBool::new(false)).unwrap();
    let (s0, _) = simulate(&p0, &mut mem0, &AtomicBool::new(false)).unwrap();
    let (v, v0) = (s.metrics.mean_forward_speed_mps, s0.metrics.mean_forward_speed_mps);
    assert!((v - v0).abs() < 0.01 * v0, "{v} vs {v0}");
    for l in 0..4 {
        assert!((s.metrics.footfall_phase[l] - s0.metrics.footfall_phase[l]).abs() < 0.02, "{:?} vs {:?}", s.metrics, s0.metrics);
    }
    // Targets recorded in the model's own angles: the knees' are the built-in run's plus the
    // 0.5 offset (at the first frame, before the two runs' rounding can part them).
    let (f, f0) = (&mem.frames[1], &mem0.frames[1]);
    for l in 0..4 {
        let k = 3 * l + 2;
        assert!((f.q_des[k] - (f0.q_des[k] + 0.5)).abs() < 1e-6, "knee {l}: {} vs {} + 0.5", f.q_des[k], f0.q_des[k]);
        assert!((f.q_des[k - 1] - f0.q_des[k - 1]).abs() < 1e-6);
    }
    // A sign that is not ±1 is an input error naming the field.
    std::fs::write(&map, toml.replacen("offsets = [0.0, 0.0, 0.5]", "offsets = [0.0, 0.0, 0.5]\nsigns = [1, 2, 1]", 1)).unwrap();
    let err = prepare(&a).err().expect("must fail").to_string();
    assert!(err.contains("LF.signs[1]"), "{err}");
}

#[test]
fn flipped_joint_axes_give_the_same_robot() {
    let xml = quadcpg::sim::BUILTIN_MODEL
        .replace(r#"<joint axis="1 0 0" range="-0.863 0.863"/>"#, r#"<joint axis="-1 0 0" range="-0.863 0.863"/>"#)
        .replace(r#"<joint axis="0 1 0" range="-0.686 4.501"/>"#, r#"<joint axis="0 -1 0" range="-4.501 0.686"/>"#)
        .replace(r#"<joint axis="0 1 0" range="-2.818 -0.888"/>"#, r#"<joint axis="0 -1 0" range="0.888 2.818"/>"#)
        .replace("0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8", "0 -0.9 1.8 0 -0.9 1.8 0 -0.9 1.8 0 -0.9 1.8");
    assert_eq!(xml.matches("0 -1 0").count(), 2, "the test's edits did not apply");
    let path = model_file("flipped", "flipped.xml", &xml);
    for gait in ["trot", "walk"] {
        let mut a = run_args(gait, 6.0);
        a.model = Some(path.clone());
        // As another model its walk would have the stiffness margin; the built-in rows' gains
        // make it the built-in robot's walk.
        let row = quadcpg::config::GaitPreset::for_gait(gait);
        (a.overrides.gait.kp, a.overrides.gait.kd) = (Some(row.kp), Some(row.kd));
        let p = prepare(&a).unwrap();
        assert_eq!(p.robot.sign, [-1.0; 12]);
        let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
        let (s0, _) = simulate(&prepare(&run_args(gait, 6.0)).unwrap(), &mut (), &AtomicBool::new(false)).unwrap();
        assert!(!s.metrics.fell, "{gait}: {s:?}");
        let (v, v0) = (s.metrics.mean_forward_speed_mps, s0.metrics.mean_forward_speed_mps);
        assert!((v - v0).abs() < 0.02 * v0, "{gait}: {v} vs {v0}");
        for l in 0..4 {
            assert!((s.metrics.footfall_phase[l] - s0.metrics.footfall_phase[l]).abs() < 0.02, "{gait}: {:?} vs {:?}", s.metrics, s0.metrics);
        }
    }
}

/// Position actuators (as MuJoCo Menagerie's Go1 uses: `<position kp=… forcerange=…>`) are turned
/// into torque motors at load, with a note; the torque limit is their forcerange, not their
/// ctrlrange (radians). The built-in model so rewritten runs exactly as the built-in model.
#[test]
fn position_actuators_become_torque_motors_limited_by_forcerange() {
    let xml = quadcpg::sim::BUILTIN_MODEL
        .replace(r#"<motor ctrllimited="true"/>"#, r#"<position ctrllimited="true" forcelimited="true" kp="80" kv="2"/>"#)
        .replace(r#"<motor ctrlrange="-23.7 23.7"/>"#, r#"<position ctrlrange="-3 3" forcerange="-23.7 23.7"/>"#)
        .replace(r#"<motor ctrlrange="-35.55 35.55"/>"#, r#"<position ctrlrange="-3 3" forcerange="-35.55 35.55"/>"#)
        .replace("<motor ", "<position ");
    assert!(!xml.contains("<motor"));
    let path = model_file("position", "position.xml", &xml);
    let mut a = run_args("trot", 4.0);
    a.model = Some(path);
    let p = prepare(&a).unwrap();
    assert!(p.notes.iter().any(|n| n.contains("turned into torque motors") && n.contains("LF_knee")), "{:?}", p.notes);
    let p0 = prepare(&run_args("trot", 4.0)).unwrap();
    assert_eq!(p.robot.torque_range, p0.robot.torque_range);
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    let (s0, _) = simulate(&p0, &mut (), &AtomicBool::new(false)).unwrap();
    assert_eq!(serde_json::to_string(&s.metrics).unwrap(), serde_json::to_string(&s0.metrics).unwrap());
}

/// A motor whose forcerange is tighter than its ctrlrange × gear (Menagerie's Go1: ctrlrange
/// ±45.43, forcerange ±23.7) is limited by the forcerange.
#[test]
fn the_tightest_actuator_limit_is_the_torque_limit() {
    let xml = quadcpg::sim::BUILTIN_MODEL
        .replace(r#"<motor ctrlrange="-23.7 23.7"/>"#, r#"<motor ctrlrange="-45.43 45.43" forcelimited="true" forcerange="-23.7 23.7"/>"#);
    let path = model_file("limits", "limits.xml", &xml);
    let mut a = run_args("trot", 1.0);
    a.model = Some(path);
    let p = prepare(&a).unwrap();
    for i in [0, 1, 3, 4] {
        assert_eq!(p.robot.torque_range[i], [-23.7, 23.7], "joint {i}");
    }
    assert_eq!(p.robot.torque_range[2], [-35.55, 35.55]);
}

/// A visual copy of a foot (no contact bits) sitting just below the real one is not taken for
/// the foot: it would never touch the ground, and no touchdown would ever be seen.
#[test]
fn a_visual_copy_of_the_foot_is_not_the_foot() {
    let xml = quadcpg::sim::BUILTIN_MODEL.replace(
        r#"<geom name="LF_foot" class="foot""#,
        r#"<geom type="sphere" size="0.023" pos="0 0 -0.214" contype="0" conaffinity="0" mass="0"/>
          <geom name="LF_foot" class="foot""#,
    );
    assert_ne!(xml, quadcpg::sim::BUILTIN_MODEL);
    let model = mujoco_rs::prelude::MjModel::from_xml_string(&xml).unwrap();
    let found = quadcpg::robot::discover::discover(&model).unwrap();
    assert_eq!(found.lf.foot, "LF_foot");
}

/// `torque_limited_ticks` counts the control ticks on which some joint's torque sat at its limit:
/// recounted here from the torques the simulation applied, tick by tick; stiffer gains saturate
/// more often.
#[test]
fn torque_limited_ticks_are_counted_from_the_applied_torques() {
    let p = prepare(&run_args("trot", 3.0)).unwrap();
    let mut sim = quadcpg::sim::Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
    let n = (3.0 / p.plan.timestep).round() as usize;
    let mut count = 0;
    for _ in 0..n {
        sim.tick().unwrap();
        let at_limit = (0..12).any(|i| {
            let [lo, hi] = p.robot.torque_range[i];
            sim.tau[i] <= lo || sim.tau[i] >= hi
        });
        count += at_limit as u64;
    }
    let s = sim.summary(1.0, false);
    assert_eq!(s.torque_limited_ticks, count);
    assert!((s.torque_limited_fraction - count as f64 / n as f64).abs() < 1e-12);
    let cfg = model_file("stiff", "stiff.toml", "[gait]\nkp = 2000.0\nkd = 5.0\n");
    let mut a = run_args("trot", 3.0);
    a.config = Some(cfg);
    let (stiff, _) = simulate(&prepare(&a).unwrap(), &mut (), &AtomicBool::new(false)).unwrap();
    assert!(stiff.torque_limited_fraction > s.torque_limited_fraction + 0.1, "{} vs {}", stiff.torque_limited_fraction, s.torque_limited_fraction);
}

/// Dynamic similarity on a robot 1.7 times as long and 4 times as heavy as the built-in one (the
/// built-in model with every length × 1.7, mass × 4, torque limit × 4·1.7, armature × 4·1.7²,
/// damping × 4·1.7^1.5): with no config, the scaled presets carry it, and the speed follows the
/// Froude rule, v ∝ √L (the same Froude number v²/(g h)) — within 5 % of √1.7 times the
/// built-in model's speed — with the footfall pattern kept. Its walk has the margin of a model
/// not tuned here (stiffness × 3, damping × √3 after scaling), so it is set against the built-in
/// model walking with the same margin.
#[test]
fn a_robot_four_times_heavier_and_longer_legged_walks_and_trots_by_similarity() {
    let (s, m) = (1.7f64, 4.0f64);
    let scale_list = |v: &str, k: f64| v.split_whitespace().map(|x| format!("{}", x.parse::<f64>().unwrap() * k)).collect::<Vec<_>>().join(" ");
    let mut xml = String::new();
    for line in quadcpg::sim::BUILTIN_MODEL.lines() {
        let mut l = line.to_string();
        let rewrite = |l: &mut String, attr: &str, k: f64| {
            let key = format!(" {attr}=\"");
            if let Some(i) = l.find(&key) {
                let start = i + key.len();
                let end = start + l[start..].find('"').unwrap();
                let v = scale_list(&l[start..end], k);
                l.replace_range(start..end, &v);
            }
        };
        for a in ["pos", "fromto"] {
            rewrite(&mut l, a, s);
        }
        if !l.contains("type=\"plane\"") && !l.contains("<light") {
            rewrite(&mut l, "size", s);
        }
        rewrite(&mut l, "mass", m);
        rewrite(&mut l, "ctrlrange", m * s);
        rewrite(&mut l, "armature", m * s * s);
        rewrite(&mut l, "damping", m * s * s.sqrt());
        xml.push_str(&l);
        xml.push('\n');
    }
    // The home key: base height × s, joint angles unchanged.
    xml = xml.replace("qpos=\"0 0 0.30 1", &format!("qpos=\"0 0 {} 1", 0.30 * s));
    let path = model_file("big", "big.xml", &xml);
    for gait in ["trot", "walk"] {
        let mut a = run_args(gait, 20.0);
        a.model = Some(path.clone());
        let p = prepare(&a).unwrap();
        let sim = p.plan.robot.similarity.expect("scaled");
        assert!((sim.length - s).abs() < 1e-9 && (sim.mass - m).abs() < 1e-9, "{sim:?}");
        // Contact durations of dynamically similar motions: × s^½.
        let r = &p.plan.robot;
        for (got, builtin) in [(r.min_air_s, 0.05), (r.min_contact_s, 0.03), (r.slow_rise_s, 0.005)] {
            assert!((got - builtin * s.sqrt()).abs() < 1e-12, "{r:?}");
        }
        let mut small_args = run_args(gait, 20.0);
        let builtin_row = quadcpg::config::GaitPreset::for_gait(gait);
        let margin = if gait == "walk" { quadcpg::robot::desc::WALK_STIFFNESS_MARGIN } else { 1.0 };
        // Its torque limits are the built-in's × M·s: the same headroom, the whole margin.
        assert!(r.walk_stiffness.iter().all(|k| (k - quadcpg::robot::desc::WALK_STIFFNESS_MARGIN).abs() < 1e-9), "{:?}", r.walk_stiffness);
        assert!((p.plan.preset.kp / (builtin_row.kp * m * s) - 1.0).abs() < 1e-12, "{gait}: kp {}", p.plan.preset.kp);
        assert!((p.plan.preset.kd / (builtin_row.kd * m * s * s.sqrt()) - 1.0).abs() < 1e-12, "{gait}: kd {}", p.plan.preset.kd);
        assert!(p.plan.preset.stiffness_scale.iter().all(|k| (k - margin).abs() < 1e-9), "{gait}: {:?}", p.plan.preset.stiffness_scale);
        small_args.overrides.gait.kp = Some(builtin_row.kp * margin);
        small_args.overrides.gait.kd = Some(builtin_row.kd * margin.sqrt());
        let (big, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
        let (small, _) = simulate(&prepare(&small_args).unwrap(), &mut (), &AtomicBool::new(false)).unwrap();
        assert!(!big.metrics.fell, "{gait}: {big:?}");
        let ratio = big.metrics.mean_forward_speed_mps / small.metrics.mean_forward_speed_mps;
        assert!((ratio / s.sqrt() - 1.0).abs() < 0.05, "{gait}: speed ratio {ratio}, Froude rule {}", s.sqrt());
        for l in 0..4 {
            assert!(big.footfall_error_cycles[l].abs() < 0.05, "{gait}: {:?}", big.footfall_error_cycles);
        }
    }
}

/// The walks' stiffness margin on another model (× 3) is limited by each joint class's torque
/// headroom against the built-in model's, and the trot's stiffness is × the headroom where it is
/// under 1: the built-in model as a file, its right hind knee's torque limit halved, has the whole
/// walk margin on abduction and hip and half of it on every knee (the class's tightest leg), the
/// trot's knees × 0.5, the other gaits nothing; the built-in model itself has none.
#[test]
fn the_walk_margin_follows_the_torque_headroom() {
    let i = quadcpg::sim::BUILTIN_MODEL.find(r#"<motor name="RH_knee_motor""#).unwrap();
    let mut xml = quadcpg::sim::BUILTIN_MODEL.to_string();
    xml.insert_str(i + r#"<motor "#.len(), r#"ctrlrange="-17.775 17.775" "#);
    let path = model_file("headroom", "weak-knee.xml", &xml);
    let m = quadcpg::robot::desc::WALK_STIFFNESS_MARGIN;
    for (gait, want) in [("walk", [m, m, m / 2.0]), ("walk-diagonal", [m, m, m / 2.0]), ("trot", [1.0, 1.0, 0.5]), ("pace", [1.0; 3])] {
        let mut a = run_args(gait, 1.0);
        a.model = Some(path.clone());
        let p = prepare(&a).unwrap();
        assert_eq!(p.robot.torque_range[11], [-17.775, 17.775], "the test's edit did not apply");
        for j in 0..3 {
            assert!((p.plan.preset.stiffness_scale[j] - want[j]).abs() < 1e-9, "{gait}: {:?}", p.plan.preset.stiffness_scale);
        }
        assert_eq!(prepare(&run_args(gait, 1.0)).unwrap().plan.preset.stiffness_scale, [1.0; 3]);
        // A config's gains are used as given, on every joint.
        a.overrides.gait.kp = Some(100.0);
        assert_eq!(prepare(&a).unwrap().plan.preset.stiffness_scale, [1.0; 3]);
    }
}

/// Soft feet (issue 13): the built-in model with the Go1's soft foot contacts (solimp 0.015 1
/// 0.031, priority 1, condim 6: the feet sink about 18 mm standing, the built-in's 1 mm) is
/// measured as sinking, its swing raised by that
/// sink beyond the built-in model's, and it walks and trots as designed; with the raise taken
/// back (the step height forced to the preset's) its walk drags the hind feet.
#[test]
fn soft_feet_are_measured_and_the_swing_clears_them() {
    let xml = quadcpg::sim::BUILTIN_MODEL.replace(r#"class="foot" type="sphere""#, r#"class="foot" solimp="0.015 1 0.031" priority="1" condim="6" type="sphere""#);
    assert_eq!(xml.matches("solimp").count(), 4, "the test's edit did not apply");
    let path = model_file("soft", "soft.xml", &xml);
    let runs: Vec<_> = std::thread::scope(|sc| {
        let hs: Vec<_> = [("walk", None), ("trot", None), ("walk", Some(0.05))]
            .map(|(gait, h)| {
                let path = path.clone();
                sc.spawn(move || {
                    let mut a = run_args(gait, 20.0);
                    a.model = Some(path);
                    a.overrides.gait.step_height = h;
                    // The built-in rows' gains, without another model's walk margin (stiffer, the
                    // walk lifts its hind feet clear without the raise too: measured).
                    let row = quadcpg::config::GaitPreset::for_gait(gait);
                    (a.overrides.gait.kp, a.overrides.gait.kd) = (Some(row.kp), Some(row.kd));
                    let p = prepare(&a).unwrap();
                    let sink = p.plan.robot.foot_sink_m;
                    assert!((p.plan.robot.step_height_extra_m - (sink - 0.001)).abs() < 5e-4, "{:?}", p.plan.robot);
                    let height = p.plan.preset.step_height;
                    (gait, h, sink, height, simulate(&p, &mut (), &AtomicBool::new(false)).unwrap().0)
                })
            })
            .into_iter()
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (gait, forced, sink, height, s) in runs {
        assert!(sink > 0.012 && sink < 0.03, "sink {sink} m");
        assert!(!s.metrics.fell, "{gait}: {s:?}");
        match forced {
            None => {
                // The preset's step height (built-in: 0.05 m) plus the sink beyond the built-in's.
                // The built-in model sinks about 1 mm.
                assert!((height - (0.05 + sink - 0.001)).abs() < 5e-4, "{gait}: step height {height}");
                assert!(s.gait_ok, "{gait}: {:?}", s.gait_warnings);
            }
            Some(_) => assert!(!s.gait_ok && s.metrics.touchdowns_per_cycle[2] < 0.5, "{gait} without the raise: {:?} {:?}", s.gait_warnings, s.metrics.touchdowns_per_cycle),
        }
    }
}
