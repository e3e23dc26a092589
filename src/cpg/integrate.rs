//! The network of a design integrated alone (`quadcpg cpg`): from a seeded random initial state
//! (uniform in the disc |z| ≤ radius) by RK4, sampled every few steps, with when the phase
//! differences (23)–(25) locked to the target and the rhythm measured at the end.

use std::f64::consts::TAU;

use super::network::{phase_error, wrap, Network};
use super::{Design, SplitMix64};
use crate::error::{positive, Error, Result};

/// How to integrate. Start from [`Integration::defaults`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integration {
    /// Integration time, s.
    pub duration: f64,
    /// RK4 step, s.
    pub dt: f64,
    /// Seed of the random initial state.
    pub seed: u64,
    /// Radius of the disc the initial state is drawn from.
    pub radius: f64,
    /// Keep every N-th step.
    pub every: usize,
}

impl Integration {
    /// The defaults for `d`: 20 e-folding times of its margin (between 5 and 200 strides; 50
    /// strides without a margin), a step of min(1 ms, 0.05 / the fastest rate), seed 1, radius 2,
    /// every 10th step.
    pub fn defaults(d: &Design) -> Self {
        let stride = TAU / d.locked_frequency;
        let duration = if d.margin > 0.0 { (20.0 / d.margin).clamp(5.0 * stride, 200.0 * stride) } else { 50.0 * stride };
        let rate = d.omega.iter().chain(d.k.iter()).fold(d.mu, |m, x| m.max(x.abs()));
        Integration { duration, dt: (0.05 / rate).min(1e-3), seed: 1, radius: 2.0, every: 10 }
    }
}

/// One kept sample: time (s), phases φ1..φ4, phase differences d12, d23, d34 (rad), amplitudes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub phi: [f64; 4],
    pub d: [f64; 3],
    pub r: [f64; 4],
}

/// What an integration found.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The start and every `every`-th step, the last step included.
    pub samples: Vec<Sample>,
    pub steps: usize,
    pub dt: f64,
    pub final_diffs: [f64; 3],
    /// Largest |final − target| on the circle, rad.
    pub final_error: f64,
    /// Time after which the error stayed below 0.05 rad / 1e-3 rad (None: never).
    pub lock_005: Option<f64>,
    pub lock_1e3: Option<f64>,
    /// Measured rhythm over the last 10 % (rad/s).
    pub rhythm: f64,
}

impl Integration {
    /// Check every field; the number of steps. Errors name the field: a non-positive duration,
    /// step or radius, `every` 0, a step count outside 1..=2e8.
    pub fn check(&self) -> Result<usize> {
        let (duration, dt) = (positive("--duration", self.duration)?, positive("--dt", self.dt)?);
        positive("--radius", self.radius)?;
        if self.every == 0 {
            return Err(Error::input("--every must be at least 1"));
        }
        let steps = (duration / dt).round();
        if !(1.0..=2e8).contains(&steps) {
            return Err(Error::input(format!("--duration / --dt gives {steps} steps; need between 1 and 2e8")));
        }
        Ok(steps as usize)
    }
}

/// Integrate `design`'s network as `how` says ([`Integration::check`]'s errors, or divergence).
pub fn integrate(design: &Design, how: &Integration) -> Result<Trajectory> {
    let steps = how.check()?;
    let dt = how.dt;
    let mut net = Network::new(design);
    let mut rng = SplitMix64::new(how.seed);
    net.randomize_with(&mut rng, how.radius);
    let record = |net: &Network| Sample { t: net.time(), phi: net.phases(), d: net.phase_diffs(), r: net.amplitudes() };
    let mut samples = vec![record(&net)];
    let (mut last_out_005, mut last_out_1e3) = (Some(0.0), Some(0.0));
    let mut acc = 0.0;
    let mut prev = net.phases()[0];
    let t_tail = 0.9 * steps as f64 * dt;
    let mut acc_tail: Option<(f64, f64)> = None;
    for n in 1..=steps {
        net.step(dt);
        if !net.is_finite() {
            return Err(Error::runtime(format!("the CPG network diverged at t = {:.4} s; use a smaller --dt", net.time())));
        }
        let phi = net.phases();
        acc += wrap(phi[0] - prev);
        prev = phi[0];
        if acc_tail.is_none() && net.time() >= t_tail {
            acc_tail = Some((net.time(), acc));
        }
        let err = phase_error(net.phase_diffs(), design.target);
        if err >= 0.05 {
            last_out_005 = Some(net.time());
        }
        if err >= 1e-3 {
            last_out_1e3 = Some(net.time());
        }
        if n % how.every == 0 || n == steps {
            samples.push(record(&net));
        }
    }
    let t_end = net.time();
    let rhythm = match acc_tail {
        Some((t0, a0)) if t_end > t0 => (acc - a0) / (t_end - t0),
        _ => acc / t_end,
    };
    let final_diffs = net.phase_diffs();
    let final_error = phase_error(final_diffs, design.target);
    let lock = |last: Option<f64>| match last {
        Some(t) if t >= t_end - 0.5 * dt => None,
        Some(t) => Some(t),
        None => Some(0.0),
    };
    Ok(Trajectory { samples, steps, dt, final_diffs, final_error, lock_005: lock(last_out_005), lock_1e3: lock(last_out_1e3), rhythm })
}
