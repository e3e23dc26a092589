//! `quadcpg run`: the main job. Flags → [`RunSpec`] → [`plan::prepare`] → simulate into the
//! recorders the flags ask for → summary table and JSON.

use clap::Args;
use std::path::{Path, PathBuf};

use quadcpg::error::{Error, Result};
use quadcpg::record::output;
use quadcpg::plan;
use quadcpg::record::mcap::McapSink;
use quadcpg::record::rerun::{RerunSinks, DEFAULT_CONNECT_URL};
use quadcpg::record::Recorders;
use quadcpg::sim::{Ending, Summary};
use quadcpg::gait::Gait;
use quadcpg::spec::{OmegaPair, RunSpec, TransitionAt};

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Gait preset: walk, walk-diagonal, trot, pace, bound, gallop-transverse, gallop-rotary, pronk, paper.
    #[arg(long, default_value = "trot", value_parser = clap::value_parser!(Gait))]
    pub gait: Gait,
    /// CPG base frequency ω₁, rad/s [default: the gait's].
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    pub omega1: Option<f64>,
    /// Simulated time, s [default: the config's, else 20].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub models: super::ModelFlags,
    #[command(flatten)]
    pub world: super::WorldFlags,
    /// TOML run configuration (docs/configuration.md: its sections and fields).
    #[arg(long, value_name = "PATH")]
    pub config: Option<PathBuf>,
    /// Write the summary as JSON.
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
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Ramp ω₁ linearly from A to B (rad/s) over the run.
    #[arg(long, value_name = "A:B", allow_hyphen_values = true, value_parser = clap::value_parser!(OmegaPair))]
    pub omega1_ramp: Option<OmegaPair>,
    /// Change to GAIT when ω₁ reaches W rad/s (repeatable), e.g. `--transition trot@13.5`.
    #[arg(long, value_name = "GAIT@W", value_parser = clap::value_parser!(TransitionAt))]
    pub transition: Vec<TransitionAt>,
    /// Relaxation time of the parameters during a gait change, s [default: 0.5; with --auto-gait 0.2]
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub transition_tau: Option<f64>,
    /// Hold this forward speed (m/s) by adjusting ω₁ in closed loop.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Ramp the commanded speed from A to B (m/s) over the run (one gait: ω₁ in closed loop, as --speed).
    #[arg(long, value_name = "A:B", allow_hyphen_values = true, value_parser = clap::value_parser!(OmegaPair))]
    pub speed_ramp: Option<OmegaPair>,
    /// With --speed-ramp: change to the gait that is cheapest at the commanded speed (from --map,
    /// else a map computed for this robot once and cached).
    #[arg(long)]
    pub auto_gait: bool,
    /// The energy map --auto-gait chooses from (`quadcpg map --json` output).
    #[arg(long = "map", value_name = "PATH")]
    pub gait_map: Option<PathBuf>,
    /// --auto-gait keeps the gait in force while it costs at most this fraction more than the cheapest.
    #[arg(long, value_name = "F", default_value_t = quadcpg::spec::DEFAULT_GAIT_HYSTERESIS, allow_negative_numbers = true)]
    pub gait_hysteresis: f64,
    /// Do not save the default recording under runs/ when no sink is given.
    #[arg(long)]
    pub no_record: bool,
    /// Pace the run to the wall clock, so that the viewer shows it as it happens; without
    /// --duration (or with --duration inf), run until stopped (Ctrl-C ends it, finishing the files).
    #[arg(long)]
    pub realtime: bool,
    /// With --realtime: X times real time [default: 1].
    #[arg(long, value_name = "X", requires = "realtime", allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// Serve the run live to Foxglove (WebSocket) at ADDR [default: 127.0.0.1:8765], with the
    /// recording's channels (to watch it; `quadcpg drive --foxglove` also takes commands); best
    /// with --realtime.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    #[command(flatten)]
    pub rerun: RerunFlags,
    #[command(flatten)]
    pub mcap: McapFlags,
}

impl RunArgs {
    /// The library's specification of this run.
    pub fn spec(&self) -> RunSpec {
        self.world.apply(self.models.apply(RunSpec {
            gait: self.gait,
            omega1: self.omega1,
            duration: self.duration,
            config: self.config.clone(),
            overrides: Default::default(),
            seed: self.seed,
            timestep: self.timestep,
            substeps: self.substeps,
            omega1_ramp: self.omega1_ramp,
            transitions: self.transition.clone(),
            transition_tau: self.transition_tau,
            speed: self.speed,
            speed_ramp: self.speed_ramp,
            auto_gait: self.auto_gait,
            gait_map: self.gait_map.clone(),
            gait_hysteresis: self.gait_hysteresis,
            ..RunSpec::default()
        }))
    }
}

/// Rerun flags of `run` (and `replay`).
#[derive(Args, Debug, Clone, Default)]
pub struct RerunFlags {
    /// Open the Rerun viewer (the `rerun` binary on PATH) and stream the run to it.
    #[arg(long)]
    pub spawn: bool,
    /// Stream to a running Rerun viewer at URL [default: rerun+http://127.0.0.1:9876/proxy].
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_CONNECT_URL)]
    pub connect: Option<String>,
    /// Save a Rerun recording (.rrd).
    #[arg(long, value_name = "PATH")]
    pub rrd: Option<PathBuf>,
    /// Fixed recording id (reproducible files; the viewer merges recordings with the same id).
    #[arg(long, value_name = "ID")]
    pub recording_id: Option<String>,
    /// Also log a wall-clock `log_time` timeline (off by default, so files depend only on the run).
    #[arg(long)]
    pub log_wall_time: bool,
    /// Show the spawned viewer's own messages here [default: they go to a log file, named when
    /// it starts].
    #[arg(long)]
    pub viewer_output: bool,
    /// Leave the RRD footer out: memory stays flat however long the run (Rerun's tools then need
    /// `--check-footers false`).
    #[arg(long)]
    pub rrd_no_footer: bool,
}

impl RerunFlags {
    pub fn sinks(&self) -> RerunSinks {
        RerunSinks {
            spawn: self.spawn,
            connect: self.connect.clone(),
            rrd: self.rrd.clone(),
            recording_id: self.recording_id.clone(),
            log_wall_time: self.log_wall_time,
            viewer_log: (self.spawn && !self.viewer_output).then(viewer_log_path),
            no_footer: self.rrd_no_footer,
        }
    }
}

/// Where a spawned viewer's own messages go: one file per user in the temporary folder.
pub fn viewer_log_path() -> PathBuf {
    std::env::temp_dir().join("quadcpg-rerun-viewer.log")
}

/// MCAP flags of `run`.
#[derive(Args, Debug, Clone, Default)]
pub struct McapFlags {
    /// Record the run as MCAP (Foxglove schemas, zstd chunks); see `quadcpg inspect`/`replay`.
    #[arg(long, value_name = "PATH")]
    pub mcap: Option<PathBuf>,
}

impl McapFlags {
    pub fn sink(&self) -> McapSink {
        McapSink { mcap: self.mcap.clone() }
    }
}

pub fn execute(args: &RunArgs) -> Result<()> {
    // First, so that a signal during set-up also ends in a finished recording.
    let stop = super::stop_flag();
    if let Some(p) = &args.summary_json {
        output::check_writable("--summary-json", p, args.force)?;
    }
    let (rerun, mcap) = (args.rerun.sinks(), args.mcap.sink());
    rerun.validate(args.force)?;
    mcap.validate(args.force)?;
    let outputs: Vec<(&str, &Path)> = [("--summary-json", &args.summary_json), ("--rrd", &args.rerun.rrd), ("--mcap", &args.mcap.mcap)]
        .into_iter()
        .filter_map(|(f, p)| p.as_deref().map(|p| (f, p)))
        .collect();
    output::check_distinct(&outputs)?;
    // `--summary-json -` is the JSON on standard output: the table stays off it.
    let quiet = args.quiet || args.summary_json.as_deref().is_some_and(output::is_stdout);
    let mut spec = args.spec();
    // --realtime without a duration, or with an infinite one: until stopped.
    let until_stopped = args.realtime && spec.duration.is_none_or(f64::is_infinite) && spec.config.is_none();
    if until_stopped {
        spec.duration = Some(super::pace::UNTIL_STOPPED_S);
    }
    let rate = args.rate.unwrap_or(1.0);
    if !(rate.is_finite() && rate > 0.0 && rate <= 1000.0) {
        return Err(Error::input(format!("--rate must be in (0, 1000] × real time, got {rate}")));
    }
    if spec.auto_gait {
        // The map's range, the drive and the first gait's run all need the command schedule
        // and the config: read each once.
        spec = spec.with_inputs_read()?;
    }
    if spec.auto_gait && spec.gait_map.is_none() {
        spec.gait_map = Some(cached_map(&spec, quiet)?);
    }
    let prepared = plan::prepare(&spec)?;
    for n in &prepared.notes {
        eprintln!("quadcpg: note: {n}");
    }
    let mut recorders = Recorders::new();
    // The pacer goes first: each frame waits for its time before the other sinks get it.
    let pacer = args.realtime.then(|| std::rc::Rc::new(std::cell::RefCell::new(super::pace::Pacer::new(rate, quiet))));
    if let Some(p) = &pacer {
        recorders.push("pace", Box::new(super::pace::Paced(p.clone())));
    }
    // With no sink at all, the main job saves a Rerun recording under runs/ (a build without the
    // Rerun sink says that it records nothing).
    let no_sink = !rerun.any() && mcap.mcap.is_none() && !args.no_record;
    if no_sink && !cfg!(feature = "rerun") {
        eprintln!("quadcpg: warning: nothing recorded: {}", quadcpg::record::rerun::NOT_BUILT);
    }
    let default_rrd = (no_sink && cfg!(feature = "rerun")).then(|| default_rrd_path(prepared.plan.gait));
    if let Some(p) = &default_rrd {
        std::fs::create_dir_all("runs").map_err(|e| Error::io("cannot create folder", Path::new("runs"), e))?;
        output::check_writable("recording", p, true)?;
    }
    let mut warnings = Vec::new();
    if let (Some(log), false) = (&rerun.viewer_log, quiet) {
        eprintln!("quadcpg: the Rerun viewer's own messages go to {} (--viewer-output to see them here)", log.display());
    }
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
    if let Some(addr) = &args.foxglove {
        recorders.push("foxglove", foxglove_viewer(addr, prepared.plan.gait, quiet)?);
    }
    let (summary, ending) = prepared.simulate(&mut recorders, &stop)?;
    for e in &recorders.errors {
        eprintln!("quadcpg: warning: {e}");
    }
    if !quiet {
        print_summary(&summary);
    }
    if !summary.gait_ok && ending != Ending::Interrupted {
        eprintln!("quadcpg: warning: {}", verdict_line(&summary));
    }
    for w in &summary.request_warnings {
        eprintln!("quadcpg: warning: {w}");
    }
    if let Some(line) = pacer.as_ref().and_then(|p| p.borrow().report()) {
        if !quiet {
            eprintln!("quadcpg: {line}");
        }
    }
    if let Some(p) = &args.summary_json {
        write_summary(p, &summary)?;
    }
    if let Some(p) = default_rrd.filter(|p| p.exists()) {
        if !quiet {
            out!("\nrecording saved; open it with:  rerun {}", p.display());
        }
    }
    if ending == Ending::Ended && !quiet {
        out!("ended at the drive's end, t = {:.3} s (its timeline's end row)", summary.duration_s);
    }
    if ending == Ending::Interrupted {
        // A run until stopped ends this way: its summary is the run's, not a partial one.
        if until_stopped {
            if !quiet {
                out!("stopped at t = {:.3} s", summary.duration_s);
            }
            return Ok(());
        }
        return Err(Error::runtime(format!("interrupted at t = {:.3} s (partial summary above)", summary.duration_s)));
    }
    Ok(())
}

/// `--foxglove ADDR`: the run's channels served live (view only: a client's commands are
/// refused, said once).
#[cfg(feature = "live")]
fn foxglove_viewer(addr: &str, gait: Gait, quiet: bool) -> Result<Box<dyn quadcpg::record::Recorder>> {
    let live = quadcpg::record::live::FoxgloveLive::start(addr, false, gait)?;
    if !quiet {
        eprintln!("quadcpg: Foxglove live at {} (Foxglove: Open connection → Foxglove WebSocket)", live.url());
    }
    Ok(Box::new(live))
}

#[cfg(not(feature = "live"))]
fn foxglove_viewer(_addr: &str, _gait: Gait, _quiet: bool) -> Result<Box<dyn quadcpg::record::Recorder>> {
    Err(Error::input("--foxglove: this build has no Foxglove server (built without the `live` feature)"))
}

/// `runs/<gait>-<unix seconds>.rrd`.
fn default_rrd_path(gait: Gait) -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{gait}-{secs}.rrd"))
}

pub fn write_summary(path: &Path, s: &Summary) -> Result<()> {
    let mut text = serde_json::to_string_pretty(s).map_err(|e| Error::runtime(e.to_string()))?;
    text.push('\n');
    output::write_atomic("summary", path, text.as_bytes())
}

/// What the run saw that may explain a fall: foot targets out of reach, torques at their limits.
fn saw(s: &Summary) -> String {
    let mut parts = Vec::new();
    if s.ik_clamped_ticks > 0 {
        parts.push(format!("a foot target out of the leg's reach on {} leg-ticks (hip height or step too large for the legs)", s.ik_clamped_ticks));
    }
    if s.torque_limited_ticks > 0 {
        parts.push(format!("a joint torque at its limit on {:.0} % of control ticks", 100.0 * s.torque_limited_fraction));
    }
    if parts.is_empty() {
        "no foot target out of reach, no torque at its limit".into()
    } else {
        format!("saw {}", parts.join("; "))
    }
}

/// The one-line gait warning: which gait the feet did not walk, and why.
pub fn verdict_line(s: &Summary) -> String {
    format!("the feet did not walk the {} as designed: {}", s.final_gait, s.gait_warnings.join("; "))
}

fn fmt4(v: [f64; 4], digits: usize) -> String {
    v.iter().map(|x| format!("{x:.digits$}")).collect::<Vec<_>>().join("  ")
}

pub fn print_summary(s: &Summary) {
    let m = &s.metrics;
    let gait = if s.final_gait != s.gait { format!("{} -> {} (final)", s.gait, s.final_gait) } else { s.gait.to_string() };
    let signed = |v: [f64; 4]| v.iter().map(|x| format!("{x:+.3}")).collect::<Vec<_>>().join(" ");
    let rows: Vec<(&str, String)> = vec![
        ("gait", gait),
        ("robot", format!("{}, {:.2} kg, legs {:.3} m (thigh + calf)", s.robot.name, s.robot.mass_kg, s.robot.leg_length_m)),
        ("omega1", format!("{:.3} rad/s (locked rhythm {:.3} Hz)", s.omega1, s.locked_frequency_hz)),
        ("duration", format!("{:.2} s sim, {:.2} s wall, {:.1}x real time", s.duration_s, s.wall_s, s.realtime_factor)),
        ("fell", if m.fell { format!("YES at t = {:.2} s; {}", m.fell_at_s.unwrap_or(0.0), saw(s)) } else { "no".into() }),
        ("forward speed", format!("{:.3} m/s (window {:.1}-{:.1} s)", m.mean_forward_speed_mps, m.analysis_window_s[0], m.analysis_window_s[1])),
        ("distance", format!("{:.3} m forward, {:+.3} m lateral drift", m.distance_m, m.lateral_drift_m)),
        ("yaw change", format!("{:+.1} deg", m.yaw_change_deg)),
        ("stride frequency", format!("{:.3} Hz over {} strides", m.stride_frequency_hz, m.strides)),
        ("duty factor", format!("{}   (LF RF LH RH)", fmt4(m.duty_factor, 3))),
        ("steps per cycle", format!("{}   (touchdowns per CPG cycle; CPG {:.3} Hz)", fmt4(m.touchdowns_per_cycle, 3), m.cpg_frequency_hz)),
        if s.segments.len() > 1 {
            ("footfall phase", format!("{}   (whole window, mixed gaits: see the segments below)", fmt4(m.footfall_phase, 3)))
        } else {
            (
                "footfall phase",
                format!("{}   target {}   error {} cycles", fmt4(m.footfall_phase, 3), fmt4(s.target_footfall_phase, 3), signed(s.footfall_error_cycles)),
            )
        },
        ("body height", format!("{:.3} m, roll {:.1} deg rms, pitch {:.1} deg rms", m.mean_body_height_m, m.roll_rms_deg, m.pitch_rms_deg)),
        (
            "cost of transport",
            m.cost_of_transport.map_or("n/a (no forward progress)".into(), |c| format!("{c:.3} (Σ|τ·q̇|); positive work only {:.3}", m.cost_of_transport_positive.unwrap_or(f64::NAN))),
        ),
        ("Froude number", format!("{:.4}", m.froude)),
        ("sim steps", format!("{}", s.sim_steps)),
    ];
    let mut rows = rows;
    if s.torque_limited_ticks > 0 && !m.fell {
        rows.push(("torque limits", format!("a joint at its limit on {:.1} % of control ticks", 100.0 * s.torque_limited_fraction)));
    }
    if let Some(c) = &s.cmd {
        let e = &c.tracking_rms;
        rows.push((
            "command",
            format!(
                "vx {:+.3} vy {:+.3} yaw rate {:+.3} (window mean; {} {}row{})",
                c.mean.vx_mps,
                c.mean.vy_mps,
                c.mean.yaw_rate_radps,
                c.source,
                if c.ramped { "ramped, " } else { "" },
                if c.rows.len() == 1 { String::new() } else { format!("s: {}", c.rows.len()) }
            ),
        ));
        rows.push(("tracking error", format!("vx {:.3} m/s, vy {:.3} m/s, yaw rate {:.3} rad/s (RMS over strides)", e.vx_mps, e.vy_mps, e.yaw_rate_radps)));
    }
    if s.cmd.is_some() || s.yaw_rate_radps.abs() > 0.02 || s.lateral_speed_mps.abs() > 0.02 {
        let radius = s.turn_radius_m.map_or(String::new(), |r| format!(", turn radius {r:.2} m"));
        rows.push(("measured", format!("vx {:+.3} vy {:+.3} m/s, yaw rate {:+.3} rad/s (heading frame, per stride){radius}", s.forward_speed_heading_mps, s.lateral_speed_mps, s.yaw_rate_radps)));
    }
    if !s.terrain.is_flat() {
        rows.push(("terrain", format!("{}: {:.2} m along the ground, {:.3} m/s", s.terrain, s.ground_distance_m, s.ground_speed_mps)));
    }
    if !s.pushes.is_empty() {
        let last = s.fall_after_push.map_or(String::new(), |f| format!("; fell {:.2} s after push {} (t = {:.2} s)", f.fell_at_s - f.push_t_s, f.push + 1, f.push_t_s));
        rows.push(("pushes", format!("{} of {:.2} m/s over {:.2} s{last}", s.pushes_applied, s.pushes[0].dv_mps, s.pushes[0].duration_s)));
    }
    if let Some(kg) = s.payload_kg {
        rows.push(("payload", format!("{kg:.2} kg on the trunk")));
    }
    if let Some(mu) = s.friction {
        rows.push(("friction", format!("{mu:.3}")));
    }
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
    if s.segments.len() > 1 {
        for g in &s.segments {
            rows.push((
                "segment",
                format!(
                    "{} {:.2}-{:.2} s: {:.3} m/s, footfalls {} target {} error {} cycles",
                    g.gait,
                    g.t_start,
                    g.t_end,
                    g.mean_forward_speed_mps,
                    fmt4(g.footfall_phase, 3),
                    fmt4(g.target_footfall_phase, 3),
                    signed(g.footfall_error_cycles)
                ),
            ));
        }
    }
    rows.push(("verdict", if s.gait_ok { format!("the feet walk the {} as designed", s.final_gait) } else { format!("NOT the {}: {}", s.final_gait, s.gait_warnings.join("; ")) }));
    for (k, v) in rows {
        out!("{k:>18}  {v}");
    }
}

/// The energy map for `spec`'s robot (the library's cache, [`quadcpg::experiment::map::cached_map`])
/// with a progress bar; its notes on stderr unless `quiet`.
fn cached_map(spec: &RunSpec, quiet: bool) -> Result<PathBuf> {
    use quadcpg::experiment::Progress;
    struct Notes<'a> {
        bar: &'a super::Bar,
        quiet: bool,
    }
    impl Progress for Notes<'_> {
        fn start(&self, total: u64) {
            self.bar.start(total);
        }
        fn advance(&self, n: u64) {
            self.bar.advance(n);
        }
        fn note(&self, text: &str) {
            if !self.quiet {
                self.bar.note(&format!("quadcpg: note: {text}"));
            }
        }
    }
    let bar = super::Bar::new("map trials");
    let path = quadcpg::experiment::map::cached_map(spec, &super::stop_flag(), &Notes { bar: &bar, quiet });
    bar.finish();
    path
}
