//! The rhythm's parts of a plan: a gait's leg mapping as a function of ω₁ (its speed anchors),
//! the ω₁ schedule of a ramp with gait changes, a gait's parameters as a stage of a schedule,
//! and the largest rhythm a control period can carry.

use crate::control::schedule::{Blend, PresetSchedule, Schedule, Stage};
use crate::cpg;
use crate::error::{Error, Result};
use crate::gait::{Gait, GaitPreset};
use crate::robot::RobotDesc;
use crate::spec::config::ConfigFile;
use crate::spec::{OmegaPair, TransitionAt};

/// Fewest control ticks in one stride. The legs' targets are sampled once a tick: a stride of
/// fewer ticks leaves a swing (a quarter to a half of the stride) a handful of samples, a
/// staircase rather than a foot path. The largest locked rhythm is 2π / (this × the control
/// period): 314 rad/s (50 Hz) at the built-in 0.002 s, against 15.7 rad/s for the trot.
pub const MIN_TICKS_PER_STRIDE: f64 = 10.0;

/// The largest locked rhythm Ω (rad/s) that `control_period` s can carry.
pub fn max_rhythm(control_period: f64) -> f64 {
    std::f64::consts::TAU / (MIN_TICKS_PER_STRIDE * control_period)
}

/// Refuse a locked rhythm above [`max_rhythm`], naming the field that asked for it.
pub(super) fn check_rhythm(field: &str, big_omega: f64, control_period: f64) -> Result<()> {
    let max = max_rhythm(control_period);
    if big_omega > max {
        return Err(Error::field(
            field,
            format!(
                "gives a locked rhythm of {big_omega:.4} rad/s, above the {max:.4} rad/s that a control period of {control_period} s can carry ({MIN_TICKS_PER_STRIDE} ticks per stride)"
            ),
        ));
    }
    Ok(())
}

/// The design spec of `gait` with the config's μ, kmax and method where it sets them (each
/// checked); the gait's own defaults elsewhere.
pub(super) fn design_spec(gait: Gait, cfg: &ConfigFile) -> Result<cpg::DesignSpec> {
    let mut d = cpg::DesignSpec::for_gait(gait);
    if let Some(mu) = cfg.cpg.mu {
        d.mu = crate::error::positive("cpg.mu", mu)?;
    }
    if let Some(k) = cfg.cpg.kmax {
        d.kmax = crate::error::positive("cpg.kmax", k)?;
    }
    if let Some(m) = &cfg.cpg.method {
        d.method = m.parse()?;
    }
    Ok(d)
}

/// The leg mapping of `gait` as a function of ω₁ (its speed anchors for this robot, the
/// config's values winning at every anchor, each checked); `None` for a gait without anchors or
/// with `gait.speed_anchors = false`.
pub(super) fn preset_schedule(desc: &RobotDesc, gait: Gait, cfg: &ConfigFile) -> Result<Option<PresetSchedule>> {
    let Some(mut s) = desc.preset_schedule(gait).filter(|_| cfg.gait.speed_anchors != Some(false)) else {
        return Ok(None);
    };
    for p in s.presets_mut() {
        p.apply(&cfg.gait);
        p.apply_feedback(&cfg.feedback);
        p.validate()?;
    }
    Ok(Some(s))
}

/// The ω₁ schedule of a ramp from `ramp.start` to `ramp.end` over `duration` s with gait
/// changes at `transitions` (the gate has checked that each lies inside the ramp).
#[allow(clippy::too_many_arguments)]
pub(super) fn schedule(
    ramp: OmegaPair,
    transitions: &[TransitionAt],
    tau_s: f64,
    duration: f64,
    gait: Gait,
    design: &cpg::Design,
    preset: &GaitPreset,
    cfg: &ConfigFile,
    dspec: &cpg::DesignSpec,
    desc: &RobotDesc,
    control_period: f64,
) -> Result<Schedule> {
    let (a, b) = (ramp.start, ramp.end);
    for w in [a, b] {
        let d = design.with_omega1(w).map_err(|e| Error::field("omega1_ramp", e.to_string()))?;
        check_rhythm("omega1_ramp", d.locked_frequency, control_period)?;
    }
    let mut stages = vec![Stage { gait, from_omega1: f64::NEG_INFINITY, blend: Blend::new(&design.with_omega1(a)?, preset), anchors: None, tuned: None }];
    for (i, t) in transitions.iter().enumerate() {
        let g = t.gait;
        // A gait whose leg mapping follows ω₁ takes the mapping of the ω₁ it switches at.
        let blend = stage_blend(desc, g, t.omega1, cfg, dspec)?;
        check_rhythm(&format!("transitions[{i}]"), t.omega1 + blend.rhythm_offset, control_period)?;
        stages.push(Stage { gait: g, from_omega1: t.omega1, blend, anchors: None, tuned: None });
    }
    stages[1..].sort_by(|x, y| x.from_omega1.total_cmp(&y.from_omega1));
    Ok(Schedule { omega1_start: a, omega1_end: b, ramp_s: duration, tau_s, stages, drive: None, events: None })
}

/// The gaits a drive can change to (number keys 1-8 of `quadcpg drive`, in this order): every
/// preset but the paper's.
pub fn drive_gaits() -> impl Iterator<Item = Gait> {
    Gait::all().iter().copied().filter(|g| *g != Gait::Paper)
}

/// A drive's schedule: stage 0 the run's gait at its design, then every other gait of
/// [`drive_gaits`] at its own preset rhythm; the gait changes of `timeline` (each row whose
/// gait differs from the row before) as events. ω₁ and the parameters relax to each gait's
/// over `tau_s`.
#[allow(clippy::too_many_arguments)]
pub(super) fn drive_schedule(
    timeline: &crate::world::command::CommandTimeline,
    tau_s: f64,
    duration: f64,
    gait: Gait,
    design: &cpg::Design,
    preset: &GaitPreset,
    cfg: &ConfigFile,
    dspec: &cpg::DesignSpec,
    desc: &RobotDesc,
    control_period: f64,
) -> Result<Schedule> {
    let mut stages = vec![Stage { gait, from_omega1: f64::NEG_INFINITY, blend: Blend::new(design, preset), anchors: None, tuned: None }];
    let mut omega1 = vec![design.omega1];
    for g in drive_gaits().filter(|g| *g != gait) {
        let mut sp = spec_like(g, dspec);
        sp.rhythm = Some(desc.preset(g).rhythm);
        let w = cpg::design(&sp)?.omega1;
        let blend = stage_blend(desc, g, w, cfg, dspec)?;
        check_rhythm(&format!("cmd_schedule ({g})"), w + blend.rhythm_offset, control_period)?;
        stages.push(Stage { gait: g, from_omega1: f64::INFINITY, blend, anchors: None, tuned: None });
        omega1.push(w);
    }
    let mut at = Vec::new();
    if let Some(d) = &timeline.drive {
        for (i, w) in d.gaits.windows(2).enumerate() {
            if w[1] != w[0] {
                let s = stages.iter().position(|s| s.gait == w[1]).ok_or_else(|| Error::field("cmd_schedule", format!("the {} is not a gait to drive", w[1])))?;
                at.push((timeline.rows[i + 1].0, s));
            }
        }
    }
    let w0 = design.omega1;
    Ok(Schedule { omega1_start: w0, omega1_end: w0, ramp_s: duration, tau_s, stages, drive: None, events: Some(crate::control::schedule::GaitEvents { at, omega1 }) })
}

/// Gait `g`'s design spec with `base`'s μ, kmax and method.
fn spec_like(g: Gait, base: &cpg::DesignSpec) -> cpg::DesignSpec {
    cpg::DesignSpec { mu: base.mu, kmax: base.kmax, method: base.method, ..cpg::DesignSpec::for_gait(g) }
}

/// The parameters of gait `g` at ω₁ = `omega1` as a stage of a schedule: its leg mapping (the
/// speed anchors' at ω₁ for a gait that has them, else the robot's preset; the config applied)
/// and its design (with `base`'s μ, kmax and method), at the design's own locked rhythm.
pub(super) fn stage_blend(desc: &RobotDesc, g: Gait, omega1: f64, cfg: &ConfigFile, base: &cpg::DesignSpec) -> Result<Blend> {
    let mut p = match preset_schedule(desc, g, cfg)? {
        Some(s) => s.at(omega1),
        None => {
            let mut p = desc.preset(g);
            p.apply(&cfg.gait);
            p.apply_feedback(&cfg.feedback);
            p
        }
    };
    p.validate()?;
    let mut sp = spec_like(g, base);
    sp.rhythm = None;
    sp.omega1 = omega1;
    let d = cpg::design(&sp)?;
    p.rhythm = d.locked_frequency;
    Ok(Blend::new(&d, &p))
}
