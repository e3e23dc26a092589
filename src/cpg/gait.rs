//! Gait presets (NOTES §5): footfall fractions p (LF, RF, LH, RH) in the paper's leg order, the
//! target phase differences they imply, d_ij = 2π (p_j − p_i) wrapped to (−π, π] (from
//! φ_i = Ωt − 2π p_i and (23)–(25)), and a default ω₁ per gait (rad/s, a typical stride of a
//! small quadruped). `paper` is the paper's example (33)–(35) in its own dimensionless units.

use std::f64::consts::{PI, TAU};
use std::str::FromStr;

use super::network::wrap;
use crate::error::{Error, Result};

/// A gait: a named preset or a custom target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gait {
    /// Lateral-sequence walk, p = (0, .5, .75, .25), d*/π = (1, .5, 1).
    Walk,
    /// Diagonal-sequence walk, p = (0, .5, .25, .75), d*/π = (1, −.5, 1).
    WalkDiagonal,
    /// Trot, p = (0, .5, .5, 0), d*/π = (1, 0, 1).
    Trot,
    /// Pace, p = (0, .5, 0, .5), d*/π = (1, 1, 1).
    Pace,
    /// Bound, p = (0, 0, .5, .5), d*/π = (0, 1, 0).
    Bound,
    /// Transverse gallop, p = (0, .1, .5, .6), d*/π = (.2, .8, .2).
    GallopTransverse,
    /// Rotary gallop, p = (0, .1, .6, .5), d*/π = (.2, 1, −.2).
    GallopRotary,
    /// Pronk, all legs together, d* = 0.
    Pronk,
    /// The paper's example (33)–(35): d* = (−π, π/4, −π), with k = (−0.5, 0.5, −0.5), μ = 1,
    /// b = 0, ω₁ = 0.5 (dimensionless time).
    Paper,
    /// Any target (d12, d23, d34) in rad.
    Custom([f64; 3]),
}

const PRESETS: [Gait; 9] = [
    Gait::Walk,
    Gait::WalkDiagonal,
    Gait::Trot,
    Gait::Pace,
    Gait::Bound,
    Gait::GallopTransverse,
    Gait::GallopRotary,
    Gait::Pronk,
    Gait::Paper,
];

impl Gait {
    /// Every named preset (not `Custom`), in the order of NOTES §5.
    pub fn all() -> &'static [Gait] {
        &PRESETS
    }

    /// Names of the presets, as accepted by [`Gait::from_str`].
    pub fn names() -> Vec<&'static str> {
        PRESETS.iter().map(|g| g.name()).collect()
    }

    /// The preset's name (`"custom"` for a custom target).
    pub fn name(&self) -> &'static str {
        match self {
            Gait::Walk => "walk",
            Gait::WalkDiagonal => "walk-diagonal",
            Gait::Trot => "trot",
            Gait::Pace => "pace",
            Gait::Bound => "bound",
            Gait::GallopTransverse => "gallop-transverse",
            Gait::GallopRotary => "gallop-rotary",
            Gait::Pronk => "pronk",
            Gait::Paper => "paper",
            Gait::Custom(_) => "custom",
        }
    }

    /// Target phase differences (d12*, d23*, d34*) in rad, in (−π, π] except the paper's −π.
    pub fn target(&self) -> [f64; 3] {
        match self {
            Gait::Paper => [-PI, PI / 4.0, -PI],
            Gait::Custom(d) => *d,
            _ => {
                let p = self.footfall();
                [wrap(TAU * (p[1] - p[0])), wrap(TAU * (p[2] - p[1])), wrap(TAU * (p[3] - p[2]))]
            }
        }
    }

    /// Footfall fractions p (LF, RF, LH, RH) in [0, 1): leg i touches down at p_i of the stride.
    /// For `Paper` and `Custom`, derived from the target with p_LF = 0.
    pub fn footfall(&self) -> [f64; 4] {
        match self {
            Gait::Walk => [0.0, 0.5, 0.75, 0.25],
            Gait::WalkDiagonal => [0.0, 0.5, 0.25, 0.75],
            Gait::Trot => [0.0, 0.5, 0.5, 0.0],
            Gait::Pace => [0.0, 0.5, 0.0, 0.5],
            Gait::Bound => [0.0, 0.0, 0.5, 0.5],
            Gait::GallopTransverse => [0.0, 0.1, 0.5, 0.6],
            Gait::GallopRotary => [0.0, 0.1, 0.6, 0.5],
            Gait::Pronk => [0.0; 4],
            Gait::Paper | Gait::Custom(_) => footfall_of(self.target()),
        }
    }

    /// Default rhythm (rad/s): a typical stride frequency for the gait (walk 1.75 Hz, trot 2.5 Hz,
    /// pace 3 Hz, bound 4 Hz, gallops 3 Hz, pronk 2 Hz, custom 2.5 Hz); 0.5 for `paper`.
    /// It is ω₁ for every preset with d12* ∈ {0, π} (there Ω = ω₁ exactly when b = 0); for the
    /// gallops Ω ≠ ω₁; set [`super::DesignSpec::rhythm`] to this value to step at it.
    pub fn default_omega1(&self) -> f64 {
        let hz = match self {
            Gait::Walk | Gait::WalkDiagonal => 1.75,
            Gait::Trot | Gait::Custom(_) => 2.5,
            Gait::Pace => 3.0,
            Gait::Bound => 4.0,
            Gait::GallopTransverse | Gait::GallopRotary => 3.0,
            Gait::Pronk => 2.0,
            Gait::Paper => return 0.5,
        };
        TAU * hz
    }
}

/// Footfall fractions (p_LF = 0) of a target: p_{i+1} = p_i + d_{i,i+1}/(2π), taken mod 1.
pub fn footfall_of(d: [f64; 3]) -> [f64; 4] {
    let mut p = [0.0; 4];
    for e in 0..3 {
        p[e + 1] = p[e] + d[e] / TAU;
    }
    p.map(|x| {
        let y = x.rem_euclid(1.0);
        if y >= 1.0 - 1e-12 { 0.0 } else { y }
    })
}

impl FromStr for Gait {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        PRESETS.iter().copied().find(|g| g.name() == s).ok_or_else(|| {
            Error::input(format!("unknown gait '{s}'; known gaits: {}", Gait::names().join(", ")))
        })
    }
}

impl std::fmt::Display for Gait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
