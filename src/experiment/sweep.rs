//! A sweep: one gait (or several) over a grid of CPG base frequencies ω₁, every trial in
//! parallel, reduced to rows of speed, cost of transport Σ|τ·q̇| / (m g v), stride frequency,
//! duty factor, Froude number v² / (g h), falls and divergences; and the monotone stretches of
//! speed against ω₁ that `tune` solves on.
//!
//! The trials run on a rayon pool of `jobs` threads: ONE `MjModel` per gait shared by every
//! worker (it is `Sync`), one [`Sim`](crate::sim::Sim) (and so one `MjData`) per trial, as in
//! MuJoCo's `testspeed`. Each trial is a pure function of its plan, so the rows are bitwise
//! identical to a sequential run whatever the number of jobs. Rows come back sorted by
//! (gait, ω₁). When `stop` is raised, the rows finished so far come back with `interrupted`.

use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

use super::shard::{trial_key, JsonlRow, JsonlSink, Shard};
use super::trial::{run_trial, SweepRow};
use super::{resolve_jobs, Progress};
use crate::error::{positive, Error, Result};
use crate::plan::{prepare, Prepared};
use crate::gait::Gait;
use crate::spec::{parse_gaits, Grid, RunSpec};

/// More trials than this need `allow_many` (`--yes`).
pub const MAX_TRIALS_WITHOUT_YES: usize = 10_000;
/// Hard limit on the number of trials, with or without `--yes`.
pub const MAX_TRIALS: usize = 10_000_000;

/// A sweep, as asked for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Gait preset names (sorted and de-duplicated by [`plan`]).
    pub gaits: Vec<Gait>,
    /// The ω₁ grid, rad/s.
    pub omega1: Grid,
    /// Every trial's run (its `gait` and `omega1` are replaced by the sweep's).
    #[serde(default)]
    pub run: RunSpec,
    /// Parallel trials (`None`: the number of available cores).
    #[serde(default)]
    pub jobs: Option<usize>,
    /// Allow more than [`MAX_TRIALS_WITHOUT_YES`] trials.
    #[serde(default)]
    pub allow_many: bool,
}

impl SweepSpec {
    /// `gaits` (comma-separated) over `omega1`, `duration` s per trial, built-in model.
    pub fn new(gaits: &str, omega1: Grid, duration: f64) -> Result<Self> {
        let run = RunSpec { duration: Some(duration), ..RunSpec::default() };
        Ok(SweepSpec { gaits: parse_gaits(gaits)?, omega1, run, jobs: None, allow_many: false })
    }

    /// The run of one gait of this sweep (at the preset's ω₁; trials change it).
    pub fn run_spec(&self, gait: Gait) -> RunSpec {
        RunSpec { gait, omega1: None, ..self.run.clone() }
    }
}

/// One gait of a sweep, prepared once: its model is shared by all of its trials.
pub struct GaitJob {
    pub prepared: Prepared,
    /// Its run specification (a trial's is this at the trial's ω₁: the trial's key).
    pub spec: RunSpec,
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
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    pub rows: Vec<SweepRow>,
    pub planned: usize,
    pub interrupted: bool,
    pub jobs: usize,
    pub wall_s: f64,
}

/// Validate the spec and prepare every gait (model loaded and bound, CPG designed, each grid
/// point checked). No trial runs here.
pub fn plan(spec: &SweepSpec) -> Result<SweepPlan> {
    // The input files read once for every gait (see `RunSpec::with_inputs_read`).
    let spec = &SweepSpec { run: spec.run.clone().with_inputs_read()?, ..spec.clone() };
    let mut gaits = spec.gaits.clone();
    gaits.sort();
    gaits.dedup();
    if gaits.is_empty() {
        return Err(Error::input("--gait: no gait given"));
    }
    let grid = spec.omega1.points(MAX_TRIALS).map_err(|e| Error::input(format!("--omega1 {e}")))?;
    let trials = grid.len() * gaits.len();
    if trials > MAX_TRIALS {
        return Err(Error::input(format!("--gait × --omega1 gives {trials} trials; at most {MAX_TRIALS}")));
    }
    if trials > MAX_TRIALS_WITHOUT_YES && !spec.allow_many {
        return Err(Error::input(format!(
            "--omega1 {} × {} gait(s) gives {trials} trials, more than {MAX_TRIALS_WITHOUT_YES}; add --yes to run them",
            spec.omega1,
            gaits.len()
        )));
    }
    if grid[0] <= 0.0 {
        return Err(Error::input(format!("--omega1: START must be > 0 rad/s, got {}", grid[0])));
    }
    if let Some(d) = spec.run.duration {
        positive("--duration", d)?;
    }
    let jobs = resolve_jobs(spec.jobs)?;
    let mut jobs_out = Vec::with_capacity(gaits.len());
    for &g in &gaits {
        let prepared = prepare(&spec.run_spec(g))?;
        // Every grid point must give a positive locked rhythm: check the ends (Ω is affine in ω₁).
        for &w in [grid[0], grid[grid.len() - 1]].iter() {
            prepared.plan_with_omega1(w).map_err(|e| Error::input(format!("--omega1 {w} for {g}: {e}")))?;
        }
        jobs_out.push(GaitJob { prepared, spec: spec.run_spec(g) });
    }
    Ok(SweepPlan { gaits: jobs_out, grid, jobs })
}

/// Run every trial of `plan` on a pool of `plan.jobs` threads. `progress` advances once per
/// finished trial. Rows are sorted by (gait, ω₁) and do not depend on the number of jobs.
pub fn run(plan: &SweepPlan, stop: &AtomicBool, progress: &dyn Progress) -> Result<SweepReport> {
    run_with(plan, stop, progress, &RunOptions::default())
}

/// How a sweep is split and kept (see [`super::shard`]).
#[derive(Default)]
pub struct RunOptions<'a> {
    /// Run only this part of the grid.
    pub shard: Option<Shard>,
    /// Append each finished trial here.
    pub jsonl: Option<&'a JsonlSink>,
    /// Trials already done (a resumed `--jsonl` file's rows): not run again, reported.
    pub done: Vec<JsonlRow>,
}

/// [`run`] with a shard, a JSONL sink and trials already done. The report's rows are this
/// shard's, done ones included, sorted by (gait, ω₁).
pub fn run_with(plan: &SweepPlan, stop: &AtomicBool, progress: &dyn Progress, opts: &RunOptions<'_>) -> Result<SweepReport> {
    use rayon::prelude::*;
    let wall = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.jobs)
        .thread_name(|i| format!("sweep-{i}"))
        .build()
        .map_err(|e| Error::runtime(format!("cannot start {} worker threads: {e}", plan.jobs)))?;
    let all: Vec<(usize, f64)> = (0..plan.gaits.len()).flat_map(|g| plan.grid.iter().map(move |&w| (g, w))).collect();
    // This shard's trials, each with its key.
    let mine: Vec<(usize, f64, String)> = all
        .iter()
        .enumerate()
        .filter(|(k, _)| opts.shard.is_none_or(|s| s.owns(*k)))
        .map(|(_, &(g, w))| (g, w, trial_key(&plan.gaits[g].spec.clone().with_omega1(w))))
        .collect();
    let done: std::collections::HashMap<&str, &JsonlRow> = opts.done.iter().map(|r| (r.key.as_str(), r)).collect();
    let todo: Vec<&(usize, f64, String)> = mine.iter().filter(|t| !done.contains_key(t.2.as_str())).collect();
    progress.start(mine.len() as u64);
    progress.advance((mine.len() - todo.len()) as u64);
    let failure: std::sync::Mutex<Option<Error>> = std::sync::Mutex::new(None);
    let results: Vec<Option<SweepRow>> = pool.install(|| {
        todo.par_iter()
            .map(|&(g, w, key)| {
                let row = run_trial(&plan.gaits[*g].prepared, *w, stop);
                if let (Some(r), Some(sink)) = (&row, opts.jsonl) {
                    let line = JsonlRow { key: key.clone(), seed: plan.gaits[*g].prepared.plan.seed, shard: opts.shard, row: r.clone() };
                    if let Err(e) = sink.append(&line) {
                        if let Ok(mut f) = failure.lock() {
                            f.get_or_insert(e);
                        }
                    }
                }
                if row.is_some() {
                    progress.advance(1);
                }
                row
            })
            .collect()
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut rows: Vec<SweepRow> = results.into_iter().flatten().collect();
    rows.extend(mine.iter().filter_map(|t| done.get(t.2.as_str()).map(|r| r.row.clone())));
    rows.sort_by(|a, b| a.gait.cmp(&b.gait).then(a.omega1.total_cmp(&b.omega1)));
    let interrupted = stop.load(Ordering::Relaxed) && rows.len() < mine.len();
    Ok(SweepReport { rows, planned: mine.len(), interrupted, jobs: plan.jobs, wall_s: wall.elapsed().as_secs_f64() })
}

/// Plan and run a sweep.
pub fn sweep(spec: &SweepSpec, stop: &AtomicBool, progress: &dyn Progress) -> Result<SweepReport> {
    let plan = plan(spec)?;
    run(&plan, stop, progress)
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
pub fn monotone_ranges(rows: &[SweepRow]) -> Vec<(Gait, Option<MonotoneRun>)> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < rows.len() {
        let gait = rows[start].gait;
        let end = rows[start..].iter().position(|r| r.gait != gait).map_or(rows.len(), |k| start + k);
        let pts: Vec<(f64, Option<f64>)> = rows[start..end].iter().map(|r| (r.omega1, r.good_speed())).collect();
        out.push((gait, longest_run(&monotone_runs(&pts))));
        start = end;
    }
    out
}

/// Numbers in a CSV cell: Rust's shortest round-trip form (`15`, not `15.0`), so equal text
/// means bitwise-equal numbers.
pub(crate) struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(&self.0)
    }
}

/// One CSV row: [`SweepRow`]'s fields in order, with `steady` before `error`.
#[derive(Serialize)]
struct CsvRow<'a> {
    gait: Gait,
    omega1: Num,
    locked_frequency_hz: Num,
    mean_forward_speed_mps: Option<Num>,
    cost_of_transport: Option<Num>,
    fell: bool,
    fell_at_s: Option<Num>,
    stride_frequency_hz: Option<Num>,
    duty_factor_mean: Option<Num>,
    froude: Option<Num>,
    distance_m: Option<Num>,
    lateral_drift_m: Option<Num>,
    yaw_change_deg: Option<Num>,
    strides: Option<usize>,
    duration_s: Num,
    diverged: bool,
    steady: bool,
    error: Option<&'a str>,
    gait_ok: bool,
    footfall_error_max_cycles: Option<Num>,
    touchdowns_per_cycle_min: Option<Num>,
    touchdowns_per_cycle_max: Option<Num>,
    gait_warnings: &'a str,
    cost_of_transport_positive: Option<Num>,
    mean_hip_height_m: Option<Num>,
}

/// The CSV header (a contract other tools read; docs/cli.md, `quadcpg sweep`).
pub const CSV_HEADER: &str = "gait,omega1,locked_frequency_hz,mean_forward_speed_mps,cost_of_transport,fell,fell_at_s,\
stride_frequency_hz,duty_factor_mean,froude,distance_m,lateral_drift_m,yaw_change_deg,strides,duration_s,diverged,steady,error,\
gait_ok,footfall_error_max_cycles,touchdowns_per_cycle_min,touchdowns_per_cycle_max,gait_warnings,cost_of_transport_positive,mean_hip_height_m";

/// The rows as CSV text (the `csv` crate: quoting where needed), numbers in Rust's shortest
/// round-trip form, empty cells for missing values.
pub fn to_csv(rows: &[SweepRow]) -> String {
    let mut w = csv::Writer::from_writer(Vec::with_capacity(64 + rows.len() * 200));
    let n = |v: Option<f64>| v.map(Num);
    for r in rows {
        let row = CsvRow {
            gait: r.gait,
            omega1: Num(r.omega1),
            locked_frequency_hz: Num(r.locked_frequency_hz),
            mean_forward_speed_mps: n(r.mean_forward_speed_mps),
            cost_of_transport: n(r.cost_of_transport),
            fell: r.fell,
            fell_at_s: n(r.fell_at_s),
            stride_frequency_hz: n(r.stride_frequency_hz),
            duty_factor_mean: n(r.duty_factor_mean),
            froude: n(r.froude),
            distance_m: n(r.distance_m),
            lateral_drift_m: n(r.lateral_drift_m),
            yaw_change_deg: n(r.yaw_change_deg),
            strides: r.strides,
            duration_s: Num(r.duration_s),
            diverged: r.diverged,
            steady: r.steady(),
            error: r.error.as_deref(),
            gait_ok: r.gait_ok,
            footfall_error_max_cycles: n(r.footfall_error_max_cycles),
            touchdowns_per_cycle_min: n(r.touchdowns_per_cycle_min),
            touchdowns_per_cycle_max: n(r.touchdowns_per_cycle_max),
            gait_warnings: &r.gait_warnings,
            cost_of_transport_positive: n(r.cost_of_transport_positive),
            mean_hip_height_m: n(r.mean_hip_height_m),
        };
        // Writing to memory cannot fail.
        let _ = w.serialize(row);
    }
    if rows.is_empty() {
        return format!("{CSV_HEADER}\n");
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

