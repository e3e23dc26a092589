//! Gaits, in one room: what a gait is ([`Gait`], a typed name), and everything that belongs to
//! it in one table ([`GaitRow`], [`Gait::row`]): its footfall fractions and target phase
//! differences (docs/paper.md §5), its one default rhythm, its leg mapping and joint gains
//! ([`GaitPreset`]), its feedback gains, its speed anchors and its stiffness rule on other robots.
//!
//! Footfall fractions p are in the paper's leg order (LF, RF, LH, RH): leg i touches down at
//! p_i of the stride. The target phase differences follow from φ_i = Ωt − 2π p_i and (23)–(25):
//! d_ij = 2π (p_j − p_i) wrapped to (−π, π]. `paper` is the paper's example (33)–(35).
//!
//! Nothing else in the library decides by a gait's name: a rule that depends on the gait reads
//! it from the gait's row.

mod preset;
mod table;

pub use preset::GaitPreset;
pub use table::{FixedDesign, GaitRow, SpeedAnchors, StiffnessRule, TROT_SPRINT_FROM};

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::f64::consts::TAU;
use std::str::FromStr;

use crate::angle::wrap_pi;
use crate::error::{Error, Result};

/// A gait preset. Serialised as its name (`"walk-diagonal"`), ordered by name (as tables sort).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Gait {
    /// Lateral-sequence walk, p = (0, .5, .75, .25), d*/π = (1, .5, 1).
    Walk,
    /// Diagonal-sequence walk, p = (0, .5, .25, .75), d*/π = (1, −.5, 1).
    WalkDiagonal,
    /// Trot, p = (0, .5, .5, 0), d*/π = (1, 0, 1).
    #[default]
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
    /// b = 0 (its ω₁ = 0.5 is in dimensionless time: [`GaitRow::design_omega1`]).
    Paper,
}

const ALL: [Gait; 9] = [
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
    /// Every preset, in the order of docs/paper.md §5.
    pub fn all() -> &'static [Gait] {
        &ALL
    }

    /// Names of the presets, as accepted by [`Gait::from_str`].
    pub fn names() -> Vec<&'static str> {
        ALL.iter().map(|g| g.name()).collect()
    }

    /// The preset's name.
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
        }
    }

    /// The gait's row of the table.
    pub fn row(&self) -> GaitRow {
        table::row(*self)
    }

    /// Target phase differences (d12*, d23*, d34*) in rad, in (−π, π] except the paper's −π.
    pub fn target(&self) -> [f64; 3] {
        self.row().target
    }

    /// Footfall fractions p (LF, RF, LH, RH) in [0, 1).
    pub fn footfall(&self) -> [f64; 4] {
        self.row().footfall
    }

    /// The one default rhythm Ω (rad/s): the stride the gait steps at on the built-in model,
    /// the rhythm of its preset ([`GaitPreset::rhythm`]); `run` steps at it and `design` designs
    /// for it.
    pub fn rhythm(&self) -> f64 {
        self.row().preset.rhythm
    }

    /// The gait's leg mapping and gains on the built-in model ([`GaitRow::preset`]).
    pub fn preset(&self) -> GaitPreset {
        self.row().preset
    }

    /// The gait's speed anchors on the built-in model (ω₁ in rad/s, ascending, with the leg
    /// mapping there); empty for a gait whose mapping does not follow ω₁.
    pub fn speed_anchors(&self) -> Vec<(f64, GaitPreset)> {
        self.row().speed_anchors.anchors()
    }
}

/// The target phase differences of footfall fractions p: d_{i,i+1} = 2π (p_{i+1} − p_i),
/// wrapped to (−π, π].
pub fn target_of(p: [f64; 4]) -> [f64; 3] {
    [wrap_pi(TAU * (p[1] - p[0])), wrap_pi(TAU * (p[2] - p[1])), wrap_pi(TAU * (p[3] - p[2]))]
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
        ALL.iter().copied().find(|g| g.name() == s).ok_or_else(|| Error::input(format!("unknown gait '{s}'; known gaits: {}", Gait::names().join(", "))))
    }
}

impl Ord for Gait {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.name().cmp(other.name())
    }
}

impl PartialOrd for Gait {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl std::fmt::Display for Gait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

impl Serialize for Gait {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Gait {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = std::borrow::Cow::<'de, str>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// A design's gait: a preset, or a custom target. Serialised as the preset's name or
/// `"custom"`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GaitOrCustom {
    Preset(Gait),
    Custom,
}

impl GaitOrCustom {
    pub fn name(&self) -> &'static str {
        match self {
            GaitOrCustom::Preset(g) => g.name(),
            GaitOrCustom::Custom => "custom",
        }
    }
}

impl std::fmt::Display for GaitOrCustom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

impl Serialize for GaitOrCustom {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_serde_and_from_str() {
        for &g in Gait::all() {
            let json = serde_json::to_string(&g).unwrap();
            assert_eq!(json, format!("\"{}\"", g.name()));
            assert_eq!(serde_json::from_str::<Gait>(&json).unwrap(), g);
            assert_eq!(g.name().parse::<Gait>().unwrap(), g);
        }
        let err = serde_json::from_str::<Gait>("\"gallop\"").unwrap_err().to_string();
        assert!(err.contains("unknown gait 'gallop'") && err.contains("walk-diagonal"), "{err}");
    }

    /// footfall_of inverts target_of for every preset (p_LF = 0 in every row).
    #[test]
    fn footfall_and_target_agree() {
        for &g in Gait::all() {
            let row = g.row();
            let back = footfall_of(row.target);
            for l in 0..4 {
                let e = (back[l] - row.footfall[l]).rem_euclid(1.0);
                assert!(e.min(1.0 - e) < 1e-12, "{g}: {back:?} vs {:?}", row.footfall);
            }
        }
    }
}
