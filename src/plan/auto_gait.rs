//! The auto gait: the energy map (`quadcpg map --json`) read back, and a plan whose gait in
//! force is the cheapest of the map at the speed asked for.

use std::path::Path;

use super::rhythm::{design_spec, preset_schedule, stage_blend};
use super::Prepared;
use crate::control::schedule::{Blend, Schedule, Stage, TunedRows};
use crate::error::{Error, Result};
use crate::gait::Gait;
use crate::spec::gate::{AutoSpeed, Checked, Drive};

/// `quadcpg map --json` as read back: the rows' fields that the auto gait needs.
#[derive(serde::Deserialize)]
struct MapFile {
    rows: Vec<MapFileRow>,
    /// The cost the map compares (`map --optimize --cost`); maps without it: mechanical.
    #[serde(default)]
    cost: crate::sim::analysis::Cost,
}

#[derive(serde::Deserialize)]
struct MapFileRow {
    gait: Gait,
    #[serde(default)]
    reached: bool,
    speed_mps: Option<f64>,
    omega1: Option<f64>,
    cost_of_transport: Option<f64>,
    #[serde(default)]
    cost_of_transport_positive: Option<f64>,
    #[serde(default)]
    cost_of_transport_electrical: Option<f64>,
    /// An optimized map's row (`map --optimize`): the winner's parameters by config key.
    #[serde(default)]
    params: Option<std::collections::BTreeMap<String, f64>>,
}

/// One gait's reached rows of an energy map, by speed: (speed m/s, ω₁ rad/s, cost of
/// transport), and each row's optimized parameters (`map --optimize`; empty for a plain map).
type Curve = (Gait, Vec<(f64, f64, f64)>, Vec<std::collections::BTreeMap<String, f64>>);

/// An energy map's reached rows per gait: (speed m/s, ω₁ rad/s, cost of transport), by speed,
/// gaits in the map's order. Read from `quadcpg map --json` output; errors name the file.
pub fn read_gait_map(path: &std::path::Path) -> Result<Vec<(Gait, Vec<(f64, f64, f64)>)>> {
    Ok(read_curves(path)?.into_iter().map(|(g, c, _)| (g, c)).collect())
}

/// [`read_gait_map`] with each row's optimized parameters.
fn read_curves(path: &std::path::Path) -> Result<Vec<Curve>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("cannot read the gait map {}: {e}", path.display())))?;
    let map: MapFile = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text)).map_err(|e| {
        let at = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            Error::input(format!("the gait map is not JSON (line {}): {}", inner.line(), path.display()))
        } else if at == "." && inner.to_string().contains("missing field `rows`") {
            Error::input(format!("the gait map has no `rows` (expected `quadcpg map --json` output): {}", path.display()))
        } else {
            Error::input(format!("the gait map's {at}: {inner}: {}", path.display()))
        }
    })?;
    let mut out: Vec<Curve> = Vec::new();
    for (i, r) in map.rows.iter().enumerate().filter(|(_, r)| r.reached) {
        let num = |v: Option<f64>, k: &str| {
            v.filter(|x| x.is_finite()).ok_or_else(|| Error::input(format!("the gait map's row {i} has no {k}: {}", path.display())))
        };
        let cost = map.cost.pick(r.cost_of_transport, r.cost_of_transport_positive, r.cost_of_transport_electrical);
        let point = (num(r.speed_mps, "speed_mps")?, num(r.omega1, "omega1")?, num(cost, map.cost.field())?);
        if !(point.1 > 0.0) {
            return Err(Error::input(format!("the gait map's row {i}: omega1 must be > 0 rad/s, got {}: {}", point.1, path.display())));
        }
        let params = r.params.clone().unwrap_or_default();
        for (k, v) in &params {
            if k.starts_with("springs.") {
                return Err(Error::input(format!(
                    "the gait map's row {i} has `{k}`: a run cannot change its joints' springs as it goes, so the auto gait cannot follow a map with springs (give them once in a config's [springs]): {}",
                    path.display()
                )));
            }
            if crate::spec::config::ConfigFile::default().slot_mut(k).is_none() || !v.is_finite() {
                return Err(Error::input(format!("the gait map's row {i}: `{k}` = {v} is not a parameter the auto gait can set: {}", path.display())));
            }
        }
        match out.iter_mut().find(|(g, _, _)| *g == r.gait) {
            Some((_, c, p)) => {
                c.push(point);
                p.push(params);
            }
            None => out.push((r.gait, vec![point], vec![params])),
        }
    }
    for (_, c, p) in &mut out {
        let mut both: Vec<_> = c.iter().copied().zip(p.iter().cloned()).collect();
        both.sort_by(|a, b| a.0 .0.total_cmp(&b.0 .0));
        (*c, *p) = both.into_iter().unzip();
    }
    if out.is_empty() {
        return Err(Error::input(format!("the gait map has no reached rows: {}", path.display())));
    }
    Ok(out)
}

/// A gait's optimized parameters along its rows (`None` for a plain map's rows). Every row of
/// an optimized gait must tune the same keys, so that the values interpolate.
fn tuned_rows(curve: &Curve, path: &Path) -> Result<Option<TunedRows>> {
    let (gait, points, params) = curve;
    if params.iter().all(|p| p.is_empty()) {
        return Ok(None);
    }
    let keys: Vec<&String> = params[0].keys().collect();
    if params.iter().any(|p| p.keys().collect::<Vec<_>>() != keys) {
        return Err(Error::input(format!("the gait map's {gait} rows do not all tune the same parameters (a map merged from two searches?): {}", path.display())));
    }
    let values = keys.iter().map(|k| ((*k).clone(), params.iter().map(|p| p[*k]).collect())).collect();
    Ok(TunedRows::new(points.iter().map(|p| p.0).collect(), values))
}

/// `--speed-ramp A:B --auto-gait --map PATH`: the run starts in the gait cheapest at A, at the
/// map's ω₁ for it, and a speed drive ([`crate::control::schedule::SpeedDrive`]) changes gait (through the
/// transitions' parameter relaxation) and ω₁ as the commanded speed ramps to B.
pub(super) fn prepare_auto_gait(c: &Checked, by: &AutoSpeed, path: &Path, h: f64) -> Result<Prepared> {
    // The speed to choose by: the ramp's, or the velocity command's planar speed.
    let (v_start, v_end, command) = match by {
        AutoSpeed::Ramp(r) => (r.start, r.end, None),
        AutoSpeed::Command(t) => (0.0, 0.0, Some(t.clone())),
    };
    let gaits = read_curves(path)?;
    let curves: Vec<Vec<(f64, f64, f64)>> = gaits.iter().map(|g| g.1.clone()).collect();
    let tuned: Vec<Option<TunedRows>> = gaits.iter().map(|g| tuned_rows(g, path)).collect::<Result<_>>()?;
    let probe = crate::control::schedule::SpeedDrive { v_start, v_end, ramp_s: 1.0, command: command.clone(), curves: curves.clone(), hysteresis: h };
    // The first gait: the cheapest at the first speed, else the one whose speeds come nearest.
    let v0 = probe.speed(0.0);
    let first =
        (0..curves.len()).filter_map(|s| probe.cost(s, v0).map(|c| (s, c))).min_by(|a, b| a.1.total_cmp(&b.1)).map(|x| x.0).unwrap_or_else(|| {
            let gap = |c: &[(f64, f64, f64)]| {
                if v0 < c[0].0 {
                    c[0].0 - v0
                } else {
                    v0 - c[c.len() - 1].0
                }
            };
            (0..curves.len()).min_by(|&a, &b| gap(&curves[a]).total_cmp(&gap(&curves[b]))).unwrap_or(0)
        });
    // Stage 0 is the first gait (the controller starts in stage 0).
    let mut order: Vec<usize> = vec![first];
    order.extend((0..gaits.len()).filter(|&i| i != first));
    let w0 = probe.omega1(first, v0).ok_or_else(|| Error::input(format!("the gait map has no ω₁ for {}: {}", gaits[first].0, path.display())))?;
    let drive = match &command {
        Some(t) => Drive::Command(t.clone()),
        None => Drive::Fixed,
    };
    // An optimized first gait starts in its form at the first speed, prepared as the row's
    // winning run was (its gains choose the timestep; the config's other keys stay).
    let cfg = match &tuned[first] {
        Some(tu) => c.cfg.clone().merged(&tu.at(v0)),
        None => c.cfg.clone(),
    };
    let mut base = super::prepare_checked(&Checked { gait: gaits[first].0, omega1: Some(w0), drive, cfg, ..c.clone() })?;
    if command.is_some() {
        // The drive sets ω₁ (each stage's speed anchors included): the command's own ω₁ follow
        // (the trot's, above its nominal speed) would fight it.
        base.plan.preset_schedule = None;
    }
    let cfg = &c.cfg;
    let desc = base.plan.robot.clone();
    let mut stages = Vec::with_capacity(order.len());
    for &i in &order {
        let g = gaits[i].0;
        // Held above the fastest ω₁ the map ran the gait at: after a change from a faster gait ω₁
        // relaxes down through rhythms the map never ran it at (from the transverse gallop's 43
        // rad/s through the trot's sprint: the auto-gait run's verdict was lost there).
        let top = curves[i].iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let anchors = preset_schedule(&desc, g, cfg)?.map(|a| if top.is_finite() { a.held_above(top) } else { a });
        let blend =
            if i == first { Blend::new(&base.plan.design, &base.plan.preset) } else { stage_blend(&desc, g, curves[i][0].1, cfg, &design_spec(g, cfg)?)? };
        if let Some(tu) = &tuned[i] {
            // Each row's parameters over the gait's own mapping must make a valid preset.
            for &v in tu.speeds() {
                let mut p = blend.preset;
                tu.apply(v, &mut p);
                p.validate().map_err(|e| Error::input(format!("the gait map's {g} row at {v} m/s: {e}: {}", path.display())))?;
            }
        }
        stages.push(Stage { gait: g, from_omega1: f64::NEG_INFINITY, blend, anchors, tuned: tuned[i].clone() });
    }
    // A speed beyond every gait of the map: the drive holds the fastest the map has.
    let fastest = curves.iter().flat_map(|c| c.iter().map(|p| p.0)).fold(f64::NEG_INFINITY, f64::max);
    let asked = match by {
        AutoSpeed::Ramp(r) => r.start.max(r.end),
        AutoSpeed::Command(t) => t.rows.iter().map(|(_, c)| c.vx_mps.hypot(c.vy_mps)).fold(0.0, f64::max),
    };
    if asked > fastest * 1.05 {
        let what = if matches!(by, AutoSpeed::Ramp(_)) { "speed_ramp" } else { "the velocity command" };
        base.plan.warnings.push(format!("{what} asks up to {asked} m/s, beyond the map's fastest gait ({fastest:.3} m/s): the run goes at most that fast ({})", path.display()));
    }
    let duration = base.plan.duration;
    let drive = crate::control::schedule::SpeedDrive {
        v_start,
        v_end,
        ramp_s: duration,
        command,
        curves: order.iter().map(|&i| curves[i].clone()).collect(),
        hysteresis: h,
    };
    base.plan.schedule = Some(Schedule { omega1_start: w0, omega1_end: w0, ramp_s: duration, tau_s: c.transition_tau, stages, drive: Some(drive), events: None });
    base.meta.config = serde_json::to_value(&base.plan).unwrap_or_default();
    base.notes.push(format!(
        "auto gait: {} gaits from the map {} ({}){}, starting in the {} at {:.3} m/s, omega1 {:.3} rad/s",
        gaits.len(),
        path.display(),
        gaits.iter().map(|g| g.0.name()).collect::<Vec<_>>().join(", "),
        if tuned.iter().any(|t| t.is_some()) { "; optimized rows: each gait's parameters follow the commanded speed" } else { "" },
        gaits[first].0,
        v0,
        w0
    ));
    Ok(base)
}
