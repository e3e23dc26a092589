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
    #[serde(default)]
    pub motor: MotorSection,
    #[serde(default)]
    pub springs: SpringsSection,
}

impl ConfigFile {
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("cannot read config: {e}: {}", path.display())))?;
        parse_toml(&text, path)
    }

    /// The number a searchable key (`gait.duty_factor`, `springs.hip` …: the keys `quadcpg
    /// optimize` searches and an optimized map's rows carry) names; `None` for any other key.
    pub fn slot_mut(&mut self, key: &str) -> Option<&mut Option<f64>> {
        let g = &mut self.gait;
        Some(match key {
            "gait.duty_factor" => &mut g.duty_factor,
            "gait.step_length" => &mut g.step_length,
            "gait.step_height" => &mut g.step_height,
            "gait.body_height" => &mut g.body_height,
            "gait.kp" => &mut g.kp,
            "gait.kd" => &mut g.kd,
            "gait.foot_x_offset" => &mut g.foot_x_offset,
            "gait.weight_feedforward" => &mut g.weight_feedforward,
            "gait.balance" => &mut g.balance,
            "gait.stumble_height" => &mut g.stumble_height,
            "springs.hip" => &mut self.springs.hip,
            "springs.knee" => &mut self.springs.knee,
            _ => return None,
        })
    }

    /// This config with every field that `over` sets replaced by `over`'s value.
    pub fn merged(mut self, over: &ConfigFile) -> Self {
        macro_rules! take {
            ($sec:ident: $($f:ident),*) => { $( if over.$sec.$f.is_some() { self.$sec.$f.clone_from(&over.$sec.$f); } )* };
        }
        take!(sim: timestep, substeps, duration, seed);
        take!(gait: omega1, duty_factor, step_length, step_height, body_height, foot_x_offset, kp, kd, heading_gain, sway, footfall_gain, posture_gain, placement_gain, weight_feedforward, balance, stumble_height, speed_anchors);
        take!(feedback: load_gain);
        take!(cpg: mu, kmax, method, initial_amplitude);
        take!(record: rate_hz);
        take!(motor: torque_constant, resistance);
        take!(springs: hip, knee);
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
    /// Weight feed-forward: the fraction of the robot's weight, shared over the stance legs,
    /// whose joint torques (through each foot's Jacobian) are added to the PD's, [0, 1.5]
    /// (0 = off).
    pub weight_feedforward: Option<f64>,
    /// Balance (stance forces from the body's needs, [`crate::control::stance`]): the fraction
    /// of the trunk's wrench (weight, velocity servo, level attitude) the stance feet make
    /// through their Jacobians, shared by least squares inside the friction cones, [0, 1.5]
    /// (0 = off). It replaces the weight feed-forward where both are set.
    pub balance: Option<f64>,
    /// Stumble reflex: how much higher a swinging foot that meets resistance is lifted for the
    /// rest of its swing, m, [0, 0.5] (0 = off).
    pub stumble_height: Option<f64>,
    /// Whether a gait whose leg mapping follows ω₁ (the trot's speed anchors) does so
    /// (default true; false: the preset's one mapping at every ω₁, as the first presets did).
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

/// `[feedback]`: sensory feedback into the oscillators (docs/configuration.md, "The presets' feedback mechanisms").
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FeedbackSection {
    /// Local load feedback (Owaki & Ishiguro's "Tegotae"): each oscillator's phase velocity gets
    /// −load_gain × Ω × (N_i / m g) × sin(φ_i − π D), N_i the leg's ground normal force, Ω the
    /// locked rhythm, D the duty factor. Dimensionless, [0, 10]; 0 = off (the designed network).
    pub load_gain: Option<f64>,
}

/// `[motor]`: the joints' motors, for the copper losses τ² R / k² (both or neither).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorSection {
    /// Torque constant at the joint, N·m/A (the gear ratio included: k_t × N).
    pub torque_constant: Option<f64>,
    /// Winding resistance of one motor, Ω.
    pub resistance: Option<f64>,
}

/// `[springs]`: elastic legs, a parallel spring at each hip (thigh pitch) and knee joint
/// (MuJoCo's joint `stiffness`), at rest in the stance pose the run starts in (`springref`).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpringsSection {
    /// Hip (thigh pitch) stiffness, N·m/rad, ≥ 0.
    pub hip: Option<f64>,
    /// Knee stiffness, N·m/rad, ≥ 0.
    pub knee: Option<f64>,
}

/// `[record]`: logging rate for recorders.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordSection {
    /// Frames per second of sim time (default 50).
    pub rate_hz: Option<f64>,
}


/// `e` with its field located in the config file at `path` when the field is a config key the
/// file sets (`c.toml:4: gait.kp must be …`), else `e`: a range checked after parsing names the
/// line as a parse error does.
pub fn locate_in(e: crate::error::Error, path: &std::path::Path) -> crate::error::Error {
    let crate::error::Error::Field { field, msg } = e else { return e };
    let Some((section, key)) = field.split_once('.') else { return crate::error::Error::Field { field, msg } };
    if !["sim", "gait", "cpg", "record", "feedback"].contains(&section) {
        return crate::error::Error::Field { field, msg };
    }
    let line = std::fs::read_to_string(path).ok().and_then(|text| {
        let mut current = "";
        for (n, raw) in text.lines().enumerate() {
            let l = raw.split('#').next().unwrap_or("").trim().trim_start_matches('\u{feff}');
            if let Some(name) = l.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
                current = name.trim();
            } else if current == section && l.split('=').next().is_some_and(|k| k.trim() == key) && l.contains('=') {
                return Some(n + 1);
            }
        }
        None
    });
    match line {
        Some(n) => crate::error::Error::Field { field: format!("{}:{n}: {field}", path.display()), msg },
        None => crate::error::Error::Field { field, msg },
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
}
