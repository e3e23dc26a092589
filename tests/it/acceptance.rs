//! Acceptance runs on the built-in model: every gait walks as designed for 60 s, the walk-to-trot
//! transition, closed-loop speed, exact durations, and bitwise determinism of two runs.

use quadcpg::{prepare, simulate};
use std::sync::atomic::AtomicBool;

use super::support::{run_args, simulate_all};
use quadcpg::RunSpec;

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

/// The acceptance run: 60 s on flat ground, no fall, forward, footfalls as in the gait
/// table (docs/paper.md §5) within 0.05 of a cycle, heading kept within 30°.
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
    // docs/paper.md §5: trot p = (0, .5, .5, 0); the default trot must reach 0.3 m/s.
    sixty_seconds("trot", [0.0, 0.5, 0.5, 0.0], 0.3);
}

#[test]
fn lateral_walk_sixty_seconds_matches_the_gait_table() {
    // docs/paper.md §5: lateral-sequence walk p = (0, .5, .75, .25).
    sixty_seconds("walk", [0.0, 0.5, 0.75, 0.25], 0.05);
}

#[test]
fn bound_sixty_seconds_matches_the_gait_table_from_several_starts() {
    // docs/paper.md §5: bound p = (0, 0, .5, .5). The preset's footfall feedback holds the hind pair
    // half a stride after the front pair (without it, 0.23–0.44 depending on the start).
    for seed in [1, 2, 3] {
        sixty_seconds_seeded("bound", [0.0, 0.0, 0.5, 0.5], 0.3, Some(seed));
    }
}

/// The gait table's acceptance on one seed: every gait of the table runs 60 s without a fall, its
/// footfalls within 0.03 cycle of the table (docs/paper.md §5, written out here), every leg stepping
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
    assert_eq!((t.from, t.to), (quadcpg::Gait::Walk, quadcpg::Gait::Trot));
    // ω₁ crosses 13.5 at t = 60 (13.5 − 11) / 4.7 ≈ 31.9 s.
    assert!((t.t_start - 60.0 * 2.5 / 4.7).abs() < 0.01, "{t:?}");
    let strides = t.strides.expect("the trot locked");
    assert!(strides <= 10, "{t:?}");
    // The last tick samples the ramp one control step before its end.
    assert!((s.omega1 - 15.7).abs() < 1e-3, "{}", s.omega1);
    // Each gait's part, measured on its own: the walk before the switch, the trot after its
    // lock; footfalls against each gait's own table (lateral walk 0, .5, .75, .25; trot 0, .5,
    // .5, 0), not the initial gait's.
    assert_eq!(s.final_gait, quadcpg::Gait::Trot);
    assert_eq!(s.segments.len(), 2, "{:?}", s.segments);
    let (w, tr) = (&s.segments[0], &s.segments[1]);
    assert_eq!((w.gait, tr.gait), (quadcpg::Gait::Walk, quadcpg::Gait::Trot));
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

/// Speed control past a gait's fastest rhythm (docs/gaits.md, "Speed control and the legs'
/// pace"). The bound's legs keep up with its rhythm to ω₁ ≈ 34 rad/s (1.54 m/s open loop) and
/// miss steps above; under `--speed 1.4` the integral winds ω₁ past that in the soft start's
/// slow strides (to 41 rad/s by 3 s). Without the step guard it went on to the top of its band
/// (70.7 rad/s) and the bound went 0.01-0.08 m/s on seeds 1-3. With it, ω₁ stays below the
/// top, and each run holds the speed as a bound or says that the legs missed steps.
#[test]
fn speed_control_stays_where_the_legs_keep_up() {
    let runs = simulate_all((1..=3).map(|seed| RunSpec { speed: Some(1.4), seed: Some(seed), ..run_args("bound", 30.0) }).collect());
    let top = quadcpg::control::schedule::omega1_band(quadcpg::Gait::Bound.rhythm()).1;
    let mut held = 0;
    for s in runs {
        assert!(!s.metrics.fell);
        let ceiling = s.speed_ceiling_omega1.expect("the guard acted");
        assert!(s.omega1 <= ceiling + 1e-9 && ceiling < 0.6 * top, "ω₁ {} ceiling {ceiling}, band top {top}", s.omega1);
        let speed = s.metrics.mean_forward_speed_mps;
        let ok = s.gait_ok && (speed - 1.4).abs() / 1.4 < 0.05;
        if ok {
            held += 1;
            // Every leg lands once a CPG cycle where it held.
            for tpc in s.metrics.touchdowns_per_cycle {
                assert!((tpc - 1.0).abs() < 0.05, "{:?}", s.metrics.touchdowns_per_cycle);
            }
        } else {
            // Not held: the run says so, by the guard's request warning or by a failed verdict
            // with its reasons (or it is within the summary's 10 % of the speed, as a bound).
            let said = s.request_warnings.iter().any(|w| w.contains("legs missed steps")) || !s.gait_ok && !s.gait_warnings.is_empty();
            assert!(said || s.gait_ok && (speed - 1.4).abs() / 1.4 < 0.1, "{speed} m/s, {:?} {:?}", s.request_warnings, s.gait_warnings);
        }
    }
    assert!(held >= 2, "the bound held 1.4 m/s within 5 % on {held} seeds of 3");
}

#[test]
fn speed_command_is_held_in_closed_loop() {
    // From the slow trot to the fast one: held within 2 % and still a trot.
    let speeds = [0.3, 0.9, 2.0];
    let runs = speeds.into_iter().zip(simulate_all(speeds.map(|v| RunSpec { speed: Some(v), ..run_args("trot", 40.0) }).to_vec()));
    for (v, s) in runs {
        assert!(!s.metrics.fell);
        let err = (s.metrics.mean_forward_speed_mps - v).abs() / v;
        assert!(err < 0.02, "commanded {v}, got {}", s.metrics.mean_forward_speed_mps);
        assert!(s.gait_ok, "{v} m/s: {:?}", s.gait_warnings);
    }
}
