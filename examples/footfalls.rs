//! Print each leg's touchdown times of a run (a debugging aid for gait tuning):
//! `cargo run --release --example footfalls -- GAIT DURATION [CONFIG.toml]`.

use quadcpg::{prepare, RunSpec};
use quadcpg::sim::Sim;
use std::sync::atomic::AtomicBool;

fn main() -> quadcpg::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let gait = args.get(1).map_or("trot", String::as_str);
    let duration: f64 = args.get(2).and_then(|d| d.parse().ok()).unwrap_or(10.0);
    let mut run = RunSpec::for_gait(gait.parse()?, duration);
    run.config = args.get(3).map(Into::into);
    let p = prepare(&run)?;
    let mut sim = Sim::new(&p.model, p.robot.clone(), p.plan.clone())?;
    let (s, _) = sim.run(&mut (), &p.meta, &AtomicBool::new(false))?;
    let period = 1.0 / s.locked_frequency_hz;
    for leg in 0..4 {
        let t: Vec<String> = sim.analyzer.touchdowns(leg).iter().filter(|&&t| t > duration - 6.0 * period).map(|t| format!("{t:.3}")).collect();
        println!("{}: {}", quadcpg::robot::LEGS[leg], t.join(" "));
    }
    println!("footfall {:?} duty {:?}", s.metrics.footfall_phase, s.metrics.duty_factor);
    Ok(())
}
