//! `tune`: find the CPG base frequency ω₁ at which a gait moves at a wanted forward speed V.
//!
//! 1. **Bracket**: a coarse parallel scan of `points` trials over `omega1_range` (default
//!    0.5–2.5 × the preset's ω₁) gives speed v(ω₁); trials that fall, diverge or are unsteady
//!    (off the CPG's rhythm, sideways, turning: [`SweepRow::unsteady`]) are not reachable.
//! 2. **Monotone part**: the scan's maximal stretches where v rises strictly with ω₁
//!    ([`sweep::monotone_runs`]); V must lie on one of them (the longest one containing V is used),
//!    else the error gives the reachable range.
//! 3. **Root**: the Illinois variant of regula falsi on v(ω₁) − V inside the bracketing pair, until
//!    |v − V| ≤ `tolerance`·V or the bracket is narrower than 1e-4 rad/s.
//! 4. **Verify**: the found ω₁ is run again the way `quadcpg run --omega1 W` runs it, and that run's
//!    speed is reported as `achieved_speed_mps`.

use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

use super::sweep::{self, MonotoneRun};
use super::trial::{run_trial, SweepRow};
use super::{resolve_jobs, Progress};
use crate::error::{positive, Error, Result};
use crate::plan::{prepare, Prepared};
use crate::sim::simulate;
use crate::sim::Ending;
use crate::spec::{OmegaPair, RunSpec};

/// Default scan range as multiples of the preset's ω₁.
pub const DEFAULT_RANGE: [f64; 2] = [0.5, 2.5];
/// Bracket width at which the root finder stops, rad/s.
pub const OMEGA_TOL: f64 = 1e-4;
/// Root-finder evaluations after the scan, at most.
pub const MAX_ITER: usize = 20;
/// Relative error of the verification run above which `tune` fails.
pub const VERIFY_LIMIT: f64 = 0.10;
/// Default number of scan points.
pub const DEFAULT_POINTS: usize = 17;
/// Default relative speed tolerance of the root finder.
pub const DEFAULT_TOLERANCE: f64 = 0.01;

/// A tuning problem, as asked for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneSpec {
    /// Wanted mean forward speed, m/s.
    pub speed: f64,
    /// The run to tune: its gait, duration, model and config (its `omega1` is ignored).
    #[serde(default)]
    pub run: RunSpec,
    /// Scan range of ω₁, rad/s (default: 0.5–2.5 × the preset's ω₁).
    #[serde(default)]
    pub omega1_range: Option<OmegaPair>,
    /// Trials in the bracketing scan (evenly spaced, ends included), 3–1000.
    pub points: usize,
    /// Stop the root finder when |v − V| ≤ this fraction of V, in (0, 1).
    pub tolerance: f64,
    /// Parallel trials in the scan (`None`: the number of available cores).
    #[serde(default)]
    pub jobs: Option<usize>,
}

impl TuneSpec {
    /// Tune `gait` for `speed` m/s with `duration` s trials and the defaults otherwise.
    pub fn new(gait: crate::gait::Gait, speed: f64, duration: f64) -> Self {
        TuneSpec {
            speed,
            run: RunSpec::for_gait(gait, duration),
            omega1_range: None,
            points: DEFAULT_POINTS,
            tolerance: DEFAULT_TOLERANCE,
            jobs: None,
        }
    }
}

/// One evaluation of v(ω₁).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Evaluation {
    /// rad/s.
    pub omega1: f64,
    /// Mean forward speed, m/s (`None`: diverged).
    pub speed_mps: Option<f64>,
    pub fell: bool,
    pub diverged: bool,
    /// Counts for the monotone part: no fall, no divergence, on rhythm, straight.
    pub steady: bool,
}

/// The `tune` result (field names are a contract; docs/cli.md, `quadcpg tune`).
#[derive(Clone, Debug, Serialize)]
pub struct TuneReport {
    pub gait: crate::gait::Gait,
    /// Requested speed, m/s.
    pub speed_mps: f64,
    /// The ω₁ found, rad/s.
    pub omega1: f64,
    /// Speed of the verification run at `omega1`, m/s.
    pub achieved_speed_mps: f64,
    /// (achieved − requested) / requested.
    pub relative_error: f64,
    /// Speed range of the monotone part used, m/s.
    pub reachable_speed_mps: [f64; 2],
    /// ω₁ range of that monotone part, rad/s.
    pub monotone_omega1: [f64; 2],
    /// Every monotone rising part of the scan.
    pub monotone_parts: Vec<MonotoneRun>,
    /// Scanned ω₁ range, rad/s.
    pub scan_omega1: [f64; 2],
    /// Simulation runs made, the verification included.
    pub evaluations: usize,
    /// Root-finder iterations after the scan.
    pub iterations: usize,
    pub duration_s: f64,
    /// Designed locked rhythm at `omega1`, Hz.
    pub locked_frequency_hz: f64,
    pub stride_frequency_hz: f64,
    pub cost_of_transport: Option<f64>,
    pub froude: f64,
    pub duty_factor: [f64; 4],
    /// The scan, sorted by ω₁.
    pub scan: Vec<Evaluation>,
    /// Root-finder evaluations in the order made.
    pub search: Vec<Evaluation>,
}

fn check_range(r: OmegaPair) -> Result<[f64; 2]> {
    let (a, b) = (r.start, r.end);
    crate::error::finite("--omega1-range: A", a)?;
    crate::error::finite("--omega1-range: B", b)?;
    if a <= 0.0 {
        return Err(Error::input(format!("--omega1-range: A must be > 0 rad/s, got {a}")));
    }
    if b <= a {
        return Err(Error::input(format!("--omega1-range: B ({b}) must be greater than A ({a})")));
    }
    Ok([a, b])
}

fn evaluation(row: &SweepRow) -> Evaluation {
    Evaluation { omega1: row.omega1, speed_mps: row.mean_forward_speed_mps, fell: row.fell, diverged: row.diverged || row.error.is_some(), steady: row.steady() }
}

fn interrupted() -> Error {
    Error::runtime("interrupted")
}

/// Validate, scan, solve and verify. `stop` (SIGINT) ends it with an error.
pub fn tune(args: &TuneSpec, stop: &AtomicBool, progress: &dyn Progress) -> Result<TuneReport> {
    let target = positive("--speed", args.speed)?;
    if args.tolerance.is_nan() || args.tolerance <= 0.0 || args.tolerance >= 1.0 {
        return Err(Error::input(format!("--tolerance must be in (0, 1), got {}", args.tolerance)));
    }
    if args.points < 3 || args.points > 1000 {
        return Err(Error::input(format!("--points must be between 3 and 1000, got {}", args.points)));
    }
    if let Some(d) = args.run.duration {
        positive("--duration", d)?;
    }
    let jobs = resolve_jobs(args.jobs)?;
    let base = RunSpec { omega1: None, ..args.run.clone().with_inputs_read()? };
    let p = prepare(&base)?;
    let range = match args.omega1_range {
        Some(r) => check_range(r)?,
        None => {
            let w = p.plan.design.omega1;
            // Keep Ω = ω₁ + offset > 0 at the low end (matters only for designs with an offset).
            let lo = (DEFAULT_RANGE[0] * w).max(-p.plan.design.frequency_offset() + 0.05 * w);
            [lo, DEFAULT_RANGE[1] * w]
        }
    };
    for w in range {
        p.plan_with_omega1(w).map_err(|e| Error::input(format!("--omega1-range {}:{}: {e}", range[0], range[1])))?;
    }

    // 1. Coarse scan, in parallel through the sweep machinery.
    let n = args.points;
    let step = (range[1] - range[0]) / (n - 1) as f64;
    let grid: Vec<f64> = (0..n).map(|i| if i == n - 1 { range[1] } else { range[0] + i as f64 * step }).collect();
    let plan = sweep::SweepPlan { gaits: vec![sweep::GaitJob { prepared: p, spec: base.clone() }], grid, jobs };
    let report = sweep::run(&plan, stop, progress)?;
    if report.interrupted {
        return Err(interrupted());
    }
    let p: &Prepared = &plan.gaits[0].prepared;
    let rows = report.rows;
    let scan: Vec<Evaluation> = rows.iter().map(evaluation).collect();
    let mut evaluations = rows.len();

    // 2. The monotone parts and the one that holds V.
    let points: Vec<(f64, Option<f64>)> = rows.iter().map(|r| (r.omega1, r.good_speed())).collect();
    let parts = sweep::monotone_runs(&points);
    let holding: Vec<MonotoneRun> = parts.iter().copied().filter(|m| m.speed_mps[0] <= target && target <= m.speed_mps[1]).collect();
    let Some(part) = sweep::longest_run(&holding) else {
        let ranges = if parts.is_empty() {
            "none (no two neighbouring steady trials whose speed rises)".to_string()
        } else {
            parts
                .iter()
                .map(|m| format!("{:.3}-{:.3} m/s (ω₁ {:.2}-{:.2} rad/s)", m.speed_mps[0], m.speed_mps[1], m.omega1[0], m.omega1[1]))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(Error::input(format!(
            "--speed {target} m/s is out of reach for {}: reachable with a steady gait {ranges}; scanned ω₁ {:.2}-{:.2} rad/s in {n} points (see --omega1-range, --points)",
            p.plan.gait, range[0], range[1]
        )));
    };
    // The bracketing pair: consecutive scan points with v_a ≤ V ≤ v_b.
    let speed_at = |i: usize| points[i].1.unwrap_or(f64::NAN);
    let k = (part.first..part.last).find(|&i| speed_at(i) <= target && target <= speed_at(i + 1)).unwrap_or(part.first);
    let (mut a, mut fa) = (points[k].0, speed_at(k) - target);
    let (mut b, mut fb) = (points[k + 1].0, speed_at(k + 1) - target);

    // 3. Illinois: regula falsi, halving the stale end's value when the same end moves twice.
    let tol = args.tolerance * target;
    let mut best = if fa.abs() <= fb.abs() { (a, fa) } else { (b, fb) };
    let mut search = Vec::new();
    let mut iterations = 0;
    let mut side = 0i8;
    while best.1.abs() > tol && b - a > OMEGA_TOL && iterations < MAX_ITER {
        if stop.load(Ordering::Relaxed) {
            return Err(interrupted());
        }
        iterations += 1;
        let mut c = if fb != fa { b - fb * (b - a) / (fb - fa) } else { 0.5 * (a + b) };
        if c.is_nan() || c <= a || c >= b {
            c = 0.5 * (a + b);
        }
        let mut row = run_trial(p, c, stop).ok_or_else(interrupted)?;
        evaluations += 1;
        search.push(evaluation(&row));
        if row.good_speed().is_none() {
            // A fall inside the bracket: fall back to bisection once.
            let mid = 0.5 * (a + b);
            if (mid - c).abs() > OMEGA_TOL {
                c = mid;
                row = run_trial(p, c, stop).ok_or_else(interrupted)?;
                evaluations += 1;
                search.push(evaluation(&row));
            }
        }
        let Some(v) = row.good_speed() else {
            return Err(Error::runtime(format!(
                "{} fell, diverged or went unsteady at ω₁ = {c:.4} rad/s between two steady trials ({a:.4}, {b:.4} rad/s); try another --duration or --omega1-range",
                p.plan.gait
            )));
        };
        let fc = v - target;
        if fc.abs() < best.1.abs() {
            best = (c, fc);
        }
        if fc < 0.0 {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    let omega1 = best.0;

    // 4. Verify the way `quadcpg run --omega1 W` would run it.
    let check = prepare(&base.clone().with_omega1(omega1))?;
    let (s, ending) = simulate(&check, &mut (), stop)?;
    evaluations += 1;
    if ending == Ending::Interrupted {
        return Err(interrupted());
    }
    let achieved = s.metrics.mean_forward_speed_mps;
    let relative_error = (achieved - target) / target;
    if s.metrics.fell {
        return Err(Error::runtime(format!("the verification run at ω₁ = {omega1:.4} rad/s fell at t = {:.2} s", s.metrics.fell_at_s.unwrap_or(0.0))));
    }
    if relative_error.abs() > VERIFY_LIMIT {
        return Err(Error::runtime(format!(
            "the verification run at ω₁ = {omega1:.4} rad/s went {achieved:.3} m/s, {:+.1}% off {target} m/s",
            100.0 * relative_error
        )));
    }
    Ok(TuneReport {
        gait: p.plan.gait,
        speed_mps: target,
        omega1,
        achieved_speed_mps: achieved,
        relative_error,
        reachable_speed_mps: part.speed_mps,
        monotone_omega1: part.omega1,
        monotone_parts: parts,
        scan_omega1: range,
        evaluations,
        iterations,
        duration_s: s.duration_s,
        locked_frequency_hz: s.locked_frequency_hz,
        stride_frequency_hz: s.metrics.stride_frequency_hz,
        cost_of_transport: s.metrics.cost_of_transport,
        froude: s.metrics.froude,
        duty_factor: s.metrics.duty_factor,
        scan,
        search,
    })
}

