//! What `design` is asked ([`DesignRequest`]: a gait or a custom target, and any parameter the
//! caller sets over the gait's defaults) and what it answers ([`DesignReport`]: the design, the
//! other locks of its network, and what its certificate covers with feedback on). The command
//! line and the Python package both fill a request; numbers given as text may be multiples of π
//! ([`parse_triple`]).

use serde::Serialize;
use std::f64::consts::PI;

use super::design::{design, other_locks, Design, DesignSpec, Method, OtherLock, DEFAULT_CERTIFY_STARTS};
use crate::error::{Error, Result};
use crate::gait::{Gait, GaitOrCustom};

/// At most this many random starts for the basin check.
pub const MAX_STARTS: usize = 100_000;

/// A design asked for. `None` fields take the gait's defaults ([`DesignSpec::for_gait`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DesignRequest {
    /// The gait (default trot); with `target`, it only supplies the defaults.
    pub gait: Option<Gait>,
    /// A custom target (d12*, d23*, d34*), rad: the design is reported as `custom`.
    pub target: Option<[f64; 3]>,
    /// Chain gains k1, k2, k3, 1/s, instead of the designer's choice.
    pub k: Option<[f64; 3]>,
    /// ω₁, rad/s (the rhythm then follows from the design).
    pub omega1: Option<f64>,
    /// The locked rhythm Ω wanted, rad/s (ω₁ is derived); excludes `omega1`.
    pub frequency: Option<f64>,
    pub kmax: Option<f64>,
    pub mu: Option<f64>,
    pub b: Option<f64>,
    pub method: Method,
    /// Random starts of the basin check (0 skips it), at most [`MAX_STARTS`].
    pub starts: usize,
}

impl Default for DesignRequest {
    fn default() -> Self {
        DesignRequest { gait: None, target: None, k: None, omega1: None, frequency: None, kmax: None, mu: None, b: None, method: Method::Exact, starts: DEFAULT_CERTIFY_STARTS }
    }
}

impl DesignRequest {
    /// The request merged over the gait's defaults (no design yet). Errors name the field.
    pub fn spec(&self) -> Result<DesignSpec> {
        if self.omega1.is_some() && self.frequency.is_some() {
            return Err(Error::input("omega1 and frequency cannot both be given: omega1 sets ω₁, frequency the rhythm Ω"));
        }
        if self.starts > MAX_STARTS {
            return Err(Error::input(format!("--starts: at most {MAX_STARTS}, got {}", self.starts)));
        }
        let mut spec = DesignSpec::for_gait(self.gait.unwrap_or_default());
        if let Some(t) = self.target {
            spec.gait = GaitOrCustom::Custom;
            spec.target = t;
        }
        if let Some(k) = self.k {
            spec.k = Some(k);
        }
        if let Some(w) = self.omega1 {
            spec.omega1 = w;
            spec.rhythm = None;
        }
        if let Some(w) = self.frequency {
            spec.rhythm = Some(w);
        }
        if let Some(v) = self.kmax {
            spec.kmax = v;
        }
        if let Some(v) = self.mu {
            spec.mu = v;
        }
        if let Some(v) = self.b {
            spec.b = v;
        }
        spec.method = self.method;
        spec.certify_starts = self.starts;
        Ok(spec)
    }

    /// Design, find the network's other locks, and say what the certificate covers.
    pub fn report(&self) -> Result<DesignReport> {
        let d = design(&self.spec()?)?;
        let other_locks = other_locks(&d);
        Ok(DesignReport { design: d, other_locks, with_feedback: WITH_FEEDBACK })
    }
}

/// The answer to a [`DesignRequest`] (`quadcpg design --json`: the design's fields, then these).
#[derive(Clone, Debug, Serialize)]
pub struct DesignReport {
    #[serde(flatten)]
    pub design: Design,
    pub other_locks: Vec<OtherLock>,
    /// What the certificate covers once sensory feedback is on (a run's `[feedback]`).
    pub with_feedback: &'static str,
}

/// What the certificate (stability, margin, basin) still says with load feedback on.
pub const WITH_FEEDBACK: &str = "the certificate is for the network alone (feedback off: a run's network is exactly this one); \
with load feedback each leg's extra phase velocity is a function of its own phase and load: when every leg's load is the same \
function of its own phase the pattern stays locked on average, wobbling within a cycle (tested on stance-load profiles: trot \
and pace at gain 0.2, within 0.015 rad of the target on average and 0.1 rad at any instant); larger gains and unequal loads \
can shift it (the transverse gallop at 1.5: 0.078 rad on average, 0.94 rad within a cycle; a walk at 0.5: 0.028 rad); on the \
robot the footfalls are measured, not guaranteed";

/// A number, or a multiple of π: `pi`, `-pi/2`, `0.25pi`, `3*pi/4`.
pub fn parse_number(s: &str) -> Option<f64> {
    let s = s.trim();
    if let Ok(v) = s.parse::<f64>() {
        return Some(v);
    }
    let (pre, post) = s.split_once("pi")?;
    let pre = pre.trim().trim_end_matches('*').trim();
    let factor = match pre {
        "" | "+" => 1.0,
        "-" => -1.0,
        p => p.parse::<f64>().ok()?,
    };
    let post = post.trim();
    let div = if post.is_empty() { 1.0 } else { post.strip_prefix('/')?.trim().parse::<f64>().ok()? };
    Some(factor * PI / div)
}

/// Three comma-separated numbers (each may be a multiple of π) for the field `name`, in `unit`.
pub fn parse_triple(name: &str, s: &str, unit: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || Error::input(format!("--{name}: expected three comma-separated numbers in {unit}, e.g. 3.1416,0,3.1416; got '{s}'"));
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = parse_number(p).ok_or_else(bad)?;
        if !o.is_finite() {
            return Err(Error::input(format!("--{name}: every value must be finite, got '{s}'")));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multiples_of_pi_parse() {
        assert_eq!(parse_number("pi"), Some(PI));
        assert_eq!(parse_number("-pi/2"), Some(-PI / 2.0));
        assert_eq!(parse_number("3*pi/4"), Some(3.0 * PI / 4.0));
        assert_eq!(parse_triple("target", "pi, pi/2 ,0.5", "rad").unwrap(), [PI, PI / 2.0, 0.5]);
        assert!(parse_triple("target", "pi,pi", "rad").unwrap_err().to_string().starts_with("--target:"));
    }

    /// The request's defaults are the gait's own design spec; omega1 and frequency exclude each
    /// other.
    #[test]
    fn a_request_merges_over_the_gaits_defaults() {
        let r = DesignRequest { gait: Some(Gait::Bound), starts: 0, ..DesignRequest::default() };
        assert_eq!(r.spec().unwrap(), DesignSpec::for_gait(Gait::Bound));
        let r = DesignRequest { omega1: Some(10.0), frequency: Some(20.0), ..DesignRequest::default() };
        assert!(r.spec().is_err());
    }
}
