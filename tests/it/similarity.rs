//! Other robots by dynamic similarity: a robot four times heavier with longer legs, the walks'
//! stiffness margin from the torque headroom, soft feet and the swing that clears them.

use quadcpg::{prepare, simulate};
use std::sync::atomic::AtomicBool;

use super::support::{model_file, run_args};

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
    for line in quadcpg::robot::model::BUILTIN_MODEL.lines() {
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
        let builtin_row = gait.parse::<quadcpg::Gait>().unwrap().preset();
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
    let i = quadcpg::robot::model::BUILTIN_MODEL.find(r#"<motor name="RH_knee_motor""#).unwrap();
    let mut xml = quadcpg::robot::model::BUILTIN_MODEL.to_string();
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

/// Soft feet: the built-in model with the Go1's soft foot contacts (solimp 0.015 1
/// 0.031, priority 1, condim 6: the feet sink about 18 mm standing, the built-in's 1 mm) is
/// measured as sinking, its swing raised by that
/// sink beyond the built-in model's, and it walks and trots as designed; with the raise taken
/// back (the step height forced to the preset's) its walk drags the hind feet.
#[test]
fn soft_feet_are_measured_and_the_swing_clears_them() {
    let xml = quadcpg::robot::model::BUILTIN_MODEL.replace(r#"class="foot" type="sphere""#, r#"class="foot" solimp="0.015 1 0.031" priority="1" condim="6" type="sphere""#);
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
                    // The built-in rows' gains and no feed-forward, without another model's walk margin (stiffer, the
                    // walk lifts its hind feet clear without the raise too: measured).
                    let row = gait.parse::<quadcpg::Gait>().unwrap().preset();
                    (a.overrides.gait.kp, a.overrides.gait.kd) = (Some(row.kp), Some(row.kd));
                    a.overrides.gait.weight_feedforward = Some(row.weight_feedforward);
                    // And the PD's stance alone (no balance forces), as the raise was measured.
                    a.overrides.gait.balance = Some(0.0);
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
