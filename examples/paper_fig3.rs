//! Reproduces the paper's Fig. 3 and numbers (52)–(54): the reduced design for d* = (−π, π/4, −π)
//! with k = (−0.5, 0.5, −0.5), μ = 1, b = 0, ω₁ = 0.5; prints δω (53), ω (54), the eigenvalues of
//! A* (at d*) and A⁺ (at (−π, 3π/4, −π)) of (43), then integrates the full network (10)–(13)
//! from a seeded random start and writes the phase differences against time.
//!
//! `cargo run --release --example paper_fig3 [-- OUT.png|OUT.svg]` (default `paper_fig3.png`).

use quadcpg::experiment::plot::phase_plot as plot;
use quadcpg::cpg::{design, reduced, DesignSpec, Method, Network};
use std::f64::consts::PI;

fn main() {
    if let Err(e) = run() {
        eprintln!("paper_fig3: {e}");
        std::process::exit(e.exit_code());
    }
}

fn run() -> quadcpg::Result<()> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "paper_fig3.png".to_string());
    let mut spec = DesignSpec::paper_example();
    spec.method = Method::Paper;
    let d = design(&spec)?;
    println!("(52) k  = ({}, {}, {})", d.k[0], d.k[1], d.k[2]);
    println!(
        "(53) δω = ({:.6}, {:.6}, {:.6})   [−1/(2√2), 1/√2, −1/(2√2)]",
        d.delta_omega[0], d.delta_omega[1], d.delta_omega[2]
    );
    println!(
        "(54) ω  = ({:.6}, {:.6}, {:.6}, {:.6})   [0.5, 0.5 + 1/(2√2), 0.5 − 1/(2√2), 0.5]",
        d.omega[0], d.omega[1], d.omega[2], d.omega[3]
    );
    for (name, at) in [("A*", [-PI, PI / 4.0, -PI]), ("A+", [-PI, 0.75 * PI, -PI])] {
        let ev = reduced::eigenvalues3(&reduced::jacobian(at, d.k));
        println!("eigenvalues of {name}: {:.4}, {:.4}, {:.4}", ev[0].0, ev[1].0, ev[2].0);
    }
    println!("full-network margin {:.4}, amplitudes {:.4?}, Ω = {:.4}", d.margin, d.amplitudes, d.locked_frequency);
    let mut net = Network::new(&d);
    net.randomize(1);
    let dt = 0.01;
    let mut samples = vec![(0.0, net.phase_diffs())];
    for n in 1..=6000 {
        net.step(dt);
        if n % 5 == 0 {
            samples.push((net.time(), net.phase_diffs()));
        }
    }
    let last = samples.last().map_or([0.0; 3], |s| s.1);
    println!("simulated d at t = 60: ({:.6}, {:.6}, {:.6})", last[0], last[1], last[2]);
    plot(std::path::Path::new(&out), "Fig. 3: phase differences, paper's example", d.target, &samples)?;
    println!("wrote {out}");
    Ok(())
}
