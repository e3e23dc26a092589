//! What a run is asked to do, as plain values: the first room of the library layer.
//!
//! A [`RunSpec`] is what the `run` flags, a script or a Python binding say about one run (serde,
//! no command-line types); [`crate::plan::prepare`] merges it with the config file and the presets into one
//! validated plan. The small value types here ([`OmegaPair`], [`Grid`], [`TransitionAt`]) parse
//! the command line's `A:B`, `START:STOP:STEP` and `GAIT@W` through [`FromStr`], so the flag
//! parser rejects a malformed value at once and a library caller never formats strings.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::str::FromStr;

pub mod config;
pub mod gate;

use crate::error::{finite, Error, Result};
use crate::gait::Gait;
use config::ConfigFile;

/// Default simulated time of a run, s.
pub const DEFAULT_DURATION_S: f64 = 20.0;
/// Default relaxation time of a scheduled gait transition (`--transition`), s.
pub const DEFAULT_TRANSITION_TAU_S: f64 = 0.5;
/// Default relaxation time of the auto gait's changes (`--auto-gait`), s: the speed drive's
/// changes go through faster gaits (the gallops' strides are 0.25-0.3 s), and lock in 2-6
/// strides at 0.2 s against 5-11 at 0.5 (docs/energy.md, "Changing gait where it is cheapest").
pub const DEFAULT_AUTO_GAIT_TAU_S: f64 = 0.2;
/// Default hysteresis of `--auto-gait`.
pub const DEFAULT_GAIT_HYSTERESIS: f64 = 0.1;
/// Default seed of the CPG's initial state.
pub const DEFAULT_SEED: u64 = 1;

/// One run, as asked for. Every field is optional except the gait; what is missing comes from
/// the config file ([`RunSpec::config`], then [`RunSpec::overrides`]) and then the gait's preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSpec {
    /// The gait (default trot).
    pub gait: Gait,
    /// CPG base frequency ω₁, rad/s (default: the preset steps at its own rhythm).
    pub omega1: Option<f64>,
    /// Simulated time, s (default: the config's, else [`DEFAULT_DURATION_S`]).
    pub duration: Option<f64>,
    /// MJCF model (default: the built-in Go1-class model).
    pub model: Option<PathBuf>,
    /// TOML name mapping of another quadruped model (needs `model`).
    pub robot: Option<PathBuf>,
    /// TOML run configuration file.
    pub config: Option<PathBuf>,
    /// Config fields given in place, applied over the file's (for scripts: no file needed).
    pub overrides: ConfigFile,
    /// Seed of the CPG's initial state (default: the config's, else [`DEFAULT_SEED`]).
    pub seed: Option<u64>,
    /// Physics timestep, s (default: the config's, else the model's).
    pub timestep: Option<f64>,
    /// Physics steps per control tick (default: the config's, else 1).
    pub substeps: Option<u32>,
    /// Ramp ω₁ linearly from A to B (rad/s) over the run.
    pub omega1_ramp: Option<OmegaPair>,
    /// Gait changes at given ω₁ (need an ω₁ ramp that reaches them).
    pub transitions: Vec<TransitionAt>,
    /// Relaxation time of the parameters during a gait change, s (default:
    /// [`DEFAULT_TRANSITION_TAU_S`], with `auto_gait` [`DEFAULT_AUTO_GAIT_TAU_S`]).
    pub transition_tau: Option<f64>,
    /// Hold this forward speed (m/s) by adjusting ω₁ in closed loop.
    pub speed: Option<f64>,
    /// Keep a model without ground as it is (else a plane is added at z = 0).
    pub no_floor: bool,
    /// A constant velocity command (vx, vy, yaw rate).
    pub cmd: Option<crate::world::command::Command>,
    /// A timeline of velocity commands (CSV `t,vx,vy,yaw_rate`).
    pub cmd_schedule: Option<PathBuf>,
    /// Ramp linearly between the schedule's rows (else each holds until the next).
    pub cmd_ramp: bool,
    /// The velocity commands as read: [`RunSpec::with_inputs_read`] reads `cmd_schedule` into
    /// it once (a library caller may also give one in place of `cmd`/`cmd_schedule`).
    pub cmd_timeline: Option<crate::world::command::CommandTimeline>,
    /// The ground (default flat).
    pub terrain: crate::world::terrain::Terrain,
    /// Periodic pushes on the base.
    pub push: Option<crate::world::disturb::PushSpec>,
    /// A mass fixed on the trunk, kg.
    pub payload: Option<f64>,
    /// Every contact's sliding friction.
    pub friction: Option<f64>,
    /// Ramp the commanded speed from A to B (m/s) over the run.
    pub speed_ramp: Option<OmegaPair>,
    /// Under a speed ramp, the gait in force is the cheapest at the commanded speed (needs
    /// `gait_map`).
    pub auto_gait: bool,
    /// The energy map (`quadcpg map --json`) that `auto_gait` chooses from.
    pub gait_map: Option<PathBuf>,
    /// `auto_gait`'s hysteresis: the gait in force stays while it costs at most this fraction
    /// more than the cheapest.
    pub gait_hysteresis: f64,
}

impl Default for RunSpec {
    fn default() -> Self {
        RunSpec {
            gait: Gait::Trot,
            omega1: None,
            duration: None,
            model: None,
            robot: None,
            config: None,
            overrides: ConfigFile::default(),
            seed: None,
            timestep: None,
            substeps: None,
            omega1_ramp: None,
            transitions: Vec::new(),
            transition_tau: None,
            speed: None,
            no_floor: false,
            cmd: None,
            cmd_schedule: None,
            cmd_ramp: false,
            cmd_timeline: None,
            terrain: crate::world::terrain::Terrain::Flat,
            push: None,
            payload: None,
            friction: None,
            speed_ramp: None,
            auto_gait: false,
            gait_map: None,
            gait_hysteresis: DEFAULT_GAIT_HYSTERESIS,
        }
    }
}

impl RunSpec {
    /// The velocity commands of this spec (`cmd`, `cmd_schedule` [`cmd_ramp`], or
    /// `cmd_timeline`), if any.
    pub fn command_timeline(&self) -> Result<Option<crate::world::command::CommandTimeline>> {
        if self.cmd_ramp && self.cmd_schedule.is_none() {
            return Err(Error::field("cmd_ramp", "needs `cmd_schedule` (the rows to ramp between)"));
        }
        let given = self.cmd.is_some() as u8 + self.cmd_schedule.is_some() as u8 + self.cmd_timeline.is_some() as u8;
        if given > 1 {
            let names: Vec<&str> =
                [(self.cmd.is_some(), "cmd"), (self.cmd_schedule.is_some(), "cmd_schedule"), (self.cmd_timeline.is_some(), "cmd_timeline")]
                    .iter()
                    .filter_map(|(g, n)| g.then_some(*n))
                    .collect();
            return Err(Error::field(
                names[0],
                format!("cannot be combined with {}: give one", names[1..].iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")),
            ));
        }
        Ok(match (&self.cmd, &self.cmd_schedule) {
            (Some(c), _) => Some(crate::world::command::CommandTimeline::constant(*c)),
            (None, Some(p)) => Some(crate::world::command::CommandTimeline::from_file(p, self.cmd_ramp)?),
            (None, None) => self.cmd_timeline.clone(),
        })
    }

    /// `gait` for `duration` s on the built-in model, everything else at its default.
    pub fn for_gait(gait: Gait, duration: f64) -> Self {
        RunSpec { gait, duration: Some(duration), ..RunSpec::default() }
    }

    /// This spec with its input files read: the config file into `overrides` (the file's
    /// fields under the ones given in place, as [`crate::plan::prepare`] merges them) and
    /// `config` cleared, the command schedule into `cmd_timeline` and `cmd_schedule` cleared.
    /// For whatever prepares many runs of one spec (experiments, the auto gait): each file is
    /// read once, so a pipe (`--config <(…)`), which can be read only once, serves every run.
    pub fn with_inputs_read(mut self) -> Result<Self> {
        if let Some(p) = self.config.take() {
            self.overrides = ConfigFile::from_file(&p)?.merged(&self.overrides);
        }
        if self.cmd_schedule.is_some() {
            self.cmd_timeline = self.command_timeline()?;
            self.cmd_schedule = None;
            self.cmd_ramp = false;
        }
        Ok(self)
    }

    /// The same run at ω₁ = `omega1` rad/s.
    pub fn with_omega1(mut self, omega1: f64) -> Self {
        self.omega1 = Some(omega1);
        self
    }
}

/// Two numbers `A:B` (e.g. the ω₁ ramp's start and end, rad/s), both finite.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OmegaPair {
    pub start: f64,
    pub end: f64,
}

impl FromStr for OmegaPair {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let bad = || Error::input(format!("expects A:B with two numbers, got '{text}'"));
        let (a, b) = text.split_once(':').ok_or_else(bad)?;
        let start: f64 = a.trim().parse().map_err(|_| bad())?;
        let end: f64 = b.trim().parse().map_err(|_| bad())?;
        finite("A", start)?;
        finite("B", end)?;
        Ok(OmegaPair { start, end })
    }
}

impl std::fmt::Display for OmegaPair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.start, self.end)
    }
}

/// A gait change `GAIT@W`: change to `gait` when ω₁ reaches `omega1` rad/s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransitionAt {
    pub gait: Gait,
    /// rad/s
    pub omega1: f64,
}

impl FromStr for TransitionAt {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let (g, w) = text.split_once('@').ok_or_else(|| Error::input(format!("expects GAIT@W, got '{text}'")))?;
        let omega1: f64 = w.trim().parse().map_err(|_| Error::input(format!("expects GAIT@W with W a number, got '{text}'")))?;
        finite("W", omega1)?;
        Ok(TransitionAt { gait: g.trim().parse()?, omega1 })
    }
}

impl std::fmt::Display for TransitionAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}", self.gait, self.omega1)
    }
}

/// STOP is part of a grid when it is within this fraction of STEP of a grid point.
pub const GRID_TOLERANCE: f64 = 1e-9;

/// A grid `START:STOP:STEP` (rad/s): START + i·STEP, i = 0, 1, …, up to STOP inclusive within
/// [`GRID_TOLERANCE`]·STEP (the last point is then STOP exactly).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
}

impl FromStr for Grid {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let parts: Vec<&str> = text.split(':').collect();
        if parts.len() != 3 {
            return Err(Error::input(format!("must be START:STOP:STEP (rad/s), got '{text}'")));
        }
        let num = |name: &str, s: &str| -> Result<f64> {
            let v: f64 = s.trim().parse().map_err(|_| Error::input(format!("{name} must be a number, got '{s}'")))?;
            finite(name, v)
        };
        let grid = Grid { start: num("START", parts[0])?, stop: num("STOP", parts[1])?, step: num("STEP", parts[2])? };
        grid.check()?;
        Ok(grid)
    }
}

impl std::fmt::Display for Grid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.start, self.stop, self.step)
    }
}

impl Grid {
    fn check(&self) -> Result<()> {
        for (name, v) in [("START", self.start), ("STOP", self.stop), ("STEP", self.step)] {
            finite(name, v)?;
        }
        if self.step <= 0.0 {
            return Err(Error::input(format!("STEP must be > 0, got {}", self.step)));
        }
        if self.stop < self.start {
            return Err(Error::input(format!("STOP ({}) must not be less than START ({})", self.stop, self.start)));
        }
        Ok(())
    }

    /// The grid's points, at most `limit` of them (else an error saying so).
    pub fn points(&self, limit: usize) -> Result<Vec<f64>> {
        self.check()?;
        let span = (self.stop - self.start) / self.step;
        if !span.is_finite() || span + 1.0 > limit as f64 {
            return Err(Error::input(format!("{self} gives more than {limit} points")));
        }
        let n = (span + GRID_TOLERANCE).floor() as usize + 1;
        Ok((0..n)
            .map(|i| {
                let w = self.start + i as f64 * self.step;
                if (w - self.stop).abs() <= GRID_TOLERANCE * self.step {
                    self.stop
                } else {
                    w
                }
            })
            .collect())
    }
}

/// Parse `NAME[,NAME…]`, check every name, and return them sorted by name and without repeats.
pub fn parse_gaits(text: &str) -> Result<Vec<Gait>> {
    let mut names = Vec::new();
    for name in text.split(',').map(str::trim) {
        if name.is_empty() {
            return Err(Error::input(format!("empty gait name in '{text}'")));
        }
        names.push(name.parse::<Gait>()?);
    }
    names.sort();
    names.dedup();
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_grid_transition_parse() {
        assert_eq!("10:-5".parse::<OmegaPair>().unwrap(), OmegaPair { start: 10.0, end: -5.0 });
        assert!("10".parse::<OmegaPair>().unwrap_err().to_string().contains("A:B"));
        assert!("nan:1".parse::<OmegaPair>().is_err());
        let t: TransitionAt = "trot@13.5".parse().unwrap();
        assert_eq!((t.gait, t.omega1), (Gait::Trot, 13.5));
        assert!("trot".parse::<TransitionAt>().unwrap_err().to_string().contains("GAIT@W"));
        assert!("nosuch@1".parse::<TransitionAt>().unwrap_err().to_string().contains("unknown gait"));
        let g: Grid = "1:2:0.25".parse().unwrap();
        assert_eq!(g.points(100).unwrap(), vec![1.0, 1.25, 1.5, 1.75, 2.0]);
        // 0.1 steps do not land on 0.3 exactly; STOP is still the last point, exactly.
        assert_eq!(*"0:0.3:0.1".parse::<Grid>().unwrap().points(10).unwrap().last().unwrap(), 0.3);
        assert!("1:2:0".parse::<Grid>().is_err());
        assert!("2:1:1".parse::<Grid>().is_err());
        assert!("0:1e9:1".parse::<Grid>().unwrap().points(1000).is_err());
    }

    #[test]
    fn spec_round_trips_through_json() {
        let mut s = RunSpec::for_gait(Gait::Walk, 5.0);
        s.omega1_ramp = Some(OmegaPair { start: 11.0, end: 15.7 });
        s.transitions.push(TransitionAt { gait: Gait::Trot, omega1: 13.5 });
        let text = serde_json::to_string(&s).unwrap();
        assert_eq!(serde_json::from_str::<RunSpec>(&text).unwrap(), s);
        // Unknown fields are errors; missing ones take defaults.
        assert!(serde_json::from_str::<RunSpec>(r#"{"gait": "trot", "duraton": 3}"#).is_err());
        assert_eq!(serde_json::from_str::<RunSpec>(r#"{"duration": 3}"#).unwrap().gait, Gait::Trot);
    }
}
