//! Determinism and robustness: two runs of the same inputs through the binary give the same
//! summary (but for the wall-clock fields) and byte-identical MCAP files; random valid configs
//! and random design targets never panic (the library may refuse them with an error).

use super::{quadcpg, scratch};
use proptest::prelude::*;
use quadcpg::{prepare, simulate, RunSpec};
use quadcpg::cpg::{self, DesignSpec, Method};
use quadcpg::record::MemoryRecorder;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::AtomicBool;

fn without_wall_clock(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().unwrap();
    assert!(o.remove("wall_s").is_some() && o.remove("realtime_factor").is_some());
    v
}

#[test]
fn same_inputs_give_the_same_summary_and_the_same_mcap_bytes() {
    for (name, extra) in [("walk", &["--gait", "walk", "--seed", "7"][..]), ("ramp", &["--omega1-ramp", "9:16", "--transition", "trot@12"][..])] {
        let mut files = Vec::new();
        for i in 0..2 {
            let dir = scratch(&format!("det-{name}-{i}"));
            let args = [&["run", "-q", "--duration", "3", "--mcap", "run.mcap", "--summary-json", "s.json"][..], extra].concat();
            let out = quadcpg(&dir, &args);
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let mcap = std::fs::read(dir.join("run.mcap")).unwrap();
            let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("s.json")).unwrap()).unwrap();
            files.push((mcap, summary));
            let _ = std::fs::remove_dir_all(&dir);
        }
        let (b, a) = (files.pop().unwrap(), files.pop().unwrap());
        assert_eq!(without_wall_clock(a.1), without_wall_clock(b.1), "{name}: summaries differ");
        assert!(a.0.len() > 10_000, "{name}: {} bytes", a.0.len());
        if a.0 != b.0 {
            let at = a.0.iter().zip(&b.0).position(|(x, y)| x != y);
            panic!("{name}: MCAP files differ ({} vs {} bytes, first difference at {at:?})", a.0.len(), b.0.len());
        }
    }
}

const GAITS: [&str; 8] = ["walk", "walk-diagonal", "trot", "pace", "bound", "gallop-transverse", "gallop-rotary", "pronk"];

#[derive(Debug, Clone)]
struct RandomRun {
    gait: usize,
    duty_factor: f64,
    step_length: f64,
    step_height: f64,
    body_height: f64,
    kp: f64,
    kd: f64,
    heading_gain: f64,
    sway: f64,
    timestep: f64,
    substeps: u32,
    duration: f64,
    seed: u64,
    rate_hz: f64,
    omega1: Option<f64>,
    speed: Option<f64>,
}

fn random_run() -> impl Strategy<Value = RandomRun> {
    (
        (0..GAITS.len(), 0.3..0.85f64, 0.0..0.3f64, 0.0..0.12f64, 0.15..0.32f64, 10.0..500.0f64, 0.0..8.0f64, 0.0..3.0f64),
        (0.0..0.09f64, 0.0005..0.005f64, 1..=5u32, 0.1..1.0f64, any::<u64>(), 1.0..200.0f64, prop::option::of(2.0..40.0f64), prop::option::of(0.1..2.0f64)),
    )
        .prop_map(|((gait, duty_factor, step_length, step_height, body_height, kp, kd, heading_gain), (sway, timestep, substeps, duration, seed, rate_hz, omega1, speed))| RandomRun {
            gait,
            duty_factor,
            step_length,
            step_height,
            body_height,
            kp,
            kd,
            heading_gain,
            sway,
            timestep,
            substeps,
            duration,
            seed,
            rate_hz,
            omega1,
            speed,
        })
}

fn config_text(r: &RandomRun) -> String {
    format!(
        "[sim]\ntimestep = {:?}\nsubsteps = {}\nseed = {}\n[gait]\nduty_factor = {:?}\nstep_length = {:?}\nstep_height = {:?}\nbody_height = {:?}\nkp = {:?}\nkd = {:?}\nheading_gain = {:?}\nsway = {:?}\n[record]\nrate_hz = {:?}\n",
        r.timestep, r.substeps, r.seed, r.duty_factor, r.step_length, r.step_height, r.body_height, r.kp, r.kd, r.heading_gain, r.sway, r.rate_hz
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random valid configs, run in-process with a recorder: an `Ok` summary or a one-line
    /// error (e.g. physics diverged), never a panic.
    #[test]
    fn random_valid_configs_never_panic(r in random_run()) {
        let dir = scratch("prop-run");
        let cfg = dir.join(format!("c{}.toml", r.seed));
        std::fs::write(&cfg, config_text(&r)).unwrap();
        let mut args = RunSpec::for_gait(GAITS[r.gait].parse().unwrap(), r.duration);
        args.config = Some(cfg.clone());
        args.omega1 = r.omega1;
        args.speed = r.speed;
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let p = prepare(&args)?;
            let mut rec = MemoryRecorder::default();
            let (s, _) = simulate(&p, &mut rec, &AtomicBool::new(false))?;
            Ok::<_, quadcpg::Error>((s, rec.finished, rec.frames.len()))
        }));
        let _ = std::fs::remove_dir_all(&dir);
        let outcome = match outcome {
            Ok(o) => o,
            Err(_) => return Err(TestCaseError::fail(format!("panicked on {}", config_text(&r)))),
        };
        match outcome {
            Ok((s, finished, frames)) => {
                prop_assert_eq!(finished, 1);
                prop_assert!(frames >= 1);
                prop_assert!(s.duration_s <= r.duration + r.timestep * r.substeps as f64 + 1e-9, "{} s", s.duration_s);
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(!msg.contains('\n') && !msg.is_empty(), "{}", msg);
            }
        }
    }

    /// Random design targets, gains, μ, b, kmax, ω₁ or Ω and method: a design or an input error,
    /// never a panic; a design that comes back is usable (finite, Ω > 0).
    #[test]
    fn random_design_targets_never_panic(
        target in prop::array::uniform3(-std::f64::consts::PI..std::f64::consts::PI),
        mu in 0.2..30.0f64,
        kmax in 0.2..50.0f64,
        b in -2.0..2.0f64,
        omega1 in 0.1..50.0f64,
        rhythm in prop::option::of(0.1..50.0f64),
        k in prop::option::of(prop::array::uniform3(-5.0..5.0f64)),
        paper in any::<bool>(),
    ) {
        let mut spec = DesignSpec::from_target(target);
        spec.target = target;
        spec.mu = mu;
        spec.kmax = kmax;
        spec.b = b;
        spec.omega1 = omega1;
        spec.rhythm = rhythm;
        spec.k = k;
        spec.method = if paper { Method::Paper } else { Method::Exact };
        let outcome = catch_unwind(AssertUnwindSafe(|| cpg::design(&spec)));
        prop_assert!(outcome.is_ok(), "design panicked on {:?}", spec);
        match outcome.unwrap() {
            Ok(d) => {
                prop_assert!(d.locked_frequency.is_finite() && d.locked_frequency > 0.0, "{:?}", d);
                prop_assert!(d.amplitudes.iter().chain(&d.omega).chain(&d.k).all(|x| x.is_finite()), "{:?}", d);
            }
            Err(e) => {
                prop_assert_eq!(e.exit_code(), 2, "{}", e);
                prop_assert!(!e.to_string().contains('\n'));
            }
        }
    }
}
