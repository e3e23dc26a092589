//! `quadcpg drive`: drive the robot from the keyboard, in real time.
//!
//! The run is paced to the wall clock (as `run --realtime`) and runs until Esc. Keys set the
//! velocity command, change the gait through the designed transition, push the robot and start
//! a new run; a status line at the bottom shows the gait, the commanded and the measured
//! velocity and the verdict so far. Every key's effect is a row of the drive's command timeline,
//! stamped with the control tick it took effect at ([`quadcpg::sim::LiveEvent`]); the timeline
//! is written next to the recording, and `run --cmd-schedule THAT` replays the drive bit for
//! bit.
//!
//! The keys ([`Driver::key`]):
//!
//! | key | does |
//! |---|---|
//! | W / ↑, S / ↓ | forward speed ± [`STEP_V`] |
//! | A / ←, D / → | sideways speed (left +) ± [`STEP_V`] |
//! | Q, E | yaw rate (counter-clockwise +) ± [`STEP_YAW`] |
//! | space | stop: every component 0 |
//! | 1 … 8 | gait: walk, walk-diagonal, trot, pace, bound, gallop-transverse, gallop-rotary, pronk |
//! | P | push: `--push-dv` m/s (default [`PUSH_DV`]) over [`PUSH_S`] s, from the robot's right |
//! | R | end this run (its files finished) and start a new one |
//! | Esc, Ctrl-C | end the run and quit |
//!
//! The terminal is in raw mode while the drive runs (crossterm's), and restored on every way
//! out: the normal end, an error, a panic (a hook), Ctrl-C (a key in raw mode), SIGINT, SIGTERM
//! or SIGHUP (a closed terminal: the run ends at the next tick and the files are finished).
//! Without a terminal (`--keys FILE` aside) the drive says so and exits 2.

use clap::Args;
use std::io::{IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Instant;

use quadcpg::error::{Error, Result};
use quadcpg::gait::Gait;
use quadcpg::plan;
use quadcpg::record::{output, Frame, Recorder, Recorders};
use quadcpg::sim::{Ending, LiveEvent, LiveInput, Sim, Summary};
use quadcpg::world::command::{Command, CommandTimeline, LIMITS};

use super::run::{McapFlags, RerunFlags, RunArgs};

/// A key's step of the forward and sideways speed, m/s.
pub const STEP_V: f64 = 0.1;
/// A key's step of the yaw rate, rad/s.
pub const STEP_YAW: f64 = 0.2;
/// The push of P: velocity change (m/s, `--push-dv`) and duration (s), a 0.1 s kick as
/// `robustness --max-kick` gives (the smallest largest kick any gait survived there was
/// 0.62 m/s, the walk's).
pub const PUSH_DV: f64 = 0.5;
pub const PUSH_S: f64 = 0.1;
/// The status line is redrawn at most this often, s of wall clock.
const STATUS_PERIOD_S: f64 = 0.1;
/// The verdict so far is recomputed this often, s of wall clock.
const VERDICT_PERIOD_S: f64 = 1.0;

#[derive(Args, Debug, Clone)]
pub struct DriveArgs {
    /// Gait to start in: walk, walk-diagonal, trot, pace, bound, gallop-transverse, gallop-rotary, pronk.
    #[arg(long, default_value = "trot", value_parser = clap::value_parser!(Gait))]
    pub gait: Gait,
    /// CPG base frequency ω₁ of the starting gait, rad/s [default: the gait's].
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    pub omega1: Option<f64>,
    /// End the run after S s of sim time [default: run until Esc].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub models: super::ModelFlags,
    #[command(flatten)]
    pub world: super::WorldFlags,
    /// TOML run configuration (docs/configuration.md).
    #[arg(long, value_name = "PATH")]
    pub config: Option<PathBuf>,
    /// Write the summary of the (last) run as JSON.
    #[arg(long, value_name = "PATH")]
    pub summary_json: Option<PathBuf>,
    /// Seed of the CPG's initial state [default: the config's, else 1].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Physics timestep, s [default: the config's, else the model's].
    #[arg(long, value_name = "DT", allow_negative_numbers = true)]
    pub timestep: Option<f64>,
    /// Physics steps per control tick [default: the config's, else 1].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub substeps: Option<u32>,
    /// Relaxation time of the parameters during a gait change, s [default: 0.5].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub transition_tau: Option<f64>,
    /// X times real time [default: 1].
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// Overwrite existing output files.
    #[arg(long, short)]
    pub force: bool,
    /// Do not save the default recording under runs/ when no sink is given.
    #[arg(long)]
    pub no_record: bool,
    /// The velocity change of P's push, m/s (0.1 s from the robot's right).
    #[arg(long, value_name = "DV", default_value_t = PUSH_DV, allow_negative_numbers = true)]
    pub push_dv: f64,
    /// Write the drive's command timeline here [default: next to the recording, NAME.timeline.csv].
    #[arg(long, value_name = "PATH")]
    pub timeline: Option<PathBuf>,
    /// Serve the run live to Foxglove (WebSocket) at ADDR [default: 127.0.0.1:8765]: the
    /// recording's channels, and /cmd_vel (geometry_msgs/Twist, JSON) and the parameter `gait`
    /// to drive it (with --foxglove, no terminal is needed).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Read the keys from a file instead of the terminal: one `T KEY` per line (sim time in s;
    /// w a s d q e up down left right space 1-8 p r esc).
    #[arg(long, value_name = "PATH")]
    pub keys: Option<PathBuf>,
    #[command(flatten)]
    pub rerun: RerunFlags,
    #[command(flatten)]
    pub mcap: McapFlags,
}

/// A key of the drive, as the terminal or a key file gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    Char(char),
    Up,
    Down,
    Left,
    Right,
    Space,
    Esc,
    /// Ctrl-C in raw mode, or the terminal closed.
    Quit,
}

impl std::str::FromStr for Key {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "up" => Key::Up,
            "down" => Key::Down,
            "left" => Key::Left,
            "right" => Key::Right,
            "space" => Key::Space,
            "esc" => Key::Esc,
            k if k.chars().count() == 1 => Key::Char(k.chars().next().unwrap_or(' ')),
            _ => return Err(format!("unknown key '{s}' (w a s d q e up down left right space 1-8 p r esc)")),
        })
    }
}

/// The keys in the bytes a terminal in raw mode sends: letters and digits as they are, the
/// arrows as `ESC [ A` … `ESC [ D` (or `ESC O A` …), a lone ESC as Esc, Ctrl-C (0x03) as quit.
pub fn keys_of(bytes: &[u8]) -> Vec<Key> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if b == 0x1b && i + 2 < bytes.len() && (bytes[i + 1] == b'[' || bytes[i + 1] == b'O') {
            let k = match bytes[i + 2] {
                b'A' => Some(Key::Up),
                b'B' => Some(Key::Down),
                b'C' => Some(Key::Right),
                b'D' => Some(Key::Left),
                _ => None,
            };
            out.extend(k);
            i += 3;
            continue;
        }
        match b {
            0x1b => out.push(Key::Esc),
            0x03 | 0x04 => out.push(Key::Quit),
            b' ' => out.push(Key::Space),
            b if b.is_ascii_alphanumeric() => out.push(Key::Char(b.to_ascii_lowercase() as char)),
            _ => {}
        }
        i += 1;
    }
    out
}

/// What a key asks of the drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Apply this at the next tick.
    Live(LiveEvent),
    /// End this run and start a new one.
    Reset,
    /// End the run and quit.
    Quit,
    /// Nothing (an unbound key, or a command already at its limit).
    Nothing,
}

/// The keyboard's state: the command being set and the gait asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Driver {
    pub cmd: Command,
    pub gait: Gait,
    /// The robot's heading, rad (the push comes from its right).
    pub heading: f64,
    /// P's velocity change, m/s.
    pub push_dv: f64,
}

impl Driver {
    pub fn new(gait: Gait, push_dv: f64) -> Self {
        Driver { cmd: Command::default(), gait, heading: 0.0, push_dv }
    }

    /// What key `k` does (see the module's table), the driver's state updated.
    pub fn key(&mut self, k: Key) -> Outcome {
        let step = |x: &mut f64, d: f64, limit: f64| -> bool {
            // In whole steps, n / (1 / step) (0.3 after three presses, not 0.30000000000000004).
            let per = (1.0 / d.abs()).round();
            let n = (*x * per).round() + d.signum();
            let y = (n / per).clamp(-limit, limit);
            let changed = y != *x;
            *x = y;
            changed
        };
        let c = &mut self.cmd;
        let changed = match k {
            Key::Char('w') | Key::Up => step(&mut c.vx_mps, STEP_V, LIMITS[0]),
            Key::Char('s') | Key::Down => step(&mut c.vx_mps, -STEP_V, LIMITS[0]),
            Key::Char('a') | Key::Left => step(&mut c.vy_mps, STEP_V, LIMITS[1]),
            Key::Char('d') | Key::Right => step(&mut c.vy_mps, -STEP_V, LIMITS[1]),
            Key::Char('q') => step(&mut c.yaw_rate_radps, STEP_YAW, LIMITS[2]),
            Key::Char('e') => step(&mut c.yaw_rate_radps, -STEP_YAW, LIMITS[2]),
            Key::Space => {
                let was = *c;
                *c = Command::default();
                was != *c
            }
            Key::Char(d @ '1'..='8') => {
                let g = plan::drive_gaits().nth(d as usize - '1' as usize);
                return match g {
                    Some(g) if g != self.gait => {
                        self.gait = g;
                        Outcome::Live(LiveEvent::Gait(g))
                    }
                    _ => Outcome::Nothing,
                };
            }
            Key::Char('p') => {
                // From the robot's right: towards its left, heading + 90°.
                let dir = (self.heading.to_degrees() + 90.0).rem_euclid(360.0);
                return Outcome::Live(LiveEvent::Push { dv_mps: self.push_dv, direction_deg: (dir * 10.0).round() / 10.0, duration_s: PUSH_S });
            }
            Key::Char('r') => return Outcome::Reset,
            Key::Esc | Key::Quit => return Outcome::Quit,
            _ => false,
        };
        if changed { Outcome::Live(LiveEvent::Command(self.cmd)) } else { Outcome::Nothing }
    }
}

/// Where keys come from: the terminal (a reader thread) or a key file (by sim time).
enum KeySource {
    /// No keyboard (a drive from Foxglove alone).
    None,
    Terminal(mpsc::Receiver<Key>),
    Script { keys: Vec<(f64, Key)>, next: usize },
}

/// Read a key file: `T KEY` per line, `#` comments, T in time order.
pub fn read_keys(path: &Path) -> Result<Vec<(f64, Key)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io("cannot read the key file", path, e))?;
    let mut keys = Vec::new();
    let mut prev = 0.0;
    for (i, line) in text.lines().enumerate() {
        let at = |m: String| Error::input(format!("{}:{}: {m}", path.display(), i + 1));
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let (Some(t), Some(k), None) = (parts.next(), parts.next(), parts.next()) else {
            return Err(at(format!("expected `T KEY` (sim time s, key name), got '{line}'")));
        };
        let t: f64 = t.parse().ok().filter(|t: &f64| t.is_finite() && *t >= prev).ok_or_else(|| at(format!("T must be a time >= 0 s, in order, got '{t}'")))?;
        prev = t;
        keys.push((t, k.parse::<Key>().map_err(at)?));
    }
    Ok(keys)
}

/// The drive's live input: keys through the [`Driver`], the signal flag as the end.
struct Input {
    source: KeySource,
    driver: Driver,
    /// SIGINT, SIGTERM, SIGHUP.
    signal: Arc<AtomicBool>,
    /// How the run is to end: a new run after it (R), or not.
    reset: bool,
    ended: bool,
    status: Status,
    last_verdict: Option<Instant>,
    /// What Foxglove clients ask (`--foxglove`).
    inbox: Option<Arc<dyn Inbox>>,
    /// Where the analysis window starts, s.
    settle_s: f64,
}

/// A live server's requests, as the drive reads them.
pub trait Inbox {
    fn pop(&self) -> Option<LiveEvent>;
    fn set_gait(&self, g: Gait);
    fn take_warnings(&self) -> Vec<String>;
}

#[cfg(feature = "live")]
impl Inbox for quadcpg::record::live::Inbox {
    fn pop(&self) -> Option<LiveEvent> {
        quadcpg::record::live::Inbox::pop(self)
    }
    fn set_gait(&self, g: Gait) {
        quadcpg::record::live::Inbox::set_gait(self, g)
    }
    fn take_warnings(&self) -> Vec<String> {
        quadcpg::record::live::Inbox::take_warnings(self)
    }
}

impl Input {
    fn next_key(&mut self, t: f64) -> Option<Key> {
        match &mut self.source {
            KeySource::None => None,
            KeySource::Terminal(rx) => rx.try_recv().ok(),
            KeySource::Script { keys, next } => {
                let k = keys.get(*next).filter(|(tk, _)| *tk <= t)?.1;
                *next += 1;
                Some(k)
            }
        }
    }
}

impl LiveInput for Input {
    fn poll(&mut self, t: f64, yaw: f64) -> Option<LiveEvent> {
        self.driver.heading = yaw;
        if self.ended {
            return None;
        }
        if self.signal.load(Ordering::Relaxed) {
            self.ended = true;
            return Some(LiveEvent::End);
        }
        while let Some(k) = self.next_key(t) {
            let o = self.driver.key(k);
            match o {
                Outcome::Live(ev) => return Some(ev),
                Outcome::Reset | Outcome::Quit => {
                    self.reset = o == Outcome::Reset;
                    self.ended = true;
                    return Some(LiveEvent::End);
                }
                Outcome::Nothing => {}
            }
        }
        // Then what the live clients asked (the keyboard's state follows it).
        while let Some(ev) = self.inbox.as_ref().and_then(|i| i.pop()) {
            match ev {
                LiveEvent::Command(c) if c != self.driver.cmd => {
                    self.driver.cmd = c;
                    return Some(ev);
                }
                LiveEvent::Gait(g) if g != self.driver.gait => {
                    self.driver.gait = g;
                    return Some(ev);
                }
                _ => {}
            }
        }
        None
    }

    fn wants_summary(&mut self) -> bool {
        if let Some(i) = &self.inbox {
            i.set_gait(self.driver.gait);
            for w in i.take_warnings() {
                // The terminal may be in raw mode: lines end with CR LF.
                let mut err = std::io::stderr().lock();
                let _ = write!(err, "\r\x1b[2Kquadcpg: warning: {w}\r\n");
            }
        }
        let due = self.last_verdict.is_none_or(|w| w.elapsed().as_secs_f64() >= VERDICT_PERIOD_S);
        if due {
            self.last_verdict = Some(Instant::now());
        }
        due && self.status.tty
    }

    fn summary(&mut self, s: &Summary) {
        let mut st = self.status.shared.borrow_mut();
        st.verdict = if s.metrics.fell {
            format!("FELL at {:.1} s (R: new run, Esc: quit)", s.metrics.fell_at_s.unwrap_or(0.0))
        } else if s.metrics.strides == 0 || s.gait_warnings.iter().any(|w| w.starts_with("no analysis window")) {
            format!("verdict: from t = {:.0} s on (the analysis window's start)", self.settle_s)
        } else if s.gait_ok {
            format!("verdict so far: the {}", s.final_gait)
        } else {
            format!("verdict so far: NOT the {} ({})", s.final_gait, s.gait_warnings.first().map_or("", String::as_str))
        };
    }
}

/// The status line's state, shared by the input (the verdict) and the recorder (the rest).
#[derive(Default)]
struct StatusState {
    verdict: String,
    measured: [f64; 3],
    last_draw: Option<Instant>,
}

#[derive(Clone)]
struct Status {
    shared: std::rc::Rc<std::cell::RefCell<StatusState>>,
    /// Drawn only on a terminal.
    tty: bool,
    run: usize,
}

/// Draws the status line from each frame (at most every [`STATUS_PERIOD_S`]).
struct StatusLine(Status);

impl Recorder for StatusLine {
    fn record(&mut self, f: &Frame<'_>) -> Result<()> {
        let mut st = self.0.shared.borrow_mut();
        // A first-order filter of the measured velocity, 0.5 s (frames at the recording rate).
        let m = [f.forward_speed, f.lateral_speed, f.yaw_rate];
        for k in 0..3 {
            if m[k].is_finite() {
                st.measured[k] += (m[k] - st.measured[k]) * 0.04;
            }
        }
        if !self.0.tty || st.last_draw.is_some_and(|w| w.elapsed().as_secs_f64() < STATUS_PERIOD_S) {
            return Ok(());
        }
        st.last_draw = Some(Instant::now());
        let c = f.cmd;
        let line = format!(
            "run {} t {:7.1} s  {:<17}  cmd vx {:+.1} vy {:+.1} yaw {:+.1}  measured vx {:+.2} vy {:+.2} yaw {:+.2}  {}",
            self.0.run, f.t, f.gait.name(), c[0], c[1], c[2], st.measured[0], st.measured[1], st.measured[2], st.verdict
        );
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r\x1b[2K{line}");
        let _ = err.flush();
        Ok(())
    }
}

/// Raw mode for as long as it lives (restored on drop, and by the panic hook).
struct RawTerminal;

impl RawTerminal {
    fn enter() -> Result<Self> {
        crossterm::terminal::enable_raw_mode().map_err(|e| Error::runtime(format!("cannot put the terminal in raw mode: {e}")))?;
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let _ = crossterm::terminal::disable_raw_mode();
            eprintln!();
            prev(info)
        }));
        Ok(RawTerminal)
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        let _ = crossterm::terminal::disable_raw_mode();
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r\x1b[2K");
        let _ = err.flush();
    }
}

/// The keys from standard input in raw mode, on a thread, until it closes (then quit).
fn spawn_key_reader() -> mpsc::Receiver<Key> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut stdin = std::io::stdin();
        let mut buf = [0u8; 64];
        loop {
            match stdin.read(&mut buf) {
                Ok(0) | Err(_) => {
                    let _ = tx.send(Key::Quit);
                    return;
                }
                Ok(n) => {
                    for k in keys_of(&buf[..n]) {
                        if tx.send(k).is_err() {
                            return;
                        }
                    }
                }
            }
        }
    });
    rx
}

/// The file next to `recording`: same name, `.timeline.csv` for its extension.
fn beside(recording: &Path) -> PathBuf {
    let stem = recording.file_stem().map_or_else(|| "drive".into(), |s| s.to_string_lossy().into_owned());
    recording.with_file_name(format!("{stem}.timeline.csv"))
}

/// `PATH` for the first run, `NAME-N.EXT` for run N.
fn numbered(path: &Path, run: usize) -> PathBuf {
    if run == 1 {
        return path.to_path_buf();
    }
    let stem = path.file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let name = match path.extension() {
        Some(e) => format!("{stem}-{run}.{}", e.to_string_lossy()),
        None => format!("{stem}-{run}"),
    };
    path.with_file_name(name)
}

impl DriveArgs {
    /// `run`'s arguments for this drive (paced, until Esc unless a duration is given).
    fn run_args(&self) -> RunArgs {
        RunArgs {
            gait: self.gait,
            omega1: self.omega1,
            duration: Some(self.duration.unwrap_or(super::pace::UNTIL_STOPPED_S)),
            models: self.models.clone(),
            world: self.world.clone(),
            config: self.config.clone(),
            summary_json: self.summary_json.clone(),
            seed: self.seed,
            timestep: self.timestep,
            substeps: self.substeps,
            quiet: false,
            force: self.force,
            omega1_ramp: None,
            transition: Vec::new(),
            transition_tau: self.transition_tau,
            speed: None,
            speed_ramp: None,
            auto_gait: false,
            gait_map: None,
            gait_hysteresis: quadcpg::spec::DEFAULT_GAIT_HYSTERESIS,
            no_record: self.no_record,
            realtime: true,
            rate: self.rate,
            foxglove: None,
            rerun: self.rerun.clone(),
            mcap: self.mcap.clone(),
        }
    }

    /// The `run` command that replays the drive's timeline `tl`.
    fn replay_command(&self, tl: &Path) -> String {
        let mut a: Vec<String> = std::env::args().skip(1).collect();
        // Everything but the drive's own flags (and their values), then the timeline.
        let mut out = vec!["quadcpg".to_string(), "run".into()];
        let mut i = 1;
        while i < a.len() {
            let f = a[i].as_str();
            let (name, inline) = f.split_once('=').map_or((f, false), |(n, _)| (n, true));
            let drops = ["--keys", "--timeline", "--rate", "--summary-json", "--rrd", "--mcap", "--connect", "--recording-id", "--push-dv"];
            if drops.contains(&name) {
                i += if inline { 1 } else { 2 };
                continue;
            }
            if name == "--foxglove" {
                // Its address is optional.
                let value_follows = !inline && a.get(i + 1).is_some_and(|v| !v.starts_with('-'));
                i += if value_follows { 2 } else { 1 };
                continue;
            }
            if ["--spawn", "--no-record", "--force", "-f", "--viewer-output", "--log-wall-time", "--rrd-no-footer"].contains(&name) {
                i += 1;
                continue;
            }
            out.push(std::mem::take(&mut a[i]));
            i += 1;
        }
        out.push("--cmd-schedule".into());
        out.push(tl.display().to_string());
        out.join(" ")
    }
}

pub fn execute(args: &DriveArgs) -> Result<()> {
    // SIGHUP too: a closed terminal ends the run at the next tick, files finished.
    let signal = super::stop_flag();
    let _ = signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&signal));
    let script = args.keys.as_deref().map(read_keys).transpose()?;
    let keyboard = script.is_none() && std::io::stdin().is_terminal();
    if script.is_none() && !keyboard && args.foxglove.is_none() {
        return Err(Error::input("drive reads its keys from a terminal, and standard input is not one (give --keys FILE to read them from a file, or --foxglove to drive it from Foxglove)"));
    }
    let server = start_foxglove(args)?;
    if !(args.push_dv.is_finite() && (0.0..=10.0).contains(&args.push_dv)) {
        return Err(Error::input(format!("--push-dv must be in [0, 10] m/s, got {}", args.push_dv)));
    }
    let rate = args.rate.unwrap_or(1.0);
    if !(rate.is_finite() && rate > 0.0 && rate <= 1000.0) {
        return Err(Error::input(format!("--rate must be in (0, 1000] × real time, got {rate}")));
    }
    let tty = keyboard;
    let mut rx = None;
    let mut raw = None;
    if tty {
        out!("quadcpg drive: W/S or ↑/↓ forward ±{STEP_V} m/s, A/D or ←/→ sideways, Q/E yaw rate ±{STEP_YAW} rad/s, space stop,");
        out!("  1-8 gait ({}), P push, R new run, Esc quit", plan::drive_gaits().map(|g| g.name()).collect::<Vec<_>>().join(" "));
    }
    let mut run = 1;
    loop {
        let source = match (&script, tty) {
            (Some(k), _) => KeySource::Script { keys: k.clone(), next: 0 },
            // One reader for the whole drive (its keys go to the run in force).
            (None, true) => KeySource::Terminal(rx.take().unwrap_or_else(spawn_key_reader)),
            (None, false) => KeySource::None,
        };
        let status = Status { shared: Default::default(), tty, run };
        let (again, back) = drive_one(args, run, source, Arc::clone(&signal), status, &mut raw, server.as_ref())?;
        if let Some(KeySource::Terminal(r)) = back {
            rx = Some(r);
        }
        if !again || script.is_some() {
            break;
        }
        run += 1;
    }
    drop(raw);
    Ok(())
}

/// One run of the drive; returns whether a new run is asked for, and the key source back.
fn drive_one(
    args: &DriveArgs,
    run: usize,
    source: KeySource,
    signal: Arc<AtomicBool>,
    status: Status,
    raw: &mut Option<RawTerminal>,
    server: Option<&Server>,
) -> Result<(bool, Option<KeySource>)> {
    let ra = args.run_args();
    let (rerun, mcap) = (ra.rerun.sinks(), ra.mcap.sink());
    let numbered_opt = |p: &Option<PathBuf>| p.as_deref().map(|p| numbered(p, run));
    let rerun = quadcpg::record::rerun::RerunSinks { rrd: numbered_opt(&ra.rerun.rrd), ..rerun };
    let mcap = quadcpg::record::mcap::McapSink { mcap: numbered_opt(&mcap.mcap) };
    let summary_json = numbered_opt(&ra.summary_json);
    rerun.validate(args.force)?;
    mcap.validate(args.force)?;
    let no_sink = !rerun.any() && mcap.mcap.is_none() && !args.no_record;
    let default_rrd = (no_sink && cfg!(feature = "rerun")).then(|| {
        let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        PathBuf::from("runs").join(format!("drive-{}-{secs}-{run}.rrd", args.gait))
    });
    let recording = default_rrd.clone().or_else(|| mcap.mcap.clone()).or_else(|| rerun.rrd.clone());
    let timeline_path = match (&args.timeline, &recording) {
        (Some(t), _) => numbered(t, run),
        (None, Some(r)) => beside(r),
        (None, None) => {
            let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
            PathBuf::from(format!("drive-{}-{secs}-{run}.timeline.csv", args.gait))
        }
    };
    output::check_writable("--timeline", &timeline_path, args.force)?;
    if let Some(p) = &summary_json {
        output::check_writable("--summary-json", p, args.force)?;
    }
    if let Some(p) = &default_rrd {
        std::fs::create_dir_all("runs").map_err(|e| Error::io("cannot create folder", Path::new("runs"), e))?;
        output::check_writable("recording", p, true)?;
    }
    let mut spec = ra.spec();
    spec.cmd_timeline = Some(CommandTimeline::drive_start(&timeline_path.display().to_string(), Command::default(), args.gait));
    let prepared = plan::prepare(&spec)?;
    if run == 1 {
        for n in &prepared.notes {
            eprintln!("quadcpg: note: {n}");
        }
    }
    let mut recorders = Recorders::new();
    let pacer = std::rc::Rc::new(std::cell::RefCell::new(super::pace::Pacer::new(args.rate.unwrap_or(1.0), !status.tty)));
    recorders.push("pace", Box::new(super::pace::Paced(pacer.clone())));
    recorders.push("status", Box::new(StatusLine(status.clone())));
    let mut warnings = Vec::new();
    let sink = rerun.recorder(default_rrd.as_deref(), &mut warnings);
    for w in warnings.drain(..) {
        eprintln!("quadcpg: warning: {w}");
    }
    if let Some(r) = sink? {
        recorders.push("rerun", r);
    }
    if let Some(r) = mcap.recorder(args.force)? {
        recorders.push("mcap", r);
    }
    let inbox = server.map(|s| {
        recorders.push("foxglove", s.recorder());
        s.inbox()
    });
    if status.tty && raw.is_none() {
        *raw = Some(RawTerminal::enter()?);
    }
    let mut input = Input { source, driver: Driver::new(args.gait, args.push_dv), signal, reset: false, ended: false, status: status.clone(), last_verdict: None, inbox, settle_s: prepared.plan.settle_s };
    let mut sim = Sim::new(&prepared.model, prepared.robot.clone(), prepared.plan.clone())?;
    // The drive's own end (Esc, R, a signal) is an event of the timeline: the run loop's stop
    // flag stays down, so that the replay ends where the drive did.
    let never = AtomicBool::new(false);
    let result = sim.run_live(&mut recorders, &prepared.meta, &never, &mut input);
    // The timeline is written whatever happened, with its end: where the drive stopped.
    let mut tl = sim.plan.command.clone().unwrap_or_else(|| CommandTimeline::constant(Command::default()));
    if let Some(d) = &mut tl.drive {
        d.end_s.get_or_insert(sim.time());
    }
    let comment = vec![
        format!("quadcpg drive timeline, run {run}: {} rows", tl.rows.len()),
        format!("replay: {}", args.replay_command(&timeline_path)),
    ];
    output::write_atomic("--timeline", &timeline_path, tl.to_csv(&comment).as_bytes())?;
    let reset = input.reset;
    let back = Some(input.source);
    // Leave raw mode before printing the summary (a new run enters it again).
    let restart = reset && result.as_ref().is_ok_and(|(_, e)| *e != Ending::Interrupted);
    if !restart {
        raw.take();
    } else if status.tty {
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r\x1b[2K");
    }
    let (summary, ending) = result?;
    for e in &recorders.errors {
        eprintln!("quadcpg: warning: {e}");
    }
    let mut lines = Vec::new();
    lines.push(format!("run {run} ended at t = {:.3} s ({})", summary.duration_s, match ending {
        Ending::Fell => "fell",
        Ending::Completed => "duration reached",
        _ => if reset { "R: new run" } else { "stopped" },
    }));
    lines.push(format!("timeline: {}  (replay: {})", timeline_path.display(), args.replay_command(&timeline_path)));
    if let Some(p) = default_rrd.filter(|p| p.exists()) {
        lines.push(format!("recording: {}  (open it with: rerun {})", p.display(), p.display()));
    }
    if let Some(p) = &summary_json {
        super::run::write_summary(p, &summary)?;
    }
    if restart {
        // Still in raw mode: lines end with CR LF.
        let mut err = std::io::stderr().lock();
        for l in &lines {
            let _ = write!(err, "{l}\r\n");
        }
        let _ = err.flush();
    } else {
        super::run::print_summary(&summary);
        if !summary.gait_ok {
            eprintln!("quadcpg: warning: {}", super::run::verdict_line(&summary));
        }
        if let Some(line) = pacer.borrow().report() {
            eprintln!("quadcpg: {line}");
        }
        for l in &lines {
            out!("{l}");
        }
    }
    Ok((restart, back))
}

/// The Foxglove server of a drive (`--foxglove`), shared by its runs.
#[cfg(feature = "live")]
pub struct Server(std::rc::Rc<std::cell::RefCell<quadcpg::record::live::FoxgloveLive>>);

#[cfg(feature = "live")]
impl Server {
    fn recorder(&self) -> Box<dyn Recorder> {
        struct Shared(std::rc::Rc<std::cell::RefCell<quadcpg::record::live::FoxgloveLive>>);
        impl Recorder for Shared {
            fn begin(&mut self, scene: &quadcpg::record::Scene, meta: &quadcpg::record::RunMeta) -> Result<()> {
                self.0.borrow_mut().begin(scene, meta)
            }
            fn record(&mut self, f: &Frame<'_>) -> Result<()> {
                self.0.borrow_mut().record(f)
            }
        }
        Box::new(Shared(self.0.clone()))
    }

    fn inbox(&self) -> Arc<dyn Inbox> {
        self.0.borrow().inbox()
    }
}

#[cfg(feature = "live")]
fn start_foxglove(args: &DriveArgs) -> Result<Option<Server>> {
    let Some(addr) = &args.foxglove else { return Ok(None) };
    let live = quadcpg::record::live::FoxgloveLive::start(addr, true, args.gait)?;
    eprintln!(
        "quadcpg: Foxglove live at {} (Foxglove: Open connection → Foxglove WebSocket); /cmd_vel (geometry_msgs/Twist, JSON) and the parameter `gait` drive it",
        live.url()
    );
    Ok(Some(Server(std::rc::Rc::new(std::cell::RefCell::new(live)))))
}

/// No server without the live feature: no value of this type exists.
#[cfg(not(feature = "live"))]
pub enum Server {}

#[cfg(not(feature = "live"))]
impl Server {
    fn recorder(&self) -> Box<dyn Recorder> {
        match *self {}
    }
    fn inbox(&self) -> Arc<dyn Inbox> {
        match *self {}
    }
}

#[cfg(not(feature = "live"))]
fn start_foxglove(args: &DriveArgs) -> Result<Option<Server>> {
    match &args.foxglove {
        None => Ok(None),
        Some(_) => Err(Error::input("--foxglove: this build has no Foxglove server (built without the `live` feature)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_bytes_are_keys() {
        assert_eq!(keys_of(b"wW \x1b[A\x1b[D\x1bOC"), [Key::Char('w'), Key::Char('w'), Key::Space, Key::Up, Key::Left, Key::Right]);
        assert_eq!(keys_of(b"\x1b"), [Key::Esc]);
        assert_eq!(keys_of(b"\x03"), [Key::Quit]);
        assert_eq!(keys_of(b"1\r\n"), [Key::Char('1')]);
    }

    /// The command is the sum of the steps, in whole steps, within the limits; space zeroes
    /// it; the digits are the drive's gaits in order; a key that changes nothing is nothing.
    #[test]
    fn keys_step_the_command_and_change_the_gait() {
        let mut d = Driver::new(Gait::Trot, 0.5);
        for _ in 0..3 {
            d.key(Key::Char('w'));
        }
        assert_eq!(d.cmd.vx_mps, 0.3);
        assert_eq!(d.key(Key::Char('e')), Outcome::Live(LiveEvent::Command(Command { vx_mps: 0.3, vy_mps: 0.0, yaw_rate_radps: -0.2 })));
        d.key(Key::Left);
        d.key(Key::Down);
        assert_eq!(d.cmd.as_array(), [0.2, 0.1, -0.2]);
        for _ in 0..100 {
            d.key(Key::Up);
        }
        assert_eq!(d.cmd.vx_mps, LIMITS[0]);
        assert_eq!(d.key(Key::Up), Outcome::Nothing);
        assert_eq!(d.key(Key::Space), Outcome::Live(LiveEvent::Command(Command::default())));
        assert_eq!(d.key(Key::Space), Outcome::Nothing);
        let gaits: Vec<Gait> = plan::drive_gaits().collect();
        assert_eq!(gaits.len(), 8);
        assert_eq!(d.key(Key::Char('1')), Outcome::Live(LiveEvent::Gait(Gait::Walk)));
        assert_eq!(d.key(Key::Char('1')), Outcome::Nothing);
        assert_eq!(d.key(Key::Char('8')), Outcome::Live(LiveEvent::Gait(Gait::Pronk)));
        assert_eq!(d.key(Key::Char('9')), Outcome::Nothing);
        d.heading = std::f64::consts::FRAC_PI_2;
        assert_eq!(d.key(Key::Char('p')), Outcome::Live(LiveEvent::Push { dv_mps: 0.5, direction_deg: 180.0, duration_s: PUSH_S }));
        assert_eq!(d.key(Key::Char('r')), Outcome::Reset);
        assert_eq!(d.key(Key::Esc), Outcome::Quit);
        assert_eq!(d.key(Key::Char('z')), Outcome::Nothing);
    }
}
