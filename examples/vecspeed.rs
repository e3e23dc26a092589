//! The vector environment's scaling in Rust alone (no Python): environment steps per second of
//! `VecEnv(n)` for n = 1, 2, 4, the default trot, zero actions, interleaved repetitions.
//!
//!     cargo run --release --example vecspeed
use quadcpg::sim::env::*;

fn rate(n: usize, steps: usize) -> f64 {
    let spec = quadcpg::RunSpec::for_gait(quadcpg::Gait::Trot, 20.0);
    let mut v = VecEnv::new(&spec, EnvConfig::default(), n).unwrap();
    v.reset(Some(0)).unwrap();
    let a = vec![0.0; n * ACTION_DIM];
    for _ in 0..50 {
        v.step(&a).unwrap();
    }
    let t = std::time::Instant::now();
    for _ in 0..steps / n {
        v.step(&a).unwrap();
    }
    (steps / n * n) as f64 / t.elapsed().as_secs_f64()
}

fn main() {
    let mut rows: Vec<Vec<f64>> = vec![Vec::new(); 3];
    for _ in 0..5 {
        for (i, n) in [1, 2, 4].into_iter().enumerate() {
            rows[i].push(rate(n, 4000));
        }
    }
    for (i, n) in [1, 2, 4].into_iter().enumerate() {
        let mut r = rows[i].clone();
        r.sort_by(f64::total_cmp);
        println!("VecEnv({n}): median {:.0} steps/s (samples {:?})", r[2], rows[i].iter().map(|x| x.round()).collect::<Vec<_>>());
    }
}
