//! `quadcpg optimize`: a gait's cheapest form at one speed. CMA-ES (the `cmaes` crate) searches
//! the gait's free parameters ([`Param`]: duty factor, step length and height, body height,
//! stance stiffness kp and damping kd) for the least mechanical cost of transport
//! Σ|τ·q̇| / (m g d), the speed held by the closed loop on ω₁ (`run --speed V`), with no fall and
//! the gait verdict as constraints (penalties, [`objective`]).
//!
//! The search runs on its own seeds (`search_seeds`); the reported figures come from fresh runs
//! on other seeds (`report_seeds`), beside the preset's own figures on those seeds. Trials of a
//! generation run in parallel; the search is deterministic for its seed, and resumable: every
//! trial is appended to a log (JSON lines), and a search started again with the same log and
//! options replays the logged trials instead of running them (CMA-ES, fed the same values,
//! asks for the same points) and goes on from there.

use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use super::Progress;
use crate::error::{Error, Result};
use crate::gait::Gait;
use crate::sim::{Ending, Summary};
use crate::spec::RunSpec;

/// One searched parameter: its config key (`gait.kp`), range and starting value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Param {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
    pub start: f64,
}

pub use crate::sim::analysis::Cost;

/// The search.
#[derive(Clone, Debug)]
pub struct OptimizeSpec {
    /// The run every trial starts from (gait, model, duration, terrain …); its `speed` is set.
    pub run: RunSpec,
    /// Forward speed to hold, m/s.
    pub speed: f64,
    pub search_seeds: Vec<u64>,
    pub report_seeds: Vec<u64>,
    pub generations: usize,
    /// CMA-ES population [default: 4 + ⌊3 ln n⌋].
    pub population: Option<usize>,
    /// Step size, as a fraction of each parameter's range.
    pub sigma: f64,
    /// CMA-ES's own seed.
    pub seed: u64,
    pub jobs: Option<usize>,
    /// The trial log (JSON lines): read first (resume), appended to.
    pub log: Option<PathBuf>,
    /// The cost minimized [default: mechanical].
    pub cost: Cost,
}

/// A search's outcome on its seeds, or a reported figure on other seeds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Figures {
    /// Mean over the seeds; `None` if a run made no forward progress.
    pub cost_of_transport: Option<f64>,
    pub cost_of_transport_positive: Option<f64>,
    /// With motor constants (`[motor]`): positive work plus copper losses, and the copper part.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_electrical: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_copper: Option<f64>,
    pub achieved_speed_mps: Option<f64>,
    /// Every seed's run kept the gait (verdict ok) and did not fall.
    pub gait_ok: bool,
    pub fell: bool,
    pub per_seed: Vec<SeedFigures>,
}

impl Figures {
    /// The mean of `cost` over the seeds.
    pub fn cost(&self, cost: Cost) -> Option<f64> {
        cost.pick(self.cost_of_transport, self.cost_of_transport_positive, self.cost_of_transport_electrical)
    }
}

/// One seed's run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SeedFigures {
    pub seed: u64,
    pub cost_of_transport: Option<f64>,
    pub cost_of_transport_positive: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_electrical: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_copper: Option<f64>,
    pub achieved_speed_mps: Option<f64>,
    /// The gait verdict ok and no fall.
    pub gait_ok: bool,
    pub fell: bool,
    /// Physics diverged.
    pub diverged: bool,
    /// The run's mean hip height, m (the Froude number's h).
    pub mean_hip_height_m: Option<f64>,
    /// ω₁ at the run's end, rad/s: where the closed loop on the speed held it.
    pub omega1: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct OptimizeReport {
    pub gait: Gait,
    pub speed_mps: f64,
    /// The winner, by config key.
    pub params: BTreeMap<String, f64>,
    /// The winner on the report seeds.
    pub cost_of_transport: Option<f64>,
    pub achieved_speed_mps: Option<f64>,
    pub gait_ok: bool,
    /// The cost the search minimized (its figures: `report`'s).
    pub cost: Cost,
    /// The motors' constants the costs were computed with (`[motor]`), N·m/A and Ω.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor: Option<[f64; 2]>,
    pub report: Figures,
    /// The gait's preset (nothing overridden) on the report seeds.
    pub baseline: Figures,
    /// The winner's figures on the search seeds, and its objective there.
    pub search: Figures,
    pub objective: f64,
    pub search_seeds: Vec<u64>,
    pub report_seeds: Vec<u64>,
    pub space: Vec<Param>,
    pub generations: usize,
    pub population: usize,
    /// Trials run, and trials taken from the log.
    pub trials_run: usize,
    pub trials_replayed: usize,
    pub interrupted: bool,
    pub wall_s: f64,
}

/// The default search space of `spec`'s gait: each parameter around its preset value for this
/// robot (duty factor 0.3-0.85, the walks' 0.5-0.85; step length 0.3-1.7 ×; step height 0.5-2 ×, below 0.3 m; body
/// height 0.8-1.1 × and below 0.95 of the leg; kp and kd 0.5-2 ×), clipped to the gate's bounds.
pub fn default_space(run: &RunSpec) -> Result<Vec<Param>> {
    let p = crate::plan::prepare(run)?;
    let g = &p.plan.preset;
    let leg = p.plan.robot.leg_length_m;
    let param = |key: &str, lo: f64, hi: f64, start: f64| Param { key: key.into(), lo, hi, start: start.clamp(lo, hi) };
    Ok(vec![
        // A walk keeps each foot down for more than half the stride (Hildebrand's walking
        // gaits): below that its footfall sequence is a running walk, not a walk.
        param("gait.duty_factor", if matches!(run.gait, Gait::Walk | Gait::WalkDiagonal) { 0.5 } else { 0.3 }, 0.85, g.duty_factor),
        param("gait.step_length", 0.3 * g.step_length, (1.7 * g.step_length).min(0.59), g.step_length),
        param("gait.step_height", 0.5 * g.step_height, (2.0 * g.step_height).min(0.29), g.step_height),
        param("gait.body_height", 0.8 * g.body_height, (1.1 * g.body_height).min(0.95 * leg), g.body_height),
        param("gait.kp", 0.5 * g.kp, 2.0 * g.kp, g.kp),
        param("gait.kd", 0.5 * g.kd, 2.0 * g.kd, g.kd),
    ])
}

/// Elastic legs in the search: hip and knee spring stiffness from 0 (the start) to half the
/// gait's stance kp (a spring no stiffer than the PD it works beside).
pub fn spring_space(run: &RunSpec) -> Result<Vec<Param>> {
    let kp = crate::plan::prepare(run)?.plan.preset.kp;
    Ok(vec![
        Param { key: "springs.hip".into(), lo: 0.0, hi: 0.5 * kp, start: 0.0 },
        Param { key: "springs.knee".into(), lo: 0.0, hi: 0.5 * kp, start: 0.0 },
    ])
}

/// `run` with the parameters `values` (in `space`'s order) set in its config overrides.
pub fn with_params(run: &RunSpec, space: &[Param], values: &[f64]) -> Result<RunSpec> {
    let mut run = run.clone();
    for (p, v) in space.iter().zip(values) {
        let slot = run.overrides.slot_mut(&p.key).ok_or_else(|| Error::input(format!("optimize: cannot search `{}`", p.key)))?;
        *slot = Some(*v);
    }
    Ok(run)
}

/// The penalized objective of one run of `s` at the commanded `speed` (lower is better): the
/// cost of transport, plus 100 and up to 10 more the earlier it fell, 10 if the gait verdict
/// failed, 20 per unit of relative speed error beyond 5 %; a run without progress costs 50.
pub fn objective(s: &Summary, speed: f64) -> f64 {
    objective_of(s, speed, Cost::Mechanical)
}

/// [`objective`] with `cost` in place of the mechanical cost of transport.
pub fn objective_of(s: &Summary, speed: f64, cost: Cost) -> f64 {
    let m = &s.metrics;
    let mut f = cost.of(m).filter(|c| c.is_finite()).unwrap_or(50.0);
    if m.fell {
        f += 100.0 + 10.0 * (1.0 - m.fell_at_s.unwrap_or(0.0) / s.duration_s.max(1e-9)).clamp(0.0, 1.0);
    }
    if !s.gait_ok {
        f += 10.0;
    }
    let v = m.mean_forward_speed_mps;
    let e = if v.is_finite() { (v - speed).abs() / speed } else { 1.0 };
    f + 20.0 * (e - 0.05).max(0.0)
}

/// Figures of `run` over `seeds`, and its mean objective (`None` when interrupted).
fn figures(run: &RunSpec, seeds: &[u64], speed: f64, cost: Cost, stop: &AtomicBool) -> Result<Option<(Figures, f64)>> {
    let mut per = Vec::new();
    let mut obj = 0.0;
    for &seed in seeds {
        let spec = RunSpec { seed: Some(seed), speed: Some(speed), ..run.clone() };
        let p = crate::plan::prepare(&spec)?;
        match p.simulate(&mut (), stop) {
            Ok((_, Ending::Interrupted)) => return Ok(None),
            Ok((s, _)) => {
                obj += objective_of(&s, speed, cost);
                let m = &s.metrics;
                per.push(SeedFigures {
                    seed,
                    cost_of_transport: m.cost_of_transport,
                    cost_of_transport_positive: m.cost_of_transport_positive,
                    cost_of_transport_electrical: m.cost_of_transport_electrical,
                    cost_of_transport_copper: m.cost_of_transport_copper,
                    achieved_speed_mps: Some(m.mean_forward_speed_mps).filter(|v| v.is_finite()),
                    gait_ok: s.gait_ok && !m.fell,
                    fell: m.fell,
                    diverged: false,
                    mean_hip_height_m: Some(m.mean_hip_height_m).filter(|h| h.is_finite()),
                    omega1: Some(s.omega1).filter(|w| w.is_finite()),
                });
            }
            // Diverged: as bad as a fall at the start.
            Err(Error::Physics { .. }) => {
                obj += 160.0;
                per.push(SeedFigures { seed, cost_of_transport: None, cost_of_transport_positive: None, cost_of_transport_electrical: None, cost_of_transport_copper: None, achieved_speed_mps: None, gait_ok: false, fell: true, diverged: true, mean_hip_height_m: None, omega1: None });
            }
            Err(e) => return Err(e),
        }
    }
    let mean = |k: &dyn Fn(&SeedFigures) -> Option<f64>| -> Option<f64> {
        let v: Option<Vec<f64>> = per.iter().map(k).collect();
        v.filter(|v| !v.is_empty()).map(|v| v.iter().sum::<f64>() / v.len() as f64)
    };
    let f = Figures {
        cost_of_transport: mean(&|r| r.cost_of_transport),
        cost_of_transport_positive: mean(&|r| r.cost_of_transport_positive),
        cost_of_transport_electrical: mean(&|r| r.cost_of_transport_electrical),
        cost_of_transport_copper: mean(&|r| r.cost_of_transport_copper),
        achieved_speed_mps: mean(&|r| r.achieved_speed_mps),
        gait_ok: per.iter().all(|r| r.gait_ok),
        fell: per.iter().any(|r| r.fell),
        per_seed: per,
    };
    Ok(Some((f, obj / seeds.len().max(1) as f64)))
}

/// One logged trial: the point asked (normalized coordinates, exactly) and its objective.
#[derive(Serialize, Deserialize)]
struct LogLine {
    u: Vec<f64>,
    objective: f64,
    params: Vec<f64>,
    /// The cost minimized (logs written before the choice existed: mechanical).
    #[serde(default, skip_serializing_if = "is_mechanical")]
    cost: Cost,
}

fn is_mechanical(c: &Cost) -> bool {
    *c == Cost::Mechanical
}

fn key(u: &[f64]) -> Vec<u64> {
    u.iter().map(|x| x.to_bits()).collect()
}

/// CMA-ES's default population for `n` parameters: 4 + ⌊3 ln n⌋ (Hansen's rule).
pub fn default_population(n: usize) -> usize {
    4 + (3.0 * (n as f64).ln()).floor() as usize
}

/// Run the search (see the module's docs).
pub fn optimize(spec: &OptimizeSpec, space: &[Param], stop: &AtomicBool, progress: &dyn Progress) -> Result<OptimizeReport> {
    let wall = std::time::Instant::now();
    if !(spec.speed.is_finite() && spec.speed > 0.0) {
        return Err(Error::input(format!("--speed must be a speed > 0 m/s, got {}", spec.speed)));
    }
    if spec.search_seeds.is_empty() || spec.report_seeds.is_empty() {
        return Err(Error::input("optimize needs at least one search seed and one report seed"));
    }
    if let Some(s) = spec.search_seeds.iter().find(|s| spec.report_seeds.contains(s)) {
        return Err(Error::input(format!("seed {s} is both a search and a report seed: the reported figures must come from seeds the search did not see")));
    }
    if space.is_empty() || space.iter().any(|p| !(p.lo.is_finite() && p.hi.is_finite() && p.lo < p.hi)) {
        return Err(Error::input("optimize: every parameter needs a range lo < hi"));
    }
    if spec.generations == 0 {
        return Err(Error::input("--generations must be at least 1"));
    }
    if !(spec.sigma.is_finite() && spec.sigma > 0.0 && spec.sigma <= 1.0) {
        return Err(Error::input(format!("--sigma must be in (0, 1] (a fraction of each range), got {}", spec.sigma)));
    }
    let run = spec.run.clone().with_inputs_read()?;
    // The starting point must be a valid run.
    let start: Vec<f64> = space.iter().map(|p| p.start).collect();
    let p0 = crate::plan::prepare(&RunSpec { speed: Some(spec.speed), ..with_params(&run, space, &start)? })?;
    if spec.cost == Cost::Electrical && p0.plan.motor.is_none() {
        return Err(Error::input("--cost electrical needs the motors' constants: a config's [motor] torque_constant and resistance"));
    }
    let n = space.len();
    let population = spec.population.unwrap_or_else(|| default_population(n));
    if population < 2 {
        return Err(Error::input("--population must be at least 2"));
    }
    // The log: earlier trials, then this search's, appended.
    let mut cache: HashMap<Vec<u64>, f64> = HashMap::new();
    if let Some(path) = &spec.log {
        if let Ok(text) = std::fs::read_to_string(path) {
            for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
                let l: LogLine = serde_json::from_str(line).map_err(|e| Error::input(format!("{}:{}: not a trial of optimize's log: {e}", path.display(), i + 1)))?;
                if l.u.len() != n {
                    return Err(Error::input(format!("{}:{}: a trial of {} parameters, this search has {n}: another search's log", path.display(), i + 1, l.u.len())));
                }
                if l.cost != spec.cost {
                    return Err(Error::input(format!("{}:{}: a trial that minimized the {} cost, this search minimizes the {} one: another search's log", path.display(), i + 1, l.cost, spec.cost)));
                }
                cache.insert(key(&l.u), l.objective);
            }
        }
    }
    let log = match &spec.log {
        Some(p) => Some(Mutex::new(
            std::fs::OpenOptions::new().create(true).append(true).open(p).map_err(|e| Error::io("cannot open the trial log", p, e))?,
        )),
        None => None,
    };
    let cache = Mutex::new(cache);
    let (run_count, replayed) = (std::sync::atomic::AtomicUsize::new(0), std::sync::atomic::AtomicUsize::new(0));
    let first_error: Mutex<Option<Error>> = Mutex::new(None);
    let to_params = |u: &[f64]| -> (Vec<f64>, f64) {
        let mut out_of_box = 0.0;
        let v = space
            .iter()
            .zip(u)
            .map(|(p, &x)| {
                let c = x.clamp(0.0, 1.0);
                out_of_box += (x - c) * (x - c);
                p.lo + (p.hi - p.lo) * c
            })
            .collect();
        (v, out_of_box)
    };
    let evaluate = |u: &nalgebra::DVector<f64>| -> f64 {
        let u: Vec<f64> = u.iter().copied().collect();
        if let Some(f) = cache.lock().ok().and_then(|c| c.get(&key(&u)).copied()) {
            replayed.fetch_add(1, Ordering::Relaxed);
            progress.advance(spec.search_seeds.len() as u64);
            return f;
        }
        if stop.load(Ordering::Relaxed) {
            return f64::NAN;
        }
        let (values, out) = to_params(&u);
        let f = match with_params(&run, space, &values).and_then(|r| figures(&r, &spec.search_seeds, spec.speed, spec.cost, stop)) {
            Ok(Some((_, f))) => f + 10.0 * out,
            Ok(None) => return f64::NAN,
            // A point the gate refuses (a body height past the leg, say) is the worst.
            Err(Error::Field { .. }) | Err(Error::Input(_)) => 1000.0 + out,
            Err(e) => {
                if let Ok(mut slot) = first_error.lock() {
                    slot.get_or_insert(e);
                }
                return f64::NAN;
            }
        };
        run_count.fetch_add(1, Ordering::Relaxed);
        progress.advance(spec.search_seeds.len() as u64);
        if let Some(l) = &log {
            if let (Ok(mut w), Ok(line)) = (l.lock(), serde_json::to_string(&LogLine { u: u.clone(), objective: f, params: values, cost: spec.cost })) {
                let _ = writeln!(w, "{line}");
                let _ = w.flush();
            }
        }
        if let Ok(mut c) = cache.lock() {
            c.insert(key(&u), f);
        }
        f
    };
    let u0: Vec<f64> = space.iter().map(|p| (p.start - p.lo) / (p.hi - p.lo)).collect();
    let mut cma = cmaes::CMAESOptions::new(u0, spec.sigma)
        .population_size(population)
        .max_generations(spec.generations)
        .seed(spec.seed)
        // Only the generation budget ends the search (no wall-clock or plateau rule: the same
        // search gives the same result on any machine).
        .tol_fun(0.0)
        .tol_fun_rel(0.0)
        .tol_fun_hist(0.0)
        .build(evaluate)
        .map_err(|e| Error::runtime(format!("optimize: CMA-ES options: {e:?}")))?;
    let jobs = super::resolve_jobs(spec.jobs)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("optimize-{i}"))
        .build()
        .map_err(|e| Error::runtime(format!("cannot start {jobs} worker threads: {e}")))?;
    progress.start(((spec.generations * population) * spec.search_seeds.len() + 2 * spec.report_seeds.len()) as u64);
    let mut interrupted = false;
    loop {
        let done = pool.install(|| cma.next_parallel());
        if let Some(e) = first_error.lock().ok().and_then(|mut e| e.take()) {
            return Err(e);
        }
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        if done.is_some() {
            break;
        }
    }
    let best = cma.overall_best_individual().map(|b| (b.point.iter().copied().collect::<Vec<f64>>(), b.value));
    let (best_u, objective_best) = best.ok_or_else(|| Error::runtime("optimize: interrupted before any trial finished"))?;
    let (values, _) = to_params(&best_u);
    let best_run = with_params(&run, space, &values)?;
    let search = figures(&best_run, &spec.search_seeds, spec.speed, spec.cost, stop)?;
    let report = figures(&best_run, &spec.report_seeds, spec.speed, spec.cost, stop)?;
    progress.advance(spec.report_seeds.len() as u64);
    let baseline = figures(&run, &spec.report_seeds, spec.speed, spec.cost, stop)?;
    progress.advance(spec.report_seeds.len() as u64);
    let (Some((search, _)), Some((report, _)), Some((baseline, _))) = (search, report, baseline) else {
        return Err(Error::runtime("interrupted while the winner was measured on the report seeds"));
    };
    Ok(OptimizeReport {
        gait: run.gait,
        speed_mps: spec.speed,
        params: space.iter().zip(&values).map(|(p, v)| (p.key.clone(), *v)).collect(),
        cost_of_transport: report.cost_of_transport,
        achieved_speed_mps: report.achieved_speed_mps,
        gait_ok: report.gait_ok,
        cost: spec.cost,
        motor: p0.plan.motor.as_ref().map(|m| [m.torque_constant, m.resistance]),
        report,
        baseline,
        search,
        objective: objective_best,
        search_seeds: spec.search_seeds.clone(),
        report_seeds: spec.report_seeds.clone(),
        space: space.to_vec(),
        generations: cma.generation(),
        population,
        trials_run: run_count.load(Ordering::Relaxed),
        trials_replayed: replayed.load(Ordering::Relaxed),
        interrupted,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

/// The winner as a run configuration (`run --gait G --config PATH --speed V` runs it).
pub fn to_toml(r: &OptimizeReport, command: &str) -> String {
    let mut out = format!(
        "# quadcpg optimize: the {} at {} m/s, {} cost of transport {} on seeds {:?} (the preset: {}).\n# {command}\n# Run it with: quadcpg run --gait {} --config THIS_FILE --speed {}\n[gait]\n",
        r.gait,
        r.speed_mps,
        r.cost,
        r.report.cost(r.cost).map_or("n/a".into(), |c| format!("{c:.4}")),
        r.report_seeds,
        r.baseline.cost(r.cost).map_or("n/a".into(), |c| format!("{c:.4}")),
        r.gait,
        r.speed_mps
    );
    for (k, v) in &r.params {
        if let Some(name) = k.strip_prefix("gait.") {
            out.push_str(&format!("{name} = {v:?}\n"));
        }
    }
    if r.params.keys().any(|k| k.starts_with("springs.")) {
        out.push_str("[springs]\n");
        for (k, v) in &r.params {
            if let Some(name) = k.strip_prefix("springs.") {
                out.push_str(&format!("{name} = {v:?}\n"));
            }
        }
    }
    if let Some([k, r]) = r.motor {
        // The constants the costs were computed with, so that the run reports them too.
        out.push_str(&format!("[motor]\ntorque_constant = {k:?}\nresistance = {r:?}\n"));
    }
    out
}

/// `map --optimize`: the budget of each cell's search.
#[derive(Clone, Debug)]
pub struct MapBudget {
    pub search_seeds: Vec<u64>,
    pub report_seeds: Vec<u64>,
    pub generations: usize,
    pub population: Option<usize>,
    pub sigma: f64,
    pub seed: u64,
    /// A folder for each cell's trial log (`GAIT-SPEED.jsonl`): a map started again resumes.
    pub log_dir: Option<PathBuf>,
    /// The cost each cell's search minimizes and the map compares.
    pub cost: Cost,
    /// Also search elastic legs ([`spring_space`]) in every cell.
    pub springs: bool,
}

/// The energy map from optimized gaits: each gait at each speed in its cheapest form
/// ([`optimize`], one search per cell, its figures from the report seeds), a row reached when
/// the winner kept the gait on every report seed, did not fall and went within
/// [`super::map::REACH_TOLERANCE`] of the speed; then the cheapest gait per speed and where it
/// changes, as the map has them ([`super::map::cheapest_per_speed`], [`super::map::crossings`]).
pub fn optimized_map(spec: &super::map::MapSpec, budget: &MapBudget, stop: &AtomicBool, progress: &dyn Progress) -> Result<super::map::MapReport> {
    use super::map::{cheapest_by, crossings_by, MapReport, MapRow, REACH_TOLERANCE};
    let wall = std::time::Instant::now();
    let speeds = super::map::speed_points(spec)?;
    if let Some(d) = &budget.log_dir {
        std::fs::create_dir_all(d).map_err(|e| Error::io("cannot create the log folder", d, e))?;
    }
    struct Quiet<'a>(&'a dyn Progress);
    impl Progress for Quiet<'_> {
        fn advance(&self, n: u64) {
            self.0.advance(n);
        }
    }
    let population = |n: usize| budget.population.unwrap_or_else(|| default_population(n));
    let mut rows = Vec::new();
    let mut total = 0u64;
    let mut spaces = Vec::new();
    for g in &spec.gaits {
        let run = RunSpec { gait: *g, omega1: None, ..spec.run.clone() };
        let base = RunSpec { speed: Some(speeds[0]), ..run.clone() };
        let mut space = default_space(&base)?;
        if budget.springs {
            space.extend(spring_space(&base)?);
        }
        total += (speeds.len() * (budget.generations * population(space.len()) * budget.search_seeds.len() + 2 * budget.report_seeds.len())) as u64;
        spaces.push((run, space));
    }
    progress.start(total);
    let mut trials = 0;
    for (run, space) in &spaces {
        for &v in &speeds {
            let log = budget.log_dir.as_ref().map(|d| d.join(format!("{}-{v}.jsonl", run.gait)));
            let o = OptimizeSpec {
                run: run.clone(),
                speed: v,
                search_seeds: budget.search_seeds.clone(),
                report_seeds: budget.report_seeds.clone(),
                generations: budget.generations,
                population: budget.population,
                sigma: budget.sigma,
                seed: budget.seed,
                jobs: spec.jobs,
                log,
                cost: budget.cost,
            };
            let r = optimize(&o, space, stop, &Quiet(progress))?;
            if r.interrupted {
                return Err(Error::runtime("interrupted (a map started again with the same --log-dir resumes)"));
            }
            let fig = |f: &Figures| f.cost(budget.cost);
            progress.note(&format!(
                "{} at {v} m/s: {} cost of transport {} (the preset: {}), {}",
                run.gait,
                budget.cost,
                fig(&r.report).map_or("n/a".into(), |c| format!("{c:.3}")),
                fig(&r.baseline).map_or("n/a".into(), |c| format!("{c:.3}")),
                if r.gait_ok { "verdict ok" } else { "verdict NOT ok" }
            ));
            trials += (r.trials_run + 2) * o.search_seeds.len().max(o.report_seeds.len());
            let a = r.achieved_speed_mps;
            let close = a.is_some_and(|a| ((a - v) / v).abs() <= REACH_TOLERANCE);
            let reached = r.gait_ok && !r.report.fell && close;
            let note = if reached {
                String::new()
            } else if r.report.fell {
                "fell on a report seed".into()
            } else if !r.gait_ok {
                "the gait's verdict failed on a report seed".into()
            } else {
                format!("went {:.3} m/s", a.unwrap_or(f64::NAN))
            };
            // Means over the report seeds that have the figure: the hip height (the Froude
            // number's h), and the ω₁ the closed loop held the speed at (the auto gait's
            // feed-forward for this row).
            let seeds_mean = |k: fn(&SeedFigures) -> Option<f64>| {
                let xs: Vec<f64> = r.report.per_seed.iter().filter_map(k).collect();
                (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
            };
            let (h, omega1) = (seeds_mean(|p| p.mean_hip_height_m), seeds_mean(|p| p.omega1));
            rows.push(MapRow {
                gait: run.gait,
                speed_mps: v,
                omega1,
                achieved_speed_mps: a,
                cost_of_transport: r.cost_of_transport,
                cost_of_transport_positive: r.report.cost_of_transport_positive,
                cost_of_transport_electrical: r.report.cost_of_transport_electrical,
                cost_of_transport_copper: r.report.cost_of_transport_copper,
                froude: h.map(|h| v * v / (crate::sim::analysis::G * h)),
                fell: r.report.fell,
                gait_ok: r.gait_ok,
                reached,
                note,
                mean_hip_height_m: h,
                params: Some(r.params.clone()),
            });
        }
    }
    let cheapest = cheapest_by(&rows, &speeds, budget.cost);
    let crossings = crossings_by(&rows, &cheapest, budget.cost);
    Ok(MapReport { cost: budget.cost, robot_mass_kg: super::map::robot_mass(spec), rows, cheapest, crossings, scan: Vec::new(), jobs: super::resolve_jobs(spec.jobs)?, trials, wall_s: wall.elapsed().as_secs_f64() })
}
