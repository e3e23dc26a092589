//! The long run: ten minutes of simulated trot on the built-in model, in-process (about 7 s).
//! Memory over run length is a benchmark, not a test: see `src/RELIABILITY_BENCHMARKS_SECTION.md`.

use quadcpg::{prepare, simulate, RunSpec};
use std::sync::atomic::AtomicBool;

#[test]
fn ten_minute_trot_does_not_fall() {
    let p = prepare(&RunSpec::for_gait(quadcpg::Gait::Trot, 600.0)).unwrap();
    let (s, ending) = simulate(&p, &mut (), &AtomicBool::new(false)).unwrap();
    assert_eq!(ending, quadcpg::sim::Ending::Completed, "{s:?}");
    assert!(!s.metrics.fell, "fell at {:?}", s.metrics.fell_at_s);
    assert!((s.duration_s - 600.0).abs() < 1e-6, "{}", s.duration_s);
    assert_eq!(s.sim_steps, 300_000);
    assert!(s.metrics.mean_forward_speed_mps > 0.3, "{s:?}");
    assert!(s.metrics.mean_body_height_m > 0.15, "{s:?}");
}
