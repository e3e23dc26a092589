//! The learning environment (the Rust side of `quadcpg.CpgEnv`): the zero action is
//! the designed network (a plain run's trajectory, bit for bit), the frequency and amplitude
//! actions do what their closed forms say, the reward is its documented formula, seeds make
//! episodes repeat, and the vectorised copies are the single environment's.

use quadcpg::sim::env::{Env, EnvConfig, VecEnv, ACTION_DIM, OBS_DIM, OBS_NAMES};
use quadcpg::sim::Sim;
use quadcpg::RunSpec;

fn spec(gait: &str, duration: f64) -> RunSpec {
    RunSpec::for_gait(gait.parse().unwrap(), duration)
}

/// Unwrapped phase of leg `l` from a sequence of observations (cos, sin entries).
fn unwrap_phase(obs: &[[f64; OBS_DIM]], l: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(obs.len());
    let mut prev: Option<f64> = None;
    let mut acc = 0.0;
    for o in obs {
        let p = o[42 + 2 * l].atan2(o[41 + 2 * l]);
        if let Some(q) = prev {
            let mut d = p - q;
            while d > std::f64::consts::PI {
                d -= std::f64::consts::TAU;
            }
            while d < -std::f64::consts::PI {
                d += std::f64::consts::TAU;
            }
            acc += d;
        }
        prev = Some(p);
        out.push(acc);
    }
    out
}

/// The zero action leaves the designed network alone: after 2 s the base and every joint are
/// where a plain simulation of the same plan and seed puts them, bit for bit (the environment
/// only adds a zero term to the oscillators' equations).
#[test]
fn the_zero_action_is_a_plain_run() {
    for gait in ["trot", "walk"] {
        let mut env = Env::new(&spec(gait, 5.0), EnvConfig::default()).unwrap();
        env.reset(Some(7)).unwrap();
        let (ticks, _) = env.control_period();
        for _ in 0..100 {
            let (_, s) = env.step(&[0.0; ACTION_DIM]).unwrap();
            assert!(!s.terminated, "{gait} fell under the zero action");
        }
        let p = env.prepared();
        let mut plan = p.plan.clone();
        plan.seed = 7;
        let mut sim = Sim::new(&p.model, p.robot.clone(), plan).unwrap();
        for _ in 0..100 * ticks {
            sim.tick().unwrap();
        }
        let a = env.sim().unwrap();
        assert_eq!(a.data.qpos(), sim.data.qpos(), "{gait}");
        assert_eq!(a.data.qvel(), sim.data.qvel(), "{gait}");
    }
}

/// Frequency: moving all four oscillators' natural frequencies by the same δ moves the locked
/// rhythm by exactly δ (the coupling only sees phase differences), so with the action +f on
/// every leg the oscillators turn at Ω (1 + frequency_range · f). Measured from the phases in the
/// observations over 4 s.
#[test]
fn the_frequency_action_shifts_the_rhythm_by_its_closed_form() {
    let cfg = EnvConfig::default();
    for f in [-0.5, 0.5] {
        let mut env = Env::new(&spec("trot", 10.0), cfg.clone()).unwrap();
        env.reset(Some(1)).unwrap();
        let omega = env.prepared().plan.preset.rhythm;
        let (_, dt) = env.control_period();
        let action = [0.0, 0.0, 0.0, 0.0, f, f, f, f];
        let mut obs = Vec::new();
        for _ in 0..300 {
            let (o, s) = env.step(&action).unwrap();
            assert!(!s.terminated);
            obs.push(o);
        }
        let tail = &obs[100..];
        for l in 0..4 {
            let ph = unwrap_phase(tail, l);
            let rate = (ph[ph.len() - 1] - ph[0]) / ((ph.len() - 1) as f64 * dt);
            let want = omega * (1.0 + cfg.frequency_range * f);
            // Load feedback (the trot's) pulls each phase within a stride, not on average: 3 %.
            assert!((rate - want).abs() < 0.03 * want, "f {f}, leg {l}: {rate} rad/s, want {want}");
        }
    }
}

/// Amplitude: with one s on every leg, oscillator i's growth rate μ + r₀ᵢ²(s² − 1) makes the
/// designed locked state scaled by s a locked state again (the coupling term is invariant under
/// a common scaling, b = 0), so every amplitude settles at s × its designed value, also on the
/// walk, whose four designed amplitudes differ. Checked from the observations after 3 s, load
/// feedback off (it only rotates the oscillators, but moves the phase differences a little).
#[test]
fn the_amplitude_action_sets_the_oscillator_amplitude_by_its_closed_form() {
    let cfg = EnvConfig::default();
    for gait in ["walk", "trot"] {
        let mut s = spec(gait, 10.0);
        s.overrides.feedback.load_gain = Some(0.0);
        for a in [-0.6, 0.6] {
            let mut env = Env::new(&s, cfg.clone()).unwrap();
            env.reset(Some(3)).unwrap();
            let r0 = env.prepared().plan.design.amplitudes;
            assert!(r0.iter().any(|&r| (r - r0[0]).abs() > 0.1 * r0[0]) || gait == "trot", "{gait}: {r0:?}");
            let action = [a, a, a, a, 0.0, 0.0, 0.0, 0.0];
            let mut last = [0.0; OBS_DIM];
            for _ in 0..150 {
                let (o, st) = env.step(&action).unwrap();
                assert!(!st.terminated, "{gait} fell at amplitude {a}");
                last = o;
            }
            let want = 1.0 + cfg.amplitude_range * a;
            for l in 0..4 {
                assert!((last[37 + l] - want).abs() < 0.01 * want, "{gait}, a {a}, leg {l}: amplitude {} × designed, want {want}", last[37 + l]);
            }
        }
    }
}

/// The leg's stroke follows the amplitude: longer strides go faster, shorter ones slower.
#[test]
fn a_larger_amplitude_walks_faster() {
    let speed = |a: f64| {
        let mut env = Env::new(&spec("trot", 10.0), EnvConfig::default()).unwrap();
        env.reset(Some(1)).unwrap();
        let mut v = Vec::new();
        for _ in 0..300 {
            let (_, s) = env.step(&[a, a, a, a, 0.0, 0.0, 0.0, 0.0]).unwrap();
            assert!(!s.terminated, "amplitude {a}: fell");
            v.push(s.info.forward_speed_mps);
        }
        v[100..].iter().sum::<f64>() / 200.0
    };
    let (lo, mid, hi) = (speed(-0.4), speed(0.0), speed(0.4));
    assert!(lo < 0.85 * mid && hi > 1.15 * mid, "speeds {lo} {mid} {hi}");
}

/// The reward is its documented formula of the step's measured speed and power; the power is
/// the mean over the step's ticks of Σ|τ·q̇|, recomputed here from the Sim's torques and rates.
#[test]
fn the_reward_is_the_documented_formula() {
    let cfg = EnvConfig { target_speed_mps: 0.4, ..EnvConfig::default() };
    let mut env = Env::new(&spec("trot", 5.0), cfg.clone()).unwrap();
    env.reset(Some(2)).unwrap();
    let mut rng = quadcpg::cpg::SplitMix64::new(9);
    for k in 0..60 {
        let a: [f64; ACTION_DIM] = std::array::from_fn(|_| 0.6 * (2.0 * rng.next_f64() - 1.0));
        let (_, s) = env.step(&a).unwrap();
        let sim = env.sim().unwrap();
        let m = sim.robot.mass * 9.81;
        let cot = s.info.power_w / (m * 0.4);
        assert_eq!(s.info.cost_of_transport, cot);
        let e = (s.info.forward_speed_mps - 0.4) / cfg.speed_tolerance_mps;
        assert!((s.reward - ((-e * e).exp() - cfg.energy_weight * cot)).abs() < 1e-12, "step {k}");
        // The last tick's power, recomputed from the torques applied and MuJoCo's joint rates.
        let last: f64 = (0..12).map(|i| (sim.tau[i] * sim.data.qvel()[sim.robot.dof_adr[i]]).abs()).sum();
        assert!(s.info.power_w > 0.0, "step {k}");
        assert_eq!(sim.analyzer.last_sample().unwrap().power, last, "the analyzer's power is Σ|τ·q̇| of the model's own torques and rates");
    }
}

/// The same seed and actions give the same episode; another seed another one. A reset without a
/// seed continues the sequence the last seed started, so it is reproducible too.
#[test]
fn seeds_make_episodes_repeat() {
    let episode = |seed: Option<u64>, pre: bool| {
        let mut env = Env::new(&spec("walk", 5.0), EnvConfig::default()).unwrap();
        if pre {
            env.reset(Some(11)).unwrap();
        }
        let mut out = vec![env.reset(seed).unwrap()];
        let mut rng = quadcpg::cpg::SplitMix64::new(5);
        for _ in 0..50 {
            let a: [f64; ACTION_DIM] = std::array::from_fn(|_| 2.0 * rng.next_f64() - 1.0);
            out.push(env.step(&a).unwrap().0);
        }
        out
    };
    assert_eq!(episode(Some(4), false), episode(Some(4), false));
    assert_ne!(episode(Some(4), false), episode(Some(5), false));
    assert_eq!(episode(None, true), episode(None, true));
}

/// Episodes end: truncated at the run's duration, terminated on a fall, and a step after the end
/// is an error until the next reset.
#[test]
fn episodes_truncate_terminate_and_need_a_reset() {
    let mut env = Env::new(&spec("trot", 1.0), EnvConfig::default()).unwrap();
    assert!(env.step(&[0.0; ACTION_DIM]).is_err(), "a step before the first reset");
    env.reset(Some(1)).unwrap();
    assert_eq!(env.max_steps(), 50);
    let mut n = 0;
    loop {
        let (_, s) = env.step(&[0.0; ACTION_DIM]).unwrap();
        n += 1;
        if s.truncated || s.terminated {
            assert!(s.truncated && !s.terminated && n == 50, "step {n}: {s:?}");
            break;
        }
    }
    let e = env.step(&[0.0; ACTION_DIM]).unwrap_err();
    assert!(e.to_string().contains("reset"), "{e}");
    // A fall terminates: the pace under pushes of 2 m/s every 2 s (it survives none, see the
    // robustness table of docs/world.md).
    let mut sp = spec("pace", 20.0);
    sp.push = Some("2:2".parse().unwrap());
    let mut env = Env::new(&sp, EnvConfig::default()).unwrap();
    env.reset(Some(1)).unwrap();
    let mut ended = None;
    for k in 0..1000 {
        let (_, s) = env.step(&[0.0; ACTION_DIM]).unwrap();
        if s.terminated || s.truncated {
            ended = Some((k, s));
            break;
        }
    }
    let (k, s) = ended.unwrap();
    assert!(s.terminated && s.info.fell && !s.truncated, "step {k}: {s:?}");
}

/// The vectorised copies are the single environment's: copy i with seed + i, stepped with its own
/// row of actions, gives that environment's observations and rewards bit for bit, also across an
/// autoreset (the step after an episode's end returns the next episode's first observation).
#[test]
fn the_vector_env_is_n_single_envs() {
    let s = spec("trot", 0.5);
    let n = 3;
    let mut v = VecEnv::new(&s, EnvConfig::default(), n).unwrap();
    let obs0 = v.reset(Some(20)).unwrap();
    let mut singles: Vec<Env> = (0..n).map(|_| Env::new(&s, EnvConfig::default()).unwrap()).collect();
    for (i, e) in singles.iter_mut().enumerate() {
        assert_eq!(&obs0[i * OBS_DIM..(i + 1) * OBS_DIM], &e.reset(Some(20 + i as u64)).unwrap()[..]);
    }
    let mut rng = quadcpg::cpg::SplitMix64::new(3);
    let mut resets = 0;
    for _ in 0..40 {
        let actions: Vec<f64> = (0..n * ACTION_DIM).map(|_| 2.0 * rng.next_f64() - 1.0).collect();
        let out = v.step(&actions).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            let (o, r) = if e.done() {
                resets += 1;
                (e.reset(None).unwrap(), 0.0)
            } else {
                let a: [f64; ACTION_DIM] = actions[i * ACTION_DIM..(i + 1) * ACTION_DIM].try_into().unwrap();
                let (o, st) = e.step(&a).unwrap();
                assert_eq!((st.terminated, st.truncated), (out.terminated[i], out.truncated[i]));
                (o, st.reward)
            };
            assert_eq!(&out.obs[i * OBS_DIM..(i + 1) * OBS_DIM], &o[..]);
            assert_eq!(out.reward[i], r);
        }
    }
    assert!(resets >= n, "every copy went through an autoreset ({resets})");
    assert!(v.step(&[0.0; 5]).unwrap_err().to_string().contains("actions"));
}

/// Bad settings are one-line input errors naming the setting; the observation's names match its
/// size.
#[test]
fn bad_settings_are_named() {
    assert_eq!(OBS_NAMES.len(), OBS_DIM);
    for (cfg, name) in [
        (EnvConfig { control_dt: 0.0, ..EnvConfig::default() }, "control_dt"),
        (EnvConfig { amplitude_range: 1.5, ..EnvConfig::default() }, "amplitude_range"),
        (EnvConfig { energy_weight: -1.0, ..EnvConfig::default() }, "energy_weight"),
        (EnvConfig { target_speed_mps: f64::NAN, ..EnvConfig::default() }, "target_speed"),
    ] {
        let e = Env::new(&spec("trot", 1.0), cfg).err().unwrap();
        assert!(e.to_string().contains(name) && e.exit_code() == 2, "{e}");
    }
    let mut s = spec("trot", 1.0);
    s.speed = Some(1.0);
    assert!(Env::new(&s, EnvConfig::default()).err().unwrap().to_string().contains("--speed"));
}

/// With `record_dir`, every episode is an MCAP file, finished when the episode ends: two 1 s
/// episodes give two complete files (the `mcap` reader finds the summary section), each with one
/// `/cpg` message per 20 ms frame from t = 0 to 1 s (51), whose oscillator states are the
/// environment's own at the matching steps; recording changes nothing in the episode; a recording in progress is finished when the
/// environment is dropped, and the copies of a vector env record into folders of their own.
#[test]
fn episodes_are_recorded_as_mcap_files() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = EnvConfig { record_dir: Some(dir.path().join("eps")), ..EnvConfig::default() };
    let mut env = Env::new(&spec("trot", 1.0), cfg.clone()).unwrap();
    let mut amps_at_end = Vec::new();
    for ep in 0..2u64 {
        env.reset(Some(ep)).unwrap();
        assert!(env.recording().is_some());
        let mut last;
        loop {
            let (o, s) = env.step(&[0.2, -0.2, 0.1, 0.0, 0.0, 0.1, 0.0, -0.1]).unwrap();
            last = o;
            if s.truncated || s.terminated {
                break;
            }
        }
        assert!(env.recording().is_none(), "finished at the episode's end");
        amps_at_end.push(last);
    }
    assert_eq!(env.recordings().len(), 2);
    // Recording changes nothing: the same episodes unrecorded end in the same observations.
    let mut plain = Env::new(&spec("trot", 1.0), EnvConfig::default()).unwrap();
    for ep in 0..2u64 {
        plain.reset(Some(ep)).unwrap();
        let mut last;
        loop {
            let (o, s) = plain.step(&[0.2, -0.2, 0.1, 0.0, 0.0, 0.1, 0.0, -0.1]).unwrap();
            last = o;
            if s.truncated || s.terminated {
                break;
            }
        }
        assert_eq!(last, amps_at_end[ep as usize], "episode {ep}");
    }
    for (k, path) in env.recordings().iter().enumerate() {
        assert!(path.file_name().unwrap().to_string_lossy().starts_with(&format!("episode-{:05}-seed-{k}", k + 1)), "{path:?}");
        let buf = std::fs::read(path).unwrap();
        assert!(mcap::Summary::read(&buf).unwrap().is_some(), "{path:?} has no summary: not finished");
        let cpg: Vec<serde_json::Value> = mcap::MessageStream::new(&buf)
            .unwrap()
            .map(Result::unwrap)
            .filter(|m| m.channel.topic == "/cpg")
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .collect();
        assert_eq!(cpg.len(), 51, "{path:?}");
        let t_last = cpg.last().unwrap()["t"].as_f64().unwrap();
        assert!((t_last - 1.0).abs() < 1e-6, "{t_last}");
        // The last frame's oscillator state is the one the last observation reports.
        let osc = &cpg.last().unwrap()["osc"];
        let r0 = env.prepared().plan.design.amplitudes;
        for l in 0..4 {
            let z = (osc[l][0].as_f64().unwrap(), osc[l][1].as_f64().unwrap());
            let amp = z.0.hypot(z.1) / r0[l];
            assert!((amp - amps_at_end[k][37 + l]).abs() < 1e-9, "episode {k}, leg {l}");
        }
    }
    // Dropped mid-episode: the file is still finished.
    env.reset(Some(9)).unwrap();
    env.step(&[0.0; ACTION_DIM]).unwrap();
    let open = env.recording().unwrap().to_path_buf();
    drop(env);
    assert!(mcap::Summary::read(&std::fs::read(&open).unwrap()).unwrap().is_some());
    // Vector copies: one folder each.
    let mut v = VecEnv::new(&spec("trot", 0.2), cfg, 2).unwrap();
    v.reset(Some(1)).unwrap();
    for _ in 0..12 {
        v.step(&[0.0; 2 * ACTION_DIM]).unwrap();
    }
    drop(v);
    for i in 0..2 {
        let sub = dir.path().join("eps").join(format!("copy-{i:02}"));
        assert!(std::fs::read_dir(&sub).unwrap().count() >= 1, "{sub:?}");
    }
}
