//! The contact reading of the gait analyzer on synthetic 500 Hz contact strings: chatter
//! (strings of short pieces with one-tick gaps), bounces, scuffs, hysteresis, and the cycle
//! counts. Expected values come from the contact rule of docs/gaits.md applied by hand, not from the analyzer.

use quadcpg::sim::analysis::{Analyzer, Sample, Thresholds};
use quadcpg::robot::reference::{MIN_AIR_S, MIN_CONTACT_S};
use std::f64::consts::TAU;

const DT: f64 = 0.002;

/// Feed `n` ticks; `force(leg, k)` is the normal force of leg `leg` at tick k (time k·DT);
/// the CPG phase of every leg advances at `cpg_hz` (touchdown at phase 0 when the foot path is
/// followed). Returns the analyzer.
fn feed(n: usize, window_start: f64, cpg_hz: f64, force: impl Fn(usize, usize) -> f64) -> Analyzer {
    let mut a = Analyzer::new(window_start, 0.25, 10.0, Thresholds::BUILTIN);
    for k in 0..n {
        let t = k as f64 * DT;
        let phase = (TAU * cpg_hz * t).rem_euclid(TAU);
        a.push(Sample {
            t,
            foot_normal: std::array::from_fn(|l| force(l, k)),
            base_pos: [0.5 * t, 0.0, 0.25],
            cpg_phase: [phase; 4],
            hip_height: 0.25,
            ground_z: 0.0,
            ..Default::default()
        });
    }
    a
}

fn assert_times(got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
}

/// A landing as the physics makes it at 500 Hz: from tick `k0`, `pieces` one-tick contacts of
/// 30 N separated by one-tick gaps at zero force, then a solid contact up to tick `k1`.
fn chattering(k: usize, k0: usize, pieces: usize, k1: usize) -> f64 {
    if k < k0 || k >= k1 {
        return 0.0;
    }
    let j = k - k0;
    if j < 2 * pieces && j % 2 == 1 {
        0.0
    } else {
        30.0
    }
}

#[test]
fn a_chattering_landing_is_one_step_from_its_first_touch() {
    // 2 Hz strides of 250 ticks: contact from tick 0 to 150 of each (60 % duty), with 20
    // one-tick pieces at its start. 10 s.
    let period = 250;
    let a = feed(5000, 1.0, 2.0, |_, k| chattering(k % period, 0, 20, 150));
    let td = a.touchdowns(0);
    assert_eq!(td.len(), 20, "{td:?}");
    for (i, &t) in td.iter().enumerate() {
        assert!((t - i as f64 * 0.5).abs() < 1e-9, "touchdown {i} at {t}");
    }
    // Liftoff at the end of the last piece (tick 150 is the first at zero force).
    for (i, &t) in a.liftoffs(0).iter().enumerate() {
        assert!((t - (i as f64 * 0.5 + 0.3)).abs() < 1e-9, "liftoff {i} at {t}");
    }
    let m = a.summary();
    // Duty factor: touchdown to liftoff, 0.3 s of each 0.5 s, over the window [1, 9.998].
    for d in m.duty_factor {
        assert!((d - 0.6).abs() < 0.005, "duty {d}");
    }
    assert!((m.stride_frequency_hz - 2.0).abs() < 1e-9);
    for n in m.touchdowns_per_cycle {
        assert!((n - 1.0).abs() < 1e-9, "{n}");
    }
    // The feet land exactly at phase 0.
    for p in m.touchdown_phase_cycles {
        assert!(p.abs() < 1e-9, "{p}");
    }
}

#[test]
fn bounces_merge_and_scuffs_are_not_steps() {
    // Per 0.5 s stride (250 ticks): a scuff of 10 ms in mid-swing (ticks 200-205, air on both
    // sides much longer than 50 ms), a landing at tick 0 for 40 ms, a 20 ms bounce in the air,
    // then stance to tick 150.
    let a = feed(2500, 0.0, 2.0, |_, k| {
        let j = k % 250;
        let on = (200..205).contains(&j) || j < 20 || (30..150).contains(&j);
        if on { 40.0 } else { 0.0 }
    });
    let td = a.touchdowns(0);
    assert_eq!(td.len(), 10, "one step per stride: {td:?}");
    for (i, &t) in td.iter().enumerate() {
        assert!((t - i as f64 * 0.5).abs() < 1e-9, "touchdown at the first touch, not after the bounce: {t}");
    }
    // A scuff inside 50 ms of a landing is a bounce of that landing: it moves the touchdown to
    // the scuff (the rule as written).
    let b = feed(500, 0.0, 2.0, |_, k| if (100..105).contains(&k) || (120..200).contains(&k) { 40.0 } else { 0.0 });
    assert_times(b.touchdowns(0), &[0.2]);
    // The same scuff 60 ms before the landing is dropped.
    let c = feed(500, 0.0, 2.0, |_, k| if (100..105).contains(&k) || (135..200).contains(&k) { 40.0 } else { 0.0 });
    assert_eq!(c.touchdowns(0).len(), 1);
    assert!((c.touchdowns(0)[0] - 0.27).abs() < 1e-9);
    // Shorter than MIN_CONTACT_S in total, even as several pieces: a scuff.
    let pieces = (MIN_CONTACT_S / DT) as usize / 2 - 1;
    let d = feed(500, 0.0, 2.0, |_, k| chattering(k, 100, pieces, 100 + 2 * pieces));
    assert!(d.touchdowns(0).is_empty(), "{:?}", d.touchdowns(0));
}

#[test]
fn contact_has_hysteresis_on_the_normal_force() {
    let th = Thresholds::BUILTIN;
    // Rises above `on`, then sags between `off` and `on` for 100 ms: one contact throughout.
    let mid = 0.5 * (th.on_n + th.off_n);
    let a = feed(500, 0.0, 2.0, |_, k| match k {
        100..120 => th.on_n + 1.0,
        120..170 => mid,
        _ => 0.0,
    });
    assert_times(a.touchdowns(0), &[0.2]);
    assert_times(a.liftoffs(0), &[0.34]);
    // Never above `on`: no contact at all.
    let b = feed(500, 0.0, 2.0, |_, k| if (100..200).contains(&k) { mid } else { 0.0 });
    assert!(b.touchdowns(0).is_empty());
}

/// The durations scale with the robot: a robot s times the built-in one's size gets bounces,
/// scuffs and slow rises × s^½ (its description), and the analyzer uses its own.
#[test]
fn contact_durations_scale_with_the_robot() {
    use quadcpg::robot::desc::Similarity;
    let s = Similarity { length: 1.7, mass: 4.0 };
    let th = Thresholds { min_air_s: s.time(MIN_AIR_S), min_contact_s: s.time(MIN_CONTACT_S), ..Thresholds::BUILTIN };
    assert!((th.min_air_s - 0.05 * 1.7f64.sqrt()).abs() < 1e-12);
    // Two contacts 60 ms apart: two steps on the built-in model, one bounce (a single step) on
    // the larger robot, whose bounces last up to 65 ms.
    let force = |_: usize, k: usize| if (50..100).contains(&k) || (130..200).contains(&k) { 30.0 } else { 0.0 };
    let mut small = Analyzer::new(0.0, 0.25, 10.0, Thresholds::BUILTIN);
    let mut big = Analyzer::new(0.0, 0.25, 10.0, th);
    for k in 0..400 {
        let sample = Sample { t: k as f64 * DT, foot_normal: std::array::from_fn(|l| force(l, k)), hip_height: 0.25, base_pos: [0.0, 0.0, 0.25], ..Default::default() };
        small.push(sample);
        big.push(sample);
    }
    assert_times(small.touchdowns(0), &[0.1, 0.26]);
    assert_times(big.touchdowns(0), &[0.1]);
    assert_times(big.liftoffs(0), &[0.4]);
}

#[test]
fn an_air_phase_of_min_air_s_ends_a_step() {
    let gap = (MIN_AIR_S / DT).round() as usize;
    // Two contacts separated by exactly MIN_AIR_S: two steps. By one tick less: one.
    let two = feed(600, 0.0, 2.0, |_, k| if (50..100).contains(&k) || (100 + gap..200 + gap).contains(&k) { 30.0 } else { 0.0 });
    assert_eq!(two.touchdowns(0).len(), 2);
    let one = feed(600, 0.0, 2.0, |_, k| if (50..100).contains(&k) || (99 + gap..200 + gap).contains(&k) { 30.0 } else { 0.0 });
    assert_eq!(one.touchdowns(0).len(), 1);
}

#[test]
fn footfall_phases_and_skipped_cycles_in_closed_form() {
    // LF lands at 0, RF at 0.5, LH at 0.25 of each 2 Hz stride; RH skips every fourth cycle.
    let period = 250;
    let lands = [0usize, 125, 62, 187];
    let a = feed(25_000, 2.0, 2.0, |l, k| {
        let j = (k + period - lands[l]) % period;
        let cycle = (k + period - lands[l]) / period;
        if l == 3 && cycle % 4 == 0 {
            return 0.0;
        }
        if j < 100 { 30.0 } else { 0.0 }
    });
    let m = a.summary();
    let expect = [0.0, 0.5, 62.0 / 250.0, 187.0 / 250.0];
    for l in 0..4 {
        assert!((m.footfall_phase[l] - expect[l]).abs() < 1e-9, "leg {l}: {} vs {}", m.footfall_phase[l], expect[l]);
    }
    for l in 0..3 {
        assert!((m.touchdowns_per_cycle[l] - 1.0).abs() < 1e-9);
    }
    // Three touchdowns in four cycles, first to last: within one step of 0.75.
    assert!((m.touchdowns_per_cycle[3] - 0.75).abs() < 0.01, "{}", m.touchdowns_per_cycle[3]);
    // The CPG says every leg lands at phase 0; RF lands half a cycle after it.
    assert!(m.touchdown_phase_cycles[0].abs() < 1e-9);
    assert!((m.touchdown_phase_cycles[1].abs() - 0.5).abs() < 1e-9);
    // Speed, distance and Froude over the window: 0.5 m/s, h = 0.25 m.
    assert!((m.mean_forward_speed_mps - 0.5).abs() < 1e-9);
    assert!((m.distance_m - 0.5 * (m.analysis_window_s[1] - 2.0)).abs() < 1e-9);
    assert!((m.froude - 0.25 / (9.81 * 0.25)).abs() < 1e-9);
}

/// A landing whose force rises slowly (a soft contact) is dated from where it passed the off
/// threshold; one that passes between the thresholds within SLOW_RISE_S is dated at the on
/// threshold, as a fast landing always was.
#[test]
fn a_slowly_loading_landing_is_dated_from_the_off_threshold() {
    use quadcpg::robot::reference::SLOW_RISE_S;
    let th = Thresholds::BUILTIN;
    // From tick 100 the force rises 0.1 N per tick (0.2 s from 0 to 10 N), then holds 30 N from
    // tick 200 to 300: it passes the off threshold (1 N) at tick 110 and the on threshold (5 N)
    // after tick 150.
    let a = feed(500, 0.0, 2.0, |_, k| match k {
        100..200 => 0.1 * (k - 100) as f64,
        200..300 => 30.0,
        _ => 0.0,
    });
    assert!(th.off_n == 1.0 && th.on_n == 5.0);
    assert_times(a.touchdowns(0), &[110.0 * DT]);
    assert_times(a.liftoffs(0), &[300.0 * DT]);
    // Between the thresholds for one tick (2 ms, under SLOW_RISE_S): dated at the on threshold.
    assert!(DT < SLOW_RISE_S);
    let b = feed(500, 0.0, 2.0, |_, k| match k {
        100 => 3.0,
        101..200 => 30.0,
        _ => 0.0,
    });
    assert_times(b.touchdowns(0), &[101.0 * DT]);
    // The same for three ticks (6 ms, over it): from the first of them.
    let c = feed(500, 0.0, 2.0, |_, k| match k {
        100..103 => 3.0,
        103..200 => 30.0,
        _ => 0.0,
    });
    assert_times(c.touchdowns(0), &[100.0 * DT]);
    // A force that dips below the off threshold starts the rise again.
    let d = feed(500, 0.0, 2.0, |_, k| match k {
        100..110 => 3.0,
        110 => 0.5,
        111..120 => 3.0,
        120..200 => 30.0,
        _ => 0.0,
    });
    assert_times(d.touchdowns(0), &[111.0 * DT]);
}

/// Record `spec` at 500 Hz (every control tick) to MCAP and return its summary, the robot's
/// description (the run's contact thresholds and durations) and the vertical ground force per
/// foot per frame.
fn run_500hz(name: &str, mut spec: quadcpg::RunSpec) -> (quadcpg::sim::Summary, quadcpg::robot::RobotDesc, Vec<(f64, [f64; 4])>) {
    use quadcpg::{prepare, simulate};
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("analysis-500hz");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.mcap"));
    let _ = std::fs::remove_file(&path);
    spec.overrides.record.rate_hz = Some(500.0);
    let prepared = prepare(&spec).unwrap();
    assert_eq!(prepared.plan.timestep * prepared.plan.substeps as f64, DT, "one frame per control tick");
    let robot = prepared.plan.robot.clone();
    let mut sink = quadcpg::record::mcap::McapSink { mcap: Some(path.clone()) }.recorder(false).unwrap().unwrap();
    let (summary, _) = simulate(&prepared, &mut sink, &std::sync::atomic::AtomicBool::new(false)).unwrap();
    drop(sink);
    // Vertical ground force per foot per frame (the floor is flat: its normal is +z).
    let buf = std::fs::read(&path).unwrap();
    let mut frames: Vec<(f64, [f64; 4])> = Vec::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/feet" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let f: Vec<f64> = v["feet"].as_array().unwrap().iter().map(|f| f["force"][2].as_f64().unwrap()).collect();
        frames.push((m.log_time as f64 * 1e-9, [f[0], f[1], f[2], f[3]]));
    }
    assert!(frames.len() > 5000);
    (summary, robot, frames)
}

/// The contact rule of docs/gaits.md, offline, on each foot's force string, with the robot's thresholds:
/// hysteresis on/off → pieces, each from its on crossing or, when the force took longer than the
/// slow-rise time from the off threshold to get there, from where it passed the off threshold;
/// gaps shorter than the bounce time merged; contacts shorter than the scuff time dropped.
/// Returns the steps (touchdown, liftoff) per leg, the number of raw pieces and of slowly loaded
/// touches (dated before their on crossing).
fn offline_steps(frames: &[(f64, [f64; 4])], r: &quadcpg::robot::RobotDesc) -> ([Vec<(f64, f64)>; 4], usize, usize) {
    let (mut pieces, mut slow) = (0, 0);
    let steps = std::array::from_fn(|leg| {
        let mut raw: Vec<(f64, f64)> = Vec::new();
        let mut on: Option<f64> = None;
        let mut above_off: Option<f64> = None;
        for (t, f) in frames.iter().map(|&(t, f)| (t, f[leg])) {
            match on {
                None if f > r.contact_on_n => {
                    let t0 = match above_off {
                        Some(t0) if t - t0 > r.slow_rise_s + 1e-9 => t0,
                        _ => t,
                    };
                    slow += (t0 < t) as usize;
                    on = Some(t0);
                }
                Some(t0) if f < r.contact_off_n => {
                    raw.push((t0, t));
                    on = None;
                }
                _ => {}
            }
            if on.is_none() {
                above_off = if f >= r.contact_off_n { above_off.or(Some(t)) } else { None };
            }
        }
        // A contact still open at the end lasts to the last frame.
        if let (Some(t0), Some(&(t, _))) = (on, frames.last()) {
            raw.push((t0, t));
        }
        pieces += raw.len();
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for p in raw {
            match merged.last_mut() {
                Some(last) if p.0 - last.1 < r.min_air_s - 1e-6 => last.1 = p.1,
                _ => merged.push(p),
            }
        }
        merged.into_iter().filter(|s| s.1 - s.0 >= r.min_contact_s - 1e-6).collect()
    });
    (steps, pieces, slow)
}

/// The summary's stride count, footfall phases and duty factors against [`offline_steps`];
/// returns the offline footfall phases.
fn assert_summary_matches_offline(summary: &quadcpg::sim::Summary, steps: &[Vec<(f64, f64)>; 4]) -> [f64; 4] {
    let [w0, w1] = summary.metrics.analysis_window_s;
    let lf: Vec<f64> = steps[0].iter().map(|s| s.0).filter(|&t| t >= w0 && t <= w1).collect();
    assert_eq!(summary.metrics.strides, lf.len() - 1);
    let mut phases = [0.0; 4];
    for leg in 1..4 {
        let (mut x, mut y) = (0.0, 0.0);
        for w in lf.windows(2) {
            if let Some(s) = steps[leg].iter().find(|s| s.0 >= w[0] && s.0 < w[1]) {
                let f = (s.0 - w[0]) / (w[1] - w[0]);
                x += (TAU * f).cos();
                y += (TAU * f).sin();
            }
        }
        phases[leg] = (y.atan2(x) / TAU).rem_euclid(1.0);
        let got = summary.metrics.footfall_phase[leg];
        let d = (phases[leg] - got + 0.5).rem_euclid(1.0) - 0.5;
        assert!(d.abs() < 1e-6, "leg {leg}: summary {got}, offline {}", phases[leg]);
    }
    for leg in 0..4 {
        let stance: f64 = steps[leg].iter().map(|s| (s.1.min(w1) - s.0.max(w0)).max(0.0)).sum();
        let duty = stance / (w1 - w0);
        assert!((duty - summary.metrics.duty_factor[leg]).abs() < 0.01, "leg {leg}: duty {duty} vs {}", summary.metrics.duty_factor[leg]);
    }
    phases
}

/// The summary's footfall phases, stride count and duty factors against the contact rule of docs/gaits.md
/// applied here, offline, to the foot forces of a 500 Hz MCAP recording (every control tick) of
/// a pace: the gait whose landings chatter most (hundreds of contact pieces for a hundred steps).
#[test]
fn summary_footfalls_match_the_rule_applied_to_a_500_hz_recording() {
    let (summary, robot, frames) = run_500hz("pace", quadcpg::RunSpec::for_gait(quadcpg::Gait::Pace, 12.0));
    let (steps, pieces, _) = offline_steps(&frames, &robot);
    let total: usize = steps.iter().map(Vec::len).sum();
    assert!(pieces > 2 * total, "the recording chatters ({pieces} pieces for {total} steps), or this test tests nothing");
    assert_summary_matches_offline(&summary, &steps);
    // And the pace is a pace.
    assert!(summary.footfall_error_cycles.iter().all(|e| e.abs() < 0.03), "{:?}", summary.footfall_error_cycles);
}

/// Soft feet load slowly: the built-in model with the Go1's foot contacts (solimp 0.015 1 0.031,
/// priority 1, condim 6) and a slower contact (solref 0.03 1: the Go1's own landings, a
/// third-party model not kept here, load as slowly), walking. Its landings rest on the ground
/// below the on threshold for tens of milliseconds (with the built-in walk row's gains); the summary's footfalls match the rule with that dating, applied
/// offline to a 500 Hz recording, and the walk's footfalls are the table's.
#[test]
fn soft_feet_touchdowns_are_dated_from_first_load_as_offline() {
    let xml = quadcpg::robot::model::BUILTIN_MODEL.replace(r#"class="foot" type="sphere""#, r#"class="foot" solimp="0.015 1 0.031" solref="0.03 1" priority="1" condim="6" type="sphere""#);
    assert_eq!(xml.matches("solimp").count(), 4, "the test's edit did not apply");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("analysis-500hz");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("soft.xml");
    std::fs::write(&model, xml).unwrap();
    let mut spec = quadcpg::RunSpec::for_gait(quadcpg::Gait::Walk, 20.0);
    spec.model = Some(model);
    // The built-in walk row's own gains and no feed-forward (a config's, so without another
    // model's stiffness margin: at × 3, or with the weight fed forward, the legs land faster and
    // few landings load slowly).
    let row = quadcpg::Gait::Walk.preset();
    (spec.overrides.gait.kp, spec.overrides.gait.kd) = (Some(row.kp), Some(row.kd));
    spec.overrides.gait.weight_feedforward = Some(row.weight_feedforward);
    // Nor the balance's stance forces (they push a landing foot down as the feed-forward does).
    spec.overrides.gait.balance = Some(0.0);
    let (summary, robot, frames) = run_500hz("soft-walk", spec);
    let (steps, _, slow) = offline_steps(&frames, &robot);
    let total: usize = steps.iter().map(Vec::len).sum();
    assert!(slow * 5 > total, "only {slow} of {total} landings load slowly: the test tests nothing");
    assert_summary_matches_offline(&summary, &steps);
    assert!(summary.gait_ok, "{:?}", summary.gait_warnings);
}
