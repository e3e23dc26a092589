//! The command line: one module per subcommand, each holding its clap arguments and an
//! `execute` function that turns them into a library specification, calls the library and
//! prints the result. clap, indicatif and printing live here and in `main.rs` only.
//!
//! Standard output goes through [`out!`]: when it is closed (`quadcpg design --json | head -1`)
//! further lines are dropped quietly instead of panicking, the command still finishes its files,
//! and the exit code is that of the work.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use quadcpg::experiment::Progress;

/// Set once standard output has been found closed; later output is skipped.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// Write one line to standard output; a closed pipe is not an error (see the module docs).
pub fn write_out(args: std::fmt::Arguments<'_>) {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut lock = std::io::stdout().lock();
    if lock.write_fmt(args).and_then(|()| lock.write_all(b"\n")).is_err() {
        // EPIPE and any other write failure on stdout: the reader is gone; stop writing.
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
    }
}

/// `println!` that survives a closed pipe.
macro_rules! out {
    () => { $crate::commands::write_out(format_args!("")) };
    ($($t:tt)*) => { $crate::commands::write_out(format_args!($($t)*)) };
}

/// The flag of a [`quadcpg::RunSpec`] field (`speed_ramp` → `--speed-ramp`; a field inside one,
/// `push.period_s` or `transitions[1]`, by its head), for the library's errors, which name
/// fields. Config keys (`gait.kp`, `sim.duration`) and names that are not spec fields stay.
pub fn flag_of(field: &str) -> Option<String> {
    let head_end = field.find(['.', '[']).unwrap_or(field.len());
    let (head, rest) = field.split_at(head_end);
    let flag = match head {
        "gait" if rest.is_empty() => "--gait",
        "omega1" => "--omega1",
        "duration" => "--duration",
        "model" => "--model",
        "robot" => "--robot",
        "config" => "--config",
        "seed" => "--seed",
        "timestep" => "--timestep",
        "substeps" => "--substeps",
        "omega1_ramp" => "--omega1-ramp",
        "transitions" => "--transition",
        "transition_tau" => "--transition-tau",
        "speed" => "--speed",
        "no_floor" => "--no-floor",
        "cmd" => "--cmd",
        "cmd_schedule" | "cmd_timeline" => "--cmd-schedule",
        "cmd_ramp" => "--cmd-ramp",
        "terrain" => "--terrain",
        "push" => "--push",
        "payload" => "--payload",
        "friction" => "--friction",
        "speed_ramp" => "--speed-ramp",
        "auto_gait" => "--auto-gait",
        "gait_map" => "--map",
        "gait_hysteresis" => "--gait-hysteresis",
        _ => return None,
    };
    // `transitions[1]` is the second `--transition`; `cmd_timeline.rows[2]` a row of the schedule.
    Some(if rest.is_empty() { flag.to_string() } else { format!("{flag} ({})", rest.trim_start_matches('.')) })
}

pub mod bench;
pub mod cpg;
pub mod design;
pub mod drive;
pub mod eval;
pub mod map;
pub mod mcap_tools;
pub mod pace;
pub mod merge;
pub mod optimize;
pub mod robot;
pub mod robustness;
pub mod run;
pub mod sweep;
pub mod tune;

/// The model flags of `run`, `sweep`, `tune` and `robot`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ModelFlags {
    /// MJCF model [default: the built-in Go1-class model, models/quadruped.xml].
    #[arg(long, value_name = "PATH")]
    pub model: Option<std::path::PathBuf>,
    /// TOML name mapping of the model's parts [default: found from its kinematic tree] (docs/robots.md).
    #[arg(long, value_name = "PATH")]
    pub robot: Option<std::path::PathBuf>,
    /// Keep a model without ground as it is [default: a plane is added at z = 0, and said so].
    #[arg(long)]
    pub no_floor: bool,
}

impl ModelFlags {
    /// `spec` with these flags' model, mapping and floor choice.
    pub fn apply(&self, spec: quadcpg::spec::RunSpec) -> quadcpg::spec::RunSpec {
        quadcpg::spec::RunSpec { model: self.model.clone(), robot: self.robot.clone(), no_floor: self.no_floor, ..spec }
    }
}

/// The flags of the commands that run many trials (`sweep`, `tune`, `map`, `robustness`): how
/// many at once, and the run configuration every trial shares.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TrialFlags {
    /// Parallel trials [default: the number of available cores].
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// TOML run configuration, as for `run` (docs/configuration.md); where the command sets ω₁
    /// (the grid of `sweep` and `map`, the scan of `tune`), its gait.omega1 is ignored.
    #[arg(long, value_name = "PATH")]
    pub config: Option<std::path::PathBuf>,
}

impl TrialFlags {
    /// `spec` with this configuration file.
    pub fn apply(&self, spec: quadcpg::spec::RunSpec) -> quadcpg::spec::RunSpec {
        quadcpg::spec::RunSpec { config: self.config.clone(), ..spec }
    }
}

/// The world flags of `run` and `sweep` (docs/world.md): commands, terrain, disturbances.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct WorldFlags {
    /// Velocity command VX[,VY[,YAW_RATE]] (m/s forward, m/s left, rad/s counter-clockwise).
    #[arg(long, value_name = "VX[,VY[,YAW_RATE]]", allow_hyphen_values = true, value_parser = clap::value_parser!(quadcpg::world::command::Command))]
    pub cmd: Option<quadcpg::world::command::Command>,
    /// A timeline of velocity commands: CSV rows t,vx,vy,yaw_rate (a header line is optional).
    #[arg(long, value_name = "PATH")]
    pub cmd_schedule: Option<std::path::PathBuf>,
    /// Ramp linearly between the schedule's rows [default: each row holds until the next].
    #[arg(long)]
    pub cmd_ramp: bool,
    /// Ground: flat, slope:DEG, rough:AMPLITUDE_M[:SEED] or stairs:RISE_M:TREAD_M.
    #[arg(long, value_name = "KIND", default_value = "flat", allow_hyphen_values = true, value_parser = clap::value_parser!(quadcpg::world::terrain::Terrain))]
    pub terrain: quadcpg::world::terrain::Terrain,
    /// Push the base every PERIOD_S by DV_MPS (over DURATION_S, default 0.1) in a seeded random direction.
    #[arg(long, value_name = "PERIOD_S:DV_MPS[:DURATION_S]", allow_hyphen_values = true, value_parser = clap::value_parser!(quadcpg::world::disturb::PushSpec))]
    pub push: Option<quadcpg::world::disturb::PushSpec>,
    /// A payload fixed on the trunk, kg.
    #[arg(long, value_name = "KG", allow_negative_numbers = true)]
    pub payload: Option<f64>,
    /// Sliding friction of every contact.
    #[arg(long, value_name = "MU", allow_negative_numbers = true)]
    pub friction: Option<f64>,
}

impl WorldFlags {
    /// `spec` with these flags.
    pub fn apply(&self, spec: quadcpg::spec::RunSpec) -> quadcpg::spec::RunSpec {
        quadcpg::spec::RunSpec {
            cmd: self.cmd,
            cmd_schedule: self.cmd_schedule.clone(),
            cmd_ramp: self.cmd_ramp,
            terrain: self.terrain,
            push: self.push,
            payload: self.payload,
            friction: self.friction,
            ..spec
        }
    }
}

/// A flag set by SIGINT and SIGTERM; the step loop polls it.
pub fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
    }
    flag
}

/// A progress bar on stderr for an experiment's [`Progress`] (hidden when stderr is not a
/// terminal, as indicatif does).
pub struct Bar {
    bar: indicatif::ProgressBar,
}

impl Bar {
    pub fn new(unit: &'static str) -> Self {
        let bar = indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
        let template = format!("{{spinner}} {{bar:40}} {{pos}}/{{len}} {unit}  {{elapsed_precise}}  eta {{eta}}");
        if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
            bar.set_style(style);
        }
        Bar { bar }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Progress for Bar {
    fn start(&self, total: u64) {
        self.bar.set_length(total);
    }
    fn advance(&self, n: u64) {
        self.bar.inc(n);
    }
    fn note(&self, text: &str) {
        self.bar.suspend(|| eprintln!("{text}"));
    }
}
