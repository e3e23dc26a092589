//! The one gate every run passes, whatever built its spec (the `run` flags, a TOML config,
//! `eval`'s JSON, Python, a library call): [`RunSpec::check`] reads the spec's input files, checks
//! every field's range with the rules of the flags' parsers (the same functions:
//! [`Terrain::check`], [`PushSpec::check`], [`CommandTimeline::check`], …), refuses the
//! combinations that cannot run, and returns a [`Checked`] run whose exclusive choices are enums
//! ([`Drive`]): what it holds can be run. Errors name the spec's field as the spec names it
//! ([`Error::Field`]: `speed_ramp`, `push`, `cmd_timeline`); the CLI alone renames fields to
//! its flags. What depends on the model (the timestep, the control period, the leg's reach) is
//! checked by [`crate::plan::prepare`] once the model is loaded, by the same rule for every caller.

use std::path::PathBuf;

use super::config::ConfigFile;
use super::{OmegaPair, RunSpec, TransitionAt, DEFAULT_DURATION_S, DEFAULT_SEED, DEFAULT_TRANSITION_TAU_S};
use crate::error::{positive, Error, Result};
use crate::gait::Gait;
use crate::world::command::CommandTimeline;
use crate::world::disturb::PushSpec;
use crate::world::terrain::Terrain;

/// Longest run, s (the messages say 1e6).
pub const MAX_DURATION_S: f64 = 1.0e6;

/// How the rhythm (ω₁) is driven through the run: one of these, never two.
#[derive(Clone, Debug, PartialEq)]
pub enum Drive {
    /// ω₁ fixed: [`Checked::omega1`] when given, else the gait's own rhythm.
    Fixed,
    /// ω₁ ramped linearly from `ramp.start` to `ramp.end` over the run, changing gait where it
    /// crosses each transition's ω₁.
    Ramp { ramp: OmegaPair, transitions: Vec<TransitionAt> },
    /// A forward speed held by ω₁ in closed loop, constant or ramped.
    Speed(SpeedTarget),
    /// Velocity commands (a constant one, a schedule file, a timeline given in place): the
    /// strokes follow them at the gait's ω₁.
    Command(CommandTimeline),
    /// The gait in force is the cheapest of an energy map at the speed asked for.
    AutoGait { by: AutoSpeed, map: PathBuf, hysteresis: f64 },
}

/// The forward speed of [`Drive::Speed`], m/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpeedTarget {
    Hold(f64),
    /// From `start` to `end` over the run.
    Ramp(OmegaPair),
}

impl SpeedTarget {
    /// The speed at the start of the run, m/s.
    pub fn start(&self) -> f64 {
        match *self {
            SpeedTarget::Hold(v) => v,
            SpeedTarget::Ramp(r) => r.start,
        }
    }
}

/// Where [`Drive::AutoGait`] takes its speed from.
#[derive(Clone, Debug, PartialEq)]
pub enum AutoSpeed {
    /// A ramp of the commanded speed, m/s.
    Ramp(OmegaPair),
    /// The velocity command's planar speed.
    Command(CommandTimeline),
}

/// The robot of a run.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotSource {
    /// The built-in Go1-class model.
    Builtin,
    /// Another MJCF or URDF: its parts named by a mapping file or found from its tree; a plane
    /// added when it has no ground, unless `no_floor`.
    File { model: PathBuf, map: Option<PathBuf>, no_floor: bool },
}

/// A run that passed the gate: every field in range, the config file read and merged, the
/// command schedule read, one [`Drive`].
#[derive(Clone, Debug)]
pub struct Checked {
    pub gait: Gait,
    /// The user's ω₁ (the spec's, else the config's `gait.omega1`), rad/s.
    pub omega1: Option<f64>,
    /// Which field gave `omega1` (`omega1` or `gait.omega1`), for errors that follow from it.
    pub omega1_field: &'static str,
    pub drive: Drive,
    /// The relaxation time of gait changes, s.
    pub transition_tau: f64,
    /// The config (file and fields given in place), merged.
    pub cfg: ConfigFile,
    pub duration: f64,
    pub substeps: u32,
    pub seed: u64,
    /// The timestep asked for (s) and who asked (`timestep` or `sim.timestep`); else the model's.
    pub timestep: Option<(f64, &'static str)>,
    /// Recording rate, frames per second of sim time.
    pub rate_hz: f64,
    /// Initial oscillator amplitude as a fraction of the locked one.
    pub initial_amplitude: f64,
    pub robot: RobotSource,
    pub terrain: Terrain,
    pub push: Option<PushSpec>,
    pub payload: Option<f64>,
    pub friction: Option<f64>,
}

impl Checked {
    /// The spec's model file, if any.
    pub fn model_path(&self) -> Option<&std::path::Path> {
        match &self.robot {
            RobotSource::Builtin => None,
            RobotSource::File { model, .. } => Some(model),
        }
    }
}

fn field(name: &str, msg: impl Into<String>) -> Error {
    Error::field(name, msg)
}

impl RunSpec {
    /// The gate: read the spec's files, check every field and combination, and return the run
    /// it asks for. No model is loaded and nothing is simulated.
    pub fn check(&self) -> Result<Checked> {
        let cfg = match &self.config {
            Some(p) => ConfigFile::from_file(p)?,
            None => ConfigFile::default(),
        }
        .merged(&self.overrides);

        // ω₁ itself, when the user gives it (the spec wins over the config file).
        let omega1 = match (self.omega1, cfg.gait.omega1) {
            (Some(w), _) => Some(positive("omega1", w)?),
            (None, Some(w)) => Some(positive("gait.omega1", w)?),
            (None, None) => None,
        };
        let (duration, duration_name) = match (self.duration, cfg.sim.duration) {
            (Some(d), _) => (d, "duration"),
            (None, Some(d)) => (d, "sim.duration"),
            (None, None) => (DEFAULT_DURATION_S, "duration"),
        };
        if !(duration.is_finite() && duration > 0.0 && duration <= MAX_DURATION_S) {
            return Err(field(duration_name, format!("must be in (0, 1e6] s, got {duration}")));
        }
        let substeps = self.substeps.or(cfg.sim.substeps).unwrap_or(1);
        if substeps == 0 {
            let name = if self.substeps.is_some() { "substeps" } else { "sim.substeps" };
            return Err(field(name, "must be an integer >= 1"));
        }
        let seed = self.seed.or(cfg.sim.seed).unwrap_or(DEFAULT_SEED);
        let timestep = match (self.timestep, cfg.sim.timestep) {
            (Some(dt), _) => Some((dt, "timestep")),
            (None, dt) => dt.map(|dt| (dt, "sim.timestep")),
        };
        if let Some((dt, name)) = timestep {
            if !(dt.is_finite() && (1e-6..=0.05).contains(&dt)) {
                return Err(field(name, format!("must be in [1e-6, 0.05] s, got {dt}")));
            }
        }
        let rate_hz = cfg.record.rate_hz.unwrap_or(50.0);
        positive("record.rate_hz", rate_hz)?;
        let initial_amplitude = cfg.cpg.initial_amplitude.unwrap_or(0.1);
        if !(initial_amplitude > 0.0 && initial_amplitude <= 1.0) {
            return Err(field("cpg.initial_amplitude", format!("must be in (0, 1], got {initial_amplitude}")));
        }
        let transition_tau = self.transition_tau.unwrap_or(if self.auto_gait { super::DEFAULT_AUTO_GAIT_TAU_S } else { DEFAULT_TRANSITION_TAU_S });
        if !(transition_tau.is_finite() && transition_tau > 0.0) {
            return Err(field("transition_tau", format!("must be a finite number > 0, got {transition_tau}")));
        }

        let robot = match (&self.model, &self.robot) {
            (None, Some(_)) => return Err(field("robot", "needs `model`: the mapping names parts of another model")),
            (None, None) => RobotSource::Builtin,
            (Some(m), map) => RobotSource::File { model: m.clone(), map: map.clone(), no_floor: self.no_floor },
        };
        self.terrain.check().map_err(|m| field("terrain", m))?;
        if let Some(p) = &self.push {
            p.check().map_err(|m| field("push", m))?;
        }
        let payload = self.payload.map(crate::world::disturb::check_payload).transpose()?;
        let friction = self.friction.map(crate::world::disturb::check_friction).transpose()?;

        let drive = self.drive(omega1)?;
        let mut duration = duration;
        if let Drive::Command(t) = &drive {
            if let Some(d) = &t.drive {
                let name = if self.cmd_timeline.is_some() { "cmd_timeline" } else { "cmd_schedule" };
                if let Some(g) = t.first_gait().filter(|g| *g != self.gait) {
                    return Err(field(name, format!("{}: the drive starts in the {g}, but the gait asked is the {}: give gait {g} (--gait {g})", t.source, self.gait)));
                }
                if self.push.is_some() {
                    return Err(field("push", format!("cannot be combined with a drive's timeline ({}), which holds its own pushes", t.source)));
                }
                // A drive ran until stopped: replayed, it runs to its end row (the same duration
                // as the drive's own, so that every figure is the drive's).
                if let Some(e) = d.end_s {
                    if duration_name == "duration" && self.duration.is_none() {
                        duration = MAX_DURATION_S;
                    }
                    if e > duration {
                        return Err(field(duration_name, format!("{duration} s ends before the drive's end row ({e} s)")));
                    }
                }
            }
        }
        Ok(Checked {
            gait: self.gait,
            omega1,
            omega1_field: if self.omega1.is_none() && omega1.is_some() { "gait.omega1" } else { "omega1" },
            drive,
            transition_tau,
            cfg,
            duration,
            substeps,
            seed,
            timestep,
            rate_hz,
            initial_amplitude,
            robot,
            terrain: self.terrain,
            push: self.push,
            payload,
            friction,
        })
    }

    /// Where the auto gait takes its speed from (`speed_ramp` or the velocity command
    /// `command`, exactly one), checked.
    pub fn auto_speed(&self, command: Option<CommandTimeline>) -> Result<AutoSpeed> {
        match (self.speed_ramp, command) {
            (Some(_), Some(_)) => {
                Err(field("auto_gait", "takes the speed from `speed_ramp` or from the velocity command (`cmd`, `cmd_schedule`), not both"))
            }
            (Some(r), None) => {
                positive("speed_ramp", r.start)?;
                positive("speed_ramp", r.end)?;
                Ok(AutoSpeed::Ramp(r))
            }
            (None, Some(c)) => Ok(AutoSpeed::Command(c)),
            (None, None) => Err(field("auto_gait", "needs `speed_ramp` A:B (m/s) or a velocity command (`cmd`, `cmd_schedule`)")),
        }
    }

    /// The one [`Drive`] of the spec's rhythm fields, each checked.
    fn drive(&self, omega1: Option<f64>) -> Result<Drive> {
        let command = self.command_timeline()?;
        let command_field = if self.cmd.is_some() {
            "cmd"
        } else if self.cmd_timeline.is_some() {
            "cmd_timeline"
        } else {
            "cmd_schedule"
        };
        if let Some(c) = &command {
            c.check().map_err(|m| field(command_field, m))?;
        }
        let pair = |name: &str, r: OmegaPair| -> Result<OmegaPair> {
            positive(name, r.start)?;
            positive(name, r.end)?;
            Ok(r)
        };
        if self.auto_gait {
            if let Some(name) = [
                (self.speed.is_some(), "speed"),
                (self.omega1.is_some() || omega1.is_some(), "omega1"),
                (self.omega1_ramp.is_some(), "omega1_ramp"),
                (!self.transitions.is_empty(), "transitions"),
            ]
            .iter()
            .find_map(|(given, n)| given.then_some(*n))
            {
                return Err(field("auto_gait", format!("chooses the gait and its omega1 itself: it cannot be combined with `{name}`")));
            }
            let by = self.auto_speed(command)?;
            let h = self.gait_hysteresis;
            if !(h.is_finite() && (0.0..=1.0).contains(&h)) {
                return Err(field("gait_hysteresis", format!("must be in [0, 1], got {h}")));
            }
            let map = self.gait_map.clone().ok_or_else(|| field("auto_gait", "needs `gait_map` (the output of quadcpg map --json)"))?;
            return Ok(Drive::AutoGait { by, map, hysteresis: h });
        }
        if self.gait_map.is_some() {
            return Err(field("gait_map", "is read only by `auto_gait`: give `auto_gait` too, or leave the map out"));
        }
        // The rhythm's sources, at most one.
        let ramp = self.omega1_ramp.is_some() || !self.transitions.is_empty();
        let given: Vec<&str> = [
            (self.speed.is_some(), "speed"),
            (self.speed_ramp.is_some(), "speed_ramp"),
            (ramp, if self.omega1_ramp.is_some() { "omega1_ramp" } else { "transitions" }),
            (command.is_some(), command_field),
        ]
        .iter()
        .filter_map(|(g, n)| g.then_some(*n))
        .collect();
        if given.len() > 1 {
            let why = if given.iter().any(|n| n.starts_with("cmd")) { " (the command sets the foot strokes at the gait's omega1)" } else { "" };
            return Err(field(
                given[0],
                format!("cannot be combined with {}: give one{why}", given[1..].iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")),
            ));
        }
        if let Some(v) = self.speed {
            return Ok(Drive::Speed(SpeedTarget::Hold(positive("speed", v)?)));
        }
        if let Some(r) = self.speed_ramp {
            return Ok(Drive::Speed(SpeedTarget::Ramp(pair("speed_ramp", r)?)));
        }
        if let Some(c) = command {
            return Ok(Drive::Command(c));
        }
        if ramp {
            let Some(r) = self.omega1_ramp else {
                let t = &self.transitions[0];
                return Err(field(
                    "transitions",
                    format!("{t} can never fire: ω₁ stays fixed without `omega1_ramp` A:B (a ramp through {} rad/s)", t.omega1),
                ));
            };
            let r = pair("omega1_ramp", r)?;
            let (lo, hi) = (r.start.min(r.end), r.start.max(r.end));
            for (i, t) in self.transitions.iter().enumerate() {
                if !(t.omega1.is_finite() && t.omega1 > lo && t.omega1 <= hi) {
                    return Err(field(
                        &format!("transitions[{i}]"),
                        format!("{t} can never fire: {} rad/s is outside the ramp {}:{} rad/s", t.omega1, r.start, r.end),
                    ));
                }
            }
            return Ok(Drive::Ramp { ramp: r, transitions: self.transitions.clone() });
        }
        Ok(Drive::Fixed)
    }
}
