//! The gait table: one row per gait, everything that is the gait's. The leg mappings and gains
//! are the built-in Go1-class model's, tuned by sweeps and random searches on it (docs/configuration.md,
//! "Gait presets"; docs/measurements.md); other robots get them scaled
//! ([`crate::robot::RobotDesc::preset`]) with the row's stiffness rule.

use std::f64::consts::{PI, TAU};

use super::{footfall_of, target_of, Gait, GaitPreset};

/// One gait's row.
#[derive(Clone, Debug, PartialEq)]
pub struct GaitRow {
    pub gait: Gait,
    /// Footfall fractions p (LF, RF, LH, RH) in [0, 1).
    pub footfall: [f64; 4],
    /// Target phase differences (d12*, d23*, d34*), rad.
    pub target: [f64; 3],
    /// Leg mapping, joint gains and feedback gains on the built-in model; its `rhythm` is the
    /// gait's one default rhythm Ω (rad/s), for `run` and `design` alike.
    pub preset: GaitPreset,
    /// How the leg mapping follows ω₁, if it does.
    pub speed_anchors: SpeedAnchors,
    /// The joint stiffness factors the row gets on another robot.
    pub stiffness: StiffnessRule,
    /// A design fixed by the gait's source instead of the designer's choice (the paper's example).
    pub design: Option<FixedDesign>,
    /// The ω₁ (rad/s) the designer solves at before it shifts the design to the rhythm. Shifting
    /// every ω is an exact symmetry of the network (b = 0), so any value gives the same network
    /// to rounding; these are the values every preset was tuned and measured with, kept so that
    /// runs stay bit for bit what was measured. Not a rhythm: nothing steps at it.
    pub design_omega1: f64,
}

/// Which per-joint-class stiffness factors of a robot ([`crate::robot::RobotDesc`]) a gait's rows
/// get on a model other than the built-in one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StiffnessRule {
    /// The scaled row as it is.
    None,
    /// The walks' margin: kp × 3 × the joint's torque headroom, within [1, 3]
    /// ([`crate::robot::RobotDesc::walk_stiffness`]).
    WalkMargin,
    /// The trot's headroom: kp × the joint's torque headroom where it is under 1
    /// ([`crate::robot::RobotDesc::trot_stiffness`]).
    TrotHeadroom,
}

/// How a gait's leg mapping depends on ω₁.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpeedAnchors {
    /// One mapping at every ω₁.
    None,
    /// The trot's anchors from 0.3 to 2.6 m/s ([`trot_anchors`]).
    Trot,
}

impl SpeedAnchors {
    /// The anchors (ω₁ in rad/s, ascending, with the built-in model's mapping there); empty for
    /// [`SpeedAnchors::None`].
    pub fn anchors(&self) -> Vec<(f64, GaitPreset)> {
        match self {
            SpeedAnchors::None => Vec::new(),
            SpeedAnchors::Trot => trot_anchors(),
        }
    }
}

/// A design given by the gait's source: μ (1/s), the gain bound (1/s) and the gains k (1/s);
/// its own ω₁ is the row's [`GaitRow::design_omega1`] (a run steps at the row's rhythm instead).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedDesign {
    pub mu: f64,
    pub kmax: f64,
    pub k: [f64; 3],
}

/// The row every preset starts from: the trot's mapping and PD without its feedback.
const BASE: GaitPreset = GaitPreset {
    // The open-loop prototype's trot on a Go1-class model (docs/measurements.md, "The open-loop
    // prototype"): 2.5 Hz, stroke 0.15 m, swing 0.05 m, hip height 0.26 m, kp 200 / kd 3 went
    // 0.70 m/s.
    rhythm: TAU * 2.5,
    duty_factor: 0.5,
    step_length: 0.15,
    step_height: 0.05,
    body_height: 0.26,
    foot_x_offset: 0.0,
    // kd within the PD rate's limit kd < 2 I/Δt (2.7 at 100 Hz, about 13 at 500 Hz).
    kp: 200.0,
    kd: 3.0,
    heading_gain: 1.0,
    sway: 0.0,
    footfall_gain: 0.0,
    posture_gain: 0.0,
    placement_gain: 0.0,
    load_gain: 0.0,
    stiffness_scale: [1.0; 3],
    weight_feedforward: 0.0,
    balance: 0.0,
    stumble_height: 0.0,
};

/// The walk: soft legs and a sway over the support triangle (the open-loop prototype walked at
/// 1.75 Hz, stroke 0.20 m, hip height 0.24 m, duty 0.78, with softer legs than the trot's).
const WALK: GaitPreset = GaitPreset {
    rhythm: TAU * 1.75,
    duty_factor: 0.75,
    step_length: 0.20,
    step_height: 0.05,
    body_height: 0.24,
    kp: 60.0,
    kd: 2.0,
    sway: 0.03,
    // The hind shift: footfalls within 0.001 here, and the hind pair on the table for larger
    // third-party robots (HyQReal 1: 0.12 off without it).
    footfall_gain: 0.1,
    // Half the trunk's wrench from the stance feet (control::stance; docs/world.md, "Balance"):
    // built-in model, 30 s, held-out seeds 41-50: 1.0 m/s kicks every 3 s survived on 7 instead
    // of 1, a 20° climb on 10 instead of 5, 10 cm stairs up on 4 instead of 1; on the flat every
    // seed's verdict ok as before, 15 % faster and 7 % cheaper. The whole wrench (1.0) lost the
    // climb (0 of 10).
    balance: 0.5,
    ..BASE
};

/// The row of `g`.
pub(super) fn row(g: Gait) -> GaitRow {
    let preset = match g {
        // Load feedback holds the trot's heading (seeds 1-5, 60 s: within 4 degrees; without it,
        // up to 12), the hind shift its footfalls (within 0.01; without it 0.03 here and
        // 0.05-0.34 on larger third-party robots). Raibert placement (0.3) keeps it on rhythm
        // where torques saturate (Spot's trot).
        Gait::Trot => GaitPreset { load_gain: 0.2, footfall_gain: 0.1, placement_gain: 0.3, ..BASE },
        Gait::Walk => WALK,
        // The walk with a smaller sway and the foot paths 2.5 cm forward, without the balance:
        // with it, 1.0 m/s kicks every 3 s were survived on 1 of seeds 1-10 instead of 8
        // (docs/world.md, "Balance").
        Gait::WalkDiagonal => GaitPreset { sway: 0.025, foot_x_offset: 0.025, balance: 0.0, ..WALK },
        Gait::Pace => GaitPreset {
            // 3.5 Hz (the prototype's pace: 1.35 m/s at 3.5 Hz, kp 150).
            rhythm: TAU * 3.5,
            step_length: 0.20,
            step_height: 0.05,
            kp: 150.0,
            kd: 4.0,
            sway: 0.04,
            load_gain: 0.2,
            placement_gain: 0.3,
            ..BASE
        },
        // The flight gaits: found by a random search over the leg mapping, PD and the feedback
        // gains (docs/configuration.md, "Every gait of the table"), checked on seeds 1-5 for 60 s.
        Gait::Bound => GaitPreset { rhythm: TAU * 4.5, step_length: 0.12, step_height: 0.03, body_height: 0.26, kp: 300.0, kd: 6.0, footfall_gain: 0.1, ..BASE },
        Gait::GallopRotary => GaitPreset {
            rhythm: TAU * 4.0,
            duty_factor: 0.5,
            step_length: 0.12,
            step_height: 0.03,
            body_height: 0.24,
            kp: 150.0,
            kd: 8.0,
            footfall_gain: 0.1,
            ..BASE
        },
        Gait::GallopTransverse => GaitPreset {
            rhythm: TAU * 4.0,
            duty_factor: 0.4,
            step_length: 0.08,
            step_height: 0.07,
            body_height: 0.24,
            kp: 100.0,
            kd: 4.0,
            footfall_gain: 0.1,
            load_gain: 1.5,
            ..BASE
        },
        Gait::Pronk => GaitPreset {
            rhythm: TAU * 3.0,
            step_length: 0.12,
            step_height: 0.07,
            body_height: 0.22,
            kp: 150.0,
            kd: 2.0,
            placement_gain: 0.5,
            ..BASE
        },
        // The paper's network on the base row's legs, at the trot's stride.
        Gait::Paper => BASE,
    };
    let footfall = match g {
        Gait::Walk => [0.0, 0.5, 0.75, 0.25],
        Gait::WalkDiagonal => [0.0, 0.5, 0.25, 0.75],
        Gait::Trot => [0.0, 0.5, 0.5, 0.0],
        Gait::Pace => [0.0, 0.5, 0.0, 0.5],
        Gait::Bound => [0.0, 0.0, 0.5, 0.5],
        // The gallops: each pair's feet 0.1 of a stride apart, the hind pair about half a
        // stride after the fore pair.
        Gait::GallopTransverse => [0.0, 0.1, 0.5, 0.6],
        Gait::GallopRotary => [0.0, 0.1, 0.6, 0.5],
        Gait::Pronk => [0.0; 4],
        Gait::Paper => footfall_of(PAPER_TARGET),
    };
    let target = if g == Gait::Paper { PAPER_TARGET } else { target_of(footfall) };
    let speed_anchors = if g == Gait::Trot { SpeedAnchors::Trot } else { SpeedAnchors::None };
    let stiffness = match g {
        Gait::Walk | Gait::WalkDiagonal => StiffnessRule::WalkMargin,
        Gait::Trot => StiffnessRule::TrotHeadroom,
        _ => StiffnessRule::None,
    };
    // The paper's (33)-(35): μ = 1, b = 0, k = (−0.5, 0.5, −0.5), ω₁ = 0.5 (dimensionless time).
    let design = (g == Gait::Paper).then_some(FixedDesign { mu: 1.0, kmax: 0.5, k: [-0.5, 0.5, -0.5] });
    let design_omega1 = match g {
        Gait::Walk | Gait::WalkDiagonal => TAU * 1.75,
        Gait::Trot => TAU * 2.5,
        Gait::Pace => TAU * 3.0,
        Gait::Bound => TAU * 4.0,
        Gait::GallopTransverse | Gait::GallopRotary => TAU * 3.0,
        Gait::Pronk => TAU * 2.0,
        // The paper's own ω₁ (its example's dimensionless time).
        Gait::Paper => 0.5,
    };
    GaitRow { gait: g, footfall, target, preset, speed_anchors, stiffness, design, design_omega1 }
}

/// The paper's target (33): d* = (−π, π/4, −π), its −π kept as written.
const PAPER_TARGET: [f64; 3] = [-PI, PI / 4.0, -PI];

/// The trot's speed anchors on the built-in model (rad/s): it steps long and slow (duty 0.7: most
/// of the stride on the ground) below ω₁ = 12, as its preset from ω₁ = 15 to 22, and with longer,
/// stiffer-damped steps from ω₁ = 28, and as the trot optimized for 2.5 m/s from 34.5, linear in
/// between (docs/gaits.md, "The trot from 0.3 to 2.6 m/s"; found by random search at each end and
/// by `quadcpg optimize` at the top, checked over the whole range by `quadcpg sweep`).
fn trot_anchors() -> Vec<(f64, GaitPreset)> {
    let trot = row(Gait::Trot).preset;
    let slow = GaitPreset { duty_factor: 0.7, step_length: 0.14, step_height: 0.04, kp: 100.0, kd: 4.0, placement_gain: 0.3, load_gain: 0.5, footfall_gain: 0.0, ..trot };
    let mid = GaitPreset { duty_factor: 0.65, step_length: 0.16, kp: 150.0, kd: 6.0, load_gain: 0.5, footfall_gain: 0.1, ..trot };
    let mid_long = GaitPreset { step_length: 0.17, ..mid };
    let fast = GaitPreset { step_length: 0.2, body_height: 0.24, kd: 8.0, placement_gain: 0.3, load_gain: 0.5, footfall_gain: 0.1, ..trot };
    // The trot optimized for 2.5 m/s (`quadcpg optimize --gait trot --speed 2.5`,
    // examples/configs/trot-2.5.toml, rounded): a flying trot of duty 0.34 on shorter, lower
    // steps. From 33.5 rad/s, the top of the steady range of `fast` (docs/gaits.md), the mapping
    // moves to it within 1 rad/s; the two have the same L / D, so the nominal speed L f / D runs
    // on without a step. On its own (the config) it holds 1.8-2.5 m/s with the verdict ok on
    // seeds 1-3; a blend over 33.5-39.2 rad/s lost a foot's steps at 2.3 m/s on two seeds.
    let sprint = GaitPreset { duty_factor: 0.337, step_length: 0.135, step_height: 0.041, body_height: 0.222, kp: 214.0, kd: 9.2, ..fast };
    vec![(12.0, slow), (13.5, mid), (15.45, mid_long), (15.65, trot), (22.0, trot), (28.0, fast), (TROT_SPRINT_FROM, fast), (34.5, sprint)]
}

/// The ω₁ (rad/s, built-in model) above which the trot's mapping moves to the sprint, the trot
/// optimized for 2.5 m/s on the built-in model. Other robots keep the anchors up to here (the
/// fast step held beyond): scaled by similarity, the sprint lost speed on held-out robots (at
/// 2.2 m/s: example-robot-data's Go1 1.77 m/s instead of 2.17, B1 1.74 instead of 2.20, pybullet's
/// Mini Cheetah 1.37 instead of 1.90; docs/gaits.md).
pub const TROT_SPRINT_FROM: f64 = 33.5;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_validates() {
        for &g in Gait::all() {
            let r = g.row();
            r.preset.validate().unwrap();
            for (_, p) in r.speed_anchors.anchors() {
                p.validate().unwrap();
            }
        }
    }

    /// Anchors ascend in ω₁, and the trot's anchors include its own row over its preset band.
    #[test]
    fn anchors_ascend_and_hold_the_row() {
        let a = Gait::Trot.speed_anchors();
        assert!(a.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(a.iter().any(|(w, p)| *p == Gait::Trot.preset() && (w - Gait::Trot.rhythm()).abs() < 0.3));
        assert!(Gait::Walk.speed_anchors().is_empty());
    }
}
