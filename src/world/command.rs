//! Velocity commands: where the user wants the robot to go. A constant command
//! (`run --cmd VX[,VY[,YAW_RATE]]`) or a timeline of them (`run --cmd-schedule PATH`, CSV rows
//! `t,vx,vy,yaw_rate`, each held until the next row, or ramped linearly with `--cmd-ramp`).
//!
//! A drive's timeline (`quadcpg drive` writes one next to its recording) has two more columns,
//! `t,vx,vy,yaw_rate,gait,event`: the gait in force from the row on (a change goes through the
//! designed transition, as `--transition`), and an event of that instant, empty, a push
//! `push:DV_MPS:DIRECTION_DEG:DURATION_S` (direction in the world frame, counter-clockwise from
//! +x) or `end` (the run stops there). `run --cmd-schedule` replays it bit for bit.
//!
//! Units: vx forward and vy to the left in the robot's heading frame, m/s; yaw rate
//! counter-clockwise seen from above, rad/s. How the controller follows a command is in
//! [`crate::control`] (the foot strokes and the yaw-rate tracking).

use serde::{Deserialize, Serialize};
use std::path::Path;
use std::str::FromStr;

use crate::error::{Error, Result};
use crate::gait::Gait;
use crate::world::disturb::Push;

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
    /// A drive's gait changes, pushes and end (the two extra columns); `None` for a plain
    /// schedule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<DriveEvents>,
}

/// What a drive's timeline holds beside the velocity commands.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DriveEvents {
    /// The gait in force from each row on, one per row of [`CommandTimeline::rows`].
    pub gaits: Vec<Gait>,
    /// The pushes, in time order (each starts at its row's time).
    pub pushes: Vec<Push>,
    /// The run ends at this time, s (the start of the tick it was stopped at); not a row.
    pub end_s: Option<f64>,
}

/// The header of a drive's timeline.
pub const DRIVE_HEADER: &str = "t,vx,vy,yaw_rate,gait,event";

/// `push:DV:DIR:DURATION`.
fn parse_push(t: f64, cell: &str) -> std::result::Result<Push, String> {
    let bad = || format!("a push is push:DV_MPS:DIRECTION_DEG:DURATION_S, got '{cell}'");
    let parts: Vec<&str> = cell.split(':').collect();
    if parts.len() != 4 || parts[0] != "push" {
        return Err(bad());
    }
    let v: Vec<f64> = parts[1..].iter().map(|x| x.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().map_err(|_| bad())?;
    let p = Push { t_s: t, dv_mps: v[0], direction_deg: v[1], duration_s: v[2] };
    if !(p.dv_mps.is_finite() && (0.0..=10.0).contains(&p.dv_mps)) {
        return Err(format!("a push's DV_MPS must be in [0, 10] m/s, got {}", p.dv_mps));
    }
    if !p.direction_deg.is_finite() {
        return Err(format!("a push's DIRECTION_DEG must be finite, got {}", p.direction_deg));
    }
    if !(p.duration_s.is_finite() && p.duration_s > 0.0 && p.duration_s <= 10.0) {
        return Err(format!("a push's DURATION_S must be in (0, 10] s, got {}", p.duration_s));
    }
    Ok(p)
}

impl CommandTimeline {
    /// One command for the whole run.
    pub fn constant(c: Command) -> Self {
        CommandTimeline { source: "--cmd".into(), ramped: false, rows: vec![(0.0, c)], drive: None }
    }

    /// A drive's timeline that starts with command `c` in `gait` (rows are added as it goes:
    /// [`CommandTimeline::push_row`]).
    pub fn drive_start(source: &str, c: Command, gait: Gait) -> Self {
        CommandTimeline { source: source.into(), ramped: false, rows: vec![(0.0, c)], drive: Some(DriveEvents { gaits: vec![gait], ..Default::default() }) }
    }

    /// Add a drive's row at `t` (s, not before the last row; a row at the last row's time
    /// replaces it): command `c` in `gait`, with a push. Returns whether the push was taken (one
    /// push per instant).
    pub fn push_row(&mut self, t: f64, c: Command, gait: Gait, push: Option<Push>) -> bool {
        let d = self.drive.get_or_insert_with(Default::default);
        let same = self.rows.last().is_some_and(|r| r.0 == t);
        if same {
            self.rows.pop();
            d.gaits.pop();
        }
        self.rows.push((t, c));
        d.gaits.push(gait);
        match push {
            Some(p) if !d.pushes.last().is_some_and(|q| q.t_s == t) => {
                d.pushes.push(Push { t_s: t, ..p });
                true
            }
            _ => false,
        }
    }

    /// The gait a drive's timeline starts in.
    pub fn first_gait(&self) -> Option<Gait> {
        self.drive.as_ref().and_then(|d| d.gaits.first().copied())
    }

    /// The timeline as the CSV that [`CommandTimeline::parse`] reads back exactly (numbers in
    /// their shortest form that parses to the same bits): a drive's with its two extra
    /// columns. `comment` lines go first, each after `# `.
    pub fn to_csv(&self, comment: &[String]) -> String {
        let mut out = String::new();
        for c in comment {
            out.push_str(&format!("# {c}\n"));
        }
        match &self.drive {
            None => {
                out.push_str("t,vx,vy,yaw_rate\n");
                for (t, c) in &self.rows {
                    out.push_str(&format!("{t},{},{},{}\n", c.vx_mps, c.vy_mps, c.yaw_rate_radps));
                }
            }
            Some(d) => {
                out.push_str(DRIVE_HEADER);
                out.push('\n');
                for (i, (t, c)) in self.rows.iter().enumerate() {
                    let event = match d.pushes.iter().find(|p| p.t_s == *t) {
                        Some(p) => format!("push:{}:{}:{}", p.dv_mps, p.direction_deg, p.duration_s),
                        None => String::new(),
                    };
                    out.push_str(&format!("{t},{},{},{},{},{event}\n", c.vx_mps, c.vy_mps, c.yaw_rate_radps, d.gaits[i]));
                }
                if let (Some(e), Some((_, c)), Some(g)) = (d.end_s, self.rows.last(), d.gaits.last()) {
                    out.push_str(&format!("{e},{},{},{},{g},end\n", c.vx_mps, c.vy_mps, c.yaw_rate_radps));
                }
            }
        }
        out
    }

    /// Parse a schedule: CSV `t,vx,vy,yaw_rate` (s, m/s, m/s, rad/s), an optional header line
    /// starting with `t`, `#` comments and blank lines allowed. Errors name `name:line`.
    pub fn parse(text: &str, name: &str, ramped: bool) -> Result<Self> {
        let mut rows: Vec<(f64, Command)> = Vec::new();
        let mut drive: Option<DriveEvents> = None;
        // A spreadsheet's UTF-8 byte-order mark is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, line) in text.lines().enumerate() {
            let at = |msg: String| Error::input(format!("{name}:{}: {msg}", i + 1));
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let mut cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if rows.is_empty() && drive.is_none() && cells.first().is_some_and(|c| c.eq_ignore_ascii_case("t")) {
                if cells == DRIVE_HEADER.split(',').collect::<Vec<_>>() {
                    if ramped {
                        return Err(at("a drive's timeline (gait and event columns) holds each row: it cannot be ramped".into()));
                    }
                    drive = Some(DriveEvents::default());
                } else if cells != ["t", "vx", "vy", "yaw_rate"] {
                    return Err(at(format!("the header must be 't,vx,vy,yaw_rate' (or '{DRIVE_HEADER}'), got '{line}'")));
                }
                continue;
            }
            if let Some(d) = &mut drive {
                if cells.len() != 6 {
                    return Err(at(format!("expected six cells {DRIVE_HEADER}, got {} in '{line}'", cells.len())));
                }
                if d.end_s.is_some() {
                    return Err(at("no row may follow the `end` row".into()));
                }
                let event = cells.pop().unwrap_or_default();
                let gait = cells.pop().unwrap_or_default();
                let gait = gait.parse::<Gait>().map_err(|e| at(format!("gait: {e}")))?;
                let t: f64 = cells[0].parse().map_err(|_| at(format!("t must be a number, got '{}'", cells[0])))?;
                match event {
                    "" => {}
                    // The end marks a time, not a command: the row's other cells repeat the
                    // last row's.
                    "end" => {
                        if !(t.is_finite() && rows.last().is_some_and(|r| t >= r.0)) {
                            return Err(at(format!("the end must be a finite time not before the last row's, got {t}")));
                        }
                        d.end_s = Some(t);
                        continue;
                    }
                    e => d.pushes.push(parse_push(t, e).map_err(at)?),
                }
                d.gaits.push(gait);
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
        Ok(CommandTimeline { source: name.into(), ramped, rows, drive })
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
        if let Some(d) = &self.drive {
            if self.ramped {
                return Err("drive: a drive's timeline cannot be ramped".into());
            }
            if d.gaits.len() != self.rows.len() {
                return Err(format!("drive.gaits: one gait per row is needed, got {} for {} rows", d.gaits.len(), self.rows.len()));
            }
            if let Some(g) = d.gaits.iter().find(|g| **g == Gait::Paper) {
                return Err(format!("drive.gaits: the {g} is not a gait to drive"));
            }
            let mut prev = f64::NEG_INFINITY;
            for (i, p) in d.pushes.iter().enumerate() {
                if !self.rows.iter().any(|r| r.0 == p.t_s) || p.t_s <= prev {
                    return Err(format!("drive.pushes[{i}]: each push starts at a row's time, in time order (t = {})", p.t_s));
                }
                prev = p.t_s;
            }
            if let Some(e) = d.end_s {
                if !(e.is_finite() && e >= self.rows.last().map_or(0.0, |r| r.0)) {
                    return Err(format!("drive.end_s: the end ({e} s) must be finite and not before the last row"));
                }
            }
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
