//! `quadcpg run`: the main job. Merge flags and the config file into one [`RunPlan`], load and
//! bind the model, design the CPG, simulate, print the summary table and write it as JSON.

use clap::Args;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::config::{ConfigFile, GaitPreset};
use crate::cpg;
use crate::error::{positive, Error, Result};
use crate::output;
use crate::record::{Recorder, Recorders, RunMeta};
use crate::robot::{Robot, RobotMap};
use crate::schedule::{Blend, Schedule, SpeedControl, Stage};
use crate::sim::{self, Ending, RunPlan, Sim, Summary};

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Gait preset: walk, walk-diagonal, trot, pace, bound, gallop-transverse, gallop-rotary, pronk.
    #[arg(long, default_value = "trot")]
    pub gait: String,
    /// CPG base frequency ω₁, rad/s (default: the gait's).
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    pub omega1: Option<f64>,
    /// Simulated time, s.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// MJCF model (default: the built-in Go1-class model, models/quadruped.xml).
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// TOML name mapping for another quadruped model (see README).
    #[arg(long, value_name = "PATH")]
    pub robot: Option<PathBuf>,
    /// TOML run configuration (see README for its sections and fields).
    #[arg(long, value_name = "PATH")]
    pub config: Option<PathBuf>,
    /// Write the summary as JSON.
    #[arg(long, value_name = "PATH")]
    pub summary_json: Option<PathBuf>,
    /// Seed of the CPG's initial state.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Physics timestep, s.
    #[arg(long, value_name = "DT", allow_negative_numbers = true)]
    pub timestep: Option<f64>,
    /// Physics steps per control tick.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub substeps: Option<u32>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Ramp ω₁ linearly from A to B (rad/s) over the run.
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub omega1_ramp: Option<String>,
    /// Change to GAIT when ω₁ reaches W rad/s (repeatable), e.g. `--transition trot@13.5`.
    #[arg(long, value_name = "GAIT@W")]
    pub transition: Vec<String>,
    /// Relaxation time of the parameters during a gait change, s.
    #[arg(long, value_name = "S", default_value_t = 0.5, allow_negative_numbers = true)]
    pub transition_tau: f64,
    /// Hold this forward speed (m/s) by adjusting ω₁ in closed loop.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Do not save the default recording under runs/ when no sink is given.
    #[arg(long)]
    pub no_record: bool,
    #[command(flatten)]
    pub rerun: crate::record::rerun::RerunArgs,
    #[command(flatten)]
    pub mcap: crate::record::mcap::McapArgs,
}

impl RunArgs {
    /// Defaults for `gait` and `duration` (built-in model, no recording): for benchmarks and tests.
    pub fn for_gait(gait: &str, duration: f64) -> Self {
        RunArgs {
            gait: gait.into(),
            omega1: None,
            duration: Some(duration),
            model: None,
            robot: None,
            config: None,
            summary_json: None,
            seed: None,
            timestep: None,
            substeps: None,
            quiet: true,
            force: false,
            no_record: true,
            omega1_ramp: None,
            transition: Vec::new(),
            transition_tau: 0.5,
            speed: None,
            rerun: Default::default(),
            mcap: Default::default(),
        }
    }
}

/// The validated plan plus where its pieces come from.
pub struct Prepared {
    pub model: mujoco_rs::prelude::MjModel,
    pub robot: Robot,
    pub plan: RunPlan,
    pub meta: RunMeta,
}

impl Prepared {
    /// The same plan at another ω₁ (rad/s): the design shifted exactly (Ω − ω₁ is a constant of
    /// the design), everything else unchanged. Errors if Ω would not be positive.
    pub fn plan_with_omega1(&self, omega1: f64) -> Result<RunPlan> {
        let mut plan = self.plan.clone();
        plan.design = plan.design.with_omega1(omega1)?;
        plan.preset.omega1 = omega1;
        Ok(plan)
    }
}

/// Merge flags, config and presets; load and bind the model. No simulation yet.
pub fn prepare(args: &RunArgs) -> Result<Prepared> {
    let cfg = match &args.config {
        Some(p) => ConfigFile::from_file(p)?,
        None => ConfigFile::default(),
    };
    let gait: cpg::Gait = args.gait.parse()?;
    let gait_name = gait.name().to_string();
    let mut preset = GaitPreset::for_gait(&gait_name);
    preset.apply(&cfg.gait);
    if let Some(w) = args.omega1 {
        preset.omega1 = w;
    }
    preset.validate().map_err(|e| match args.omega1 {
        Some(_) if e.to_string().starts_with("omega1") => Error::input(e.to_string().replacen("omega1", "--omega1", 1)),
        _ => e,
    })?;
    let duration = args.duration.or(cfg.sim.duration).unwrap_or(20.0);
    let duration_name = if args.duration.is_none() && cfg.sim.duration.is_some() { "sim.duration" } else { "--duration" };
    positive(duration_name, duration)?;
    if duration > 1.0e6 {
        return Err(Error::input(format!("{duration_name} must be at most 1e6 s, got {duration}")));
    }
    let substeps = args.substeps.or(cfg.sim.substeps).unwrap_or(1);
    if substeps == 0 {
        return Err(Error::input("--substeps (sim.substeps) must be an integer >= 1"));
    }
    let seed = args.seed.or(cfg.sim.seed).unwrap_or(1);
    let rate = cfg.record.rate_hz.unwrap_or(50.0);
    positive("record.rate_hz", rate)?;
    let initial_amplitude = cfg.cpg.initial_amplitude.unwrap_or(0.1);
    if !(initial_amplitude > 0.0 && initial_amplitude <= 1.0) {
        return Err(Error::input(format!("cpg.initial_amplitude must be in (0, 1], got {initial_amplitude}")));
    }

    let mut spec = cpg::DesignSpec::for_gait(gait);
    let omega1_given = args.omega1.is_some() || cfg.gait.omega1.is_some();
    if omega1_given {
        // The user's knob is ω₁ itself; the locked rhythm Ω follows from the design.
        spec.omega1 = preset.omega1;
        spec.rhythm = None;
    } else {
        // Preset: step at the preset's rhythm (Ω = ω₁ except for the gallops, where Ω − ω₁ ≠ 0).
        spec.rhythm = Some(preset.omega1);
    }
    if let Some(mu) = cfg.cpg.mu {
        spec.mu = positive("cpg.mu", mu)?;
    }
    if let Some(k) = cfg.cpg.kmax {
        spec.kmax = positive("cpg.kmax", k)?;
    }
    if let Some(m) = &cfg.cpg.method {
        spec.method = m.parse()?;
    }
    // The presets at the default μ, kmax and method pass the basin check (tests, 200 starts);
    // a changed [cpg] section gets it here (and the best gains that pass it).
    if cfg.cpg.mu.is_some() || cfg.cpg.kmax.is_some() || cfg.cpg.method.is_some() {
        spec.certify_starts = cpg::design::DEFAULT_CERTIFY_STARTS;
    }
    let design = cpg::design(&spec)?;

    let map = match &args.robot {
        Some(p) => RobotMap::from_file(p)?,
        None => RobotMap::builtin(),
    };
    if args.robot.is_some() && args.model.is_none() {
        return Err(Error::input("--robot needs --model: the mapping names parts of another MJCF"));
    }
    let mut model = sim::load_model(args.model.as_deref())?;
    let timestep = sim::prepare_model(&mut model, args.timestep.or(cfg.sim.timestep)).map_err(|e| match args.timestep {
        Some(_) => Error::input(e.to_string().replacen("sim.timestep", "--timestep", 1)),
        None => e,
    })?;
    if !(1e-6..=0.05).contains(&timestep) {
        return Err(Error::input(format!("--timestep (sim.timestep) must be in [1e-6, 0.05] s, got {timestep:?}")));
    }
    let control_period = timestep * substeps as f64;
    if control_period > 0.05 {
        return Err(Error::input(format!("--timestep × --substeps (the control period) must be at most 0.05 s, got {control_period} s")));
    }
    if duration < control_period {
        return Err(Error::input(format!("--duration ({duration} s) must be at least one control period ({control_period} s)")));
    }
    let robot = Robot::bind(&model, &map).map_err(|e| match &args.model {
        Some(p) => Error::input(format!("{e}: {}", p.display())),
        None => e,
    })?;
    let schedule = schedule(args, &gait_name, &design, &preset, &cfg, &spec)?;
    let speed = match args.speed {
        None => None,
        Some(v) => {
            positive("--speed", v)?;
            if schedule.is_some() {
                return Err(Error::input("--speed cannot be combined with --omega1-ramp or --transition"));
            }
            let w = design.omega1;
            Some(SpeedControl::new(v, 0.3 * w, 2.5 * w))
        }
    };
    let settle_s = if speed.is_some() { duration / 2.0 } else { (duration / 3.0).min(3.0) };
    let plan = RunPlan {
        gait: gait_name.clone(),
        preset,
        design: design.clone(),
        timestep,
        substeps,
        duration,
        seed,
        initial_amplitude,
        record_rate_hz: rate,
        settle_s,
        schedule,
        speed,
    };
    let model_path = args.model.as_ref().map_or_else(|| "models/quadruped.xml (built-in)".to_string(), |p| p.display().to_string());
    let meta = RunMeta {
        gait: gait_name,
        model_path,
        config: serde_json::to_value(&plan).unwrap_or_default(),
        design: serde_json::to_value(&design).unwrap_or_default(),
        rate_hz: rate,
    };
    Ok(Prepared { model, robot, plan, meta })
}

/// `A:B` → (A, B), finite.
fn parse_pair(flag: &str, text: &str) -> Result<(f64, f64)> {
    let bad = || Error::input(format!("{flag} expects A:B with two numbers, got '{text}'"));
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    crate::error::finite(flag, a)?;
    crate::error::finite(flag, b)?;
    Ok((a, b))
}

/// The ω₁ schedule of `--omega1-ramp` and `--transition` (None without either).
fn schedule(
    args: &RunArgs,
    gait: &str,
    design: &cpg::Design,
    preset: &GaitPreset,
    cfg: &ConfigFile,
    spec: &cpg::DesignSpec,
) -> Result<Option<Schedule>> {
    // Checked even when unused: a bad value is a mistake on the command line either way.
    if !(args.transition_tau.is_finite() && args.transition_tau > 0.0) {
        return Err(Error::input(format!("--transition-tau must be a finite number > 0, got {}", args.transition_tau)));
    }
    if args.omega1_ramp.is_none() && args.transition.is_empty() {
        return Ok(None);
    }
    let (a, b) = match &args.omega1_ramp {
        Some(r) => parse_pair("--omega1-ramp", r)?,
        None => (design.omega1, design.omega1),
    };
    for w in [a, b] {
        positive("--omega1-ramp", w)?;
        design.with_omega1(w).map_err(|e| Error::input(format!("--omega1-ramp: {e}")))?;
    }
    let initial: cpg::Gait = gait.parse()?;
    let mut stages = vec![Stage { gait: initial.name(), from_omega1: f64::NEG_INFINITY, blend: Blend::new(&design.with_omega1(a)?, preset) }];
    for t in &args.transition {
        let (g, w) = t.split_once('@').ok_or_else(|| Error::input(format!("--transition expects GAIT@W, got '{t}'")))?;
        let w: f64 = w.trim().parse().map_err(|_| Error::input(format!("--transition expects GAIT@W with W a number, got '{t}'")))?;
        crate::error::finite("--transition", w)?;
        let g: cpg::Gait = g.trim().parse()?;
        let mut p = GaitPreset::for_gait(g.name());
        p.apply(&cfg.gait);
        p.validate()?;
        let mut sp = cpg::DesignSpec::for_gait(g);
        sp.mu = spec.mu;
        sp.kmax = spec.kmax;
        sp.method = spec.method;
        sp.rhythm = None;
        sp.omega1 = w;
        let d = cpg::design(&sp)?;
        stages.push(Stage { gait: g.name(), from_omega1: w, blend: Blend::new(&d, &p) });
    }
    stages[1..].sort_by(|x, y| x.from_omega1.total_cmp(&y.from_omega1));
    Ok(Some(Schedule { omega1_start: a, omega1_end: b, ramp_s: args.duration.or(cfg.sim.duration).unwrap_or(20.0), tau_s: args.transition_tau, stages }))
}

/// A flag set by SIGINT and SIGTERM; the step loop polls it.
pub fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
    }
    flag
}

pub fn execute(args: &RunArgs) -> Result<()> {
    // First, so that a signal during set-up also ends in a finished recording.
    let stop = stop_flag();
    if let Some(p) = &args.summary_json {
        output::check_writable("--summary-json", p, true)?;
    }
    args.rerun.validate(args.force)?;
    args.mcap.validate(args.force)?;
    let prepared = prepare(args)?;
    let mut recorders = Recorders::new();
    // With no sink at all, the main job saves a Rerun recording under runs/.
    let default_rrd = (!args.rerun.any() && args.mcap.mcap.is_none() && !args.no_record).then(|| default_rrd_path(&prepared.plan.gait));
    if let Some(p) = &default_rrd {
        std::fs::create_dir_all("runs").map_err(|e| Error::io("cannot create folder", Path::new("runs"), e))?;
        output::check_writable("recording", p, true)?;
    }
    if let Some(r) = args.rerun.recorder(default_rrd.as_deref())? {
        recorders.push("rerun", r);
    }
    if let Some(r) = args.mcap.recorder(args.force)? {
        recorders.push("mcap", r);
    }
    let (summary, ending) = simulate(&prepared, &mut recorders, &stop)?;
    for e in &recorders.errors {
        eprintln!("quadcpg: warning: {e}");
    }
    if !args.quiet {
        print_summary(&summary);
    }
    if let Some(p) = &args.summary_json {
        write_summary(p, &summary)?;
    }
    if let Some(p) = default_rrd.filter(|p| p.exists()) {
        if !args.quiet {
            println!("\nrecording saved; open it with:  rerun {}", p.display());
        }
    }
    if ending == Ending::Interrupted {
        return Err(Error::runtime(format!("interrupted at t = {:.3} s (partial summary above)", summary.duration_s)));
    }
    Ok(())
}

/// `runs/<gait>-<unix seconds>.rrd`.
fn default_rrd_path(gait: &str) -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{gait}-{secs}.rrd"))
}

/// Run a prepared plan into `rec`.
pub fn simulate(p: &Prepared, rec: &mut dyn Recorder, stop: &AtomicBool) -> Result<(Summary, Ending)> {
    let mut sim = Sim::new(&p.model, p.robot.clone(), p.plan.clone())?;
    sim.run(rec, &p.meta, stop)
}

pub fn write_summary(path: &Path, s: &Summary) -> Result<()> {
    let mut text = serde_json::to_string_pretty(s).map_err(|e| Error::runtime(e.to_string()))?;
    text.push('\n');
    output::write_atomic("summary", path, text.as_bytes())
}

fn fmt4(v: [f64; 4], digits: usize) -> String {
    v.iter().map(|x| format!("{x:.digits$}")).collect::<Vec<_>>().join("  ")
}

pub fn print_summary(s: &Summary) {
    let m = &s.metrics;
    let rows: Vec<(&str, String)> = vec![
        ("gait", s.gait.clone()),
        ("omega1", format!("{:.3} rad/s (locked rhythm {:.3} Hz)", s.omega1, s.locked_frequency_hz)),
        ("duration", format!("{:.2} s sim, {:.2} s wall, {:.1}x real time", s.duration_s, s.wall_s, s.realtime_factor)),
        ("fell", if m.fell { format!("YES at t = {:.2} s", m.fell_at_s.unwrap_or(0.0)) } else { "no".into() }),
        ("forward speed", format!("{:.3} m/s (window {:.1}-{:.1} s)", m.mean_forward_speed_mps, m.analysis_window_s[0], m.analysis_window_s[1])),
        ("distance", format!("{:.3} m forward, {:+.3} m lateral drift", m.distance_m, m.lateral_drift_m)),
        ("yaw change", format!("{:+.1} deg", m.yaw_change_deg)),
        ("stride frequency", format!("{:.3} Hz over {} strides", m.stride_frequency_hz, m.strides)),
        ("duty factor", format!("{}   (LF RF LH RH)", fmt4(m.duty_factor, 3))),
        ("footfall phase", format!("{}   target {}", fmt4(m.footfall_phase, 3), fmt4(s.target_footfall_phase, 3))),
        ("body height", format!("{:.3} m, roll {:.1} deg rms, pitch {:.1} deg rms", m.mean_body_height_m, m.roll_rms_deg, m.pitch_rms_deg)),
        ("cost of transport", m.cost_of_transport.map_or("n/a (no forward progress)".into(), |c| format!("{c:.3}"))),
        ("Froude number", format!("{:.4}", m.froude)),
        ("sim steps", format!("{}", s.sim_steps)),
    ];
    let mut rows = rows;
    if let Some(v) = s.speed_command_mps {
        rows.push(("speed command", format!("{v:.3} m/s; omega1 {:.3} -> {:.3} rad/s", s.omega1_initial, s.omega1)));
    }
    for t in &s.transitions {
        let how = match (t.t_locked, t.strides) {
            (Some(tl), Some(n)) => format!("locked at t = {tl:.2} s after {n} strides"),
            _ => "did not lock".into(),
        };
        rows.push(("transition", format!("{} -> {} at omega1 = {:.2} rad/s, t = {:.2} s: {how}", t.from, t.to, t.omega1, t.t_start)));
    }
    for (k, v) in rows {
        println!("{k:>18}  {v}");
    }
}
