//! quadcpg as a library: a small ω₁ sweep of the trot, built from specifications alone (no
//! command line, no strings to format), then one run at the fastest steady ω₁.
//!
//! `cargo run --release --example library`

use quadcpg::experiment::{sweep, SweepSpec};
use quadcpg::spec::Grid;
use quadcpg::{prepare, RunSpec};
use std::sync::atomic::AtomicBool;

fn main() -> quadcpg::Result<()> {
    let stop = AtomicBool::new(false);
    // Five trials of 6 s each, ω₁ = 14, 16, …, 22 rad/s, on every core.
    let spec = SweepSpec::new("trot", Grid { start: 14.0, stop: 22.0, step: 2.0 }, 6.0)?;
    let report = sweep(&spec, &stop, &())?;
    println!("{:>9} {:>9} {:>7}  steady", "ω₁ rad/s", "speed m/s", "CoT");
    for r in &report.rows {
        let cot = r.cost_of_transport.map_or("-".into(), |c| format!("{c:.3}"));
        println!("{:>9.1} {:>9.3} {:>7}  {}", r.omega1, r.mean_forward_speed_mps.unwrap_or(f64::NAN), cot, r.steady());
    }
    // The fastest steady trial, run again on its own with a longer duration.
    let best = report.rows.iter().filter(|r| r.steady()).max_by(|a, b| a.mean_forward_speed_mps.partial_cmp(&b.mean_forward_speed_mps).unwrap());
    let Some(best) = best else {
        return Err(quadcpg::Error::runtime("no steady trial in the sweep"));
    };
    let run = prepare(&RunSpec::for_gait(quadcpg::Gait::Trot, 10.0).with_omega1(best.omega1))?;
    let (summary, _) = run.simulate(&mut (), &stop)?;
    println!(
        "trot at ω₁ = {} rad/s for 10 s: {:.3} m/s, footfalls {:?}, fell: {}",
        best.omega1, summary.metrics.mean_forward_speed_mps, summary.metrics.footfall_phase, summary.metrics.fell
    );
    Ok(())
}
