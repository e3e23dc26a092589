//! Where a gait's mechanical work goes: Σ|τ·q̇| over the analysis window of one run, split by
//! joint (abduction, hip, knee) and by the leg's contact (stance, swing), positive and negative,
//! each as its share of the cost of transport (÷ m g d). Read from a 500 Hz recording in memory.
//!
//!     cargo run --release --example energy_split -- GAIT SPEED [CONFIG.toml] [SEED]
use quadcpg::record::MemoryRecorder;
use quadcpg::{prepare, RunSpec};
use std::sync::atomic::AtomicBool;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let gait = args.first().ok_or("usage: energy_split GAIT SPEED [CONFIG] [SEED]")?;
    let mut spec = RunSpec::for_gait(gait.parse()?, 20.0);
    spec.speed = Some(args.get(1).ok_or("SPEED")?.parse()?);
    spec.config = args.get(2).filter(|c| !c.is_empty()).map(Into::into);
    spec.seed = Some(args.get(3).map_or(Ok(101), |s| s.parse())?);
    spec.overrides.record.rate_hz = Some(500.0);
    let p = prepare(&spec)?;
    let mut rec = MemoryRecorder::default();
    let (s, _) = p.simulate(&mut rec, &AtomicBool::new(false))?;
    let [w0, w1] = s.metrics.analysis_window_s;
    let dt = 0.002;
    // [stance/swing][abd/hip/knee][pos/neg]
    let mut w = [[[0.0; 2]; 3]; 2];
    for f in rec.frames.iter().filter(|f| f.t > w0 + 1e-9 && f.t <= w1 + 1e-9) {
        for i in 0..12 {
            let pw = f.tau[i] * f.qd[i] * dt;
            let phase = if f.feet[i / 3].contact { 0 } else { 1 };
            w[phase][i % 3][if pw > 0.0 { 0 } else { 1 }] += pw.abs();
        }
    }
    let base = p.robot.base_body;
    let at = |t: f64| rec.frames.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs())).unwrap().body_pos[base];
    let (a, b) = (at(w0), at(w1));
    let mgd = s.robot.mass_kg * 9.81 * (b[0] - a[0]).hypot(b[1] - a[1]);
    let total: f64 = w.iter().flatten().flatten().sum::<f64>() / mgd;
    println!("{gait} at {} m/s: cost of transport {total:.3} (summary {:.3}), verdict ok {}, {:.3} m/s", args[1], s.metrics.cost_of_transport.unwrap_or(f64::NAN), s.gait_ok, s.metrics.mean_forward_speed_mps);
    for (k, phase) in ["stance", "swing"].iter().enumerate() {
        for (j, joint) in ["abduction", "hip", "knee"].iter().enumerate() {
            println!("  {phase:6} {joint:9} +{:.3} -{:.3}", w[k][j][0] / mgd, w[k][j][1] / mgd);
        }
    }
    Ok(())
}
