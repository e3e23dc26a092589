//! The robustness table (docs/world.md): every gait × condition × seed run without recording, in
//! parallel, reduced to a row; then per gait × condition: how many seeds survived, the earliest
//! fall (and the push before it), the speed along the ground, the worst footfall error and the
//! gait verdicts.
//!
//! A condition is one of: `flat`, a terrain (`slope:DEG`, `rough:A[:SEED]`,
//! `stairs:RISE:TREAD`; `rough:A` without a seed draws each trial's ground from the trial's
//! seed), `push:PERIOD:DV[:DURATION]`, `payload:KG` (or `payload:P%` of the
//! robot's mass), `friction:MU`, or `cmd:VX[,VY[,YAW_RATE]]`; several joined with `+` act together
//! (`rough:0.03+push:2:0.5`).

use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

use super::sweep::Num;
use super::Progress;
use crate::error::{Error, Result};
use crate::gait::Gait;
use crate::spec::RunSpec;

/// One condition: what it changes in a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Condition {
    /// As written.
    pub name: String,
    #[serde(skip)]
    parts: Vec<Part>,
}

#[derive(Clone, Debug, PartialEq)]
enum Part {
    Terrain(crate::world::terrain::Terrain),
    /// `rough:A` without a seed: the trial's seed draws the ground.
    RoughPerSeed(f64),
    Push(crate::world::disturb::PushSpec),
    PayloadKg(f64),
    PayloadFraction(f64),
    Friction(f64),
    Cmd(crate::world::command::Command),
}

impl std::str::FromStr for Condition {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let mut parts = Vec::new();
        for p in text.split('+').map(str::trim) {
            let (kind, rest) = p.split_once(':').unwrap_or((p, ""));
            let bad = |e: Error| Error::input(format!("condition '{p}': {e}"));
            parts.push(match kind {
                "rough" if !rest.contains(':') => match p.parse().map_err(bad)? {
                    crate::world::terrain::Terrain::Rough { amplitude_m, .. } => Part::RoughPerSeed(amplitude_m),
                    t => Part::Terrain(t),
                },
                "flat" | "slope" | "rough" | "stairs" => Part::Terrain(p.parse().map_err(bad)?),
                "push" => Part::Push(rest.parse().map_err(bad)?),
                "payload" => match rest.strip_suffix('%') {
                    Some(pc) => {
                        let f: f64 = pc.parse().map_err(|_| Error::input(format!("condition '{p}': expected payload:KG or payload:P%")))?;
                        crate::world::disturb::check_payload(f).map_err(bad)?;
                        Part::PayloadFraction(f / 100.0)
                    }
                    None => Part::PayloadKg(crate::world::disturb::check_payload(rest.parse().map_err(|_| Error::input(format!("condition '{p}': expected payload:KG or payload:P%")))?).map_err(bad)?),
                },
                "friction" => Part::Friction(crate::world::disturb::check_friction(rest.parse().map_err(|_| Error::input(format!("condition '{p}': expected friction:MU")))?).map_err(bad)?),
                "cmd" => Part::Cmd(rest.parse().map_err(bad)?),
                other => {
                    return Err(Error::input(format!(
                        "unknown condition '{other}' in '{text}': expected flat, slope:, rough:, stairs:, push:, payload:, friction: or cmd:"
                    )))
                }
            });
        }
        // One part of each kind: two terrains (or two pushes, …) would have the last one win
        // silently under the joined label.
        for (i, a) in parts.iter().enumerate() {
            if let Some(b) = parts[..i].iter().find(|b| b.kind() == a.kind()) {
                let _ = b;
                return Err(Error::input(format!(
                    "condition '{text}' has two {} parts: join at most one of each kind (terrain, push, payload, friction, cmd)",
                    a.kind()
                )));
            }
        }
        Ok(Condition { name: text.to_string(), parts })
    }
}

impl Part {
    /// What the part sets in a run: one of each kind per condition.
    fn kind(&self) -> &'static str {
        match self {
            Part::Terrain(_) | Part::RoughPerSeed(_) => "terrain",
            Part::Push(_) => "push",
            Part::PayloadKg(_) | Part::PayloadFraction(_) => "payload",
            Part::Friction(_) => "friction",
            Part::Cmd(_) => "cmd",
        }
    }
}

impl Condition {
    /// `spec` under this condition; `mass` is the robot's (for `payload:P%`), kg.
    pub fn apply(&self, mut spec: RunSpec, mass: f64) -> RunSpec {
        for p in &self.parts {
            match p {
                Part::Terrain(t) => spec.terrain = *t,
                Part::RoughPerSeed(a) => spec.terrain = crate::world::terrain::Terrain::Rough { amplitude_m: *a, seed: spec.seed.unwrap_or(1) },
                Part::Push(s) => spec.push = Some(*s),
                Part::PayloadKg(kg) => spec.payload = Some(*kg),
                Part::PayloadFraction(f) => spec.payload = Some(f * mass),
                Part::Friction(mu) => spec.friction = Some(*mu),
                Part::Cmd(c) => spec.cmd = Some(*c),
            }
        }
        spec
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct RobustnessSpec {
    pub gaits: Vec<Gait>,
    pub conditions: Vec<Condition>,
    pub seeds: Vec<u64>,
    /// The base run (model, duration, config); gait, seed and the conditions' fields are set
    /// per trial.
    pub run: RunSpec,
    pub jobs: Option<usize>,
}

/// One trial.
#[derive(Clone, Debug, Serialize)]
pub struct RobustnessRow {
    pub gait: Gait,
    pub condition: String,
    pub seed: u64,
    pub survived: bool,
    pub fell_at_s: Option<f64>,
    /// Time from the last push to the fall, s.
    pub fall_after_push_s: Option<f64>,
    pub ground_speed_mps: Option<f64>,
    pub footfall_error_max_cycles: Option<f64>,
    pub gait_ok: bool,
    pub pushes_applied: usize,
    /// Why the trial failed to run (bad input or divergence).
    pub error: Option<String>,
}

/// Per gait × condition.
#[derive(Clone, Debug, Serialize)]
pub struct RobustnessCell {
    pub gait: Gait,
    pub condition: String,
    pub seeds: usize,
    pub survived: usize,
    pub earliest_fall_s: Option<f64>,
    /// The mean speed along the ground of the trials that survived, m/s (`None` when none did).
    pub mean_ground_speed_mps: Option<f64>,
    pub footfall_error_max_cycles: Option<f64>,
    pub gait_ok: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct RobustnessReport {
    pub rows: Vec<RobustnessRow>,
    pub cells: Vec<RobustnessCell>,
    pub interrupted: bool,
    pub wall_s: f64,
}

/// Run the table (rows in gait, condition, seed order whatever the number of jobs).
pub fn robustness(spec: &RobustnessSpec, stop: &AtomicBool, progress: &dyn Progress) -> Result<RobustnessReport> {
    use rayon::prelude::*;
    if spec.gaits.is_empty() || spec.conditions.is_empty() || spec.seeds.is_empty() {
        return Err(Error::input("robustness needs at least one gait, one condition and one seed"));
    }
    // A repeated condition or seed would count one trial's outcome twice ("2/2" from one seed).
    for (i, c) in spec.conditions.iter().enumerate() {
        if spec.conditions[..i].iter().any(|d| d.name == c.name) {
            return Err(Error::input(format!("--condition {} is given twice: each condition once", c.name)));
        }
    }
    let mut seeds = spec.seeds.clone();
    seeds.sort_unstable();
    if let Some(w) = seeds.windows(2).find(|w| w[0] == w[1]) {
        return Err(Error::input(format!("--seeds has seed {} twice: each seed once", w[0])));
    }
    // The input files read once for every trial (see `RunSpec::with_inputs_read`).
    let spec = &RobustnessSpec { run: spec.run.clone().with_inputs_read()?, ..spec.clone() };
    // Check every gait and condition once, before the work (bad input fails fast), and learn
    // the robot's mass for `payload:P%`.
    let mut mass = 0.0;
    for g in &spec.gaits {
        let p = crate::plan::prepare(&RunSpec { gait: g.clone(), ..spec.run.clone() })?;
        mass = p.robot.mass;
    }
    let jobs = super::resolve_jobs(spec.jobs)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("robust-{i}"))
        .build()
        .map_err(|e| Error::runtime(format!("cannot start {jobs} worker threads: {e}")))?;
    let mut tasks = Vec::new();
    for g in &spec.gaits {
        for c in &spec.conditions {
            for &s in &spec.seeds {
                tasks.push((g.clone(), c.clone(), s));
            }
        }
    }
    progress.start(tasks.len() as u64);
    let wall = std::time::Instant::now();
    let rows: Vec<Option<RobustnessRow>> = pool.install(|| {
        tasks
            .par_iter()
            .map(|(g, c, s)| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let run = c.apply(RunSpec { gait: *g, seed: Some(*s), ..spec.run.clone() }, mass);
                let row = trial(*g, c, *s, &run, stop);
                if row.is_some() {
                    progress.advance(1);
                }
                row
            })
            .collect()
    });
    let rows: Vec<RobustnessRow> = rows.into_iter().flatten().collect();
    let interrupted = rows.len() < tasks.len();
    let mut cells = Vec::new();
    for g in &spec.gaits {
        for c in &spec.conditions {
            let rs: Vec<&RobustnessRow> = rows.iter().filter(|r| r.gait == *g && r.condition == c.name).collect();
            if rs.is_empty() {
                continue;
            }
            // The speed of the trials that survived: a run that fell within its first seconds
            // has the speed of its fall (the trot's 10 cm stairs: −2.3 and 12.2 m/s).
            let speeds: Vec<f64> = rs.iter().filter(|r| r.survived).filter_map(|r| r.ground_speed_mps).filter(|v| v.is_finite()).collect();
            cells.push(RobustnessCell {
                gait: *g,
                condition: c.name.clone(),
                seeds: rs.len(),
                survived: rs.iter().filter(|r| r.survived).count(),
                earliest_fall_s: rs.iter().filter_map(|r| r.fell_at_s).reduce(f64::min),
                mean_ground_speed_mps: (!speeds.is_empty()).then(|| speeds.iter().sum::<f64>() / speeds.len() as f64),
                footfall_error_max_cycles: rs.iter().filter_map(|r| r.footfall_error_max_cycles).reduce(f64::max),
                gait_ok: rs.iter().filter(|r| r.gait_ok).count(),
            });
        }
    }
    Ok(RobustnessReport { rows, cells, interrupted, wall_s: wall.elapsed().as_secs_f64() })
}

fn trial(gait: Gait, c: &Condition, seed: u64, run: &RunSpec, stop: &AtomicBool) -> Option<RobustnessRow> {
    let mut row = RobustnessRow {
        gait,
        condition: c.name.clone(),
        seed,
        survived: false,
        fell_at_s: None,
        fall_after_push_s: None,
        ground_speed_mps: None,
        footfall_error_max_cycles: None,
        gait_ok: false,
        pushes_applied: 0,
        error: None,
    };
    let result = crate::plan::prepare(run).and_then(|p| p.simulate(&mut (), stop));
    match result {
        Ok((_, crate::sim::Ending::Interrupted)) => return None,
        Ok((s, _)) => {
            row.survived = !s.metrics.fell;
            row.fell_at_s = s.metrics.fell_at_s;
            row.fall_after_push_s = s.fall_after_push.map(|f| f.fell_at_s - f.push_t_s);
            row.ground_speed_mps = Some(s.ground_speed_mps).filter(|v| v.is_finite());
            row.footfall_error_max_cycles = s.footfall_error_cycles.iter().try_fold(0.0f64, |m, e| e.is_finite().then(|| m.max(e.abs())));
            row.gait_ok = s.gait_ok;
            row.pushes_applied = s.pushes_applied;
        }
        Err(e) => row.error = Some(e.to_string()),
    }
    Some(row)
}

/// The CSV header (a contract other tools read).
pub const CSV_HEADER: &str = "gait,condition,seed,survived,fell_at_s,fall_after_push_s,ground_speed_mps,footfall_error_max_cycles,gait_ok,pushes_applied,error";

/// One CSV row: the header's columns in order.
#[derive(Serialize)]
struct CsvRow<'a> {
    gait: Gait,
    condition: &'a str,
    seed: u64,
    survived: bool,
    fell_at_s: Option<Num>,
    fall_after_push_s: Option<Num>,
    ground_speed_mps: Option<Num>,
    footfall_error_max_cycles: Option<Num>,
    gait_ok: bool,
    pushes_applied: usize,
    error: &'a str,
}

/// The rows as CSV, header first (the `csv` crate: a cell with a comma or a quote, such as the
/// condition `cmd:0.3,0,0.5`, is quoted), numbers in Rust's shortest round-trip form, empty
/// cells for missing values.
pub fn to_csv(rows: &[RobustnessRow]) -> String {
    if rows.is_empty() {
        return format!("{CSV_HEADER}\n");
    }
    let mut w = csv::Writer::from_writer(Vec::with_capacity(128 + rows.len() * 100));
    let n = |v: Option<f64>| v.map(Num);
    for r in rows {
        // Writing to memory cannot fail.
        let _ = w.serialize(CsvRow {
            gait: r.gait,
            condition: &r.condition,
            seed: r.seed,
            survived: r.survived,
            fell_at_s: n(r.fell_at_s),
            fall_after_push_s: n(r.fall_after_push_s),
            ground_speed_mps: n(r.ground_speed_mps),
            footfall_error_max_cycles: n(r.footfall_error_max_cycles),
            gait_ok: r.gait_ok,
            pushes_applied: r.pushes_applied,
            error: r.error.as_deref().unwrap_or(""),
        });
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A condition with commas (a velocity command) stays one cell: every row read back by a
    /// CSV reader has the header's columns, and its condition and error as written.
    #[test]
    fn csv_quotes_conditions_with_commas() {
        let row = |condition: &str, error: Option<&str>| RobustnessRow {
            gait: Gait::Trot,
            condition: condition.into(),
            seed: 3,
            survived: error.is_none(),
            fell_at_s: None,
            fall_after_push_s: None,
            ground_speed_mps: Some(0.25),
            footfall_error_max_cycles: None,
            gait_ok: true,
            pushes_applied: 0,
            error: error.map(str::to_string),
        };
        let rows = [row("cmd:0.3,0,0.5", None), row("flat", Some("a \"quoted\", comma"))];
        let text = to_csv(&rows);
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
        assert_eq!(header.join(","), CSV_HEADER);
        let recs: Vec<csv::StringRecord> = r.records().collect::<std::result::Result<_, _>>().unwrap();
        assert_eq!(recs.len(), 2);
        for (rec, want) in recs.iter().zip(&rows) {
            assert_eq!(rec.len(), header.len(), "{rec:?}");
            assert_eq!(&rec[1], want.condition);
            assert_eq!(&rec[10], want.error.as_deref().unwrap_or(""));
            assert_eq!(&rec[6], "0.25");
        }
    }

    #[test]
    fn conditions_parse_combine_and_apply() {
        let c: Condition = "rough:0.03:2+push:2:0.5+payload:50%".parse().unwrap();
        let s = c.apply(RunSpec::default(), 12.0);
        assert_eq!(s.terrain, crate::world::terrain::Terrain::Rough { amplitude_m: 0.03, seed: 2 });
        assert_eq!(s.push.unwrap().dv_mps, 0.5);
        assert_eq!(s.payload, Some(6.0));
        let c: Condition = "friction:0.4+cmd:0.3,0,0.5".parse().unwrap();
        let s = c.apply(RunSpec::default(), 12.0);
        assert_eq!((s.friction, s.cmd.unwrap().yaw_rate_radps), (Some(0.4), 0.5));
        for bad in ["ice", "push:0:1", "payload:-3", "payload:x%", "friction:0", "slope:99", "cmd:9"] {
            assert!(bad.parse::<Condition>().is_err(), "{bad}");
        }
    }
}

/// The largest kick each gait survives, per seed: `quadcpg robustness --max-kick`.
#[derive(Clone, Debug)]
pub struct KickSpec {
    pub gaits: Vec<Gait>,
    pub seeds: Vec<u64>,
    /// The base run (model, duration, config).
    pub run: RunSpec,
    /// Kicks every `period_s` lasting `duration_s`, s (the push condition's).
    pub period_s: f64,
    pub duration_s: f64,
    /// The range searched, m/s: (0, `max_mps`].
    pub max_mps: f64,
    /// Bisection steps after the bracket (each halves the interval).
    pub steps: u32,
    pub jobs: Option<usize>,
}

/// One gait and seed: the largest kick it survived and the smallest it fell under (the bracket
/// the bisection ended with), m/s.
#[derive(Clone, Debug, Serialize)]
pub struct KickRow {
    pub gait: Gait,
    pub seed: u64,
    /// The largest velocity change survived; 0 when it fell under every kick tried.
    pub survived_mps: f64,
    /// The smallest that made it fall; `None` when it survived the top of the range.
    pub fell_mps: Option<f64>,
    /// Trials run.
    pub trials: u32,
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct KickReport {
    pub rows: Vec<KickRow>,
    pub period_s: f64,
    pub duration_s: f64,
    pub max_mps: f64,
    pub interrupted: bool,
    pub wall_s: f64,
}

/// Bisect, per gait and seed, the kick (m/s of velocity change, every `period_s`) between one the
/// robot survives and one it falls under. It assumes one boundary: a robot that survives a kick
/// survives every smaller one (not checked; a seed where that fails reports one of its bounds).
pub fn max_kick(spec: &KickSpec, stop: &AtomicBool, progress: &dyn Progress) -> Result<KickReport> {
    use rayon::prelude::*;
    if spec.gaits.is_empty() || spec.seeds.is_empty() {
        return Err(Error::input("--max-kick needs at least one gait and one seed"));
    }
    if !(spec.max_mps.is_finite() && spec.max_mps > 0.0 && spec.max_mps <= 20.0) {
        return Err(Error::input(format!("--max-kick: the range's top must be in (0, 20] m/s, got {}", spec.max_mps)));
    }
    let run = spec.run.clone().with_inputs_read()?;
    // Every gait and the push at the top of the range checked once, before the work.
    let push_at = |dv: f64| crate::world::disturb::PushSpec { period_s: spec.period_s, dv_mps: dv, duration_s: spec.duration_s };
    for g in &spec.gaits {
        crate::plan::prepare(&RunSpec { gait: *g, push: Some(push_at(spec.max_mps)), ..run.clone() })?;
    }
    let jobs = super::resolve_jobs(spec.jobs)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("kick-{i}"))
        .build()
        .map_err(|e| Error::runtime(format!("cannot start {jobs} worker threads: {e}")))?;
    let tasks: Vec<(Gait, u64)> = spec.gaits.iter().flat_map(|g| spec.seeds.iter().map(move |s| (*g, *s))).collect();
    progress.start(tasks.len() as u64);
    let wall = std::time::Instant::now();
    let rows: Vec<Option<KickRow>> = pool.install(|| {
        tasks
            .par_iter()
            .map(|&(gait, seed)| {
                // Ok(Some(survived)), Ok(None) when interrupted.
                let survives = |dv: f64| -> Result<Option<bool>> {
                    let r = RunSpec { gait, seed: Some(seed), push: Some(push_at(dv)), ..run.clone() };
                    let (s, ending) = crate::plan::prepare(&r)?.simulate(&mut (), stop)?;
                    Ok((ending != crate::sim::Ending::Interrupted).then_some(!s.metrics.fell))
                };
                let mut row = KickRow { gait, seed, survived_mps: 0.0, fell_mps: None, trials: 0, error: None };
                match bisect_kick(&survives, spec.max_mps, spec.steps, &mut row) {
                    Ok(false) => return None,
                    Ok(true) => {}
                    Err(e) => row.error = Some(e.to_string()),
                }
                progress.advance(1);
                Some(row)
            })
            .collect()
    });
    let interrupted = rows.iter().any(Option::is_none);
    Ok(KickReport {
        rows: rows.into_iter().flatten().collect(),
        period_s: spec.period_s,
        duration_s: spec.duration_s,
        max_mps: spec.max_mps,
        interrupted,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

/// The bisection of [`max_kick`] for one gait and seed, into `row`: the top of the range first,
/// then `steps` halvings of the bracket. `survives(dv)` runs one trial (`None`: interrupted).
/// Returns whether it finished (false: interrupted).
fn bisect_kick(survives: &dyn Fn(f64) -> Result<Option<bool>>, max_mps: f64, steps: u32, row: &mut KickRow) -> Result<bool> {
    let trial = |dv: f64, row: &mut KickRow| {
        row.trials += 1;
        survives(dv)
    };
    match trial(max_mps, row)? {
        None => return Ok(false),
        Some(true) => {
            row.survived_mps = max_mps;
            return Ok(true);
        }
        Some(false) => {}
    }
    let (mut lo, mut hi) = (0.0, max_mps);
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        match trial(mid, row)? {
            None => return Ok(false),
            Some(true) => lo = mid,
            Some(false) => hi = mid,
        }
    }
    row.survived_mps = lo;
    row.fell_mps = Some(hi);
    Ok(true)
}
