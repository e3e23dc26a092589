//! A gait's leg mapping, joint gains and feedback gains as one `Copy` row ([`GaitPreset`]), and
//! what a config file changes in it. The rows themselves are in the table ([`super::Gait::row`]).

use serde::Serialize;

use crate::spec::config::{FeedbackSection, GaitSection};
use crate::error::{Error, Result};

/// Locomotion parameters of one gait: leg mapping, PD and rhythm. SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GaitPreset {
    /// Locked rhythm Ω the gait steps at, rad/s (equal to ω₁ except for the gallops). For a
    /// preset, the tuned stride; once a run is planned, the designed Ω (also when the user set
    /// ω₁ itself, `--omega1` / `gait.omega1`).
    pub rhythm: f64,
    pub duty_factor: f64,
    /// m
    pub step_length: f64,
    /// m
    pub step_height: f64,
    /// m
    pub body_height: f64,
    /// m
    pub foot_x_offset: f64,
    /// N·m/rad
    pub kp: f64,
    /// N·m·s/rad
    pub kd: f64,
    /// 1/rad
    pub heading_gain: f64,
    /// m
    pub sway: f64,
    /// per touchdown, in [0, 1)
    pub footfall_gain: f64,
    /// Posture: the fraction of the trunk's roll and pitch taken out of the foot paths, in
    /// [0, 1]. The foot paths are laid out in the level frame under each hip (at the stance
    /// height below it), so stance legs level the trunk and hold the hip height. 0: off.
    pub posture_gain: f64,
    /// Foot placement (Raibert): the touchdown point moves by `placement_gain` × √(h/g) ×
    /// (v − v_nominal) forward and × the lateral velocity sideways (h: stance height, v_nominal:
    /// the stance stroke over the stance time). Dimensionless, ≥ 0. 0: off.
    pub placement_gain: f64,
    /// Local load feedback into the oscillators (`[feedback] load_gain`; see
    /// [`crate::spec::config::FeedbackSection::load_gain`]). 0: off, the network is exactly the designed one.
    pub load_gain: f64,
    /// Per joint class (abduction, hip, knee), a factor on `kp` (and its square root on `kd`,
    /// the same damping ratio): 1 in every row; on another model the walks' margin and the
    /// trot's headroom ([`crate::robot::RobotDesc::walk_stiffness`],
    /// [`crate::robot::RobotDesc::trot_stiffness`]). A config's `kp` or `kd` sets it back to 1.
    pub stiffness_scale: [f64; 3],
    /// Weight feed-forward: each stance leg (by the CPG's phase) adds the joint torques that hold
    /// this fraction of the robot's weight shared over the stance legs, τ = −Jᵀ (0, 0, w m g / n)
    /// with J the foot's Jacobian, so that the PD's stiffness is not spent holding the robot up.
    /// In [0, 1.5]; 0: off.
    pub weight_feedforward: f64,
    /// Balance: the stance feet make this fraction of the trunk's wrench (weight, a velocity
    /// servo, roll and pitch held at the ground plane's), shared by least squares inside the
    /// friction cones and applied through the feet's Jacobians ([`crate::control::stance`]). In
    /// [0, 1.5]; 0: off. Where it is on, it takes the weight feed-forward's place.
    pub balance: f64,
    /// Stumble reflex (Tekken's, Fukuoka et al.): a swinging foot that has left the ground and
    /// meets resistance (a contact force pushing it back more than up) before the last tenth of
    /// its swing is lifted by up to this much more for the rest of that swing, m. 0: off.
    pub stumble_height: f64,
}

impl GaitPreset {
    /// `self` and `other` mixed: `self` + t (`other` − `self`) in every field but the rhythm
    /// (kept), t in [0, 1]. Exact at t = 0 and where both agree.
    pub fn lerp(&self, other: &GaitPreset, t: f64) -> GaitPreset {
        let m = |a: f64, b: f64| if a == b { a } else { a + (b - a) * t };
        GaitPreset {
            rhythm: self.rhythm,
            duty_factor: m(self.duty_factor, other.duty_factor),
            step_length: m(self.step_length, other.step_length),
            step_height: m(self.step_height, other.step_height),
            body_height: m(self.body_height, other.body_height),
            foot_x_offset: m(self.foot_x_offset, other.foot_x_offset),
            kp: m(self.kp, other.kp),
            kd: m(self.kd, other.kd),
            heading_gain: m(self.heading_gain, other.heading_gain),
            sway: m(self.sway, other.sway),
            footfall_gain: m(self.footfall_gain, other.footfall_gain),
            posture_gain: m(self.posture_gain, other.posture_gain),
            placement_gain: m(self.placement_gain, other.placement_gain),
            load_gain: m(self.load_gain, other.load_gain),
            stiffness_scale: std::array::from_fn(|j| m(self.stiffness_scale[j], other.stiffness_scale[j])),
            weight_feedforward: m(self.weight_feedforward, other.weight_feedforward),
            balance: m(self.balance, other.balance),
            stumble_height: m(self.stumble_height, other.stumble_height),
        }
    }

    /// Apply the `[gait]` section of a config file (all but `omega1`, which sets the design's
    /// ω₁, not a field of the preset).
    pub fn apply(&mut self, s: &GaitSection) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = s.$f { self.$f = v; } )* };
        }
        set!(duty_factor, step_length, step_height, body_height, foot_x_offset, kp, kd, heading_gain, sway, footfall_gain, posture_gain, placement_gain, weight_feedforward, balance, stumble_height);
        // The config's gains are the gains, on every joint.
        if s.kp.is_some() || s.kd.is_some() {
            self.stiffness_scale = [1.0; 3];
        }
    }

    /// Apply the `[feedback]` section of a config file.
    pub fn apply_feedback(&mut self, s: &FeedbackSection) {
        if let Some(v) = s.load_gain {
            self.load_gain = v;
        }
    }

    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<()> {
        use crate::error::{finite, positive};
        positive("rhythm", self.rhythm)?;
        if !(self.duty_factor > 0.0 && self.duty_factor < 1.0) {
            return Err(Error::field("gait.duty_factor", format!("must be in (0, 1), got {}", self.duty_factor)));
        }
        if !(self.step_length.is_finite() && self.step_length >= 0.0 && self.step_length < 0.6) {
            return Err(Error::field("gait.step_length", format!("must be in [0, 0.6) m, got {}", self.step_length)));
        }
        if !(self.step_height.is_finite() && self.step_height >= 0.0 && self.step_height < 0.3) {
            return Err(Error::field("gait.step_height", format!("must be in [0, 0.3) m, got {}", self.step_height)));
        }
        positive("gait.body_height", self.body_height)?;
        finite("gait.foot_x_offset", self.foot_x_offset)?;
        positive("gait.kp", self.kp)?;
        if !(self.kd.is_finite() && self.kd >= 0.0) {
            return Err(Error::field("gait.kd", format!("must be a finite number >= 0, got {}", self.kd)));
        }
        if !(self.footfall_gain.is_finite() && self.footfall_gain >= 0.0 && self.footfall_gain < 1.0) {
            return Err(Error::field("gait.footfall_gain", format!("must be in [0, 1), got {}", self.footfall_gain)));
        }
        if !(self.sway.is_finite() && self.sway >= 0.0 && self.sway < 0.1) {
            return Err(Error::field("gait.sway", format!("must be in [0, 0.1) m, got {}", self.sway)));
        }
        if !(self.posture_gain.is_finite() && (0.0..=1.0).contains(&self.posture_gain)) {
            return Err(Error::field("gait.posture_gain", format!("must be in [0, 1], got {}", self.posture_gain)));
        }
        if !(self.placement_gain.is_finite() && self.placement_gain >= 0.0 && self.placement_gain <= 5.0) {
            return Err(Error::field("gait.placement_gain", format!("must be in [0, 5], got {}", self.placement_gain)));
        }
        if !(self.load_gain.is_finite() && (0.0..=10.0).contains(&self.load_gain)) {
            return Err(Error::field("feedback.load_gain", format!("must be in [0, 10], got {}", self.load_gain)));
        }
        if !(self.weight_feedforward.is_finite() && (0.0..=1.5).contains(&self.weight_feedforward)) {
            return Err(Error::field("gait.weight_feedforward", format!("must be in [0, 1.5], got {}", self.weight_feedforward)));
        }
        if !(self.balance.is_finite() && (0.0..=1.5).contains(&self.balance)) {
            return Err(Error::field("gait.balance", format!("must be in [0, 1.5], got {}", self.balance)));
        }
        if !(self.stumble_height.is_finite() && (0.0..=0.5).contains(&self.stumble_height)) {
            return Err(Error::field("gait.stumble_height", format!("must be in [0, 0.5] m, got {}", self.stumble_height)));
        }
        if !(self.heading_gain.is_finite() && self.heading_gain >= 0.0) {
            return Err(Error::field("gait.heading_gain", format!("must be a finite number >= 0, got {}", self.heading_gain)));
        }
        Ok(())
    }
}

