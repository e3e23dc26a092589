//! The energy map: the positive-work cost of transport recomputed from a 500 Hz recording, and the
//! energy map against plain runs and its own rows.

use quadcpg::experiment::map::{cheapest_per_speed, map, MapSpec};
use quadcpg::record::MemoryRecorder;
use quadcpg::spec::Grid;
use quadcpg::{prepare, RunSpec};
use std::sync::atomic::AtomicBool;

/// Σ max(τ·q̇, 0), Σ|τ·q̇|, Σ max(−τ·q̇, 0) and the copper losses Σ τ² R / k² over the analysis
/// window, integrated here from the recorded joint torques and rates of every control tick, over
/// the weight and the recorded distance, agree with the summary's costs; the positive one is never
/// above the absolute one, and the parts add up (absolute = positive + negative; electrical =
/// positive + copper).
#[test]
fn both_costs_of_transport_recomputed_from_the_recording() {
    for gait in ["trot", "walk"] {
        let mut spec = RunSpec::for_gait(gait.parse().unwrap(), 8.0);
        spec.overrides.record.rate_hz = Some(500.0);
        // A Go1-class motor at the joint: k_t 0.1 N·m/A × gear 9 = 0.9 N·m/A, 0.4 Ω (made-up
        // numbers of the right size: what matters here is R / k²).
        let (k, r) = (0.9, 0.4);
        spec.overrides.motor.torque_constant = Some(k);
        spec.overrides.motor.resistance = Some(r);
        let p = prepare(&spec).unwrap();
        let base = p.robot.base_body;
        let mut rec = MemoryRecorder::default();
        let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
        let [w0, w1] = s.metrics.analysis_window_s;
        let dt = 0.002;
        let (mut abs, mut pos, mut neg, mut copper) = (0.0, 0.0, 0.0, 0.0);
        for f in rec.frames.iter().filter(|f| f.t > w0 + 1e-9 && f.t <= w1 + 1e-9) {
            for i in 0..12 {
                let pw = f.tau[i] * f.qd[i];
                abs += pw.abs() * dt;
                pos += pw.max(0.0) * dt;
                neg += (-pw).max(0.0) * dt;
                copper += f.tau[i] * f.tau[i] * r / (k * k) * dt;
            }
        }
        let at = |t: f64| rec.frames.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs())).unwrap().body_pos[base];
        let (a, b) = (at(w0), at(w1));
        let dist = (b[0] - a[0]).hypot(b[1] - a[1]);
        let weight = s.robot.mass_kg * 9.81;
        let (cot, cotp) = (abs / (weight * dist), pos / (weight * dist));
        let (sc, sp) = (s.metrics.cost_of_transport.unwrap(), s.metrics.cost_of_transport_positive.unwrap());
        assert!((cot - sc).abs() < 0.02 * sc, "{gait}: absolute {cot} vs summary {sc}");
        assert!((cotp - sp).abs() < 0.02 * sp, "{gait}: positive {cotp} vs summary {sp}");
        assert!(sp <= sc && sp > 0.0, "{gait}: {sp} {sc}");
        let (sn, scu, se) = (s.metrics.cost_of_transport_negative.unwrap(), s.metrics.cost_of_transport_copper.unwrap(), s.metrics.cost_of_transport_electrical.unwrap());
        let (cotn, cotc) = (neg / (weight * dist), copper / (weight * dist));
        assert!((cotn - sn).abs() < 0.02 * sn, "{gait}: negative {cotn} vs summary {sn}");
        assert!((cotc - scu).abs() < 0.02 * scu, "{gait}: copper {cotc} vs summary {scu}");
        assert!((se - (sp + scu)).abs() < 1e-12 && (sc - (sp + sn)).abs() < 1e-9 * sc, "{gait}: the parts add up");
    }
}

/// A small map: the cheapest gait at each speed is the reached row with the lowest cost
/// (recomputed here), every reached row is a plain run at its ω₁ (the same numbers), and the
/// report does not depend on the number of jobs.
#[test]
fn the_map_is_plain_runs_and_its_cheapest_is_recomputable() {
    let spec = |jobs| MapSpec {
        gaits: vec![quadcpg::Gait::Walk, quadcpg::Gait::Trot],
        speeds: Grid { start: 0.3, stop: 0.5, step: 0.2 },
        run: RunSpec { duration: Some(8.0), ..RunSpec::default() },
        jobs: Some(jobs),
        scan_points: 9,
    };
    let stop = AtomicBool::new(false);
    let r = map(&spec(2), &stop, &()).unwrap();
    assert_eq!(r.rows.len(), 4);
    let reached: Vec<_> = r.rows.iter().filter(|x| x.reached).collect();
    assert!(reached.len() >= 2, "{:?}", r.rows);
    for c in &r.cheapest {
        let best = r.rows.iter().filter(|x| x.speed_mps == c.speed_mps && x.reached).min_by(|a, b| a.cost_of_transport.unwrap().total_cmp(&b.cost_of_transport.unwrap()));
        assert_eq!(best.map(|x| x.gait.clone()), c.gait);
        if let Some(b) = best {
            assert!((b.achieved_speed_mps.unwrap() - c.speed_mps).abs() <= 0.03 * c.speed_mps);
        }
    }
    let speeds: Vec<f64> = r.cheapest.iter().map(|c| c.speed_mps).collect();
    assert_eq!(format!("{:?}", cheapest_per_speed(&r.rows, &speeds)), format!("{:?}", r.cheapest));
    let row = reached[0];
    let plain = prepare(&RunSpec { gait: row.gait.clone(), omega1: row.omega1, duration: Some(8.0), ..RunSpec::default() }).unwrap();
    let (s, _) = plain.simulate(&mut (), &stop).unwrap();
    let c = s.metrics.cost_of_transport.unwrap();
    assert!((c - row.cost_of_transport.unwrap()).abs() <= 0.02 * c, "map {:?} vs run {c}", row.cost_of_transport);
    assert!((s.metrics.mean_forward_speed_mps - row.achieved_speed_mps.unwrap()).abs() < 1e-9);
    let one = map(&spec(1), &stop, &()).unwrap();
    assert_eq!(serde_json::to_string(&one.rows).unwrap(), serde_json::to_string(&r.rows).unwrap());
    assert_eq!(serde_json::to_string(&one.crossings).unwrap(), serde_json::to_string(&r.crossings).unwrap());
}

/// `--speed-ramp 0.2:0.6 --auto-gait` over a hand-made map whose walk and trot costs are lines
/// between its speeds: the walk → trot change comes where the walk costs 10 % (the hysteresis)
/// more than the trot, in closed form 0.4606 m/s, i.e. t = 13.03 s on a 20 s ramp; it locks,
/// nothing falls, and its Froude number is v² / (g h) with the run's mean hip height.
#[test]
fn auto_gait_changes_where_the_map_says() {
    let dir = std::env::temp_dir().join(format!("quadcpg-energy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("map.json");
    let row = |g: &str, v: f64, w: f64, c: f64| serde_json::json!({"gait": g, "speed_mps": v, "omega1": w, "cost_of_transport": c, "reached": true});
    let rows = vec![
        row("walk", 0.2, 6.297, 1.637),
        row("walk", 0.3, 8.019, 1.448),
        row("walk", 0.4, 9.472, 1.638),
        row("walk", 0.5, 10.885, 1.911),
        row("walk", 0.6, 12.659, 2.284),
        row("trot", 0.3, 10.616, 1.8),
        row("trot", 0.4, 12.408, 1.7),
        row("trot", 0.5, 13.315, 1.6),
        row("trot", 0.6, 14.704, 1.5),
    ];
    std::fs::write(&path, serde_json::json!({ "rows": rows }).to_string()).unwrap();
    let spec = RunSpec {
        speed_ramp: Some("0.2:0.6".parse().unwrap()),
        auto_gait: true,
        gait_map: Some(path),
        transition_tau: Some(0.2),
        ..RunSpec::for_gait(quadcpg::Gait::Trot, 20.0)
    };
    let (s, tr) = one_walk_to_trot_change(&spec);
    let tr = &tr;
    // walk(v) = 1.638 + 2.73 (v − 0.4), trot(v) = 1.7 − (v − 0.4): walk = 1.1 trot at u = 0.232 / 3.83.
    let v = 0.4 + 0.232 / 3.83;
    assert!((tr.speed_mps.unwrap() - v).abs() < 1e-3, "{tr:?} against {v}");
    assert!((tr.t_start - (v - 0.2) / 0.02).abs() < 0.01, "{tr:?}");
    assert!(tr.t_locked.is_some(), "{tr:?}");
    let h = s.metrics.mean_hip_height_m;
    assert!((tr.froude.unwrap() - v * v / (9.81 * h)).abs() < 1e-3 * tr.froude.unwrap() + 1e-6, "{tr:?}");
    assert_eq!(s.final_gait, quadcpg::Gait::Trot);
}

/// An optimized map's rows carry their winners' parameters (`params`), and the auto gait
/// follows them along the commanded speed: two trot rows at 0.4 and 0.8 m/s whose only tuned
/// parameter is the step height (0.03 and 0.08 m; the same ω₁), run at a constant commanded
/// 0.4, 0.6 and 0.8 m/s, against plain trots at that ω₁ with `gait.step_height` 0.03, 0.055 and
/// 0.08 in their config. Read from each run's 500 Hz recording, the feet's mean swing apex (the
/// highest point of each foot between liftoff and touchdown, over its stance height) is the
/// plain run's at each speed (0.6 m/s: the rows' interpolation), and rises with the step height;
/// a row with springs is refused, naming the key.
#[test]
fn the_auto_gait_follows_an_optimized_maps_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.json");
    let row = |v: f64, h: f64| serde_json::json!({"gait": "trot", "speed_mps": v, "omega1": 14.0, "cost_of_transport": 1.0, "reached": true, "params": {"gait.step_height": h}});
    std::fs::write(&path, serde_json::json!({ "rows": [row(0.4, 0.03), row(0.8, 0.08)] }).to_string()).unwrap();
    let apex = |mut spec: RunSpec| -> f64 {
        spec.overrides.record.rate_hz = Some(500.0);
        let p = prepare(&spec).unwrap();
        let mut rec = MemoryRecorder::default();
        let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
        assert!(!s.metrics.fell);
        // Per foot: the stance height (its contact frames' mean z), then each swing's highest z.
        let frames: Vec<_> = rec.frames.iter().filter(|f| f.t > 3.0).collect();
        let mut apexes = Vec::new();
        for l in 0..4 {
            let ground: Vec<f64> = frames.iter().filter(|f| f.feet[l].contact).map(|f| f.feet[l].pos[2]).collect();
            let z0 = ground.iter().sum::<f64>() / ground.len() as f64;
            let mut top: Option<f64> = None;
            for f in &frames {
                if f.feet[l].contact {
                    apexes.extend(top.take().map(|t| t - z0));
                } else {
                    top = Some(top.unwrap_or(f64::MIN).max(f.feet[l].pos[2]));
                }
            }
        }
        assert!(apexes.len() > 20, "{} swings", apexes.len());
        apexes.iter().sum::<f64>() / apexes.len() as f64
    };
    let auto = |v: f64| {
        apex(RunSpec { speed_ramp: Some(format!("{v}:{v}").parse().unwrap()), auto_gait: true, gait_map: Some(path.clone()), ..RunSpec::for_gait(quadcpg::Gait::Trot, 8.0) })
    };
    let plain = |h: f64| {
        let mut spec = RunSpec { omega1: Some(14.0), ..RunSpec::for_gait(quadcpg::Gait::Trot, 8.0) };
        spec.overrides.gait.step_height = Some(h);
        apex(spec)
    };
    let (a4, a6, a8) = (auto(0.4), auto(0.6), auto(0.8));
    let (p4, p6, p8) = (plain(0.03), plain(0.055), plain(0.08));
    assert!(p8 - p4 > 0.01, "the plain runs' apex {p4} and {p8}");
    for (a, p, v) in [(a4, p4, 0.4), (a6, p6, 0.6), (a8, p8, 0.8)] {
        assert!((a - p).abs() < 0.15 * (p8 - p4), "at {v} m/s: the auto gait's apex {a}, the plain run's {p} (plain 0.03 m: {p4}, 0.08 m: {p8})");
    }
    let bad = dir.path().join("springs.json");
    let mut r = row(0.4, 0.03);
    r["params"]["springs.hip"] = serde_json::json!(5.0);
    std::fs::write(&bad, serde_json::json!({ "rows": [r] }).to_string()).unwrap();
    let spec = RunSpec { speed_ramp: Some("0.4:0.4".parse().unwrap()), auto_gait: true, gait_map: Some(bad), ..RunSpec::for_gait(quadcpg::Gait::Trot, 2.0) };
    let e = prepare(&spec).err().expect("a map with springs is refused").to_string();
    assert!(e.contains("springs.hip") && e.contains("springs.json"), "{e}");
}

/// A map says which cost it compares (`map --optimize --cost`): the auto gait chooses by that
/// column. Two gaits whose mechanical costs favour the trot at 0.3 m/s and whose electrical
/// costs favour the walk there: the run starts in the trot from the map without `cost`, in the
/// walk from the same map with `"cost": "electrical"`; a map that names a cost its rows lack is
/// refused, naming the column.
#[test]
fn the_auto_gait_compares_the_maps_cost() {
    let dir = tempfile::tempdir().unwrap();
    let row = |g: &str, v: f64, w: f64, mech: f64, elec: f64| {
        serde_json::json!({"gait": g, "speed_mps": v, "omega1": w, "cost_of_transport": mech, "cost_of_transport_electrical": elec, "reached": true})
    };
    let rows = vec![row("walk", 0.3, 8.0, 1.4, 3.0), row("walk", 0.6, 12.7, 1.5, 2.8), row("trot", 0.3, 10.6, 1.0, 3.5), row("trot", 0.6, 14.7, 0.9, 2.9)];
    let first = |map: serde_json::Value| {
        let path = dir.path().join("map.json");
        std::fs::write(&path, map.to_string()).unwrap();
        let spec = RunSpec { speed_ramp: Some("0.3:0.6".parse().unwrap()), auto_gait: true, gait_map: Some(path), ..RunSpec::for_gait(quadcpg::Gait::Trot, 4.0) };
        prepare(&spec).map(|p| p.plan.gait)
    };
    assert_eq!(first(serde_json::json!({ "rows": rows })).unwrap(), quadcpg::Gait::Trot);
    assert_eq!(first(serde_json::json!({ "rows": rows, "cost": "electrical" })).unwrap(), quadcpg::Gait::Walk);
    let e = first(serde_json::json!({ "rows": rows, "cost": "positive" })).err().unwrap().to_string();
    assert!(e.contains("cost_of_transport_positive"), "{e}");
}

/// docs/energy.md's electrical map (`examples/maps/electrical-walk-trot.json`: walk and trot
/// optimized for the electrical cost with `examples/configs/motor-illustrative.toml`'s
/// constants): its cheapest gait changes walk → trot where the two curves cross, and a
/// `--speed-ramp 0.2:1.0 --auto-gait --gait-hysteresis 0.05` run on it (40 s) starts in the walk
/// and changes once, to the trot, where the walk costs 5 % (the hysteresis) more than the trot:
/// the closed form from the map's rows, linear between its speeds, solved here; the change
/// locks, nothing falls. (With the default 10 % the walk is kept to 1.0 m/s, where it costs 8.5 %
/// more.)
#[test]
fn the_electrical_map_changes_walk_to_trot_where_the_curves_cross() {
    let path = support_root().join("examples/maps/electrical-walk-trot.json");
    let map: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(map["cost"], "electrical");
    let curve = |g: &str| -> Vec<(f64, f64)> {
        map["rows"].as_array().unwrap().iter().filter(|r| r["gait"] == g && r["reached"] == true).map(|r| (r["speed_mps"].as_f64().unwrap(), r["cost_of_transport_electrical"].as_f64().unwrap())).collect()
    };
    let (walk, trot) = (curve("walk"), curve("trot"));
    // Where the walk's cost first exceeds (1 + h) × the trot's, linear between grid speeds.
    let h = 0.05;
    let mut v_change = None;
    for (w, t) in walk.windows(2).zip(trot.windows(2)) {
        assert_eq!((w[0].0, w[1].0), (t[0].0, t[1].0));
        let d = |k: usize| w[k].1 - (1.0 + h) * t[k].1;
        if d(0) < 0.0 && d(1) >= 0.0 {
            v_change = Some(w[0].0 + (w[1].0 - w[0].0) * d(0) / (d(0) - d(1)));
            break;
        }
    }
    let v = v_change.expect("the walk is cheaper at the low speeds and the trot at the high ones");
    let x = &map["crossings"][0];
    assert_eq!((x["from"].as_str(), x["to"].as_str(), x["kind"].as_str()), (Some("walk"), Some("trot"), Some("crossing")));
    let cfg = support_root().join("examples/configs/motor-illustrative.toml");
    let spec = RunSpec { speed_ramp: Some("0.2:1.0".parse().unwrap()), auto_gait: true, gait_map: Some(path), config: Some(cfg), gait_hysteresis: h, ..RunSpec::for_gait(quadcpg::Gait::Walk, 40.0) };
    let (s, tr) = one_walk_to_trot_change(&spec);
    let tr = &tr;
    assert!((tr.speed_mps.unwrap() - v).abs() < 2e-3, "changed at {:?} m/s, the map says {v}", tr.speed_mps);
    assert!(tr.t_locked.is_some() && tr.strides.unwrap() <= 3, "{tr:?}");
    assert!(s.metrics.cost_of_transport_electrical.is_some());
}

/// docs/energy.md's auto gait (`run --speed-ramp 0.2:2.0 --auto-gait --duration 90`, here with the
/// built-in model's map as a file, `tests/data/map-builtin.json`: the rows of `quadcpg map`
/// over those speeds): it changes gait at least twice without a fall, every change locks within
/// 5 strides (the bound; the trot → transverse gallop takes 5, the others 2-4), and the
/// lock holds: read
/// from a 100 Hz recording, the phase differences' circular mean over every later stride of that
/// gait stays within 0.15 rad of the new target; and each gait's footfalls are within 0.05 cycle
/// of its own table.
#[test]
fn the_auto_gait_changes_lock_within_a_few_strides_and_stay_locked() {
    let map = crate::support::root().join("tests/data/map-builtin.json");
    let mut spec = RunSpec {
        speed_ramp: Some("0.2:2.0".parse().unwrap()),
        auto_gait: true,
        gait_map: Some(map),
        ..RunSpec::for_gait(quadcpg::Gait::Trot, 90.0)
    };
    spec.overrides.record.rate_hz = Some(100.0);
    let p = prepare(&spec).unwrap();
    let mut rec = MemoryRecorder::default();
    let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell, "fell at {:?}", s.metrics.fell_at_s);
    assert!(s.transitions.len() >= 2, "{:?}", s.transitions);
    for (k, tr) in s.transitions.iter().enumerate() {
        let strides = tr.strides.unwrap_or_else(|| panic!("{} → {} never locked", tr.from, tr.to));
        assert!(strides <= 5, "{} → {}: {strides} strides", tr.from, tr.to);
        let t_locked = tr.t_locked.unwrap();
        let t_end = s.transitions.get(k + 1).map_or(90.0, |n| n.t_start);
        let seg = s.segments.iter().find(|g| g.gait == tr.to && g.t_start >= tr.t_start - 1e-9).unwrap();
        let stride = 1.0 / seg.cpg_frequency_hz;
        let mut t0 = t_locked;
        while t0 + stride <= t_end {
            let w: Vec<_> = rec.frames.iter().filter(|f| f.t >= t0 && f.t < t0 + stride).collect();
            for e in 0..3 {
                let (sn, cs) = w.iter().fold((0.0, 0.0), |(a, b), f| {
                    let (x, y) = (f.phase_diffs[e] - f.target_diffs[e]).sin_cos();
                    (a + x, b + y)
                });
                let err = f64::atan2(sn, cs).abs();
                assert!(err < 0.15, "{} → {}: edge {e}, stride at {t0:.2} s: mean error {err:.3} rad", tr.from, tr.to);
            }
            t0 += stride;
        }
    }
    for seg in &s.segments {
        let worst = seg.footfall_error_cycles.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(worst < 0.05, "{} from {:.1} s: footfalls {worst:.3} cycle off", seg.gait, seg.t_start);
    }
}

/// The auto gait under a velocity command (`--auto-gait --cmd-schedule`): the gait in force is
/// the cheapest at the command's speed. A walk at 0.2 m/s speeding up to 0.5 m/s while it starts
/// to turn at 0.3 rad/s changes to the trot where the map's trot begins (0.3 m/s), locks within 5
/// strides, does not fall, and then goes round at the commanded speed and yaw rate: read from the
/// recorded base path (the arc length and the heading's change over the last 10 s), within 5 %.
#[test]
fn the_auto_gait_follows_a_velocity_command() {
    let dir = tempfile::tempdir().unwrap();
    let cmd = dir.path().join("cmd.csv");
    std::fs::write(&cmd, "t,vx,vy,yaw_rate\n0,0.2,0,0\n8,0.2,0,0\n16,0.5,0,0.3\n30,0.5,0,0.3\n").unwrap();
    let map = crate::support::root().join("tests/data/map-builtin.json");
    let mut spec = RunSpec { auto_gait: true, gait_map: Some(map), cmd_schedule: Some(cmd), cmd_ramp: true, ..RunSpec::for_gait(quadcpg::Gait::Trot, 30.0) };
    spec.overrides.record.rate_hz = Some(20.0);
    let p = prepare(&spec).unwrap();
    assert_eq!(p.plan.gait, quadcpg::Gait::Walk);
    let base = p.robot.base_body;
    let mut rec = MemoryRecorder::default();
    let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell);
    assert_eq!(s.transitions.len(), 1, "{:?}", s.transitions);
    let tr = &s.transitions[0];
    assert_eq!((tr.from, tr.to), (quadcpg::Gait::Walk, quadcpg::Gait::Trot));
    assert!((tr.speed_mps.unwrap() - 0.3).abs() < 0.01, "{tr:?}");
    assert!(tr.strides.is_some_and(|n| n <= 5), "{tr:?}");
    let yaw = |q: [f64; 4]| (2.0 * (q[0] * q[3] + q[1] * q[2])).atan2(1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
    let tail: Vec<_> = rec.frames.iter().filter(|f| f.t >= 20.0 - 1e-9).collect();
    let (mut arc, mut turn) = (0.0, 0.0);
    for w in tail.windows(2) {
        let (a, b) = (w[0].body_pos[base], w[1].body_pos[base]);
        arc += (b[0] - a[0]).hypot(b[1] - a[1]);
        turn += (yaw(w[1].body_quat[base]) - yaw(w[0].body_quat[base]) + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    }
    let dt = tail.last().unwrap().t - tail[0].t;
    let (v, r) = (arc / dt, turn / dt);
    assert!((v - 0.5).abs() < 0.025, "speed {v} m/s");
    assert!((r - 0.3).abs() < 0.015, "yaw rate {r} rad/s");
}

/// Elastic legs (`[springs]`): the hip and knee joints get the stiffness asked, at rest in the
/// pose the run starts in (the Sim's first joint angles, exactly), the abduction joints none;
/// MuJoCo's passive force on a knee after a second of trotting is −k (q − q_rest); the motors'
/// torques (and so the cost of transport) do not count the spring's.
#[test]
fn elastic_legs_are_springs_at_the_stance_pose() {
    let mut spec = RunSpec::for_gait(quadcpg::Gait::Trot, 2.0);
    spec.overrides.springs.hip = Some(5.0);
    spec.overrides.springs.knee = Some(20.0);
    let p = prepare(&spec).unwrap();
    let r = &p.robot;
    let mut sim = quadcpg::sim::Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
    for i in 0..12 {
        let want = [0.0, 5.0, 20.0][i % 3];
        assert_eq!(p.model.jnt_stiffness()[r.joint_id[i]], want, "joint {i}");
        if i % 3 != 0 {
            assert_eq!(p.model.qpos_spring()[r.qpos_adr[i]], sim.data.qpos()[r.qpos_adr[i]], "joint {i}: rest angle");
        }
    }
    for _ in 0..500 {
        sim.tick().unwrap();
    }
    sim.data.forward();
    for l in 0..4 {
        let i = 3 * l + 2;
        let q = sim.data.qpos()[r.qpos_adr[i]];
        let f = sim.data.qfrc_spring()[r.dof_adr[i]];
        let want = -20.0 * (q - p.model.qpos_spring()[r.qpos_adr[i]]);
        assert!((f - want).abs() < 1e-9 * want.abs().max(1.0), "leg {l}: {f} vs {want}");
        assert!(want.abs() > 1e-3, "leg {l}: the knee never left its rest angle");
    }
    let bad = RunSpec { overrides: { let mut o = spec.overrides.clone(); o.springs.knee = Some(-1.0); o }, ..spec.clone() };
    let e = prepare(&bad).err().unwrap().to_string();
    assert!(e.contains("springs.knee"), "{e}");
}

/// An optimized trot config (`examples/configs/…`) at 0.8 m/s on a seed neither its search nor
/// its report saw: the cost of transport integrated here from a 500 Hz recording (the motors'
/// τ·q̇; springs are passive) is the summary's within 2 %, at most 0.5, with the verdict ok and
/// the speed held.
fn optimized_trot_costs_at_most_half(config: &str, seed: u64) {
    let mut spec = RunSpec::for_gait(quadcpg::Gait::Trot, 20.0);
    spec.config = Some(support_root().join("examples/configs").join(config));
    spec.speed = Some(0.8);
    spec.seed = Some(seed);
    let (s, cot) = cost_from_recording(spec, |tau, qd| (tau * qd).abs());
    let sc = s.metrics.cost_of_transport.unwrap();
    assert!((cot - sc).abs() < 0.02 * sc, "{config}: recomputed {cot} vs summary {sc}");
    assert!(cot <= 0.5, "{config}: cost of transport {cot}");
    assert!(s.gait_ok && !s.metrics.fell, "{config}: {:?}", s.gait_warnings);
    assert!((s.metrics.mean_forward_speed_mps - 0.8).abs() < 0.04, "{config}: {}", s.metrics.mean_forward_speed_mps);
}

/// The elastic trot (`trot-0.8-elastic.toml`, `optimize --springs`), on seed 104.
#[test]
fn the_optimized_elastic_trot_costs_at_most_half() {
    optimized_trot_costs_at_most_half("trot-0.8-elastic.toml", 104);
}

/// The tall trot without springs (`trot-0.8-tall.toml`: the search's body-height range centred
/// on 0.30 m by a config), on seed 105.
#[test]
fn the_optimized_tall_trot_costs_at_most_half_without_springs() {
    optimized_trot_costs_at_most_half("trot-0.8-tall.toml", 105);
}

/// An auto-gait run of `spec` that starts in the walk, does not fall and changes gait once, walk
/// → trot: its summary and that change.
fn one_walk_to_trot_change(spec: &RunSpec) -> (quadcpg::sim::Summary, quadcpg::control::schedule::Transition) {
    let p = prepare(spec).unwrap();
    assert_eq!(p.plan.gait, quadcpg::Gait::Walk);
    let (s, _) = p.simulate(&mut (), &AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell);
    assert_eq!(s.transitions.len(), 1, "{:?}", s.transitions);
    let tr = s.transitions[0].clone();
    assert_eq!((tr.from, tr.to), (quadcpg::Gait::Walk, quadcpg::Gait::Trot));
    (s, tr)
}

fn support_root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A cost of transport of one run of `spec`, integrated here from the joint torques and rates of
/// a 500 Hz recording (Σ `power(τ, q̇)` dt over the joints and the analysis window's frames) over
/// the weight and the recorded distance of that window; and the run's summary.
fn cost_from_recording(mut spec: RunSpec, power: impl Fn(f64, f64) -> f64) -> (quadcpg::sim::Summary, f64) {
    spec.overrides.record.rate_hz = Some(500.0);
    let p = prepare(&spec).unwrap();
    let base = p.robot.base_body;
    let mut rec = MemoryRecorder::default();
    let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
    let [w0, w1] = s.metrics.analysis_window_s;
    // The frames' spacing (the gains may have halved the timestep: a frame every other tick).
    let dt = rec.frames[1].t - rec.frames[0].t;
    assert!((dt - 0.002).abs() < 1e-9, "{dt}");
    let mut e = 0.0;
    for f in rec.frames.iter().filter(|f| f.t > w0 + 1e-9 && f.t <= w1 + 1e-9) {
        e += (0..12).map(|i| power(f.tau[i], f.qd[i])).sum::<f64>() * dt;
    }
    let at = |t: f64| rec.frames.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs())).unwrap().body_pos[base];
    let (a, b) = (at(w0), at(w1));
    let cot = e / (s.robot.mass_kg * 9.81 * (b[0] - a[0]).hypot(b[1] - a[1]));
    (s, cot)
}

/// docs/energy.md's bound (`examples/maps/electrical-bound.json`: `map --optimize --gaits bound
/// --speeds 0.2:2.2:0.2 --cost electrical` with `motor-illustrative.toml`): its curve has an
/// interior minimum, a U. Its cheapest reached cell and the reached cells on either side are run
/// again here from their rows' parameters, on the map's report seeds, and their electrical cost
/// integrated from 500 Hz recordings (not taken from the map or the summary): each within 2 % of
/// the map's figure, the minimum below both neighbours, every run a bound at the speed.
#[test]
fn the_bounds_optimized_electrical_curve_is_u_shaped() {
    let map: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(support_root().join("examples/maps/electrical-bound.json")).unwrap()).unwrap();
    assert_eq!(map["cost"], "electrical");
    let rows: Vec<&serde_json::Value> = map["rows"].as_array().unwrap().iter().filter(|r| r["gait"] == "bound" && r["reached"] == true).collect();
    let cost = |r: &serde_json::Value| r["cost_of_transport_electrical"].as_f64().unwrap();
    let i = (0..rows.len()).min_by(|&a, &b| cost(rows[a]).total_cmp(&cost(rows[b]))).unwrap();
    assert!(i > 0 && i + 1 < rows.len(), "the minimum is at the edge of the reached speeds");
    // The map's motor constants, from the config it was made with.
    let motor_path = support_root().join("examples/configs/motor-illustrative.toml");
    let motor: quadcpg::spec::config::ConfigFile = quadcpg::spec::config::parse_toml(&std::fs::read_to_string(&motor_path).unwrap(), &motor_path).unwrap();
    let (k, r) = (motor.motor.torque_constant.unwrap(), motor.motor.resistance.unwrap());
    let recomputed: Vec<f64> = std::thread::scope(|sc| {
        let hs: Vec<_> = [rows[i - 1], rows[i], rows[i + 1]]
            .into_iter()
            .map(|row| {
                sc.spawn(move || {
                    let v = row["speed_mps"].as_f64().unwrap();
                    let mut toml = format!("[motor]\ntorque_constant = {k}\nresistance = {r}\n[gait]\n");
                    for (key, val) in row["params"].as_object().unwrap() {
                        toml.push_str(&format!("{} = {val}\n", key.strip_prefix("gait.").unwrap()));
                    }
                    let cfg = crate::support::model_file("bound-u", &format!("{v}.toml"), &toml);
                    let costs: Vec<f64> = [101, 102, 103]
                        .into_iter()
                        .map(|seed| {
                            let spec = RunSpec { speed: Some(v), seed: Some(seed), config: Some(cfg.clone()), ..RunSpec::for_gait(quadcpg::Gait::Bound, 20.0) };
                            // The electrical power: positive work + copper losses τ² R / k².
                            let (s, e) = cost_from_recording(spec, |tau, qd| (tau * qd).max(0.0) + tau * tau * r / (k * k));
                            assert!(s.gait_ok && !s.metrics.fell, "{v} m/s, seed {seed}: {:?}", s.gait_warnings);
                            assert!((s.metrics.mean_forward_speed_mps - v).abs() <= 0.03 * v, "{v} m/s, seed {seed}: {}", s.metrics.mean_forward_speed_mps);
                            e
                        })
                        .collect();
                    let mean = costs.iter().sum::<f64>() / 3.0;
                    assert!((mean - cost(row)).abs() < 0.02 * cost(row), "{v} m/s: recomputed {mean}, the map {}", cost(row));
                    mean
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(recomputed[1] < recomputed[0] && recomputed[1] < recomputed[2], "{recomputed:?}");
}
