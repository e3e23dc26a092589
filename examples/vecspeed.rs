//! The vector environment's scaling in Rust alone (no Python): environment steps per second of
//! `VecEnv(n)` for n = 1, 2, 4, the default trot, under zero actions and under uniform random
//! actions in [-1, 1], interleaved repetitions; then the bound that lock-step puts on two copies.
//!
//!     cargo run --release --example vecspeed
//!
//! A synchronous vector's step ends when its slowest copy's step ends. Stepping the two copies
//! one after the other on one thread, with the same actions, gives each step's two costs c0, c1
//! free of any thread hand-over; two copies on two cores can then step at most
//! 2 / mean(max(c0, c1)) per second, against 1 / mean(c) for one copy.
use quadcpg::sim::env::*;
use std::time::Instant;

/// Uniform actions in [-1, 1] from a fixed LCG: the same sequence on every side.
fn actions(n: usize, steps: usize, random: bool) -> Vec<Vec<f64>> {
    let mut s: u64 = 12345;
    (0..steps)
        .map(|_| {
            (0..n * ACTION_DIM)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    if random { (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0 } else { 0.0 }
                })
                .collect()
        })
        .collect()
}

fn spec() -> quadcpg::RunSpec {
    quadcpg::RunSpec::for_gait(quadcpg::Gait::Trot, 20.0)
}

fn rate(n: usize, steps: usize, random: bool) -> f64 {
    let mut v = VecEnv::new(&spec(), EnvConfig::default(), n).unwrap();
    v.reset(Some(0)).unwrap();
    let acts = actions(n, 50 + steps / n, random);
    for a in &acts[..50] {
        v.step(a).unwrap();
    }
    let t = Instant::now();
    for a in &acts[50..] {
        v.step(a).unwrap();
    }
    (steps / n * n) as f64 / t.elapsed().as_secs_f64()
}

/// Mean per-step cost of one copy and mean of the slower of two, µs (one thread, in turn).
fn lockstep(steps: usize) -> (f64, f64) {
    let mut e0 = Env::new(&spec(), EnvConfig::default()).unwrap();
    let mut e1 = Env::with_prepared(e0.prepared().clone(), EnvConfig::default()).unwrap();
    e0.reset(Some(0)).unwrap();
    e1.reset(Some(1)).unwrap();
    let acts = actions(2, steps, true);
    let (mut sum, mut sum_max) = (0.0, 0.0);
    for a in &acts {
        let mut c = [0.0; 2];
        for (k, e) in [&mut e0, &mut e1].into_iter().enumerate() {
            let row: [f64; ACTION_DIM] = a[k * ACTION_DIM..(k + 1) * ACTION_DIM].try_into().unwrap();
            let t = Instant::now();
            let (_, st) = e.step(&row).unwrap();
            if st.terminated || st.truncated {
                e.reset(None).unwrap();
            }
            c[k] = t.elapsed().as_secs_f64() * 1e6;
        }
        sum += c[0] + c[1];
        sum_max += c[0].max(c[1]);
    }
    (sum / (2 * steps) as f64, sum_max / steps as f64)
}

fn median(mut r: Vec<f64>) -> f64 {
    r.sort_by(f64::total_cmp);
    r[r.len() / 2]
}

fn main() {
    for random in [false, true] {
        let mut rows: Vec<Vec<f64>> = vec![Vec::new(); 3];
        for _ in 0..5 {
            for (i, n) in [1, 2, 4].into_iter().enumerate() {
                rows[i].push(rate(n, 4000, random));
            }
        }
        let what = if random { "random actions" } else { "zero actions" };
        let one = median(rows[0].clone());
        for (i, n) in [1, 2, 4].into_iter().enumerate() {
            let m = median(rows[i].clone());
            println!("{what}: VecEnv({n}): median {m:.0} steps/s, {:.2} x VecEnv(1) (samples {:?})", m / one, rows[i].iter().map(|x| x.round()).collect::<Vec<_>>());
        }
    }
    let (mean, mean_max) = lockstep(6000);
    println!(
        "random actions, lock-step bound: one copy's step {mean:.1} us, the slower of two {mean_max:.1} us: two copies at most {:.2} x one",
        2.0 * mean / mean_max
    );
}
