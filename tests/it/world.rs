//! Velocity commands, terrain, pushes, payloads and friction, each checked against a
//! measurement taken another way than the summary's (the recorded base path, MuJoCo's own ray
//! casts against the compiled geometry, the model's masses and contact parameters).

use mujoco_rs::prelude::*;
use quadcpg::world::command::Command;
use quadcpg::record::MemoryRecorder;
use quadcpg::world::terrain::Terrain;
use quadcpg::{prepare, RunSpec};
use std::f64::consts::TAU;
use std::process::Command as Process;
use std::sync::atomic::AtomicBool;

const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

fn cmd(vx: f64, vy: f64, r: f64) -> Option<Command> {
    Some(Command { vx_mps: vx, vy_mps: vy, yaw_rate_radps: r })
}

/// Run `spec`, recording every frame at `rate` Hz; the summary and the recorded frames.
fn recorded(mut spec: RunSpec, rate: f64) -> (quadcpg::sim::Summary, MemoryRecorder) {
    spec.overrides.record.rate_hz = Some(rate);
    let p = prepare(&spec).unwrap();
    let mut rec = MemoryRecorder::default();
    let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
    (s, rec)
}

/// The base's world position and yaw per recorded frame (yaw from the recorded quaternion,
/// unwrapped here).
fn base_path(rec: &MemoryRecorder, base: usize) -> Vec<(f64, [f64; 3], f64)> {
    let mut out: Vec<(f64, [f64; 3], f64)> = Vec::new();
    for f in &rec.frames {
        let [w, x, y, z] = f.body_quat[base];
        let mut yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        if let Some(&(_, _, prev)) = out.last() {
            yaw += TAU * ((prev - yaw) / TAU).round();
        }
        out.push((f.t, f.body_pos[base], yaw));
    }
    out
}

fn base_body(spec: &RunSpec) -> usize {
    prepare(spec).unwrap().robot.base_body
}

/// Turning at ±0.5 rad/s for 30 s: the yaw rate read from the recorded orientation is within
/// 10 % of the command, and the base walks a circle whose radius (mean distance of the recorded
/// path from its centre over whole laps) is v/ω.
#[test]
fn turning_commands_are_tracked_and_walk_a_circle() {
    for (gait, r) in [("trot", 0.5), ("trot", -0.5), ("walk", 0.5)] {
        let spec = RunSpec { cmd: cmd(0.5, 0.0, r), ..RunSpec::for_gait(gait.parse().unwrap(), 30.0) };
        let base = base_body(&spec);
        let (s, rec) = recorded(spec, 50.0);
        assert!(!s.metrics.fell && s.gait_ok, "{gait} {r}: {:?}", s.gait_warnings);
        let path = base_path(&rec, base);
        let window: Vec<_> = path.iter().filter(|p| p.0 >= 5.0).collect();
        let (a, b) = (window[0], window[window.len() - 1]);
        let rate = (b.2 - a.2) / (b.0 - a.0);
        assert!((rate - r).abs() < 0.1 * r.abs(), "{gait}: yaw rate {rate} for {r}");
        assert!((s.yaw_rate_radps - rate).abs() < 0.02, "{gait}: summary {} vs recorded {rate}", s.yaw_rate_radps);
        // Whole laps (period 2π/|r|) from t = 5 s: the centre is the mean position.
        let lap = TAU / r.abs();
        let laps = ((b.0 - a.0) / lap).floor();
        let pts: Vec<_> = window.iter().filter(|p| p.0 < a.0 + laps * lap).collect();
        let n = pts.len() as f64;
        let c = [pts.iter().map(|p| p.1[0]).sum::<f64>() / n, pts.iter().map(|p| p.1[1]).sum::<f64>() / n];
        let radius = pts.iter().map(|p| (p.1[0] - c[0]).hypot(p.1[1] - c[1])).sum::<f64>() / n;
        let want = 0.5 / r.abs();
        assert!((radius - want).abs() < 0.1 * want, "{gait}: radius {radius} for {want}");
        let sr = s.turn_radius_m.unwrap();
        assert!((sr - radius).abs() < 0.05 * radius, "{gait}: summary radius {sr} vs path {radius}");
    }
}

/// Sideways at 0.2 m/s (no forward command): the recorded path moves left by 0.2 m/s within
/// 20 % and hardly forward; the trot keeps its footfalls.
#[test]
fn a_sideways_command_moves_the_robot_sideways() {
    let spec = RunSpec { cmd: cmd(0.0, 0.2, 0.0), ..RunSpec::for_gait(quadcpg::Gait::Trot, 20.0) };
    let base = base_body(&spec);
    let (s, rec) = recorded(spec, 50.0);
    assert!(!s.metrics.fell && s.gait_ok, "{:?}", s.gait_warnings);
    let path = base_path(&rec, base);
    let w: Vec<_> = path.iter().filter(|p| p.0 >= 5.0).collect();
    let (a, b) = (w[0], w[w.len() - 1]);
    let (vx, vy) = ((b.1[0] - a.1[0]) / (b.0 - a.0), (b.1[1] - a.1[1]) / (b.0 - a.0));
    assert!((vy - 0.2).abs() < 0.04, "sideways {vy}");
    assert!(vx.abs() < 0.05, "forward {vx}");
    assert!((s.lateral_speed_mps - 0.2).abs() < 0.04, "{}", s.lateral_speed_mps);
    let c = s.cmd.unwrap();
    assert!(c.tracking_rms.vy_mps < 0.04, "{:?}", c.tracking_rms);
}

/// The example timeline (forward, turn, sideways, stop) on the trot: no fall, the verdict holds,
/// and after the stop row (t = 30 s) the recorded base stays within a few centimetres.
#[test]
fn a_command_timeline_runs_forward_turn_sideways_stop() {
    let schedule = crate::support::root().join("examples/commands/tour.csv");
    let spec = RunSpec { cmd_schedule: Some(schedule), ..RunSpec::for_gait(quadcpg::Gait::Trot, 40.0) };
    let base = base_body(&spec);
    let (s, rec) = recorded(spec, 50.0);
    assert!(!s.metrics.fell && s.gait_ok, "{:?}", s.gait_warnings);
    assert_eq!(s.cmd.as_ref().unwrap().rows.len(), 4);
    let path = base_path(&rec, base);
    let at = |t: f64| path.iter().find(|p| p.0 >= t).unwrap();
    let (p33, p40) = (at(33.0), path.last().unwrap());
    let moved = (p40.1[0] - p33.1[0]).hypot(p40.1[1] - p33.1[1]);
    assert!(moved < 0.1, "moved {moved} m after the stop");
    // The turn: 10 s at 0.5 rad/s is 5 rad of heading.
    let turned = at(20.0).2 - at(10.0).2;
    assert!((turned - 5.0).abs() < 0.5, "turned {turned} rad");
}

/// The terrain's height function against MuJoCo's own ray casts on the compiled model (the
/// generated geoms, the height field's triangles, the floor switched off for a slope down).
#[test]
fn terrain_heights_match_the_compiled_geometry() {
    for t in ["slope:10", "slope:-10", "stairs:0.05:0.3", "rough:0.03:3"] {
        let terrain: Terrain = t.parse().unwrap();
        let p = prepare(&RunSpec { terrain, ..RunSpec::for_gait(quadcpg::Gait::Trot, 1.0) }).unwrap();
        let ground = &p.plan.ground;
        let mut data = MjData::new(&*p.model);
        data.forward();
        let mut rng = 12345u64;
        let mut next = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        for _ in 0..400 {
            let (x, y) = (-0.5 + 30.0 * next(), -2.0 + 4.0 * next());
            let (geom, dist) = data.ray(&[x, y, 10.0], &[0.0, 0.0, -1.0], None, true, Some(p.robot.root_body), None);
            let Some(g) = geom else { continue };
            // Stair edges: a ray within 1 mm of a riser may hit either step.
            if t.starts_with("stairs") && ((x - 1.0) / 0.3 - ((x - 1.0) / 0.3).round()).abs() < 0.004 {
                continue;
            }
            let h = 10.0 - dist;
            let tol = if t.starts_with("rough") { 1.5e-3 } else { 1e-6 };
            assert!((h - ground.height(x, y)).abs() < tol, "{t} at ({x:.3}, {y:.3}): MuJoCo {h} (geom {g}) vs {}", ground.height(x, y));
            checked += 1;
        }
        assert!(checked > 300, "{t}: {checked}");
    }
}

/// Slopes of 10° up and down, and 3 cm rough ground: 30 s without a fall, and the base ends
/// on the ground at the hip height the gait holds (its height over the ground under it, read
/// from the recording, within 0.1 m of the preset's).
#[test]
fn slopes_and_rough_ground_are_walked() {
    for (gait, t) in [("trot", "slope:-10"), ("walk", "slope:10"), ("walk", "rough:0.03:2"), ("walk", "slope:-10")] {
        let terrain: Terrain = t.parse().unwrap();
        let spec = RunSpec { terrain, ..RunSpec::for_gait(gait.parse().unwrap(), 30.0) };
        let base = base_body(&spec);
        let (s, rec) = recorded(spec, 10.0);
        assert!(!s.metrics.fell, "{gait} on {t}: fell at {:?}", s.metrics.fell_at_s);
        let end = base_path(&rec, base).last().unwrap().1;
        assert!(end[0] > 5.0, "{gait} on {t}: only reached x = {}", end[0]);
        let over = end[2] - terrain.ground().height(end[0], end[1]);
        assert!((0.15..0.4).contains(&over), "{gait} on {t}: base {over} m over the ground");
        assert!(s.ground_distance_m >= s.metrics.distance_m, "{} {}", s.ground_distance_m, s.metrics.distance_m);
    }
}

/// Pushes: the recorded base velocity changes in the push's direction by about DV (the feet's
/// friction takes some of the impulse), and the summary lists every push.
#[test]
fn pushes_kick_the_base_in_their_direction() {
    let spec = RunSpec { push: Some("2:0.5:0.1".parse().unwrap()), ..RunSpec::for_gait(quadcpg::Gait::Trot, 7.0) };
    let base = base_body(&spec);
    let (s, rec) = recorded(spec, 500.0);
    assert_eq!(s.pushes_applied, 3);
    assert!(!s.metrics.fell);
    let path = base_path(&rec, base);
    // Velocity averaged over a stride (0.4 s) before the push and just after it.
    let vel = |t0: f64, t1: f64| {
        let a = path.iter().find(|p| p.0 >= t0).unwrap();
        let b = path.iter().find(|p| p.0 >= t1).unwrap();
        [(b.1[0] - a.1[0]) / (b.0 - a.0), (b.1[1] - a.1[1]) / (b.0 - a.0)]
    };
    for p in &s.pushes {
        let before = vel(p.t_s - 0.4, p.t_s);
        // Over the push itself plus 20 ms.
        let t = p.t_s + p.duration_s;
        let (a, b) = (path.iter().find(|q| q.0 >= t - 0.02).unwrap(), path.iter().find(|q| q.0 >= t + 0.02).unwrap());
        let after = [(b.1[0] - a.1[0]) / (b.0 - a.0), (b.1[1] - a.1[1]) / (b.0 - a.0)];
        let dv = [after[0] - before[0], after[1] - before[1]];
        let dir = p.direction_deg.to_radians();
        let along = dv[0] * dir.cos() + dv[1] * dir.sin();
        assert!((0.3 * p.dv_mps..1.3 * p.dv_mps).contains(&along), "push at {}: {along} m/s along, dv {dv:?}", p.t_s);
    }
}

/// A payload is a mass on the trunk: the model's total mass grows by it exactly, it collides
/// with nothing, and with +50 % of the robot's mass trot and walk go 30 s without a fall.
#[test]
fn a_payload_adds_its_mass_and_is_carried() {
    let plain = prepare(&RunSpec::for_gait(quadcpg::Gait::Trot, 1.0)).unwrap();
    let total = |m: &MjModel| m.body_mass().iter().sum::<f64>();
    let kg = 0.5 * plain.robot.mass;
    for gait in ["trot", "walk"] {
        let spec = RunSpec { payload: Some(kg), ..RunSpec::for_gait(gait.parse().unwrap(), 30.0) };
        let p = prepare(&spec).unwrap();
        assert!((total(&p.model) - total(&plain.model) - kg).abs() < 1e-9);
        // The built-in model with a payload keeps its own rows' margin (none), scaled by mass.
        assert_eq!(p.plan.robot.walk_stiffness, [1.0; 3]);
        assert_eq!(p.plan.preset.stiffness_scale, [1.0; 3]);
        let m = p.plan.robot.similarity.expect("a payload is scaled").mass;
        assert!((p.plan.preset.kp / (gait.parse::<quadcpg::Gait>().unwrap().preset().kp * m) - 1.0).abs() < 1e-12, "{gait}: kp {}", p.plan.preset.kp);
        let g = p.model.name_to_id(MjtObjBase::mjOBJ_GEOM, quadcpg::world::disturb::PAYLOAD).unwrap();
        assert_eq!((p.model.geom_contype()[g], p.model.geom_conaffinity()[g]), (0, 0));
        let (s, _) = p.simulate(&mut (), &AtomicBool::new(false)).unwrap();
        assert!(!s.metrics.fell && s.gait_ok, "{gait} with {kg} kg: {:?}", s.gait_warnings);
        assert!((s.robot.mass_kg - plain.robot.mass - kg).abs() < 1e-9);
    }
}

/// `--friction MU`: every contact MuJoCo makes during a trot has sliding friction MU.
#[test]
fn friction_sets_every_contact() {
    let p = prepare(&RunSpec { friction: Some(0.3), ..RunSpec::for_gait(quadcpg::Gait::Trot, 1.0) }).unwrap();
    let mut sim = quadcpg::sim::Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
    let mut seen = 0;
    for _ in 0..500 {
        sim.tick().unwrap();
        for c in sim.data.contact() {
            assert_eq!(c.friction[0], 0.3);
            seen += 1;
        }
    }
    assert!(seen > 500, "{seen}");
}

/// Bad input: one line naming the flag or the file and line, exit code 2.
#[test]
fn bad_world_input_is_one_line_and_exit_2() {
    let dir = std::env::temp_dir().join(format!("quadcpg-world-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t,vx,vy,yaw_rate\n0,0.5,0,0\n5,0.5,zero,0\n").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--terrain".into(), "ice".into()], "unknown terrain 'ice'"),
        (vec!["--terrain".into(), "rough:-0.03".into()], "amplitude"),
        (vec!["--push".into(), "-2:0.5".into()], "period"),
        (vec!["--cmd".into(), "0.5,x".into()], "VX[,VY[,YAW_RATE]]"),
        (vec!["--cmd-schedule".into(), bad.display().to_string()], "bad.csv:3:"),
        (vec!["--payload".into(), "-1".into()], "--payload"),
        (vec!["--friction".into(), "0".into()], "--friction"),
    ];
    for (args, want) in cases {
        let out = Process::new(BIN).args(["run", "--no-record", "--duration", "1"]).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

/// The robustness table: one row per gait × condition × seed, and each cell's counts are those
/// of its rows.
#[test]
fn robustness_cells_summarise_their_rows() {
    let out = Process::new(BIN)
        .args(["robustness", "--gait", "trot", "--condition", "flat", "--condition", "push:1:0.3", "--seeds", "1-2", "--duration", "3", "--json", "--jobs", "2"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for c in v["cells"].as_array().unwrap() {
        let mine: Vec<_> = rows.iter().filter(|r| r["condition"] == c["condition"]).collect();
        assert_eq!(c["seeds"].as_u64().unwrap() as usize, mine.len());
        assert_eq!(c["survived"].as_u64().unwrap() as usize, mine.iter().filter(|r| r["survived"] == true).count());
        // The cell's speed: the mean over the trials that survived.
        let alive: Vec<f64> = mine.iter().filter(|r| r["survived"] == true).map(|r| r["ground_speed_mps"].as_f64().unwrap()).collect();
        match c["mean_ground_speed_mps"].as_f64() {
            Some(v) => assert!((v - alive.iter().sum::<f64>() / alive.len() as f64).abs() < 1e-12, "{c:?}"),
            None => assert!(alive.is_empty(), "{c:?}"),
        }
    }
    let pushed: Vec<_> = rows.iter().filter(|r| r["condition"] == "push:1:0.3").collect();
    assert!(pushed.iter().all(|r| r["pushes_applied"] == 2), "{pushed:?}");
}

/// `robustness --max-kick`'s bisection against runs made here: for the trot on two seeds, the kick
/// it reports as survived is survived and the one it reports as a fall is a fall (each re-run
/// through the library), and the bracket is as narrow as the steps make it.
#[test]
fn the_largest_kick_is_bracketed_by_a_survival_and_a_fall() {
    use quadcpg::experiment::robustness::{max_kick, KickSpec};
    use quadcpg::world::disturb::PushSpec;
    let base = RunSpec::for_gait(quadcpg::Gait::Trot, 8.0);
    let spec = KickSpec { gaits: vec![quadcpg::Gait::Trot], seeds: vec![1, 2], run: base.clone(), period_s: 2.0, duration_s: 0.1, max_mps: 4.0, steps: 4, jobs: Some(2) };
    let r = max_kick(&spec, &AtomicBool::new(false), &()).unwrap();
    assert_eq!(r.rows.len(), 2);
    let fell = |seed: u64, dv: f64| {
        let run = RunSpec { seed: Some(seed), push: Some(PushSpec { period_s: 2.0, dv_mps: dv, duration_s: 0.1 }), ..base.clone() };
        let (s, _) = prepare(&run).unwrap().simulate(&mut (), &AtomicBool::new(false)).unwrap();
        s.metrics.fell
    };
    for row in &r.rows {
        assert!(row.error.is_none(), "{row:?}");
        let top = row.fell_mps.expect("the trot falls under a 4 m/s kick");
        assert!(fell(row.seed, top), "{row:?}: reported a fall at {top}");
        if row.survived_mps > 0.0 {
            assert!(!fell(row.seed, row.survived_mps), "{row:?}: reported survived at {}", row.survived_mps);
        }
        assert!((top - row.survived_mps - 4.0 / 16.0).abs() < 1e-9, "{row:?}: the bracket after 4 steps is 4/16 m/s");
        assert_eq!(row.trials, 5);
    }
}

/// The trot optimized for 2.5 m/s (`examples/configs/trot-2.5.toml`, from `quadcpg optimize
/// --speed 2.5` on seeds 1-2) on a seed neither its search nor its report saw: 2.5 m/s held
/// within 2 %, the verdict ok, no fall, the heading kept (the preset trot reaches 1.45 m/s there).
#[test]
fn the_optimized_trot_holds_two_and_a_half_metres_a_second() {
    let mut spec = RunSpec::for_gait(quadcpg::Gait::Trot, 20.0);
    spec.config = Some(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/configs/trot-2.5.toml"));
    spec.speed = Some(2.5);
    spec.seed = Some(104);
    let (s, _) = quadcpg::prepare(&spec).unwrap().simulate(&mut (), &std::sync::atomic::AtomicBool::new(false)).unwrap();
    assert!(!s.metrics.fell && s.gait_ok, "{:?}", s.gait_warnings);
    assert!((s.metrics.mean_forward_speed_mps - 2.5).abs() < 0.05, "{}", s.metrics.mean_forward_speed_mps);
    assert!(s.metrics.yaw_change_deg.abs() < 10.0, "{}", s.metrics.yaw_change_deg);
}

/// Issue #26's speed: `run --gait trot --speed 2.5`, 30 s, seeds 1-5, with no config: the trot's
/// mapping above 33.5 rad/s is the optimized 2.5 m/s trot (`GaitRow`'s speed anchors): held
/// within 1 %, the verdict ok, no fall, the heading kept. (Before, on seeds 1-3: 1.90 m/s with
/// the verdict failed, a fall at 0.95 s, 1.59 m/s with the verdict failed.)
#[test]
fn the_preset_trot_holds_two_and_a_half_metres_a_second() {
    let runs = crate::support::simulate_all((1..=5).map(|seed| RunSpec { speed: Some(2.5), seed: Some(seed), ..RunSpec::for_gait(quadcpg::Gait::Trot, 30.0) }).collect());
    for (seed, s) in (1..=5).zip(runs) {
        assert!(!s.metrics.fell && s.gait_ok, "seed {seed}: {:?}", s.gait_warnings);
        assert!((s.metrics.mean_forward_speed_mps - 2.5).abs() < 0.025, "seed {seed}: {}", s.metrics.mean_forward_speed_mps);
        assert!(s.metrics.yaw_change_deg.abs() < 10.0, "seed {seed}: {}", s.metrics.yaw_change_deg);
        assert!(s.request_warnings.is_empty(), "seed {seed}: {:?}", s.request_warnings);
    }
}

/// A run of `config` (under `examples/configs/`) at `speed` with 1.0 m/s kicks every 3 s for
/// 30 s on `seed`: the kicks applied, and whether it fell.
fn kicked(gait: quadcpg::Gait, config: &str, speed: f64, seed: u64) -> bool {
    let mut spec = RunSpec::for_gait(gait, 30.0);
    spec.config = Some(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/configs").join(config));
    spec.speed = Some(speed);
    spec.push = Some("3:1.0".parse().unwrap());
    spec.seed = Some(seed);
    let (s, _) = quadcpg::prepare(&spec).unwrap().simulate(&mut (), &std::sync::atomic::AtomicBool::new(false)).unwrap();
    assert_eq!(s.pushes_applied, 9, "seed {seed}");
    s.metrics.fell
}

/// The trot optimized under kicks (`examples/configs/trot-kick-1.0.toml`: `quadcpg optimize
/// --speed 0.6 --push 3:1.0` on seeds 1-3) on seeds neither its search nor its report saw:
/// 1.0 m/s kicks every 3 s for 30 s in the seed's directions, and no fall.
#[test]
fn the_trot_optimized_under_kicks_survives_them() {
    for seed in [111, 112, 113] {
        assert!(!kicked(quadcpg::Gait::Trot, "trot-kick-1.0.toml", 0.6, seed), "seed {seed}: fell");
    }
}

/// The walk optimized under kicks (`examples/configs/walk-kick-1.0.toml`: `quadcpg optimize
/// --gait walk --speed 0.4 --push 3:1.0` on seeds 1-3) on seeds neither its search nor its
/// report saw: 1.0 m/s kicks every 3 s for 30 s, and no fall.
#[test]
fn the_walk_optimized_under_kicks_survives_them() {
    for seed in [111, 112, 113] {
        assert!(!kicked(quadcpg::Gait::Walk, "walk-kick-1.0.toml", 0.4, seed), "seed {seed}: fell");
    }
}

/// The built-in walk with the balance controller on (`gait.balance`, here 0.5).
fn balanced_walk(duration: f64) -> RunSpec {
    let mut spec = RunSpec::for_gait(quadcpg::Gait::Walk, duration);
    spec.overrides.gait.balance = Some(0.5);
    spec
}

/// The balance controller's ground plane, fitted to the feet's last contact points, against
/// the terrain's own geometry: on a 15° slope rising along +x (from x = START_X), whenever every
/// foot last touched the slope itself, the estimated normal is within 0.5° of the slope's true
/// normal (−sin 15°, 0, cos 15°) on average and 2° at worst (the feet sink into the soft
/// contact by their loads: 1.4° is 9 mm over the feet's 0.38 m); while every foot is on the
/// flat before it, the same bounds from straight up.
#[test]
fn the_ground_plane_the_feet_find_is_the_terrains() {
    use quadcpg::world::terrain::{LENGTH, START_X};
    let spec = RunSpec { terrain: "slope:15".parse().unwrap(), ..balanced_walk(14.0) };
    let p = prepare(&spec).unwrap();
    let mut sim = quadcpg::sim::Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
    let th = 15f64.to_radians();
    let slope = [-th.sin(), 0.0, th.cos()];
    let angle = |a: [f64; 3], b: [f64; 3]| (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0).acos().to_degrees();
    let (mut on_slope, mut on_flat, mut worst_slope, mut worst_flat, mut sum_slope, mut sum_flat) = (0, 0, 0.0f64, 0.0f64, 0.0, 0.0);
    // The feet's contact points, read here from MuJoCo's contacts (the lowest point of each
    // foot's contacts), independently of the controller's bookkeeping.
    let (mut last_x, mut prev_x) = ([0.0f64; 4], [0.0f64; 4]);
    while sim.time() < 14.0 {
        sim.tick().unwrap();
        for c in sim.data.contact() {
            for l in 0..4 {
                let g = sim.robot.foot_geom[l] as i32;
                if c.geom[0] == g || c.geom[1] == g {
                    last_x[l] = c.pos[0];
                }
            }
        }
        // The controller fits the points at its next tick's start: a foot's new point counts
        // from the tick after it touched.
        let n = sim.ground_normal();
        if prev_x.iter().all(|&x| x > START_X + 0.03 && x < START_X + LENGTH) {
            on_slope += 1;
            worst_slope = worst_slope.max(angle(n, slope));
            sum_slope += angle(n, slope);
        } else if sim.time() > 1.0 && prev_x.iter().all(|&x| x < START_X - 0.03) {
            on_flat += 1;
            worst_flat = worst_flat.max(angle(n, [0.0, 0.0, 1.0]));
            sum_flat += angle(n, [0.0, 0.0, 1.0]);
        }
        prev_x = last_x;
    }
    assert!(on_slope > 1000 && on_flat > 100, "ticks on the slope {on_slope}, on the flat {on_flat}");
    let mean = sum_slope / on_slope as f64;
    let mean_flat = sum_flat / on_flat as f64;
    assert!(mean < 0.5 && worst_slope < 2.0, "on the slope the estimate was {mean:.2}° off the true normal on average, {worst_slope:.2}° at worst");
    assert!(mean_flat < 0.5 && worst_flat < 2.0, "on the flat the estimate was {mean_flat:.2}° off vertical on average, {worst_flat:.2}° at worst");
}

/// A kick's recovery, read from a 500 Hz recording: the built-in walk with the balance
/// controller takes 1.0 m/s kicks every 3 s (seed 7's directions) without a fall, and after each
/// kick its velocity averaged over a stride (from the recorded base positions) comes back within
/// 10 % of the walk's speed (of the stride before the kick) within 3 strides (measured: 2.2,
/// then 1.0; the walk without it took 3.03 after the first kick).
#[test]
fn a_kicked_walk_is_back_on_its_pace_within_three_strides() {
    let spec = RunSpec { push: Some("3:1.0".parse().unwrap()), seed: Some(7), ..balanced_walk(16.0) };
    let base = base_body(&spec);
    let (s, rec) = recorded(spec, 500.0);
    assert!(!s.metrics.fell, "fell at {:?}", s.metrics.fell_at_s);
    assert!(s.pushes_applied >= 4, "{}", s.pushes_applied);
    let stride = 1.0 / s.metrics.cpg_frequency_hz;
    let path = base_path(&rec, base);
    let vel = |t0: f64| {
        let a = path.iter().find(|p| p.0 >= t0).unwrap();
        let b = path.iter().find(|p| p.0 >= t0 + stride).unwrap();
        [(b.1[0] - a.1[0]) / (b.0 - a.0), (b.1[1] - a.1[1]) / (b.0 - a.0)]
    };
    for p in s.pushes.iter().filter(|p| p.t_s + 4.0 * stride < 16.0) {
        let v0 = vel(p.t_s - stride);
        let tol = 0.1 * v0[0].hypot(v0[1]);
        let end = p.t_s + p.duration_s;
        // The first stride-long window, starting at the kick's end or later, on the pace again.
        let back = (0..)
            .map(|k| end + k as f64 * 0.01)
            .take_while(|&t| t + stride < 16.0)
            .find(|&t| {
                let v = vel(t);
                (v[0] - v0[0]).hypot(v[1] - v0[1]) <= tol
            });
        let after = back.map(|t| (t + stride - end) / stride);
        assert!(after.is_some_and(|n| n <= 3.0), "kick at {:.1} s ({:.0}°): back on pace after {after:?} strides", p.t_s, p.direction_deg);
    }
}

/// The stance forces read MuJoCo's kinematics of the state they act on, so recording (which
/// refreshes the kinematics for its frames) does not change the run: the built-in walk with the
/// balance controller, and with the weight feed-forward instead, give the same summary recorded
/// at 50 Hz and unrecorded, bit for bit.
#[test]
fn recording_does_not_change_a_run_with_stance_forces() {
    for (balance, w) in [(0.5, 0.0), (0.0, 1.0)] {
        let mut spec = RunSpec::for_gait(quadcpg::Gait::Walk, 6.0);
        spec.overrides.gait.balance = Some(balance);
        spec.overrides.gait.weight_feedforward = Some(w);
        let p = prepare(&spec).unwrap();
        let (plain, _) = p.simulate(&mut (), &AtomicBool::new(false)).unwrap();
        let (s, rec) = recorded(spec, 50.0);
        assert!(rec.frames.len() >= 250, "{} frames", rec.frames.len());
        assert_eq!(format!("{:?}", plain.metrics), format!("{:?}", s.metrics), "balance {balance}, feed-forward {w}");
    }
}

/// The stumble reflex (`gait.stumble_height`): on flat ground it never fires (the walk and the
/// trot, 20 s); walking into 10 cm stairs with the preset's 5 cm swing (a config's `step_height`,
/// so that the swing is not raised for the terrain), it fires, and every time it fires the foot
/// was touching a riser: MuJoCo's contact of that foot in the tick before (what the reflex felt)
/// has a normal that is more horizontal than vertical or lies within 3 cm of a step's edge.
#[test]
fn the_stumble_reflex_fires_on_a_riser_and_not_on_flat_ground() {
    use quadcpg::world::terrain::START_X;
    for gait in [quadcpg::Gait::Walk, quadcpg::Gait::Trot] {
        let mut spec = RunSpec::for_gait(gait, 20.0);
        spec.overrides.gait.stumble_height = Some(0.05);
        let (s, _) = prepare(&spec).unwrap().simulate(&mut (), &AtomicBool::new(false)).unwrap();
        assert_eq!(s.stumble_reflexes, [0; 4], "{gait} on flat ground");
    }
    let (rise, tread) = (0.1, 0.3);
    let mut spec = RunSpec { terrain: format!("stairs:{rise}:{tread}").parse().unwrap(), ..RunSpec::for_gait(quadcpg::Gait::Walk, 8.0) };
    spec.overrides.gait.stumble_height = Some(0.05);
    spec.overrides.gait.step_height = Some(0.05);
    let p = prepare(&spec).unwrap();
    let mut sim = quadcpg::sim::Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
    let mut fired = 0;
    while sim.time() < 8.0 {
        // Each foot's contacts now (what the next tick's controller reads): position x, normal z.
        let feet: Vec<Vec<(f64, f64)>> = (0..4)
            .map(|l| {
                let g = sim.robot.foot_geom[l] as i32;
                sim.data.contact().iter().filter(|c| c.geom[0] == g || c.geom[1] == g).map(|c| (c.pos[0], c.frame[2])).collect()
            })
            .collect();
        let before = sim.controller.stumbles();
        if sim.tick().is_err() {
            break;
        }
        let after = sim.controller.stumbles();
        for l in (0..4).filter(|&l| after[l] > before[l]) {
            fired += 1;
            let on_riser = feet[l].iter().any(|&(x, nz)| {
                let k = ((x - START_X) / tread).round();
                nz.abs() < std::f64::consts::FRAC_1_SQRT_2 || (k >= 0.0 && (x - (START_X + k * tread)).abs() < 0.03)
            });
            assert!(on_riser, "leg {l} at {:.2} s: the reflex fired on contacts {:?} (x, normal z), not on a riser", sim.time(), feet[l]);
        }
    }
    assert!(fired > 0, "the reflex never fired walking into the stairs");
}

/// The walk with foot placement at the capture point (`examples/configs/walk-kicks.toml`:
/// `placement_gain = 1.0` on the preset walk, whose balance is on) under 1.0 m/s kicks every 3 s
/// for 30 s, in each seed's directions, on seeds its choice never ran (it was measured on seeds
/// 1-10 and 41-50): no fall.
#[test]
fn the_walk_with_capture_point_placement_survives_one_metre_a_second_kicks() {
    for seed in [61, 62, 63] {
        let spec = RunSpec {
            push: Some("3:1.0".parse().unwrap()),
            seed: Some(seed),
            config: Some(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/configs/walk-kicks.toml")),
            ..RunSpec::for_gait(quadcpg::Gait::Walk, 30.0)
        };
        let (s, _) = prepare(&spec).unwrap().simulate(&mut (), &AtomicBool::new(false)).unwrap();
        assert_eq!(s.pushes_applied, 9, "seed {seed}");
        assert!(!s.metrics.fell, "seed {seed}: fell at {:?}", s.metrics.fell_at_s);
    }
}
