//! The robot binding on the built-in model and on edited copies of it: what is missing, parts
//! found from the tree, mappings, zero offsets, flipped axes, actuators made torque motors, torque
//! limits, feet, and the torque-limit count.

use mujoco_rs::prelude::*;
use quadcpg::{prepare, simulate};
use std::sync::atomic::AtomicBool;

use super::support::{model_file, run_args};

#[test]
fn binding_lists_what_is_missing() {
    let model = MjModel::from_xml_string(quadcpg::robot::model::BUILTIN_MODEL).unwrap();
    let mut map = quadcpg::robot::RobotMap::builtin();
    map.lf.joints[1] = "no_such_hip".into();
    map.rh.foot = "no_such_foot".into();
    let err = quadcpg::robot::Robot::bind(&model, &map).unwrap_err().to_string();
    assert!(err.contains("no_such_hip") && err.contains("no_such_foot") && err.contains("LF hip"), "{err}");
}

#[test]
fn builtin_model_has_go1_mass_and_stands_on_four_feet() {
    let model = MjModel::from_xml_string(quadcpg::robot::model::BUILTIN_MODEL).unwrap();
    let robot = quadcpg::robot::Robot::bind(&model, &quadcpg::robot::RobotMap::builtin()).unwrap();
    assert!((robot.mass - 12.74).abs() < 0.05, "{}", robot.mass);
    for l in &robot.leg {
        assert!((l.thigh - 0.213).abs() < 1e-9 && (l.calf - 0.213).abs() < 1e-9);
    }
}

/// Another quadruped through a `--robot` mapping: the built-in model with every name changed
/// (Unitree-style names) binds through a TOML file and trots like the original.
#[test]
fn a_renamed_model_binds_through_a_mapping_file_and_trots() {
    let dir = std::env::temp_dir().join(format!("quadcpg-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut xml = quadcpg::robot::model::BUILTIN_MODEL.to_string();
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
    let model = quadcpg::robot::model::load_model(None).unwrap();
    let found = quadcpg::robot::discover::discover(&model).unwrap();
    assert_eq!(found, quadcpg::robot::RobotMap::builtin());
    let path = model_file("discover", "copy.xml", quadcpg::robot::model::BUILTIN_MODEL);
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
    let xml = quadcpg::robot::model::BUILTIN_MODEL.lines().filter(|l| !l.contains("name=\"floor\"")).collect::<Vec<_>>().join("\n");
    assert_ne!(xml.len(), quadcpg::robot::model::BUILTIN_MODEL.len());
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
/// Joint zero offsets: the built-in model with every knee's zero moved by 0.5 rad (MuJoCo's
/// joint `ref`: the XML pose is now at knee angle 0.5, so at angle 0 the leg is bent) gets its
/// offsets from the kinematic chain without a mapping, and with `offsets = [0, 0, 0.5]` per leg
/// it is the built-in robot again: the same speed and footfalls, targets recorded in the model's
/// angles.
#[test]
fn joint_zero_offsets_from_the_mapping_give_the_same_robot() {
    let xml = quadcpg::robot::model::BUILTIN_MODEL
        .replace(r#"<joint axis="0 1 0" range="-2.818 -0.888"/>"#, r#"<joint axis="0 1 0" range="-2.318 -0.388" ref="0.5"/>"#)
        .replace("0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8", "0 0.9 -1.3 0 0.9 -1.3 0 0.9 -1.3 0 0.9 -1.3");
    assert!(xml.contains(r#"ref="0.5""#) && xml.contains("-1.3 0 0.9"), "the test's edits did not apply");
    let path = model_file("offsets", "offsets.xml", &xml);
    let mut a = run_args("trot", 6.0);
    a.model = Some(path.clone());
    // Without a mapping the offsets come from the chain: the knee's zero is 0.5 rad from the
    // straight leg (to rounding), said in a note.
    let auto = prepare(&a).unwrap();
    for l in 0..4 {
        assert!(auto.robot.offset[3 * l + 1].abs() < 1e-9 && (auto.robot.offset[3 * l + 2] - 0.5).abs() < 1e-9, "{:?}", auto.robot.offset);
    }
    assert!(auto.notes.iter().any(|n| n.contains("zero offsets computed from the kinematic chain")), "{:?}", auto.notes);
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
    let xml = quadcpg::robot::model::BUILTIN_MODEL
        .replace(r#"<joint axis="1 0 0" range="-0.863 0.863"/>"#, r#"<joint axis="-1 0 0" range="-0.863 0.863"/>"#)
        .replace(r#"<joint axis="0 1 0" range="-0.686 4.501"/>"#, r#"<joint axis="0 -1 0" range="-4.501 0.686"/>"#)
        .replace(r#"<joint axis="0 1 0" range="-2.818 -0.888"/>"#, r#"<joint axis="0 -1 0" range="0.888 2.818"/>"#)
        .replace("0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8", "0 -0.9 1.8 0 -0.9 1.8 0 -0.9 1.8 0 -0.9 1.8");
    assert_eq!(xml.matches("0 -1 0").count(), 2, "the test's edits did not apply");
    let path = model_file("flipped", "flipped.xml", &xml);
    for gait in ["trot", "walk"] {
        let mut a = run_args(gait, 6.0);
        a.model = Some(path.clone());
        // As another model its walk would have the stiffness margin and the weight feed-forward
        // instead of the balance; the built-in rows' gains, none and the row's balance make it
        // the built-in robot's walk (the balance's torques through the flipped joints).
        let row = gait.parse::<quadcpg::Gait>().unwrap().preset();
        (a.overrides.gait.kp, a.overrides.gait.kd) = (Some(row.kp), Some(row.kd));
        a.overrides.gait.weight_feedforward = Some(row.weight_feedforward);
        a.overrides.gait.balance = Some(row.balance);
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
    let xml = quadcpg::robot::model::BUILTIN_MODEL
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
    let xml = quadcpg::robot::model::BUILTIN_MODEL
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
    let xml = quadcpg::robot::model::BUILTIN_MODEL.replace(
        r#"<geom name="LF_foot" class="foot""#,
        r#"<geom type="sphere" size="0.023" pos="0 0 -0.214" contype="0" conaffinity="0" mass="0"/>
          <geom name="LF_foot" class="foot""#,
    );
    assert_ne!(xml, quadcpg::robot::model::BUILTIN_MODEL);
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

/// Model intake (the built-in model edited as the models people download differ from it): no
/// actuators at all (a learning framework's model) gets torque motors and walks; actuators
/// listed in another order than the joints run bit for bit as the original; a keyframe named
/// otherwise (the only one) is the start; no keyframe at all starts standing on the feet.
#[test]
fn models_without_actuators_reordered_or_without_home_key_run() {
    let builtin = quadcpg::robot::model::BUILTIN_MODEL;
    let start = builtin.find("  <actuator>").unwrap();
    let end = builtin.find("  </actuator>").unwrap() + "  </actuator>".len();
    let (head, motors, tail) = (&builtin[..start], &builtin[start..end], &builtin[end..]);
    let run = |name: &str, text: &str| {
        let mut spec = run_args("trot", 6.0);
        spec.model = Some(model_file("intake", name, text));
        let p = prepare(&spec).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
        (p.notes.clone(), s)
    };
    let (_, original) = run("copy.xml", builtin);
    // No actuators: motors added, said in one note, and the trot stands and goes forward.
    let (notes, bare) = run("bare.xml", &format!("{head}{tail}"));
    assert!(notes.iter().any(|n| n.contains("12 leg joints have no actuator")), "{notes:?}");
    assert!(!bare.metrics.fell && bare.metrics.mean_forward_speed_mps > 0.2, "{:?}", bare.metrics);
    // Actuators in reverse order: the same run.
    let mut lines: Vec<&str> = motors.lines().collect();
    let n = lines.len();
    lines[1..n - 1].reverse();
    let (_, reordered) = run("reordered.xml", &format!("{head}{}{tail}", lines.join("\n")));
    assert_eq!(serde_json::to_value(&reordered.metrics).unwrap(), serde_json::to_value(&original.metrics).unwrap());
    // The only keyframe, named `standing`: the same start, the same run.
    let (_, standing) = run("standing.xml", &builtin.replace("key name=\"home\"", "key name=\"standing\""));
    assert_eq!(serde_json::to_value(&standing.metrics).unwrap(), serde_json::to_value(&original.metrics).unwrap());
    // No keyframe: the base of the file sits where the body is declared; the run starts on its feet.
    let k0 = builtin.find("  <keyframe>").unwrap();
    let k1 = builtin.find("  </keyframe>").unwrap() + "  </keyframe>".len();
    let (_, nokey) = run("nokey.xml", &format!("{}{}", &builtin[..k0], &builtin[k1..]));
    assert!(!nokey.metrics.fell && nokey.metrics.mean_forward_speed_mps > 0.2, "{:?}", nokey.metrics);
}

/// A Go1-sized quadruped written as a URDF the way simulator packages ship them: a root link
/// fixed to the world (no floating joint), no actuators (effort limits on the joints), fixed
/// foot links, meshes by a relative path and by `package://`, a COLLADA mesh MuJoCo cannot
/// read, and a massless frame link. It loads, gets a free joint, motors at the efforts, a
/// floor, its feet found on the foot links, and trots.
#[test]
fn a_urdf_as_packages_ship_it_loads_and_trots() {
    let dir = std::env::temp_dir().join(format!("quadcpg-urdf-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    // A box mesh 0.04 × 0.04 × 0.213 m hanging from its origin (OBJ), and a "COLLADA" file.
    let (a, h) = (0.02, 0.213);
    let mut obj = String::new();
    for x in [-a, a] {
        for y in [-a, a] {
            for z in [0.0, -h] {
                obj.push_str(&format!("v {x} {y} {z}\n"));
            }
        }
    }
    for f in ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"] {
        obj.push_str(&format!("f {f}\n"));
    }
    std::fs::write(dir.join("meshes/thigh.obj"), obj).unwrap();
    std::fs::write(dir.join("meshes/shell.dae"), "<COLLADA/>").unwrap();
    let inertial = |m: f64, i: f64| format!("<inertial><origin xyz=\"0 0 0\"/><mass value=\"{m}\"/><inertia ixx=\"{i}\" ixy=\"0\" ixz=\"0\" iyy=\"{i}\" iyz=\"0\" izz=\"{i}\"/></inertial>");
    let mut urdf = String::from("<?xml version=\"1.0\"?>\n<robot name=\"testbot\">\n");
    urdf.push_str(&format!(
        "<link name=\"base\">{}<collision><geometry><box size=\"0.376 0.0935 0.114\"/></geometry></collision>\
         <collision><geometry><mesh filename=\"package://testbot/meshes/shell.dae\"/></geometry></collision></link>\n",
        inertial(5.2, 0.02)
    ));
    urdf.push_str("<link name=\"imu\"/>\n<joint name=\"imu_joint\" type=\"fixed\"><parent link=\"base\"/><child link=\"imu\"/></joint>\n");
    for (i, (leg, x, y)) in [("FL", 0.1881f64, 0.04675f64), ("FR", 0.1881, -0.04675), ("RL", -0.1881, 0.04675), ("RR", -0.1881, -0.04675)].into_iter().enumerate() {
        let side = y.signum() * 0.08;
        let thigh_mesh = if i % 2 == 0 { "../meshes/thigh.obj".to_string() } else { "package://testbot/meshes/thigh.obj".to_string() };
        urdf.push_str(&format!(
            "<link name=\"{leg}_hip\">{}<collision><origin xyz=\"0 {} 0\" rpy=\"1.5708 0 0\"/><geometry><cylinder radius=\"0.046\" length=\"0.04\"/></geometry></collision></link>\n\
             <joint name=\"{leg}_hip_joint\" type=\"revolute\"><origin xyz=\"{x} {y} 0\"/><parent link=\"base\"/><child link=\"{leg}_hip\"/><axis xyz=\"1 0 0\"/><limit lower=\"-0.863\" upper=\"0.863\" effort=\"23.7\" velocity=\"30\"/></joint>\n\
             <link name=\"{leg}_thigh\">{}<collision><geometry><mesh filename=\"{thigh_mesh}\"/></geometry></collision></link>\n\
             <joint name=\"{leg}_thigh_joint\" type=\"revolute\"><origin xyz=\"0 {side} 0\"/><parent link=\"{leg}_hip\"/><child link=\"{leg}_thigh\"/><axis xyz=\"0 1 0\"/><limit lower=\"-0.686\" upper=\"4.501\" effort=\"23.7\" velocity=\"30\"/></joint>\n\
             <link name=\"{leg}_calf\">{}<collision><origin xyz=\"0 0 -0.1065\"/><geometry><box size=\"0.016 0.016 0.213\"/></geometry></collision></link>\n\
             <joint name=\"{leg}_calf_joint\" type=\"revolute\"><origin xyz=\"0 0 -0.213\"/><parent link=\"{leg}_thigh\"/><child link=\"{leg}_calf\"/><axis xyz=\"0 1 0\"/><limit lower=\"-2.818\" upper=\"-0.888\" effort=\"35.55\" velocity=\"20\"/></joint>\n\
             <link name=\"{leg}_foot\">{}<collision><geometry><sphere radius=\"0.023\"/></geometry></collision></link>\n\
             <joint name=\"{leg}_foot_fixed\" type=\"fixed\"><origin xyz=\"0 0 -0.213\"/><parent link=\"{leg}_calf\"/><child link=\"{leg}_foot\"/></joint>\n",
            inertial(0.68, 1e-3),
            y.signum() * 0.055,
            inertial(1.0, 5e-3),
            inertial(0.2, 1e-3),
            inertial(0.03, 1e-5),
        ));
    }
    urdf.push_str("</robot>\n");
    let path = dir.join("urdf/testbot.urdf");
    std::fs::write(&path, urdf).unwrap();
    let mut spec = run_args("trot", 6.0);
    spec.model = Some(path.clone());
    let p = prepare(&spec).unwrap_or_else(|e| panic!("{e}"));
    assert!(p.notes.iter().any(|n| n.contains("12 leg joints have no actuator")), "{:?}", p.notes);
    assert!(p.notes.iter().any(|n| n.contains("no ground")), "{:?}", p.notes);
    // Motors at the URDF's efforts; the feet on the foot links (fused into the calves).
    assert_eq!(p.robot.torque_range[2], [-35.55, 35.55]);
    for l in 0..4 {
        let name = p.model.id_to_name(MjtObjBase::mjOBJ_GEOM, p.robot.foot_geom[l]).unwrap_or("?").to_string();
        assert!(name.ends_with("_foot_geom1"), "leg {l}: foot {name}");
    }
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell && s.metrics.mean_forward_speed_mps > 0.2, "{:?} {:?}", s.metrics, s.gait_warnings);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Knees that bend forward (HyQ's hind legs, ANYmal's X configuration), read from the knee's
/// joint range: the built-in model with its hind knees' ranges mirrored to positive angles
/// binds them as forward knees, stands on them (the IK's other branch: the hind knee angles of
/// the first targets are positive) and trots.
#[test]
fn forward_knees_are_read_from_the_joint_range() {
    let xml = quadcpg::robot::model::BUILTIN_MODEL
        .replace(r#"<joint name="LH_knee" class="knee"/>"#, r#"<joint name="LH_knee" class="knee" range="0.888 2.818"/>"#)
        .replace(r#"<joint name="RH_knee" class="knee"/>"#, r#"<joint name="RH_knee" class="knee" range="0.888 2.818"/>"#)
        .replace("0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8", "0 0.9 -1.8 0 0.9 -1.8 0 -0.9 1.8 0 -0.9 1.8");
    assert_eq!(xml.matches(r#"range="0.888 2.818""#).count(), 2, "the test's edits did not apply");
    let mut a = run_args("trot", 6.0);
    a.model = Some(model_file("knees", "knees.xml", &xml));
    let p = prepare(&a).unwrap();
    assert_eq!(p.robot.knee_forward, [false, false, true, true]);
    assert!(p.notes.iter().any(|n| n.contains("knees that bend forward") && n.contains("LH, RH")), "{:?}", p.notes);
    let mut mem = quadcpg::record::MemoryRecorder::default();
    let (s, _) = simulate(&p, &mut mem, &AtomicBool::new(false)).unwrap();
    let q = &mem.frames[1].q_des;
    assert!(q[2] < 0.0 && q[5] < 0.0 && q[8] > 0.0 && q[11] > 0.0, "knee targets {q:?}");
    assert!(!s.metrics.fell && s.metrics.mean_forward_speed_mps > 0.2, "{:?}", s.metrics);
}

/// Each leg joint's effective inertia, 1 / (M⁻¹)ᵢᵢ, measured another way: with gravity, contacts
/// and passive forces off and the robot at rest in its start pose, a unit torque on the joint
/// alone gives it an acceleration of (M⁻¹)ᵢᵢ (MuJoCo's forward dynamics).
#[test]
fn the_joint_inertia_is_the_inverse_mass_matrix_diagonal() {
    let p = prepare(&run_args("trot", 1.0)).unwrap();
    let mut model = quadcpg::robot::model::load_model(None).unwrap();
    let opt = model.opt_mut();
    opt.disableflags |= (MjtDisableBit::mjDSBL_GRAVITY as i32) | (MjtDisableBit::mjDSBL_CONTACT as i32) | (MjtDisableBit::mjDSBL_SPRING as i32) | (MjtDisableBit::mjDSBL_DAMPER as i32);
    for i in 0..12 {
        let mut data = MjData::new(&model);
        data.reset_keyframe(p.robot.home_key.unwrap()).unwrap();
        let dof = p.robot.dof_adr[i];
        data.qfrc_applied_mut()[dof] = 1.0;
        data.forward();
        let measured = 1.0 / data.qacc()[dof];
        let rel = (measured - p.robot.inertia[i]).abs() / measured;
        assert!(rel < 1e-9, "{}: {measured} vs {}", p.robot.joint_names[i], p.robot.inertia[i]);
        // Armature included: the knee's is at least its 0.01 kg·m².
        assert!(p.robot.inertia[i] > 0.01);
    }
}

/// The built-in robot without its armature: the knees' inertia falls from 0.013 to 0.003 kg·m²,
/// and the trot's kd 3 at the 2 ms step is past the one-joint stability bound itself
/// (h kd / I = 2.03 > 2). The run halves the model's timestep (the largest fraction at which
/// kp + 2 kd / h ≤ 3 I / h² holds on every joint), says so in one line, and trots as designed; a
/// timestep given on the command line is kept.
#[test]
fn a_timestep_too_long_for_the_gains_is_divided_and_said() {
    let xml = quadcpg::robot::model::BUILTIN_MODEL.replace(r#"<joint armature="0.01" damping="0.1"/>"#, r#"<joint armature="0" damping="0.1"/>"#);
    assert_ne!(xml, quadcpg::robot::model::BUILTIN_MODEL);
    let mut spec = run_args("trot", 12.0);
    spec.model = Some(model_file("pd-timestep", "no-armature.xml", &xml));
    let p = prepare(&spec).unwrap();
    assert_eq!(p.plan.timestep, 0.001);
    assert!(p.notes.iter().any(|n| n.contains("timestep 2.0000 ms → 1.0000 ms (1/2)") && n.contains("LF_knee")), "{:?}", p.notes);
    assert!(!p.notes.iter().any(|n| n.contains("scaled down, damping ratio kept")), "{:?}", p.notes);
    let (s, _) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert!(s.gait_ok && !s.metrics.fell, "{:?}", s.gait_warnings);
    spec.timestep = Some(0.002);
    let kept = prepare(&spec).unwrap();
    assert_eq!(kept.plan.timestep, 0.002);
    assert!(kept.notes.iter().any(|n| n.contains("scaled down, damping ratio kept")), "{:?}", kept.notes);
}

/// Light lower legs without armature and the gains scaled from the built-in robot: an explicit PD
/// is past its stability limit on the knees even at 1/8 of the 2 ms step (kp + 2 kd / h ≫ 3 I / h²).
/// The run says so in one note, with the gains it used instead (scaled down, the damping ratio
/// kept), and does not diverge (it may fall: the knees are soft). The built-in model with nothing
/// changed: no note.
#[test]
fn gains_past_the_explicit_pd_limit_are_scaled_and_said() {
    let light = quadcpg::robot::model::BUILTIN_MODEL
        .replace(r#"<joint armature="0.01" damping="0.1"/>"#, r#"<joint armature="0" damping="0.1"/>"#)
        .replace(r#"fromto="0 0 0 0 0 -0.19" mass="0.166""#, r#"fromto="0 0 0 0 0 -0.19" mass="0.02""#)
        .replace(r#"pos="0 0 -0.213" mass="0.03""#, r#"pos="0 0 -0.213" mass="0.005""#);
    assert_ne!(light, quadcpg::robot::model::BUILTIN_MODEL);
    let mut spec = run_args("trot", 3.0);
    spec.model = Some(model_file("pd-limit", "light-legs.xml", &light));
    let p = prepare(&spec).unwrap();
    let note = p.notes.iter().find(|n| n.contains("explicit PD")).unwrap_or_else(|| panic!("{:?}", p.notes));
    assert!(note.contains("LF_knee") && note.contains("RH_knee"), "{note}");
    let h = p.plan.timestep * p.plan.substeps as f64;
    for i in [2, 5, 8, 11] {
        let lim = quadcpg::control::pd::PdLimit::new(p.robot.inertia[i], h);
        assert!(lim.limits(p.plan.preset.kp, p.plan.preset.kd), "{}", p.robot.joint_names[i]);
    }
    // Stable: the run ends without a physics error (it may fall: the knees are soft now).
    let out = simulate(&p, &mut (), &AtomicBool::new(false));
    assert!(out.is_ok(), "{:?}", out.err());
    // The built-in model: every joint within its limit, no note.
    let b = prepare(&run_args("trot", 1.0)).unwrap();
    assert!(!b.notes.iter().any(|n| n.contains("explicit PD")), "{:?}", b.notes);
}
