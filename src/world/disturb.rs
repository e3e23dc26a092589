//! Disturbances: pushes, a payload and the ground's friction.
//!
//! - `--push PERIOD_S:DV_MPS[:DURATION_S]`: every PERIOD s (the first at t = PERIOD), a
//!   horizontal force F = m·DV/DURATION on the base for DURATION s (default 0.1 s), m the whole
//!   model's mass: an impulse that would change a free body's velocity by DV. The direction of
//!   each push is uniform on the circle, drawn from the run's seed (the same seed, the same
//!   pushes). MuJoCo Playground's Go1 kicks are 0.05–0.2 s long, up to 3 m/s, every 1–3 s.
//! - `--payload KG`: a box of KG kg fixed on the trunk, centred 5 cm above the base body's centre
//!   of mass (no collisions; it changes mass, inertia and the centre of mass).
//! - `--friction MU`: every geom's sliding friction set to MU, so that each contact's friction
//!   is MU whatever MuJoCo's mixing rule (maximum, or the higher priority's).

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

use crate::error::{Error, Result};

/// Default push duration, s.
pub const DEFAULT_PUSH_S: f64 = 0.1;
/// Name of the payload body.
pub const PAYLOAD: &str = "quadcpg_payload";

/// `--push PERIOD:DV[:DURATION]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushSpec {
    pub period_s: f64,
    pub dv_mps: f64,
    pub duration_s: f64,
}

impl FromStr for PushSpec {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let p: Vec<&str> = text.split(':').collect();
        if !(2..=3).contains(&p.len()) {
            return Err(Error::input(format!("expects PERIOD_S:DV_MPS[:DURATION_S], got '{text}'")));
        }
        let num = |k: usize, what: &str| -> Result<f64> {
            p[k].trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::input(format!("'{text}': {what} must be a number, got '{}'", p[k])))
        };
        let period_s = num(0, "PERIOD_S")?;
        let dv_mps = num(1, "DV_MPS")?;
        let duration_s = if p.len() == 3 { num(2, "DURATION_S")? } else { DEFAULT_PUSH_S };
        let push = PushSpec { period_s, dv_mps, duration_s };
        push.check().map_err(|m| Error::input(format!("'{text}': {m}")))?;
        Ok(push)
    }
}

impl std::fmt::Display for PushSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.period_s, self.dv_mps, self.duration_s)
    }
}

/// One push: when, which way, how hard.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Push {
    /// Start, s.
    pub t_s: f64,
    /// Direction in the world frame, degrees counter-clockwise from +x.
    pub direction_deg: f64,
    pub dv_mps: f64,
    pub duration_s: f64,
}

/// Most pushes a run may hold (its duration over the period): a bound on what a spec can
/// make the plan allocate (a period of 1e-12 s once asked for 4 GiB).
pub const MAX_PUSHES: f64 = 100_000.0;

impl PushSpec {
    /// Whether the values are in range, however the push was given: a period > 0 s, a velocity
    /// change in [0, 10] m/s, a duration > 0 s and shorter than the period. (That the duration
    /// spans a control period, and the count of pushes, are checked against the run: see
    /// [`PushSpec::check_against`].)
    pub fn check(&self) -> std::result::Result<(), String> {
        let PushSpec { period_s, dv_mps, duration_s } = *self;
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(format!("the period must be > 0 s, got {period_s}"));
        }
        if !(dv_mps.is_finite() && (0.0..=10.0).contains(&dv_mps)) {
            return Err(format!("the velocity change must be in [0, 10] m/s, got {dv_mps}"));
        }
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s < period_s) {
            return Err(format!("the duration must be > 0 s and shorter than the period, got {duration_s}"));
        }
        Ok(())
    }

    /// Whether the pushes can act in a run of `duration` s ticking every `control_period` s: a
    /// push lasts at least one control period (the force is applied tick by tick: a shorter one
    /// is never applied) and the run holds at most [`MAX_PUSHES`].
    pub fn check_against(&self, duration: f64, control_period: f64) -> std::result::Result<(), String> {
        if self.duration_s < control_period {
            return Err(format!("the duration ({} s) must be at least one control period ({control_period} s)", self.duration_s));
        }
        let n = (duration / self.period_s).floor();
        if n > MAX_PUSHES {
            return Err(format!("a period of {} s gives {n} pushes in {duration} s: at most {MAX_PUSHES}", self.period_s));
        }
        Ok(())
    }

    /// The pushes of a run of `duration` s: at PERIOD, 2·PERIOD, … (those that start before the
    /// end), directions from `seed`.
    pub fn pushes(&self, duration: f64, seed: u64) -> Vec<Push> {
        let mut rng = crate::cpg::SplitMix64::new(seed ^ 0x7075_7368_0000_0000);
        let n = (duration / self.period_s).floor() as usize;
        (1..=n)
            .map(|k| Push {
                t_s: k as f64 * self.period_s,
                direction_deg: rng.uniform(-180.0, 180.0),
                dv_mps: self.dv_mps,
                duration_s: self.duration_s,
            })
            .filter(|p| p.t_s < duration)
            .collect()
    }
}

/// Check a payload mass (kg).
pub fn check_payload(kg: f64) -> Result<f64> {
    if !(kg.is_finite() && kg > 0.0 && kg <= 1000.0) {
        return Err(Error::field("payload", format!("must be in (0, 1000] kg, got {kg}")));
    }
    Ok(kg)
}

/// Check a friction coefficient.
pub fn check_friction(mu: f64) -> Result<f64> {
    if !(mu.is_finite() && mu > 0.0 && mu <= 5.0) {
        return Err(Error::field("friction", format!("must be in (0, 5], got {mu}")));
    }
    Ok(mu)
}

/// Fix a payload of `kg` on body `base` of `spec`: a box of density 1000 kg/m³ (a 10 kg payload
/// is a 21.5 cm cube), `ipos` the base's centre of mass in its frame.
pub fn add_payload(spec: &mut MjSpec, base: &str, ipos: [f64; 3], kg: f64) -> Result<()> {
    let side = (kg / 1000.0).cbrt();
    let body = spec.body_mut(base).ok_or_else(|| Error::runtime(format!("internal: no body '{base}' for the payload")))?;
    body.add_body()
        .with_name(PAYLOAD)
        .with_pos([ipos[0], ipos[1], ipos[2] + 0.05])
        .add_geom()
        .with_type(MjtGeomBase::mjGEOM_BOX)
        .with_size([0.5 * side, 0.5 * side, 0.25 * side])
        .with_mass(kg)
        .with_contype(0)
        .with_conaffinity(0)
        .with_rgba([0.9, 0.55, 0.1, 1.0])
        .with_name(PAYLOAD);
    Ok(())
}

/// Set every geom's sliding friction to `mu`.
pub fn set_friction(model: &mut MjModel, mu: f64) {
    for f in model.geom_friction_mut() {
        f[0] = mu;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_spec_parses_and_rejects() {
        assert_eq!("2:0.5".parse::<PushSpec>().unwrap(), PushSpec { period_s: 2.0, dv_mps: 0.5, duration_s: 0.1 });
        assert_eq!("2:0.5:0.2".parse::<PushSpec>().unwrap().duration_s, 0.2);
        for bad in ["2", "-2:0.5", "0:0.5", "2:-0.5", "2:0.5:0", "2:0.5:3", "a:b", "2:0.5:0.1:1"] {
            assert!(bad.parse::<PushSpec>().is_err(), "{bad}");
        }
    }

    /// Pushes come every period, inside the run, in seeded directions spread over the circle.
    #[test]
    fn pushes_are_periodic_seeded_and_spread() {
        let s: PushSpec = "2:0.5".parse().unwrap();
        let p = s.pushes(60.0, 1);
        assert_eq!(p.len(), 29);
        assert!(p.iter().enumerate().all(|(k, x)| (x.t_s - 2.0 * (k + 1) as f64).abs() < 1e-12));
        assert_eq!(p, s.pushes(60.0, 1));
        assert_ne!(p, s.pushes(60.0, 2));
        let quadrants: std::collections::BTreeSet<i32> = p.iter().map(|x| (x.direction_deg / 90.0).floor() as i32).collect();
        assert_eq!(quadrants.len(), 4, "{p:?}");
    }
}
