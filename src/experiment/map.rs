//! The energy map (docs/energy.md): for each gait and each wanted speed, the ω₁ that gives that speed
//! and the cost of transport measured there; per speed the cheapest gait; where the cheapest
//! gait changes, the crossing speed and its Froude number.
//!
//! How the ω₁ for a speed is found (the tuning machinery, batched): a scan of
//! [`DEFAULT_SCAN_POINTS`] ω₁ per gait, its locked rhythm from 0.5 to 2 × the gait's own, all
//! trials in parallel;
//! the longest stretch on which the speed rises steadily with ω₁ ([`super::sweep::longest_run`],
//! steady trials only); for each wanted speed inside it, ω₁ by linear interpolation between the
//! neighbouring scan points, a run there, and one secant step when that run is more than
//! [`REFINE_TOLERANCE`] off, keeping the closer of the two. A row is `reached` when its run is
//! steady (no fall, on rhythm, the gait verdict, straight) and within [`REACH_TOLERANCE`] of the
//! wanted speed. Every number in a row is that of a plain run at the row's ω₁ (a test re-runs
//! one). Rows, cheapest and crossings do not depend on the number of jobs.

use serde::Serialize;
use std::sync::atomic::AtomicBool;

use super::sweep::{longest_run, monotone_runs, Num};
use super::trial::run_trial;
use super::{Progress, SweepRow};
use crate::error::{Error, Result};
use crate::gait::Gait;
use crate::sim::analysis::Cost;
use crate::spec::{Grid, RunSpec};

/// ω₁ points of each gait's scan.
pub const DEFAULT_SCAN_POINTS: usize = 41;
/// The scan's range: the locked rhythm Ω from this fraction to that of the gait's own.
pub const SCAN_RANGE: [f64; 2] = [0.5, 2.0];
/// A verification run further than this fraction from the wanted speed gets one secant step.
pub const REFINE_TOLERANCE: f64 = 0.01;
/// A row within this fraction of the wanted speed (and steady) has reached it.
pub const REACH_TOLERANCE: f64 = 0.03;

#[derive(Clone, Debug)]
pub struct MapSpec {
    /// The gaits, in the order of the report.
    pub gaits: Vec<Gait>,
    /// Wanted speeds, m/s.
    pub speeds: Grid,
    /// The base run (model, duration, config); gait and ω₁ set per trial.
    pub run: RunSpec,
    pub jobs: Option<usize>,
    pub scan_points: usize,
}

/// One gait at one wanted speed.
#[derive(Clone, Debug, Serialize)]
pub struct MapRow {
    pub gait: Gait,
    /// Wanted, m/s.
    pub speed_mps: f64,
    /// The ω₁ run (`None` when the speed is outside the gait's steady range).
    pub omega1: Option<f64>,
    pub achieved_speed_mps: Option<f64>,
    /// Σ|τ·q̇| / (m g d).
    pub cost_of_transport: Option<f64>,
    /// Σ max(τ·q̇, 0) / (m g d).
    pub cost_of_transport_positive: Option<f64>,
    /// With motor constants (`[motor]`): positive work plus the copper losses, and that part.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_electrical: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_copper: Option<f64>,
    pub froude: Option<f64>,
    pub fell: bool,
    pub gait_ok: bool,
    /// Steady and within [`REACH_TOLERANCE`] of the wanted speed.
    pub reached: bool,
    /// Why not reached, one line (empty when reached).
    pub note: String,
    /// The run's mean hip height, m.
    pub mean_hip_height_m: Option<f64>,
    /// `map --optimize`: the gait's optimized parameters at this speed (config keys).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub params: Option<std::collections::BTreeMap<String, f64>>,
}

impl MapRow {
    /// The row's figure of `cost`.
    pub fn cost(&self, cost: Cost) -> Option<f64> {
        cost.pick(self.cost_of_transport, self.cost_of_transport_positive, self.cost_of_transport_electrical)
    }
}

/// The cheapest gait at one speed (`None` when no gait reached it).
#[derive(Clone, Debug, Serialize)]
pub struct Cheapest {
    pub speed_mps: f64,
    pub gait: Option<Gait>,
    /// Its cost of transport: the map's `cost` (mechanical unless the map says otherwise).
    pub cost_of_transport: Option<f64>,
}

/// Where the cheapest gait changes.
#[derive(Clone, Debug, Serialize)]
pub struct Crossing {
    pub from: Gait,
    pub to: Gait,
    /// Where the two gaits' cost curves cross, linear between the two grid speeds (kind
    /// `crossing`), or the midpoint (kind `range`), m/s.
    pub speed_mps: f64,
    /// v² / (g h), h the two gaits' mean hip height there.
    pub froude: f64,
    pub kind: CrossingKind,
}

/// Why the cheapest gait changes between two speeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CrossingKind {
    /// The two cost curves cross (both gaits reached both speeds).
    Crossing,
    /// One gait's steady speed range ends or starts between the two speeds.
    Range,
}

#[derive(Clone, Debug, Serialize)]
pub struct MapReport {
    /// The cost compared (the cheapest gait, crossings, the auto gait's choice).
    pub cost: Cost,
    /// The robot's mass, kg (the plot's animal anchor of this mass).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot_mass_kg: Option<f64>,
    pub rows: Vec<MapRow>,
    pub cheapest: Vec<Cheapest>,
    pub crossings: Vec<Crossing>,
    /// Each gait's scan (the ω₁ grid it was mapped from).
    pub scan: Vec<SweepRow>,
    pub jobs: usize,
    pub trials: usize,
    pub wall_s: f64,
}

/// The map's wanted speeds, each > 0, rounded to 1e-9 m/s (the grid's 0.30000000000000004 is
/// 0.3).
pub fn speed_points(spec: &MapSpec) -> Result<Vec<f64>> {
    let speeds: Vec<f64> =
        spec.speeds.points(1000).map_err(|e| Error::input(format!("--speeds: {e}")))?.into_iter().map(|v| (v * 1e9).round() / 1e9).collect();
    if speeds.iter().any(|v| *v <= 0.0) {
        return Err(Error::input("--speeds: every speed must be > 0 m/s"));
    }
    Ok(speeds)
}

/// Build the map.
pub fn map(spec: &MapSpec, stop: &AtomicBool, progress: &dyn Progress) -> Result<MapReport> {
    use rayon::prelude::*;
    let wall = std::time::Instant::now();
    let speeds = speed_points(spec)?;
    if spec.scan_points < 3 {
        return Err(Error::input("the scan needs at least 3 points"));
    }
    let jobs = super::resolve_jobs(spec.jobs)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("map-{i}"))
        .build()
        .map_err(|e| Error::runtime(format!("cannot start {jobs} worker threads: {e}")))?;
    // The input files read once for every trial; its gait.omega1 is not the map's (the scan sets ω₁).
    let mut run = spec.run.clone().with_inputs_read()?;
    run.overrides.gait.omega1 = None;
    let spec = &MapSpec { run, ..spec.clone() };
    let prepared: Vec<crate::plan::Prepared> =
        spec.gaits.iter().map(|g| crate::plan::prepare(&RunSpec { gait: *g, omega1: None, ..spec.run.clone() })).collect::<Result<_>>()?;
    // 1. The scans.
    let n = spec.scan_points;
    let mut tasks: Vec<(usize, f64)> = Vec::new();
    for (g, p) in prepared.iter().enumerate() {
        // Over the locked rhythm Ω = ω₁ + (Ω − ω₁): the gallops' Ω − ω₁ is large, and ω₁ × 0.5
        // would be no rhythm at all.
        let (w0, rhythm0) = (p.plan.design.omega1, p.plan.design.locked_frequency);
        for k in 0..n {
            let f = SCAN_RANGE[0] + (SCAN_RANGE[1] - SCAN_RANGE[0]) * k as f64 / (n - 1) as f64;
            tasks.push((g, w0 + rhythm0 * (f - 1.0)));
        }
    }
    progress.start((tasks.len() + spec.gaits.len() * speeds.len()) as u64);
    let run = |tasks: &[(usize, f64)]| -> Vec<Option<SweepRow>> {
        pool.install(|| {
            tasks
                .par_iter()
                .map(|&(g, w)| {
                    let r = run_trial(&prepared[g], w, stop);
                    progress.advance(1);
                    r
                })
                .collect()
        })
    };
    let scan_rows = run(&tasks);
    if scan_rows.iter().any(Option::is_none) {
        return Err(Error::runtime("interrupted during the scan"));
    }
    let scan: Vec<SweepRow> = scan_rows.into_iter().flatten().collect();
    // 2. Each gait's steady, rising stretch; the ω₁ for each wanted speed inside it.
    let mut first: Vec<(usize, usize, Option<f64>, String)> = Vec::new(); // (gait, speed index, ω₁, note)
    for (g, _) in prepared.iter().enumerate() {
        let mine: Vec<&SweepRow> = scan.iter().skip(g * n).take(n).collect();
        let pts: Vec<(f64, Option<f64>)> = mine.iter().map(|r| (r.omega1, r.good_speed())).collect();
        let best = longest_run(&monotone_runs(&pts));
        for (i, &v) in speeds.iter().enumerate() {
            let found = best.and_then(|b| {
                (b.first..b.last).find_map(|k| {
                    let ((w0, v0), (w1, v1)) = ((pts[k].0, pts[k].1?), (pts[k + 1].0, pts[k + 1].1?));
                    (v >= v0 && v <= v1).then(|| w0 + (w1 - w0) * (v - v0) / (v1 - v0))
                })
            });
            let note = match (found, best) {
                (Some(_), _) => String::new(),
                (None, Some(b)) => format!("outside the gait's steady speed range {:.3}-{:.3} m/s", b.speed_mps[0], b.speed_mps[1]),
                (None, None) => "no steady stretch in the scan".to_string(),
            };
            first.push((g, i, found, note));
        }
    }
    let verify: Vec<(usize, f64)> = first.iter().filter_map(|&(g, _, w, _)| w.map(|w| (g, w))).collect();
    progress.advance((first.len() - verify.len()) as u64);
    let mut results = run(&verify).into_iter();
    // 3. One secant step where the first run is off.
    let mut picked: Vec<Option<SweepRow>> = Vec::new();
    let mut refine: Vec<(usize, f64)> = Vec::new();
    let mut refine_at: Vec<usize> = Vec::new();
    for (k, &(g, i, w, _)) in first.iter().enumerate() {
        let Some(w) = w else {
            picked.push(None);
            continue;
        };
        let row = results.next().flatten().ok_or_else(|| Error::runtime("interrupted"))?;
        let v = speeds[i];
        if let Some(a) = row.good_speed().filter(|a| ((a - v) / v).abs() > REFINE_TOLERANCE) {
            // The local slope dv/dω₁ of the scan around w.
            let mine: Vec<&SweepRow> = scan.iter().skip(g * n).take(n).collect();
            let slope = mine.windows(2).find(|p| p[0].omega1 <= w && w <= p[1].omega1).and_then(|p| {
                let (a0, a1) = (p[0].good_speed()?, p[1].good_speed()?);
                Some((a1 - a0) / (p[1].omega1 - p[0].omega1)).filter(|s| *s > 0.0)
            });
            if let Some(s) = slope {
                refine.push((g, w + (v - a) / s));
                refine_at.push(k);
            }
        }
        picked.push(Some(row));
    }
    progress.start((tasks.len() + spec.gaits.len() * speeds.len() + refine.len()) as u64);
    let refined = run(&refine);
    for (k, r) in refine_at.into_iter().zip(refined) {
        let r = r.ok_or_else(|| Error::runtime("interrupted"))?;
        let v = speeds[first[k].1];
        let err = |x: &SweepRow| x.good_speed().map_or(f64::INFINITY, |a| (a - v).abs());
        if let Some(old) = &picked[k] {
            if err(&r) < err(old) {
                picked[k] = Some(r);
            }
        }
    }
    // 4. Rows.
    let mut rows = Vec::with_capacity(first.len());
    for ((g, i, _, note), r) in first.into_iter().zip(picked) {
        let v = speeds[i];
        let gait = spec.gaits[g].clone();
        rows.push(match r {
            None => MapRow {
                gait,
                speed_mps: v,
                omega1: None,
                achieved_speed_mps: None,
                cost_of_transport: None,
                cost_of_transport_positive: None,
                cost_of_transport_electrical: None,
                cost_of_transport_copper: None,
                froude: None,
                fell: false,
                gait_ok: false,
                reached: false,
                note,
                mean_hip_height_m: None,
                params: None,
            },
            Some(r) => {
                let a = r.mean_forward_speed_mps;
                let close = a.is_some_and(|a| ((a - v) / v).abs() <= REACH_TOLERANCE);
                let reached = r.steady() && close;
                let note = if reached {
                    String::new()
                } else if r.fell {
                    "fell".into()
                } else if let Some(why) = r.unsteady() {
                    format!("not steady: {why}")
                } else if !close {
                    format!("went {:.3} m/s", a.unwrap_or(f64::NAN))
                } else {
                    r.error.clone().unwrap_or_default()
                };
                MapRow {
                    gait,
                    speed_mps: v,
                    omega1: Some(r.omega1),
                    achieved_speed_mps: a,
                    cost_of_transport: r.cost_of_transport,
                    cost_of_transport_positive: r.cost_of_transport_positive,
                    cost_of_transport_electrical: None,
                    cost_of_transport_copper: None,
                    froude: r.froude,
                    fell: r.fell,
                    gait_ok: r.gait_ok,
                    reached,
                    note,
                    mean_hip_height_m: r.mean_hip_height_m,
                    params: None,
                }
            }
        });
    }
    let cheapest = cheapest_per_speed(&rows, &speeds);
    let crossings = crossings(&rows, &cheapest);
    let trials = tasks.len() + verify.len() + refine.len();
    Ok(MapReport { cost: Cost::Mechanical, robot_mass_kg: robot_mass(spec), rows, cheapest, crossings, scan, jobs, trials, wall_s: wall.elapsed().as_secs_f64() })
}

/// Gaits of the energy map the auto gait computes when it is given none.
pub const AUTO_GAITS: [Gait; 6] = [Gait::Walk, Gait::Trot, Gait::Pace, Gait::Bound, Gait::GallopRotary, Gait::GallopTransverse];

/// The energy map for `spec`'s robot over its speed ramp or the speeds its velocity command
/// passes through (0.1 m/s steps), for the auto gait: read from the cache
/// (`$XDG_CACHE_HOME/quadcpg/maps`, else `~/.cache/quadcpg/maps`) if this robot, config and
/// range were mapped by this version before, else computed ([`AUTO_GAITS`], `progress` told)
/// and cached. What it does is said through `progress.note`.
pub fn cached_map(spec: &RunSpec, stop: &AtomicBool, progress: &dyn Progress) -> Result<std::path::PathBuf> {
    use std::path::PathBuf;
    // The speeds to map: the ramp's, or those the velocity command passes through (its rows'
    // planar speeds: a schedule is piecewise constant or linear between them).
    let (lo, hi) = match spec.auto_speed(spec.command_timeline()?)? {
        crate::spec::gate::AutoSpeed::Ramp(r) => (r.start.min(r.end), r.start.max(r.end)),
        crate::spec::gate::AutoSpeed::Command(c) => {
            c.rows.iter().map(|(_, c)| c.vx_mps.hypot(c.vy_mps)).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)))
        }
    };
    let (lo, hi) = (((lo * 10.0).floor() / 10.0).max(0.1), (hi * 10.0).ceil() / 10.0);
    // What the map depends on: the robot and its files, the config, the range, this version
    // (the robot part keyed as a sweep trial is).
    let robot = RunSpec {
        model: spec.model.clone(),
        robot: spec.robot.clone(),
        config: spec.config.clone(),
        overrides: spec.overrides.clone(),
        no_floor: spec.no_floor,
        ..RunSpec::default()
    };
    let names = AUTO_GAITS.map(|g| g.name());
    let key = format!("{}|{}|{lo}|{hi}|{}", env!("CARGO_PKG_VERSION"), super::shard::trial_key(&robot), names.join(","));
    let dir = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("quadcpg")
        .join("maps");
    let path = dir.join(format!("map-{:016x}.json", super::shard::fnv(key.as_bytes())));
    if path.is_file() {
        progress.note(&format!("auto gait: the energy map of this robot from the cache: {}", path.display()));
        return Ok(path);
    }
    progress.note(&format!(
        "auto gait: mapping the cost of transport of {} over {lo}-{hi} m/s for this robot (once; cached at {})",
        names.join(", "),
        path.display()
    ));
    let mspec = MapSpec {
        gaits: AUTO_GAITS.to_vec(),
        speeds: Grid { start: lo, stop: hi, step: 0.1 },
        run: RunSpec { duration: Some(20.0), ..robot },
        jobs: None,
        scan_points: DEFAULT_SCAN_POINTS,
    };
    let report = map(&mspec, stop, progress)?;
    std::fs::create_dir_all(&dir).map_err(|e| Error::io("cannot create the map cache folder", &dir, e))?;
    let text = serde_json::to_string_pretty(&report).map_err(|e| Error::runtime(e.to_string()))?;
    crate::record::output::write_atomic("gait map cache", &path, text.as_bytes())?;
    Ok(path)
}

/// The mass of the map's robot, kg (`None` if its first gait does not prepare).
pub fn robot_mass(spec: &MapSpec) -> Option<f64> {
    let gait = *spec.gaits.first()?;
    crate::plan::prepare(&RunSpec { gait, omega1: None, ..spec.run.clone() }).ok().map(|p| p.robot.mass)
}

/// Per speed, the reached row with the lowest cost of transport.
pub fn cheapest_per_speed(rows: &[MapRow], speeds: &[f64]) -> Vec<Cheapest> {
    cheapest_by(rows, speeds, Cost::Mechanical)
}

/// [`cheapest_per_speed`] by `cost`.
pub fn cheapest_by(rows: &[MapRow], speeds: &[f64], cost: Cost) -> Vec<Cheapest> {
    speeds
        .iter()
        .map(|&v| {
            let best = rows
                .iter()
                .filter(|r| r.speed_mps == v && r.reached)
                .filter_map(|r| r.cost(cost).map(|c| (r, c)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            Cheapest { speed_mps: v, gait: best.map(|(r, _)| r.gait), cost_of_transport: best.map(|(_, c)| c) }
        })
        .collect()
}

/// Where the cheapest gait changes between neighbouring speeds.
pub fn crossings(rows: &[MapRow], cheapest: &[Cheapest]) -> Vec<Crossing> {
    crossings_by(rows, cheapest, Cost::Mechanical)
}

/// [`crossings`] by `cost`.
pub fn crossings_by(rows: &[MapRow], cheapest: &[Cheapest], by: Cost) -> Vec<Crossing> {
    let at = |g: Gait, v: f64| rows.iter().find(|r| r.gait == g && r.speed_mps == v && r.reached);
    let mut out = Vec::new();
    for w in cheapest.windows(2) {
        let (Some(a), Some(b)) = (w[0].gait, w[1].gait) else {
            continue;
        };
        if a == b {
            continue;
        }
        let (v0, v1) = (w[0].speed_mps, w[1].speed_mps);
        // A crossing of the two cost curves when both gaits reached both speeds (linear between
        // them); otherwise one gait's speed range ends or starts there (the midpoint).
        let cost = |r: Option<&MapRow>| r.and_then(|r| r.cost(by));
        let (speed, kind) = match (cost(at(a, v0)), cost(at(a, v1)), cost(at(b, v0)), cost(at(b, v1))) {
            (Some(ca0), Some(ca1), Some(cb0), Some(cb1)) => {
                let (d0, d1) = (ca0 - cb0, ca1 - cb1);
                (if d0 != d1 { v0 + (v1 - v0) * (d0 / (d0 - d1)).clamp(0.0, 1.0) } else { 0.5 * (v0 + v1) }, CrossingKind::Crossing)
            }
            _ => (0.5 * (v0 + v1), CrossingKind::Range),
        };
        let hs: Vec<f64> = [at(a, v0), at(a, v1), at(b, v0), at(b, v1)].into_iter().flatten().filter_map(|r| r.mean_hip_height_m).collect();
        let h = if hs.is_empty() { f64::NAN } else { hs.iter().sum::<f64>() / hs.len() as f64 };
        out.push(Crossing { from: a, to: b, speed_mps: speed, froude: speed * speed / (crate::sim::analysis::G * h), kind });
    }
    out
}

/// The CSV header (a contract other tools read).
pub const CSV_HEADER: &str = "gait,speed_mps,omega1,achieved_speed_mps,cost_of_transport,cost_of_transport_positive,froude,fell,gait_ok,reached,note";

/// One CSV row: the header's columns in order.
#[derive(Serialize)]
struct CsvRow<'a> {
    gait: Gait,
    speed_mps: Num,
    omega1: Option<Num>,
    achieved_speed_mps: Option<Num>,
    cost_of_transport: Option<Num>,
    cost_of_transport_positive: Option<Num>,
    froude: Option<Num>,
    fell: bool,
    gait_ok: bool,
    reached: bool,
    note: &'a str,
}

/// The rows as CSV (the `csv` crate: quoting where needed), numbers in Rust's shortest
/// round-trip form, empty cells for missing values.
pub fn to_csv(rows: &[MapRow]) -> String {
    if rows.is_empty() {
        return format!("{CSV_HEADER}\n");
    }
    let mut w = csv::Writer::from_writer(Vec::with_capacity(128 + rows.len() * 120));
    let n = |v: Option<f64>| v.map(Num);
    for r in rows {
        // Writing to memory cannot fail.
        let _ = w.serialize(CsvRow {
            gait: r.gait,
            speed_mps: Num(r.speed_mps),
            omega1: n(r.omega1),
            achieved_speed_mps: n(r.achieved_speed_mps),
            cost_of_transport: n(r.cost_of_transport),
            cost_of_transport_positive: n(r.cost_of_transport_positive),
            froude: n(r.froude),
            fell: r.fell,
            gait_ok: r.gait_ok,
            reached: r.reached,
            note: &r.note,
        });
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}
