//! `quadcpg optimize`: the penalized objective in closed form, the search deterministic for its
//! seed and resumable from its log (the same winner, no run repeated), the winner's
//! configuration reproducing its figures through `run --config`, and bad input refused.

use quadcpg::experiment::optimize::{default_space, optimize, with_params, OptimizeSpec};
use quadcpg::RunSpec;
use std::process::Command;
use std::sync::atomic::AtomicBool;

const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-optimize-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn small(log: Option<std::path::PathBuf>) -> OptimizeSpec {
    OptimizeSpec {
        run: RunSpec { gait: quadcpg::Gait::Trot, duration: Some(4.0), ..RunSpec::default() },
        speed: 0.5,
        search_seeds: vec![1],
        report_seeds: vec![7],
        generations: 2,
        population: Some(4),
        sigma: 0.2,
        seed: 3,
        jobs: Some(2),
        log,
        cost: Default::default(),
    }
}

/// Two searches from the same seed give the same winner bit for bit; a third with the first's
/// log runs nothing and gives it again; the winner is inside the space, and its parameters set
/// in a run's config give the search's figure on a search seed.
#[test]
fn the_search_is_deterministic_and_resumable() {
    let d = scratch("resume");
    let log = d.join("trials.jsonl");
    let stop = AtomicBool::new(false);
    let space = default_space(&RunSpec { speed: Some(0.5), ..small(None).run }).unwrap();
    let a = optimize(&small(Some(log.clone())), &space, &stop, &()).unwrap();
    let lines = std::fs::read_to_string(&log).unwrap().lines().count();
    assert_eq!(a.trials_run, lines);
    assert_eq!(a.trials_run, 2 * 4, "2 generations of 4");
    let b = optimize(&small(None), &space, &stop, &()).unwrap();
    assert_eq!(serde_json::to_value(&a.params).unwrap(), serde_json::to_value(&b.params).unwrap());
    assert_eq!(a.objective.to_bits(), b.objective.to_bits());
    let c = optimize(&small(Some(log.clone())), &space, &stop, &()).unwrap();
    assert_eq!((c.trials_run, c.trials_replayed), (0, 8));
    assert_eq!(serde_json::to_value(&a.params).unwrap(), serde_json::to_value(&c.params).unwrap());
    for p in &space {
        let v = a.params[&p.key];
        assert!(v >= p.lo && v <= p.hi, "{} = {v} outside {}-{}", p.key, p.lo, p.hi);
    }
    // The winner's figure on the search seed is a run with its parameters.
    let values: Vec<f64> = space.iter().map(|p| a.params[&p.key]).collect();
    let run = with_params(&RunSpec { seed: Some(1), speed: Some(0.5), ..small(None).run }, &space, &values).unwrap();
    let (s, _) = quadcpg::prepare(&run).unwrap().simulate(&mut (), &stop).unwrap();
    assert_eq!(s.metrics.cost_of_transport, a.search.cost_of_transport);
    assert_eq!(a.search.per_seed[0].seed, 1);
    assert_eq!(a.report.per_seed[0].seed, 7);
}

/// The objective: the cost of transport when the run is good; a fall, a failed verdict and a
/// missed speed each add their penalty (from the summary's own fields).
#[test]
fn the_objective_penalizes_falls_verdicts_and_missed_speed() {
    let stop = AtomicBool::new(false);
    let p = quadcpg::prepare(&RunSpec { gait: quadcpg::Gait::Trot, duration: Some(6.0), speed: Some(0.5), ..RunSpec::default() }).unwrap();
    let (mut s, _) = p.simulate(&mut (), &stop).unwrap();
    use quadcpg::experiment::optimize::objective;
    s.gait_ok = true;
    s.metrics.fell = false;
    s.metrics.cost_of_transport = Some(0.7);
    s.metrics.mean_forward_speed_mps = 0.5;
    assert_eq!(objective(&s, 0.5), 0.7);
    s.metrics.mean_forward_speed_mps = 0.4; // 20 % slow: 15 % beyond the 5 % allowed
    assert!((objective(&s, 0.5) - (0.7 + 20.0 * 0.15)).abs() < 1e-12);
    s.metrics.mean_forward_speed_mps = 0.5;
    s.gait_ok = false;
    assert_eq!(objective(&s, 0.5), 10.7);
    s.metrics.fell = true;
    s.metrics.fell_at_s = Some(s.duration_s / 2.0);
    assert!((objective(&s, 0.5) - (10.7 + 100.0 + 5.0)).abs() < 1e-9);
}

/// `--cost electrical`: the search minimizes positive work plus copper losses. Its objective is
/// that figure (the summary's own, recomputed here from its parts: the positive-work and the
/// copper cost, the latter Σ τ² R / k² ∝ R / k², so doubling R doubles it); the winner's
/// saved configuration carries the motor constants, and its run on a report seed gives the
/// reported electrical figure; without motor constants, and with another cost's log, the search
/// is refused.
#[test]
fn the_electrical_cost_is_minimized_with_the_motor_constants() {
    let d = scratch("electrical");
    let cfg = d.join("motor.toml");
    std::fs::write(&cfg, "[motor]\ntorque_constant = 0.9\nresistance = 0.4\n").unwrap();
    let stop = AtomicBool::new(false);
    use quadcpg::experiment::optimize::{objective_of, Cost};
    let mut spec = small(Some(d.join("e.jsonl")));
    spec.run.config = Some(cfg.clone());
    spec.cost = Cost::Electrical;
    let space = default_space(&RunSpec { speed: Some(spec.speed), ..spec.run.clone() }).unwrap();
    let r = optimize(&spec, &space, &stop, &()).unwrap();
    assert_eq!(r.cost, Cost::Electrical);
    assert_eq!(r.motor, Some([0.9, 0.4]));
    let (e, pos, cu) = (r.report.cost_of_transport_electrical.unwrap(), r.report.cost_of_transport_positive.unwrap(), r.report.cost_of_transport_copper.unwrap());
    assert!((e - (pos + cu)).abs() < 1e-12 * e && r.report.cost(Cost::Electrical) == Some(e));
    // The objective of one of the winner's runs is its electrical figure (it kept the gait).
    let values: Vec<f64> = space.iter().map(|p| r.params[&p.key]).collect();
    let run = with_params(&RunSpec { seed: Some(7), speed: Some(0.5), ..spec.run.clone() }, &space, &values).unwrap();
    let (s, _) = quadcpg::prepare(&run).unwrap().simulate(&mut (), &stop).unwrap();
    assert_eq!(s.metrics.cost_of_transport_electrical, Some(e));
    if s.gait_ok && !s.metrics.fell && (s.metrics.mean_forward_speed_mps - 0.5).abs() <= 0.025 {
        assert_eq!(objective_of(&s, 0.5, Cost::Electrical), e);
    }
    // Twice the resistance: twice the copper part, the same positive work.
    std::fs::write(&cfg, "[motor]\ntorque_constant = 0.9\nresistance = 0.8\n").unwrap();
    let (s2, _) = quadcpg::prepare(&run).unwrap().simulate(&mut (), &stop).unwrap();
    let cu2 = s2.metrics.cost_of_transport_copper.unwrap();
    assert!((cu2 - 2.0 * cu).abs() < 1e-9 * cu && s2.metrics.cost_of_transport_positive == Some(pos), "{cu} {cu2}");
    // The same log for a mechanical search: refused, naming both costs.
    let mut mech = spec.clone();
    mech.cost = Cost::Mechanical;
    let err = optimize(&mech, &space, &stop, &()).err().unwrap().to_string();
    assert!(err.contains("electrical") && err.contains("mechanical"), "{err}");
    // No motor constants: refused before any run.
    let mut none = small(None);
    none.cost = Cost::Electrical;
    let err = optimize(&none, &space, &stop, &()).err().unwrap().to_string();
    assert!(err.contains("[motor]"), "{err}");
}

/// The command line: `--save` writes a configuration that `run --config` takes, and whose run
/// on a report seed gives the reported cost of transport; report seeds that are search seeds,
/// and no --speed, are refused.
#[test]
fn the_saved_configuration_reproduces_the_report() {
    let d = scratch("cli");
    let (cfg, json) = (d.join("best.toml"), d.join("r.json"));
    let out = Command::new(BIN)
        .args(["optimize", "--gait", "trot", "--speed", "0.5", "--duration", "4", "--generations", "1", "--population", "3", "--search-seeds", "1", "--report-seeds", "5", "--json", "--save"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in ["params", "cost_of_transport", "achieved_speed_mps", "gait_ok"] {
        assert!(r.get(k).is_some(), "{k} missing: {r}");
    }
    let text = std::fs::read_to_string(&cfg).unwrap();
    assert!(text.contains("[gait]") && text.contains("kp = "), "{text}");
    let run = Command::new(BIN)
        .args(["run", "--no-record", "--quiet", "--gait", "trot", "--speed", "0.5", "--duration", "4", "--seed", "5", "--config"])
        .arg(&cfg)
        .arg("--summary-json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["cost_of_transport"], r["cost_of_transport"], "the saved configuration's run differs from the report");
    for bad in [vec!["optimize", "--speed", "0.5", "--search-seeds", "1-3", "--report-seeds", "3-4"], vec!["optimize"]] {
        let out = Command::new(BIN).args(&bad).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
    }
}

/// `map --optimize`: one search per gait and speed; each row carries its winner's parameters,
/// and its cost of transport is a run of those parameters on the report seed (recomputed here
/// through `run`, not taken from the map), as are its `omega1` (the run's final ω₁, the closed
/// loop's on the speed) and the map's `robot_mass_kg`. With `--springs` the rows tune the
/// springs too, and the same holds with them in the run's `[springs]`.
#[test]
fn the_optimized_map_rows_are_runs_of_their_parameters() {
    let d = scratch("map");
    for springs in [false, true] {
        let mut args = vec!["map", "--optimize", "--gaits", "trot", "--speeds", "0.4:0.6:0.2", "--duration", "4", "--generations", "1", "--search-seeds", "1", "--report-seeds", "9", "--json"];
        if springs {
            args.push("--springs");
        }
        let out = Command::new(BIN).args(&args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let rows = r["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 2);
        for (i, row) in rows.iter().enumerate() {
            let params = row["params"].as_object().unwrap();
            assert_eq!(params.contains_key("springs.hip") && params.contains_key("springs.knee"), springs, "row {i}: {row}");
            let mut toml = String::from("[gait]\n");
            for (k, v) in params.iter().filter(|(k, _)| k.starts_with("gait.")) {
                toml.push_str(&format!("{} = {}\n", k.strip_prefix("gait.").unwrap(), v));
            }
            if springs {
                toml.push_str(&format!("[springs]\nhip = {}\nknee = {}\n", params["springs.hip"], params["springs.knee"]));
            }
            let cfg = d.join(format!("{i}-{springs}.toml"));
            std::fs::write(&cfg, toml).unwrap();
            let v = row["speed_mps"].as_f64().unwrap().to_string();
            let run = Command::new(BIN)
                .args(["run", "--no-record", "--quiet", "--gait", "trot", "--duration", "4", "--seed", "9", "--speed", &v, "--summary-json", "-", "--config"])
                .arg(&cfg)
                .output()
                .unwrap();
            assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
            let s: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
            assert_eq!(s["cost_of_transport"], row["cost_of_transport"], "row {i}");
            assert_eq!(s["omega1"], row["omega1"], "row {i}");
            assert_eq!(s["robot"]["mass_kg"], r["robot_mass_kg"]);
            let reached = row["reached"].as_bool().unwrap();
            let speed_ok = ((s["mean_forward_speed_mps"].as_f64().unwrap() - row["speed_mps"].as_f64().unwrap()) / row["speed_mps"].as_f64().unwrap()).abs() <= 0.03;
            assert_eq!(reached, s["gait_ok"].as_bool().unwrap() && !s["fell"].as_bool().unwrap() && speed_ok, "row {i}: {row}");
        }
    }
}

/// The springs' space: both stiffnesses from 0 to half the stance kp, set in the run's
/// `[springs]` by `with_params`, and a run with them has the model's joint stiffness.
#[test]
fn the_spring_space_sets_elastic_legs() {
    use quadcpg::experiment::optimize::spring_space;
    let run = RunSpec { gait: quadcpg::Gait::Trot, duration: Some(2.0), speed: Some(0.5), ..RunSpec::default() };
    let space = spring_space(&run).unwrap();
    let kp = quadcpg::prepare(&run).unwrap().plan.preset.kp;
    assert_eq!(space.iter().map(|p| (p.key.as_str(), p.lo, p.hi, p.start)).collect::<Vec<_>>(), [("springs.hip", 0.0, 0.5 * kp, 0.0), ("springs.knee", 0.0, 0.5 * kp, 0.0)]);
    let r = with_params(&run, &space, &[3.0, 7.0]).unwrap();
    assert_eq!((r.overrides.springs.hip, r.overrides.springs.knee), (Some(3.0), Some(7.0)));
    let p = quadcpg::prepare(&r).unwrap();
    assert_eq!(p.model.jnt_stiffness()[p.robot.joint_id[1]], 3.0);
    assert_eq!(p.model.jnt_stiffness()[p.robot.joint_id[2]], 7.0);
}

/// The walks' duty factor stays above one half in the search (a walk keeps each foot down for
/// more than half the stride; below that it is a running walk), the other gaits' from 0.3.
#[test]
fn the_walks_search_keeps_walking_duty_factors() {
    for (gait, lo) in [(quadcpg::Gait::Walk, 0.5), (quadcpg::Gait::WalkDiagonal, 0.5), (quadcpg::Gait::Trot, 0.3), (quadcpg::Gait::Bound, 0.3)] {
        let space = default_space(&RunSpec { gait, duration: Some(2.0), speed: Some(0.4), ..RunSpec::default() }).unwrap();
        let duty = space.iter().find(|p| p.key == "gait.duty_factor").unwrap();
        assert_eq!((duty.lo, duty.hi), (lo, 0.85), "{gait}");
        assert!(duty.start >= duty.lo && duty.start <= duty.hi, "{gait}");
    }
}
