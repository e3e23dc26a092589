//! `quadcpg sweep`: run one gait (or several) over a grid of CPG base frequencies ω₁ and tabulate
//! how each trial moved: forward speed, cost of transport Σ|τ·q̇| / (m g v), stride frequency, duty
//! factor, Froude number v² / (g h), falls and divergences.
//!
//! The trials run in parallel on a rayon pool of `--jobs` threads: ONE `MjModel` per gait shared by
//! every worker (it is `Sync`), one [`Sim`] (and so one `MjData`) per trial, as in MuJoCo's
//! `testspeed`. Each trial is a pure function of its plan, so the rows are bitwise identical to a
//! sequential run whatever the number of jobs. A trial that falls or diverges is a row, not a crash;
//! rows come back sorted by (gait, ω₁). SIGINT/SIGTERM stops the sweep: the rows finished so far
//! are printed and written, and the exit code is 1.

use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::commands::run::{prepare, Prepared, RunArgs};
use crate::cpg;
use crate::error::{finite, positive, Error, Result};
use crate::output;
use crate::sim::{Ending, Sim};

/// More trials than this need `--yes`.
pub const MAX_TRIALS_WITHOUT_YES: usize = 10_000;
/// Hard limit on the number of trials, with or without `--yes`.
pub const MAX_TRIALS: usize = 10_000_000;
/// A steady trial's stride frequency is within this fraction of the locked rhythm Ω / 2π.
pub const STRIDE_MATCH: f64 = 0.03;
/// A steady trial's |lateral drift| is at most this fraction of its forward distance.
pub const MAX_DRIFT_RATIO: f64 = 0.5;
/// A steady trial turns by at most this much, degrees.
pub const MAX_YAW_DEG: f64 = 90.0;
/// STOP is part of the grid when it is within this fraction of STEP of a grid point.
pub const GRID_TOLERANCE: f64 = 1e-9;

/// `quadcpg sweep` arguments.
#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// Gait preset(s), comma-separated: walk, walk-diagonal, trot, pace, bound, gallop-transverse,
    /// gallop-rotary, pronk.
    #[arg(long, value_name = "NAME[,NAME…]", default_value = "trot")]
    pub gait: String,
    /// Grid of CPG base frequencies ω₁, rad/s: START:STOP:STEP, STOP included (within 1e-9 STEP)
    /// (required).
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true)]
    pub omega1: Option<String>,
    /// Simulated time per trial, s [default: the config's, else 20].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Parallel trials [default: the number of available cores].
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// Write the rows as CSV (see README for the columns).
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Plot speed and cost of transport against ω₁ per gait; PNG or SVG by extension.
    #[arg(long, value_name = "PATH")]
    pub plot: Option<PathBuf>,
    /// Allow more than 10,000 trials.
    #[arg(long)]
    pub yes: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Do not print the table.
    #[arg(long, short)]
    pub quiet: bool,
    /// MJCF model (default: the built-in Go1-class model).
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// TOML name mapping for another quadruped model (needs --model).
    #[arg(long, value_name = "PATH")]
    pub robot: Option<PathBuf>,
    /// TOML run configuration (as for `run`; its gait.omega1 is ignored: the grid sets ω₁).
    #[arg(long, value_name = "PATH")]
    pub config: Option<PathBuf>,
}

impl SweepArgs {
    /// A sweep of `gaits` over the grid `omega1` (START:STOP:STEP) with `duration` s per trial,
    /// built-in model, no output files, no table: for tests and benchmarks.
    pub fn for_grid(gaits: &str, omega1: &str, duration: f64) -> Self {
        SweepArgs {
            gait: gaits.into(),
            omega1: Some(omega1.into()),
            duration: Some(duration),
            jobs: None,
            csv: None,
            plot: None,
            yes: false,
            force: false,
            quiet: true,
            model: None,
            robot: None,
            config: None,
        }
    }

    /// The `run` arguments of one gait of this sweep.
    pub fn run_args(&self, gait: &str) -> RunArgs {
        let mut a = RunArgs::for_gait(gait, 0.0);
        a.duration = self.duration;
        a.model.clone_from(&self.model);
        a.robot.clone_from(&self.robot);
        a.config.clone_from(&self.config);
        a
    }
}

/// One trial's outcome: a row of the table and the CSV. Metrics are `None` when the trial
/// diverged (or failed otherwise) before producing them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepRow {
    pub gait: String,
    /// CPG base frequency ω₁, rad/s.
    pub omega1: f64,
    /// Designed locked rhythm Ω / 2π, Hz.
    pub locked_frequency_hz: f64,
    pub mean_forward_speed_mps: Option<f64>,
    pub cost_of_transport: Option<f64>,
    pub fell: bool,
    pub fell_at_s: Option<f64>,
    pub stride_frequency_hz: Option<f64>,
    /// Mean of the four legs' measured duty factors.
    pub duty_factor_mean: Option<f64>,
    pub froude: Option<f64>,
    pub distance_m: Option<f64>,
    pub lateral_drift_m: Option<f64>,
    pub yaw_change_deg: Option<f64>,
    pub strides: Option<usize>,
    /// Sim time reached, s.
    pub duration_s: f64,
    /// MuJoCo diverged (bad accelerations, NaN, runaway joint speed).
    pub diverged: bool,
    /// Why the trial did not complete (divergence or another failure), one line.
    pub error: Option<String>,
}

impl SweepRow {
    /// Why a trial that neither fell nor diverged is still not a steady gait: its feet did not
    /// follow the CPG's rhythm (measured stride frequency more than [`STRIDE_MATCH`] off the
    /// locked rhythm: skipped or extra steps), it went sideways more than [`MAX_DRIFT_RATIO`] of
    /// the way forward, or it turned more than [`MAX_YAW_DEG`]. `None` when steady (or failed).
    pub fn unsteady(&self) -> Option<&'static str> {
        if self.fell || self.diverged || self.error.is_some() {
            return None;
        }
        // Written so that a missing or NaN metric counts as unsteady.
        let within = |v: f64, limit: f64| v.abs() <= limit;
        let f = self.stride_frequency_hz.unwrap_or(0.0);
        if !within(f / self.locked_frequency_hz - 1.0, STRIDE_MATCH) {
            return Some("off rhythm");
        }
        if !within(self.lateral_drift_m.unwrap_or(f64::NAN), MAX_DRIFT_RATIO * self.distance_m.unwrap_or(0.0).abs()) {
            return Some("sideways");
        }
        if !within(self.yaw_change_deg.unwrap_or(f64::NAN), MAX_YAW_DEG) {
            return Some("turned");
        }
        None
    }

    /// Neither fell nor diverged, and a steady gait ([`SweepRow::unsteady`]).
    pub fn steady(&self) -> bool {
        !(self.fell || self.diverged || self.error.is_some()) && self.unsteady().is_none()
    }

    /// The speed of a steady trial (`None` otherwise): what counts for monotone ranges and `tune`.
    pub fn good_speed(&self) -> Option<f64> {
        if self.steady() {
            self.mean_forward_speed_mps.filter(|v| v.is_finite())
        } else {
            None
        }
    }
}

/// One gait of a sweep, prepared once: its model is shared by all of its trials.
pub struct GaitJob {
    pub prepared: Prepared,
}

/// A planned sweep: prepared gaits (sorted by name) and the ω₁ grid.
pub struct SweepPlan {
    pub gaits: Vec<GaitJob>,
    pub grid: Vec<f64>,
    pub jobs: usize,
}

impl SweepPlan {
    pub fn trials(&self) -> usize {
        self.gaits.len() * self.grid.len()
    }
}

/// The result of a sweep. `rows` are sorted by (gait, ω₁); when `interrupted`, they are the
/// trials finished before the stop.
#[derive(Clone, Debug)]
pub struct SweepReport {
    pub rows: Vec<SweepRow>,
    pub planned: usize,
    pub interrupted: bool,
    pub jobs: usize,
    pub wall_s: f64,
}

/// Parse `START:STOP:STEP` (rad/s) into the grid START + i·STEP, i = 0, 1, …, up to STOP inclusive
/// within [`GRID_TOLERANCE`]·STEP (the last point is then STOP exactly). `flag` names the option.
/// `limit` bounds the number of points (the error says so).
pub fn parse_grid(flag: &str, text: &str, limit: usize) -> Result<Vec<f64>> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 3 {
        return Err(Error::input(format!("{flag} must be START:STOP:STEP (rad/s), got '{text}'")));
    }
    let num = |name: &str, s: &str| -> Result<f64> {
        let v: f64 = s.trim().parse().map_err(|_| Error::input(format!("{flag}: {name} must be a number, got '{s}'")))?;
        finite(&format!("{flag}: {name}"), v)
    };
    let (start, stop, step) = (num("START", parts[0])?, num("STOP", parts[1])?, num("STEP", parts[2])?);
    if step <= 0.0 {
        return Err(Error::input(format!("{flag}: STEP must be > 0, got {step}")));
    }
    if stop < start {
        return Err(Error::input(format!("{flag}: STOP ({stop}) must not be less than START ({start})")));
    }
    let span = (stop - start) / step;
    if !span.is_finite() || span + 1.0 > limit as f64 {
        return Err(Error::input(format!("{flag} {text} gives more than {limit} points")));
    }
    let n = (span + GRID_TOLERANCE).floor() as usize + 1;
    let grid = (0..n)
        .map(|i| {
            let w = start + i as f64 * step;
            if (w - stop).abs() <= GRID_TOLERANCE * step { stop } else { w }
        })
        .collect();
    Ok(grid)
}

/// Parse `NAME[,NAME…]`, check every name, and return them sorted and without repeats.
pub fn parse_gaits(flag: &str, text: &str) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for name in text.split(',').map(str::trim) {
        if name.is_empty() {
            return Err(Error::input(format!("{flag}: empty gait name in '{text}'")));
        }
        let gait: cpg::Gait = name.parse().map_err(|e: Error| Error::input(format!("{flag}: {e}")))?;
        names.push(gait.name().to_string());
    }
    names.sort();
    names.dedup();
    Ok(names)
}

/// Validate the arguments and prepare every gait (model loaded and bound, CPG designed, each
/// grid point checked). No trial runs here; output paths are not checked here either.
pub fn plan(args: &SweepArgs) -> Result<SweepPlan> {
    let gaits = parse_gaits("--gait", &args.gait)?;
    let grid_text = args.omega1.as_deref().ok_or_else(|| Error::input("--omega1 START:STOP:STEP (rad/s) is required"))?;
    let grid = parse_grid("--omega1", grid_text, MAX_TRIALS)?;
    let trials = grid.len() * gaits.len();
    if trials > MAX_TRIALS {
        return Err(Error::input(format!("--gait × --omega1 gives {trials} trials; at most {MAX_TRIALS}")));
    }
    if trials > MAX_TRIALS_WITHOUT_YES && !args.yes {
        return Err(Error::input(format!(
            "--omega1 {grid_text} × {} gait(s) gives {trials} trials, more than {MAX_TRIALS_WITHOUT_YES}; add --yes to run them",
            gaits.len()
        )));
    }
    if grid[0] <= 0.0 {
        return Err(Error::input(format!("--omega1: START must be > 0 rad/s, got {}", grid[0])));
    }
    if let Some(d) = args.duration {
        positive("--duration", d)?;
    }
    let jobs = match args.jobs {
        Some(0) => return Err(Error::input("--jobs must be at least 1")),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let mut jobs_out = Vec::with_capacity(gaits.len());
    for g in &gaits {
        let prepared = prepare(&args.run_args(g))?;
        // Every grid point must give a positive locked rhythm: check the ends (Ω is affine in ω₁).
        for &w in [grid[0], grid[grid.len() - 1]].iter() {
            prepared.plan_with_omega1(w).map_err(|e| Error::input(format!("--omega1 {w} for {g}: {e}")))?;
        }
        jobs_out.push(GaitJob { prepared });
    }
    Ok(SweepPlan { gaits: jobs_out, grid, jobs })
}

/// Run one trial of `p` at ω₁ = `omega1` (rad/s). `None` when `stop` ended it before it finished.
/// Physics divergence and other failures become rows with `diverged`/`error` set.
pub fn run_trial(p: &Prepared, omega1: f64, stop: &AtomicBool) -> Option<SweepRow> {
    let gait = p.plan.gait.clone();
    let failed = |locked_hz: f64, t: f64, diverged: bool, msg: String| SweepRow {
        gait: gait.clone(),
        omega1,
        locked_frequency_hz: locked_hz,
        mean_forward_speed_mps: None,
        cost_of_transport: None,
        fell: false,
        fell_at_s: None,
        stride_frequency_hz: None,
        duty_factor_mean: None,
        froude: None,
        distance_m: None,
        lateral_drift_m: None,
        yaw_change_deg: None,
        strides: None,
        duration_s: t,
        diverged,
        error: Some(msg.replace('\n', " ")),
    };
    if stop.load(Ordering::Relaxed) {
        return None;
    }
    let plan = match p.plan_with_omega1(omega1) {
        Ok(plan) => plan,
        Err(e) => return Some(failed(f64::NAN, 0.0, false, e.to_string())),
    };
    let locked_hz = plan.design.locked_frequency / std::f64::consts::TAU;
    let mut sim = match Sim::new(&p.model, p.robot.clone(), plan) {
        Ok(s) => s,
        Err(e) => return Some(failed(locked_hz, 0.0, false, e.to_string())),
    };
    match sim.run(&mut (), &p.meta, stop) {
        Ok((_, Ending::Interrupted)) => None,
        Ok((s, _)) => {
            let m = &s.metrics;
            let finite = |v: f64| Some(v).filter(|v| v.is_finite());
            Some(SweepRow {
                gait,
                omega1,
                locked_frequency_hz: s.locked_frequency_hz,
                mean_forward_speed_mps: finite(m.mean_forward_speed_mps),
                cost_of_transport: m.cost_of_transport.filter(|v| v.is_finite()),
                fell: m.fell,
                fell_at_s: m.fell_at_s,
                stride_frequency_hz: finite(m.stride_frequency_hz),
                duty_factor_mean: finite(m.duty_factor.iter().sum::<f64>() / 4.0),
                froude: finite(m.froude),
                distance_m: finite(m.distance_m),
                lateral_drift_m: finite(m.lateral_drift_m),
                yaw_change_deg: finite(m.yaw_change_deg),
                strides: Some(m.strides),
                duration_s: s.duration_s,
                diverged: false,
                error: None,
            })
        }
        Err(Error::Physics { t, reason }) => Some(failed(locked_hz, t, true, format!("physics diverged at t = {t:.3} s: {reason}"))),
        Err(e) => Some(failed(locked_hz, sim.time(), false, e.to_string())),
    }
}

/// Run every trial of `plan` on a pool of `plan.jobs` threads. `progress` gets one tick per
/// finished trial. Rows are sorted by (gait, ω₁) and do not depend on the number of jobs.
pub fn run(plan: &SweepPlan, stop: &AtomicBool, progress: Option<&indicatif::ProgressBar>) -> Result<SweepReport> {
    use rayon::prelude::*;
    let wall = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.jobs)
        .thread_name(|i| format!("sweep-{i}"))
        .build()
        .map_err(|e| Error::runtime(format!("cannot start {} worker threads: {e}", plan.jobs)))?;
    let tasks: Vec<(usize, f64)> = (0..plan.gaits.len()).flat_map(|g| plan.grid.iter().map(move |&w| (g, w))).collect();
    let results: Vec<Option<SweepRow>> = pool.install(|| {
        tasks
            .par_iter()
            .map(|&(g, w)| {
                let row = run_trial(&plan.gaits[g].prepared, w, stop);
                if let (Some(pb), Some(_)) = (progress, &row) {
                    pb.inc(1);
                }
                row
            })
            .collect()
    });
    let mut rows: Vec<SweepRow> = results.into_iter().flatten().collect();
    rows.sort_by(|a, b| a.gait.cmp(&b.gait).then(a.omega1.total_cmp(&b.omega1)));
    let interrupted = stop.load(Ordering::Relaxed) && rows.len() < tasks.len();
    Ok(SweepReport { rows, planned: tasks.len(), interrupted, jobs: plan.jobs, wall_s: wall.elapsed().as_secs_f64() })
}

/// Plan and run a sweep without progress bar or output files (the library entry point).
pub fn sweep(args: &SweepArgs, stop: &AtomicBool) -> Result<SweepReport> {
    let plan = plan(args)?;
    run(&plan, stop, None)
}

/// A contiguous stretch of a gait's rows (indices `first..=last` into the slice given to
/// [`monotone_runs`]) on which every trial is steady ([`SweepRow::steady`]: no fall, no divergence,
/// on rhythm, straight) and the speed rises strictly with ω₁.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MonotoneRun {
    pub first: usize,
    pub last: usize,
    /// ω₁ at both ends, rad/s.
    pub omega1: [f64; 2],
    /// Forward speed at both ends, m/s.
    pub speed_mps: [f64; 2],
}

/// The maximal monotone rising runs (at least two points) of `(ω₁, good speed)` points sorted by
/// ω₁; a `None` speed (fell, diverged, unsteady) breaks a run. Sorted by ω₁.
pub fn monotone_runs(points: &[(f64, Option<f64>)]) -> Vec<MonotoneRun> {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < points.len() {
        if points[i].1.is_none() {
            i += 1;
            continue;
        }
        let mut j = i;
        while j + 1 < points.len() {
            match (points[j].1, points[j + 1].1) {
                (Some(a), Some(b)) if b > a => j += 1,
                _ => break,
            }
        }
        if j > i {
            runs.push(MonotoneRun {
                first: i,
                last: j,
                omega1: [points[i].0, points[j].0],
                speed_mps: [points[i].1.unwrap_or(f64::NAN), points[j].1.unwrap_or(f64::NAN)],
            });
        }
        i = j + 1;
    }
    runs
}

/// The longest monotone run (most points; ties: the wider speed range, then the lower ω₁).
pub fn longest_run(runs: &[MonotoneRun]) -> Option<MonotoneRun> {
    runs.iter().copied().reduce(|best, r| {
        let (nb, nr) = (best.last - best.first, r.last - r.first);
        let (sb, sr) = (best.speed_mps[1] - best.speed_mps[0], r.speed_mps[1] - r.speed_mps[0]);
        if nr > nb || (nr == nb && sr > sb) { r } else { best }
    })
}

/// The longest monotone rising run of each gait in `rows` (sorted by gait, then ω₁).
pub fn monotone_ranges(rows: &[SweepRow]) -> Vec<(String, Option<MonotoneRun>)> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < rows.len() {
        let gait = &rows[start].gait;
        let end = rows[start..].iter().position(|r| &r.gait != gait).map_or(rows.len(), |k| start + k);
        let pts: Vec<(f64, Option<f64>)> = rows[start..end].iter().map(|r| (r.omega1, r.good_speed())).collect();
        out.push((gait.clone(), longest_run(&monotone_runs(&pts))));
        start = end;
    }
    out
}

/// The CSV header; the columns follow [`SweepRow`]'s fields in order.
pub const CSV_HEADER: &str = "gait,omega1,locked_frequency_hz,mean_forward_speed_mps,cost_of_transport,fell,fell_at_s,\
stride_frequency_hz,duty_factor_mean,froude,distance_m,lateral_drift_m,yaw_change_deg,strides,duration_s,diverged,steady,error";

/// The rows as CSV text: numbers in Rust's shortest round-trip form (so equal text means
/// bitwise-equal numbers), empty cells for missing values, the error quoted.
pub fn to_csv(rows: &[SweepRow]) -> String {
    use std::fmt::Write;
    fn opt<T: std::fmt::Display>(v: &Option<T>) -> String {
        v.as_ref().map_or(String::new(), |x| x.to_string())
    }
    let mut s = String::with_capacity(64 + rows.len() * 200);
    s.push_str(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let err = r.error.as_ref().map_or(String::new(), |e| format!("\"{}\"", e.replace('"', "\"\"")));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.gait,
            r.omega1,
            r.locked_frequency_hz,
            opt(&r.mean_forward_speed_mps),
            opt(&r.cost_of_transport),
            r.fell,
            opt(&r.fell_at_s),
            opt(&r.stride_frequency_hz),
            opt(&r.duty_factor_mean),
            opt(&r.froude),
            opt(&r.distance_m),
            opt(&r.lateral_drift_m),
            opt(&r.yaw_change_deg),
            opt(&r.strides),
            r.duration_s,
            r.diverged,
            r.steady(),
            err
        );
    }
    s
}

fn plot_is_svg(path: &Path) -> Result<bool> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("svg") => Ok(true),
        Some("png") => Ok(false),
        _ => Err(Error::input(format!("--plot: the file name must end in .png or .svg: {}", path.display()))),
    }
}

/// Check the output paths before any trial runs.
pub fn check_outputs(args: &SweepArgs) -> Result<()> {
    if let Some(p) = &args.csv {
        output::check_writable("--csv", p, args.force)?;
    }
    if let Some(p) = &args.plot {
        plot_is_svg(p)?;
        output::check_writable("--plot", p, args.force)?;
    }
    if let (Some(a), Some(b)) = (&args.csv, &args.plot) {
        if a == b {
            return Err(Error::input(format!("--csv and --plot name the same file: {}", a.display())));
        }
    }
    Ok(())
}

/// Speed (top) and cost of transport (bottom) against ω₁, one colour per gait; trials that fell
/// are crosses, trials that diverged are crosses on the ω₁ axis. Written under a temporary name
/// (same extension, for the encoder) and renamed.
pub fn plot(path: &Path, rows: &[SweepRow]) -> Result<()> {
    let is_svg = plot_is_svg(path)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = if is_svg { "svg" } else { "png" };
    let tmp = path.with_file_name(format!(".{name}.partial.{ext}"));
    let size = (1000, 760);
    let res = if is_svg {
        draw(plotters::backend::SVGBackend::new(&tmp, size), rows)
    } else {
        draw(plotters::backend::BitMapBackend::new(&tmp, size), rows)
    };
    if let Err(msg) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::runtime(format!("cannot draw the plot ({msg}): {}", path.display())));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io("cannot write plot", path, e)
    })
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-3 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

fn draw<DB: plotters::prelude::DrawingBackend>(backend: DB, rows: &[SweepRow]) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::*;
    let text = super::cpg::ensure_font();
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, bottom) = root.split_vertically(380);
    let palette = [
        RGBColor(0x1f, 0x77, 0xb4),
        RGBColor(0xff, 0x7f, 0x0e),
        RGBColor(0x2c, 0xa0, 0x2c),
        RGBColor(0x94, 0x67, 0xbd),
        RGBColor(0x8c, 0x56, 0x4b),
        RGBColor(0xe3, 0x77, 0xc2),
        RGBColor(0x7f, 0x7f, 0x7f),
        RGBColor(0x17, 0xbe, 0xcf),
    ];
    let mut gaits: Vec<&str> = rows.iter().map(|r| r.gait.as_str()).collect();
    gaits.dedup();
    let (wmin, wmax) = rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r.omega1), b.max(r.omega1)));
    let (wlo, whi) = padded(wmin, wmax);
    type Pick = fn(&SweepRow) -> Option<f64>;
    let panels: [(&DrawingArea<DB, plotters::coord::Shift>, &str, Pick); 2] = [
        (&top, "forward speed (m/s)", |r| r.mean_forward_speed_mps),
        (&bottom, "cost of transport", |r| r.cost_of_transport),
    ];
    for (pi, (area, ylabel, pick)) in panels.into_iter().enumerate() {
        let vals: Vec<f64> = rows.iter().filter_map(pick).filter(|v| v.is_finite()).collect();
        let (vmin, vmax) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        // Cost of transport explodes as the speed goes to zero: cap its axis at 4× the median
        // and draw larger values on the top edge.
        let mut sorted = vals.clone();
        sorted.sort_by(f64::total_cmp);
        let cap = if pi == 1 && !sorted.is_empty() { 4.0 * sorted[sorted.len() / 2].abs() } else { f64::INFINITY };
        let vmax = if vmax > cap && cap > 0.0 { cap } else { vmax };
        let (ylo, yhi) = if vals.is_empty() { (0.0, 1.0) } else { padded(vmin.min(0.0), vmax) };
        let pick = move |r: &SweepRow| pick(r).map(|v| v.clamp(ylo, yhi));
        let mut builder = ChartBuilder::on(area);
        builder.margin(14);
        if text {
            builder.x_label_area_size(40).y_label_area_size(64);
            if pi == 0 {
                builder.caption("quadcpg sweep: speed and cost of transport against ω₁ (○ unsteady, × fell or diverged)", ("sans-serif", 20));
            }
        }
        let mut chart = builder.build_cartesian_2d(wlo..whi, ylo..yhi).map_err(|e| e.to_string())?;
        if text {
            chart
                .configure_mesh()
                .x_desc("ω₁ (rad/s)")
                .y_desc(ylabel)
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
        } else {
            chart.configure_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
        }
        for (gi, g) in gaits.iter().enumerate() {
            let c = palette[gi % palette.len()];
            let mine: Vec<&SweepRow> = rows.iter().filter(|r| r.gait == *g).collect();
            let good: Vec<(f64, f64)> = mine.iter().filter(|r| !r.fell && !r.diverged).filter_map(|r| pick(r).map(|v| (r.omega1, v))).collect();
            let drawn = chart.draw_series(LineSeries::new(good.iter().copied(), c.stroke_width(2))).map_err(|e| e.to_string())?;
            if text && pi == 0 {
                drawn.label(*g).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
            // Steady trials filled, unsteady ones (off rhythm, sideways, turning) hollow.
            let dots: Vec<((f64, f64), bool)> = mine
                .iter()
                .filter(|r| !r.fell && !r.diverged)
                .filter_map(|r| pick(r).map(|v| ((r.omega1, v), r.steady())))
                .collect();
            chart
                .draw_series(dots.iter().map(|&(p, steady)| Circle::new(p, 3, if steady { c.filled() } else { c.stroke_width(1) })))
                .map_err(|e| e.to_string())?;
            // Falls at their measured value (or on the axis), divergences on the axis.
            let bad: Vec<(f64, f64)> = mine
                .iter()
                .filter(|r| r.fell || r.diverged || r.error.is_some())
                .map(|r| (r.omega1, pick(r).filter(|v| v.is_finite()).unwrap_or(ylo.max(0.0)).clamp(ylo, yhi)))
                .collect();
            chart.draw_series(bad.iter().map(|&p| Cross::new(p, 6, c.stroke_width(2)))).map_err(|e| e.to_string())?;
        }
        if text && pi == 0 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// The rows as a fixed-width table, then the monotone range of each gait.
pub fn print_table(report: &SweepReport) {
    println!(
        "{:<18} {:>9} {:>7} {:>8} {:>7} {:>8} {:>6} {:>7} {:>7} {:>7}  status",
        "gait", "ω₁ rad/s", "Ω Hz", "speed", "CoT", "stride", "duty", "Froude", "yaw°", "drift"
    );
    for r in &report.rows {
        let status = if r.diverged {
            "DIVERGED".to_string()
        } else if let Some(e) = &r.error {
            format!("ERROR: {e}")
        } else if r.fell {
            format!("FELL at {:.2} s", r.fell_at_s.unwrap_or(r.duration_s))
        } else if let Some(why) = r.unsteady() {
            format!("unsteady ({why})")
        } else {
            "ok".to_string()
        };
        println!(
            "{:<18} {:>9.3} {:>7.3} {:>8} {:>7} {:>8} {:>6} {:>7} {:>7} {:>7}  {status}",
            r.gait,
            r.omega1,
            r.locked_frequency_hz,
            cell(r.mean_forward_speed_mps, 3),
            cell(r.cost_of_transport, 3),
            cell(r.stride_frequency_hz, 3),
            cell(r.duty_factor_mean, 3),
            cell(r.froude, 3),
            cell(r.yaw_change_deg, 1),
            cell(r.lateral_drift_m, 3),
        );
    }
    for (gait, run) in monotone_ranges(&report.rows) {
        match run {
            Some(m) => println!(
                "{gait}: speed rises monotonically from {:.3} m/s at ω₁ = {:.3} rad/s to {:.3} m/s at {:.3} rad/s ({} points)",
                m.speed_mps[0],
                m.omega1[0],
                m.speed_mps[1],
                m.omega1[1],
                m.last - m.first + 1
            ),
            None => println!("{gait}: no monotone rising stretch of two or more steady trials"),
        }
    }
    let fell = report.rows.iter().filter(|r| r.fell).count();
    let diverged = report.rows.iter().filter(|r| r.diverged).count();
    let unsteady = report.rows.iter().filter(|r| r.unsteady().is_some()).count();
    println!(
        "{} of {} trials on {} jobs in {:.2} s wall; {fell} fell, {diverged} diverged, {unsteady} unsteady",
        report.rows.len(),
        report.planned,
        report.jobs,
        report.wall_s
    );
}

/// Run `quadcpg sweep`.
pub fn execute(args: &SweepArgs) -> Result<()> {
    let plan = plan(args)?;
    check_outputs(args)?;
    let stop = crate::commands::run::stop_flag();
    let pb = indicatif::ProgressBar::with_draw_target(Some(plan.trials() as u64), indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} {bar:40} {pos}/{len} trials  {elapsed_precise}  eta {eta}") {
        pb.set_style(style);
    }
    let report = run(&plan, &stop, Some(&pb));
    pb.finish_and_clear();
    let report = report?;
    if !args.quiet {
        print_table(&report);
    }
    if let Some(p) = &args.csv {
        output::write_atomic("CSV", p, to_csv(&report.rows).as_bytes())?;
        if !args.quiet {
            println!("wrote {} rows: {}", report.rows.len(), p.display());
        }
    }
    if let Some(p) = &args.plot {
        if !report.rows.is_empty() {
            plot(p, &report.rows)?;
            if !args.quiet {
                println!("wrote plot: {}", p.display());
            }
        }
    }
    if report.interrupted {
        return Err(Error::runtime(format!(
            "interrupted: {} of {} trials finished (partial results above{})",
            report.rows.len(),
            report.planned,
            if args.csv.is_some() || args.plot.is_some() { " and in the output files" } else { "" }
        )));
    }
    Ok(())
}
