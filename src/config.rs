//! Run configuration: the `--config` TOML file and the per-gait locomotion presets it overrides.
//!
//! Every field is optional; what is missing comes from the preset of the chosen gait
//! ([`GaitPreset::for_gait`]). Unknown fields are errors that name the line and column.
//! Units are SI and are part of each field's name or documentation.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::{Error, Result};

/// Parse TOML into `T`, reporting `file:line:column: key: message` on one line. The key
/// (`section.key`) comes from `serde_path_to_error`, for messages that do not name it (a wrong
/// type says what it expected, not where).
pub fn parse_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    serde_path_to_error::deserialize(toml::Deserializer::new(text)).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        let msg = inner.message().replace('\n', " ");
        let last = key.rsplit('.').next().unwrap_or(&key);
        let named = key.is_empty() || key == "." || msg.contains(&format!("`{last}`"));
        let key = if named { String::new() } else { format!("{key}: ") };
        match inner.span() {
            Some(span) => {
                let (line, col) = line_col(text, span.start);
                Error::input(format!("{}:{line}:{col}: {key}{msg}", path.display()))
            }
            None => Error::input(format!("{}: {key}{msg}", path.display())),
        }
    })
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// The `--config` file.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    #[serde(default)]
    pub sim: SimSection,
    #[serde(default)]
    pub gait: GaitSection,
    #[serde(default)]
    pub cpg: CpgSection,
    #[serde(default)]
    pub record: RecordSection,
    #[serde(default)]
    pub feedback: FeedbackSection,
}

impl ConfigFile {
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("cannot read config: {e}: {}", path.display())))?;
        parse_toml(&text, path)
    }

    /// This config with every field that `over` sets replaced by `over`'s value.
    pub fn merged(mut self, over: &ConfigFile) -> Self {
        macro_rules! take {
            ($sec:ident: $($f:ident),*) => { $( if over.$sec.$f.is_some() { self.$sec.$f.clone_from(&over.$sec.$f); } )* };
        }
        take!(sim: timestep, substeps, duration, seed);
        take!(gait: omega1, duty_factor, step_length, step_height, body_height, foot_x_offset, kp, kd, heading_gain, sway, footfall_gain, posture_gain, placement_gain, speed_anchors);
        take!(feedback: load_gain);
        take!(cpg: mu, kmax, method, initial_amplitude);
        take!(record: rate_hz);
        self
    }
}

/// `[sim]`: physics and control timing.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Physics timestep, s (default: the model's, 0.002 for the built-in model).
    pub timestep: Option<f64>,
    /// Physics steps per control tick, an integer ≥ 1 (default 1: control at the physics rate).
    pub substeps: Option<u32>,
    /// Simulated duration, s (default 20; `--duration` overrides).
    pub duration: Option<f64>,
    /// Seed of the CPG's initial state (default 1).
    pub seed: Option<u64>,
}

/// `[gait]`: the leg mapping and joint PD of the chosen gait (defaults per gait).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GaitSection {
    /// Base frequency ω₁ of the CPG, rad/s (`--omega1` overrides).
    pub omega1: Option<f64>,
    /// Stance fraction of the stride, in (0, 1).
    pub duty_factor: Option<f64>,
    /// Foot stroke relative to the hip, m.
    pub step_length: Option<f64>,
    /// Swing height, m.
    pub step_height: Option<f64>,
    /// Hip height above the ground in stance, m.
    pub body_height: Option<f64>,
    /// Forward offset of the foot path from the hip, m.
    pub foot_x_offset: Option<f64>,
    /// Joint stiffness, N·m/rad.
    pub kp: Option<f64>,
    /// Joint damping, N·m·s/rad.
    pub kd: Option<f64>,
    /// Heading correction: relative step-length difference per rad of yaw error (0 = off).
    pub heading_gain: Option<f64>,
    /// Lateral body sway away from the swinging legs, m (0 = off; used by the walk).
    pub sway: Option<f64>,
    /// Footfall feedback: fraction of a hind leg's measured footfall error (against the gait
    /// table) taken out per hind touchdown by shifting the hind pair's foot paths in time
    /// (0 = off).
    pub footfall_gain: Option<f64>,
    /// Posture: fraction of trunk roll and pitch taken out of the foot paths, [0, 1] (0 = off).
    pub posture_gain: Option<f64>,
    /// Raibert foot placement gain, dimensionless, [0, 5] (0 = off).
    pub placement_gain: Option<f64>,
    /// Whether a gait whose leg mapping follows ω₁ (the trot's speed anchors) does so
    /// (default true; false: the preset's one mapping at every ω₁, as before issue 12).
    pub speed_anchors: Option<bool>,
}

/// `[cpg]`: oscillator parameters (see `quadcpg design`).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CpgSection {
    /// Growth rate μ, 1/s.
    pub mu: Option<f64>,
    /// Gain bound for the designer, 1/s.
    pub kmax: Option<f64>,
    /// Design method: "exact" (default) or "paper".
    pub method: Option<String>,
    /// Initial oscillator amplitude as a fraction of √μ (the soft start), in (0, 1].
    pub initial_amplitude: Option<f64>,
}

/// `[feedback]`: sensory feedback into the oscillators (README, "Sensory feedback").
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FeedbackSection {
    /// Local load feedback (Owaki & Ishiguro's "Tegotae"): each oscillator's phase velocity gets
    /// −load_gain × Ω × (N_i / m g) × sin(φ_i − π D), N_i the leg's ground normal force, Ω the
    /// locked rhythm, D the duty factor. Dimensionless, [0, 10]; 0 = off (the designed network).
    pub load_gain: Option<f64>,
}

/// `[record]`: logging rate for recorders.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordSection {
    /// Frames per second of sim time (default 50).
    pub rate_hz: Option<f64>,
}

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
    /// [`FeedbackSection::load_gain`]). 0: off, the network is exactly the designed one.
    pub load_gain: f64,
    /// Per joint class (abduction, hip, knee), a factor on `kp` (and its square root on `kd`,
    /// the same damping ratio): 1 in every row; on another model the walks' margin and the
    /// trot's headroom ([`crate::robot::RobotDesc::walk_stiffness`],
    /// [`crate::robot::RobotDesc::trot_stiffness`]). A config's `kp` or `kd` sets it back to 1.
    pub stiffness_scale: [f64; 3],
}

impl GaitPreset {
    /// The rows of the built-in Go1-class model, tuned by sweeps (README, "Gait presets"); other
    /// robots get them scaled ([`crate::robot::RobotDesc::preset`]).
    pub fn for_gait(name: &str) -> Self {
        use std::f64::consts::TAU;
        let base = GaitPreset {
            rhythm: TAU * 2.5,
            duty_factor: 0.5,
            step_length: 0.15,
            step_height: 0.05,
            body_height: 0.26,
            foot_x_offset: 0.0,
            kp: 200.0,
            kd: 3.0,
            heading_gain: 1.0,
            sway: 0.0,
            footfall_gain: 0.0,
            posture_gain: 0.0,
            placement_gain: 0.0,
            load_gain: 0.0,
            stiffness_scale: [1.0; 3],
        };
        match name {
            // Load feedback holds the trot's heading (seeds 1-5, 60 s: within 4 degrees; without
            // it, up to 12), the hind shift its footfalls (within 0.01; without it 0.03 here and
            // 0.05-0.34 on larger third-party robots).
            // Raibert placement (0.3) keeps it on rhythm where torques saturate (Spot's trot).
            "trot" => GaitPreset { load_gain: 0.2, footfall_gain: 0.1, placement_gain: 0.3, ..base },
            "walk-diagonal" => GaitPreset { sway: 0.025, foot_x_offset: 0.025, ..GaitPreset::for_gait("walk") },
            "walk" => GaitPreset {
                rhythm: TAU * 1.75,
                duty_factor: 0.75,
                step_length: 0.20,
                step_height: 0.05,
                body_height: 0.24,
                kp: 60.0,
                kd: 2.0,
                sway: 0.03,
                // The hind shift: footfalls within 0.001 here, and the hind pair on the table
                // for larger third-party robots (HyQReal 1: 0.12 off without it).
                footfall_gain: 0.1,
                ..base
            },
            "pace" => GaitPreset { rhythm: TAU * 3.5, step_length: 0.20, step_height: 0.05, kp: 150.0, kd: 4.0, sway: 0.04, load_gain: 0.2, placement_gain: 0.3, ..base },
            // The flight gaits (issue 12): found by a random search over the leg mapping, PD and
            // the feedback gains (README, "Every gait"), checked on seeds 1-5 for 60 s.
            "bound" => GaitPreset { rhythm: TAU * 4.5, step_length: 0.12, step_height: 0.03, body_height: 0.26, kp: 300.0, kd: 6.0, footfall_gain: 0.1, ..base },
            "gallop-rotary" => GaitPreset {
                rhythm: TAU * 4.0,
                duty_factor: 0.5,
                step_length: 0.12,
                step_height: 0.03,
                body_height: 0.24,
                kp: 150.0,
                kd: 8.0,
                footfall_gain: 0.1,
                ..base
            },
            "gallop-transverse" => GaitPreset {
                rhythm: TAU * 4.0,
                duty_factor: 0.4,
                step_length: 0.08,
                step_height: 0.07,
                body_height: 0.24,
                kp: 100.0,
                kd: 4.0,
                footfall_gain: 0.1,
                load_gain: 1.5,
                ..base
            },
            "pronk" => GaitPreset {
                rhythm: TAU * 3.0,
                step_length: 0.12,
                step_height: 0.07,
                body_height: 0.22,
                kp: 150.0,
                kd: 2.0,
                placement_gain: 0.5,
                ..base
            },
            _ => base,
        }
    }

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
        }
    }

    /// The speed anchors of a gait whose leg mapping changes with ω₁ (built-in model, rad/s):
    /// the trot steps long and slow (duty 0.7: most of the stride on the ground) below ω₁ = 12,
    /// as its preset from ω₁ = 15 to 22, and with longer, stiffer-damped steps from ω₁ = 28,
    /// linear in between (README, "The trot from 0.3 to 2 m/s"; found by random search at each
    /// end, checked over the whole range by `quadcpg sweep`). Empty for the other gaits.
    pub fn speed_anchors(name: &str) -> Vec<(f64, GaitPreset)> {
        if name != "trot" {
            return Vec::new();
        }
        let trot = GaitPreset::for_gait("trot");
        let slow = GaitPreset { duty_factor: 0.7, step_length: 0.14, step_height: 0.04, kp: 100.0, kd: 4.0, placement_gain: 0.3, load_gain: 0.5, footfall_gain: 0.0, ..trot };
        let mid = GaitPreset { duty_factor: 0.65, step_length: 0.16, kp: 150.0, kd: 6.0, load_gain: 0.5, footfall_gain: 0.1, ..trot };
        let mid_long = GaitPreset { step_length: 0.17, ..mid };
        let fast = GaitPreset { step_length: 0.2, body_height: 0.24, kd: 8.0, placement_gain: 0.3, load_gain: 0.5, footfall_gain: 0.1, ..trot };
        vec![(12.0, slow), (13.5, mid), (15.45, mid_long), (15.65, trot), (22.0, trot), (28.0, fast)]
    }

    /// Apply the `[gait]` section of a config file (all but `omega1`, which sets the design's
    /// ω₁, not a field of the preset).
    pub fn apply(&mut self, s: &GaitSection) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = s.$f { self.$f = v; } )* };
        }
        set!(duty_factor, step_length, step_height, body_height, foot_x_offset, kp, kd, heading_gain, sway, footfall_gain, posture_gain, placement_gain);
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
            return Err(Error::input(format!("gait.duty_factor must be in (0, 1), got {}", self.duty_factor)));
        }
        if !(self.step_length.is_finite() && self.step_length >= 0.0 && self.step_length < 0.6) {
            return Err(Error::input(format!("gait.step_length must be in [0, 0.6) m, got {}", self.step_length)));
        }
        if !(self.step_height.is_finite() && self.step_height >= 0.0 && self.step_height < 0.3) {
            return Err(Error::input(format!("gait.step_height must be in [0, 0.3) m, got {}", self.step_height)));
        }
        positive("gait.body_height", self.body_height)?;
        finite("gait.foot_x_offset", self.foot_x_offset)?;
        positive("gait.kp", self.kp)?;
        if !(self.kd.is_finite() && self.kd >= 0.0) {
            return Err(Error::input(format!("gait.kd must be a finite number >= 0, got {}", self.kd)));
        }
        if !(self.footfall_gain.is_finite() && self.footfall_gain >= 0.0 && self.footfall_gain < 1.0) {
            return Err(Error::input(format!("gait.footfall_gain must be in [0, 1), got {}", self.footfall_gain)));
        }
        if !(self.sway.is_finite() && self.sway >= 0.0 && self.sway < 0.1) {
            return Err(Error::input(format!("gait.sway must be in [0, 0.1) m, got {}", self.sway)));
        }
        if !(self.posture_gain.is_finite() && (0.0..=1.0).contains(&self.posture_gain)) {
            return Err(Error::input(format!("gait.posture_gain must be in [0, 1], got {}", self.posture_gain)));
        }
        if !(self.placement_gain.is_finite() && self.placement_gain >= 0.0 && self.placement_gain <= 5.0) {
            return Err(Error::input(format!("gait.placement_gain must be in [0, 5], got {}", self.placement_gain)));
        }
        if !(self.load_gain.is_finite() && (0.0..=10.0).contains(&self.load_gain)) {
            return Err(Error::input(format!("feedback.load_gain must be in [0, 10], got {}", self.load_gain)));
        }
        if !(self.heading_gain.is_finite() && self.heading_gain >= 0.0) {
            return Err(Error::input(format!("gait.heading_gain must be a finite number >= 0, got {}", self.heading_gain)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_field_names_line_and_column() {
        let err = parse_toml::<ConfigFile>("[sim]\ntimestep = 0.002\n[gait]\nstep_lenght = 0.1\n", Path::new("c.toml")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("c.toml:4:1:"), "{msg}");
        assert!(msg.contains("step_lenght") && !msg.contains('\n'), "{msg}");
    }

    #[test]
    fn wrong_type_is_an_input_error() {
        let err = parse_toml::<ConfigFile>("[gait]\nkp = \"stiff\"\n", Path::new("c.toml")).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        assert!(err.to_string().contains("c.toml:2:"), "{err}");
        assert!(err.to_string().contains("gait.kp: "), "{err}");
        let err = parse_toml::<ConfigFile>("[sim]\nseed = 1\n\n[record]\nrate_hz = true\n", Path::new("c.toml")).unwrap_err();
        assert!(err.to_string().starts_with("c.toml:5:11: record.rate_hz: "), "{err}");
    }

    #[test]
    fn presets_validate() {
        for g in ["walk", "walk-diagonal", "trot", "pace", "bound", "gallop-transverse", "gallop-rotary", "pronk", "paper"] {
            GaitPreset::for_gait(g).validate().unwrap();
        }
    }
}
