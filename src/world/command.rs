//! Velocity commands: where the user wants the robot to go. A constant command
//! (`run --cmd VX[,VY[,YAW_RATE]]`) or a timeline of them (`run --cmd-schedule PATH`, CSV rows
//! `t,vx,vy,yaw_rate`, each held until the next row, or ramped linearly with `--cmd-ramp`).
//!
//! Units: vx forward and vy to the left in the robot's heading frame, m/s; yaw rate
//! counter-clockwise seen from above, rad/s. How the controller follows a command is in
//! [`crate::control`] (the foot strokes and the yaw-rate tracking).

use serde::{Deserialize, Serialize};
use std::path::Path;
use std::str::FromStr;

use crate::error::{Error, Result};

/// Largest commanded |vx|, |vy| (m/s) and |yaw rate| (rad/s) accepted: beyond any gait of a
/// Go1-class robot and well beyond MuJoCo Playground's Go1 joystick ranges (±1.5, ±0.8, ±1.2).
pub const LIMITS: [f64; 3] = [3.0, 2.0, 3.0];

/// One velocity command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Forward, m/s.
    pub vx_mps: f64,
    /// To the left, m/s.
    pub vy_mps: f64,
    /// Counter-clockwise, rad/s.
    pub yaw_rate_radps: f64,
}

impl Command {
    fn from_values(v: &[f64]) -> std::result::Result<Self, String> {
        let c = Command { vx_mps: v[0], vy_mps: v.get(1).copied().unwrap_or(0.0), yaw_rate_radps: v.get(2).copied().unwrap_or(0.0) };
        c.check()?;
        Ok(c)
    }

    /// Whether each component is finite and within its [`LIMITS`], however the command was
    /// given.
    pub fn check(&self) -> std::result::Result<(), String> {
        let names = ["vx", "vy", "yaw_rate"];
        for (k, x) in self.as_array().iter().enumerate() {
            if !x.is_finite() || x.abs() > LIMITS[k] {
                return Err(format!("{} must be finite and within ±{}, got {x}", names[k], LIMITS[k]));
            }
        }
        Ok(())
    }

    /// As an array [vx, vy, yaw rate].
    pub fn as_array(&self) -> [f64; 3] {
        [self.vx_mps, self.vy_mps, self.yaw_rate_radps]
    }
}

/// `VX[,VY[,YAW_RATE]]`.
impl FromStr for Command {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let parts: Vec<&str> = text.split(',').collect();
        let bad = || Error::input(format!("expects VX[,VY[,YAW_RATE]] (m/s, m/s, rad/s), got '{text}'"));
        if parts.is_empty() || parts.len() > 3 {
            return Err(bad());
        }
        let v: Vec<f64> = parts.iter().map(|p| p.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().map_err(|_| bad())?;
        Command::from_values(&v).map_err(Error::input)
    }
}

/// Commands over time: rows (t, command) with strictly increasing t ≥ 0. Before the first row
/// the first row holds; after the last, the last.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CommandTimeline {
    /// Where it came from: `--cmd` or the schedule's path.
    pub source: String,
    /// Linear between rows (else each row holds until the next).
    pub ramped: bool,
    /// (t s, command).
    pub rows: Vec<(f64, Command)>,
}

impl CommandTimeline {
    /// One command for the whole run.
    pub fn constant(c: Command) -> Self {
        CommandTimeline { source: "--cmd".into(), ramped: false, rows: vec![(0.0, c)] }
    }

    /// Parse a schedule: CSV `t,vx,vy,yaw_rate` (s, m/s, m/s, rad/s), an optional header line
    /// starting with `t`, `#` comments and blank lines allowed. Errors name `name:line`.
    pub fn parse(text: &str, name: &str, ramped: bool) -> Result<Self> {
        let mut rows: Vec<(f64, Command)> = Vec::new();
        // A spreadsheet's UTF-8 byte-order mark is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, line) in text.lines().enumerate() {
            let at = |msg: String| Error::input(format!("{name}:{}: {msg}", i + 1));
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if rows.is_empty() && cells.first().is_some_and(|c| c.eq_ignore_ascii_case("t")) {
                if cells != ["t", "vx", "vy", "yaw_rate"] {
                    return Err(at(format!("the header must be 't,vx,vy,yaw_rate', got '{line}'")));
                }
                continue;
            }
            let v: Vec<f64> = cells
                .iter()
                .map(|c| c.parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| at(format!("expected four numbers t,vx,vy,yaw_rate, got '{line}'")))?;
            if v.len() != 4 {
                return Err(at(format!("expected four numbers t,vx,vy,yaw_rate, got {} in '{line}'", v.len())));
            }
            let t = v[0];
            if !t.is_finite() || t < 0.0 {
                return Err(at(format!("t must be a finite time >= 0 s, got {t}")));
            }
            if let Some(&(prev, _)) = rows.last() {
                if t <= prev {
                    return Err(at(format!("t must increase from row to row, got {t} after {prev}")));
                }
            }
            rows.push((t, Command::from_values(&v[1..]).map_err(at)?));
        }
        if rows.is_empty() {
            return Err(Error::input(format!("{name}: no command rows (expected CSV t,vx,vy,yaw_rate)")));
        }
        Ok(CommandTimeline { source: name.into(), ramped, rows })
    }

    /// Whether the rows are a timeline, however it was given (a file, a spec's JSON, Python):
    /// at least one row, times finite, >= 0 and increasing, each command within [`LIMITS`].
    /// Errors name the row (`rows[2].t`: …).
    pub fn check(&self) -> std::result::Result<(), String> {
        if self.rows.is_empty() {
            return Err("rows: no command rows (at least one (t, command) row is needed)".into());
        }
        let mut prev = f64::NEG_INFINITY;
        for (i, (t, c)) in self.rows.iter().enumerate() {
            if !(t.is_finite() && *t >= 0.0) {
                return Err(format!("rows[{i}].t must be a finite time >= 0 s, got {t}"));
            }
            if *t <= prev {
                return Err(format!("rows[{i}].t must increase from row to row, got {t} after {prev}"));
            }
            prev = *t;
            c.check().map_err(|m| format!("rows[{i}]: {m}"))?;
        }
        Ok(())
    }

    /// Read and parse a schedule file.
    pub fn from_file(path: &Path, ramped: bool) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("cannot read the command schedule {}: {e}", path.display())))?;
        Self::parse(&text, &path.display().to_string(), ramped)
    }

    /// The command at time `t`, s.
    pub fn at(&self, t: f64) -> Command {
        let rows = &self.rows;
        // Index of the last row with t_row <= t (rows are few: a linear scan).
        let k = rows.iter().rposition(|(tr, _)| *tr <= t);
        match k {
            None => rows[0].1,
            Some(k) if !self.ramped || k + 1 == rows.len() => rows[k].1,
            Some(k) => {
                let ((t0, a), (t1, b)) = (rows[k], rows[k + 1]);
                let w = (t - t0) / (t1 - t0);
                let lerp = |x: f64, y: f64| x + w * (y - x);
                Command {
                    vx_mps: lerp(a.vx_mps, b.vx_mps),
                    vy_mps: lerp(a.vy_mps, b.vy_mps),
                    yaw_rate_radps: lerp(a.yaw_rate_radps, b.yaw_rate_radps),
                }
            }
        }
    }

    /// The mean command over [t0, t1] (trapezoid rule on 32 intervals; exact for ramps, and for
    /// held rows to within one interval's share at a row change).
    pub fn mean(&self, t0: f64, t1: f64) -> Command {
        if t1 <= t0 {
            return self.at(t0);
        }
        let n = 32;
        let mut s = [0.0; 3];
        for k in 0..=n {
            let w = if k == 0 || k == n { 0.5 } else { 1.0 };
            let c = self.at(t0 + (t1 - t0) * k as f64 / n as f64).as_array();
            for j in 0..3 {
                s[j] += w * c[j];
            }
        }
        let s = s.map(|x| x / n as f64);
        Command { vx_mps: s[0], vy_mps: s[1], yaw_rate_radps: s[2] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmd_parses_one_to_three_numbers() {
        assert_eq!("0.5".parse::<Command>().unwrap(), Command { vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0 });
        assert_eq!("0.5,-0.2,0.3".parse::<Command>().unwrap().as_array(), [0.5, -0.2, 0.3]);
        for bad in ["", "a", "1,2,3,4", "9", "0,0,nan", "0,,1"] {
            assert!(bad.parse::<Command>().is_err(), "{bad}");
        }
    }

    #[test]
    fn schedule_holds_or_ramps_between_rows() {
        let text = "t,vx,vy,yaw_rate\n# forward, then turn\n0,0.5,0,0\n10,0.5,0,0.5\n\n20,0,0.2,0\n";
        let held = CommandTimeline::parse(text, "s.csv", false).unwrap();
        assert_eq!(held.at(5.0).yaw_rate_radps, 0.0);
        assert_eq!(held.at(15.0).yaw_rate_radps, 0.5);
        assert_eq!(held.at(99.0).vy_mps, 0.2);
        let ramped = CommandTimeline::parse(text, "s.csv", true).unwrap();
        assert!((ramped.at(15.0).yaw_rate_radps - 0.25).abs() < 1e-12);
        assert!((ramped.at(15.0).vx_mps - 0.25).abs() < 1e-12);
        // The mean of a ramp is its midpoint value.
        assert!((ramped.mean(10.0, 20.0).vy_mps - 0.1).abs() < 1e-12);
    }

    #[test]
    fn schedule_errors_name_file_and_line() {
        let e = CommandTimeline::parse("t,vx,vy,yaw_rate\n0,0.5,0,0\n1,0.5,0\n", "s.csv", false).unwrap_err().to_string();
        assert!(e.starts_with("s.csv:3: "), "{e}");
        let e = CommandTimeline::parse("0,0.5,0,0\n0,0.5,0,0\n", "s.csv", false).unwrap_err().to_string();
        assert!(e.starts_with("s.csv:2: ") && e.contains("increase"), "{e}");
        let e = CommandTimeline::parse("0,0.5,x,0\n", "s.csv", false).unwrap_err().to_string();
        assert!(e.starts_with("s.csv:1: "), "{e}");
        let e = CommandTimeline::parse("0,0.5,0,7\n", "s.csv", false).unwrap_err().to_string();
        assert!(e.starts_with("s.csv:1: yaw_rate"), "{e}");
        assert!(CommandTimeline::parse("# nothing\n", "s.csv", false).is_err());
    }
}
