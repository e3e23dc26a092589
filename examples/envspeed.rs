use quadcpg::sim::env::*;
fn main() {
    let spec = quadcpg::RunSpec::for_gait(quadcpg::Gait::Trot, 20.0);
    let mut env = Env::new(&spec, EnvConfig::default()).unwrap();
    let mut rng = quadcpg::cpg::SplitMix64::new(1);
    let acts: Vec<[f64; 8]> = (0..6000).map(|_| std::array::from_fn(|_| 2.0 * rng.next_f64() - 1.0)).collect();
    env.reset(Some(0)).unwrap();
    let t = std::time::Instant::now();
    for k in 0..6000 {
        let (_, s) = env.step(&acts[k]).unwrap();
        if s.terminated || s.truncated { env.reset(None).unwrap(); }
    }
    println!("random: {:.0} steps/s", 6000.0 / t.elapsed().as_secs_f64());
}
