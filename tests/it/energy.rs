//! Issue 15: the positive-work cost of transport recomputed from a 500 Hz recording, and the
//! energy map against plain runs and its own rows.

use quadcpg::experiment::map::{cheapest_per_speed, map, MapSpec};
use quadcpg::record::MemoryRecorder;
use quadcpg::spec::Grid;
use quadcpg::{prepare, RunSpec};
use std::sync::atomic::AtomicBool;

/// Σ max(τ·q̇, 0) and Σ|τ·q̇| over the analysis window, integrated here from the recorded joint
/// torques and rates of every control tick, over the weight and the recorded distance, agree with
/// the summary's two costs; and the positive one is never above the absolute one.
#[test]
fn both_costs_of_transport_recomputed_from_the_recording() {
    for gait in ["trot", "walk"] {
        let mut spec = RunSpec::for_gait(gait, 8.0);
        spec.overrides.record.rate_hz = Some(500.0);
        let p = prepare(&spec).unwrap();
        let base = p.robot.base_body;
        let mut rec = MemoryRecorder::default();
        let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false)).unwrap();
        let [w0, w1] = s.metrics.analysis_window_s;
        let dt = 0.002;
        let (mut abs, mut pos) = (0.0, 0.0);
        for f in rec.frames.iter().filter(|f| f.t > w0 + 1e-9 && f.t <= w1 + 1e-9) {
            for i in 0..12 {
                let pw = f.tau[i] * f.qd[i];
                abs += pw.abs() * dt;
                pos += pw.max(0.0) * dt;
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
    }
}

/// A small map: the cheapest gait at each speed is the reached row with the lowest cost
/// (recomputed here), every reached row is a plain run at its ω₁ (the same numbers), and the
/// report does not depend on the number of jobs.
#[test]
fn the_map_is_plain_runs_and_its_cheapest_is_recomputable() {
    let spec = |jobs| MapSpec {
        gaits: vec!["walk".into(), "trot".into()],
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
