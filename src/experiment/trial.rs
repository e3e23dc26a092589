//! One trial: a prepared plan at one ω₁, run without recording, reduced to a row of numbers.
//! A trial that falls or diverges is a row (`fell`, `diverged`, `error`), not an error; the
//! steadiness rules ([`SweepRow::unsteady`]) say whether its feet kept the CPG's rhythm.

use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::Error;
use crate::plan::Prepared;
use crate::sim::{Ending, Sim};

/// A steady trial's stride frequency is within this fraction of the locked rhythm Ω / 2π.
pub const STRIDE_MATCH: f64 = 0.03;
/// A steady trial's |lateral drift| is at most this fraction of its forward distance.
pub const MAX_DRIFT_RATIO: f64 = 0.5;
/// A steady trial turns by at most this much, degrees.
pub const MAX_YAW_DEG: f64 = 90.0;

/// One trial's outcome: a row of the sweep table and CSV. Metrics are `None` when the trial
/// diverged (or failed otherwise) before producing them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    pub gait: crate::gait::Gait,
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
    /// The gait verdict of the run summary: the feet walked the gait designed
    /// ([`crate::sim::analysis::gait_verdict`]); false for a fall or failure.
    pub gait_ok: bool,
    /// Largest |footfall error| of the legs, cycles (`None` also when a leg never landed in an
    /// LF stride).
    pub footfall_error_max_cycles: Option<f64>,
    /// Smallest and largest touchdowns per CPG cycle of the four legs.
    pub touchdowns_per_cycle_min: Option<f64>,
    pub touchdowns_per_cycle_max: Option<f64>,
    /// Why the feet did not walk the gait, clauses joined by "; " (empty when `gait_ok`).
    pub gait_warnings: String,
    /// Positive work only: Σ max(τ·q̇, 0) / (m g distance).
    pub cost_of_transport_positive: Option<f64>,
    /// Mean hip height over the window, m (the Froude number's h).
    pub mean_hip_height_m: Option<f64>,
}

impl SweepRow {
    /// Why a trial that neither fell nor diverged is still not a steady gait: its feet did not
    /// follow the CPG's rhythm (measured stride frequency more than [`STRIDE_MATCH`] off the
    /// locked rhythm: skipped or extra steps), they did not walk the gait designed (the run's
    /// gait verdict: footfalls off the table, a leg skipping or adding steps), it went sideways
    /// more than [`MAX_DRIFT_RATIO`] of the way forward, or it turned more than [`MAX_YAW_DEG`].
    /// `None` when steady (or failed).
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
        if !self.gait_ok {
            return Some("not the gait");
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

/// Run one trial of `p` at ω₁ = `omega1` (rad/s). `None` when `stop` ended it before it finished.
/// Physics divergence and other failures become rows with `diverged`/`error` set.
pub fn run_trial(p: &Prepared, omega1: f64, stop: &AtomicBool) -> Option<SweepRow> {
    let gait = p.plan.gait;
    let failed = |locked_hz: f64, t: f64, diverged: bool, msg: String| SweepRow {
        gait,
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
        gait_ok: false,
        footfall_error_max_cycles: None,
        touchdowns_per_cycle_min: None,
        touchdowns_per_cycle_max: None,
        gait_warnings: String::new(),
        cost_of_transport_positive: None,
        mean_hip_height_m: None,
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
                gait_ok: s.gait_ok,
                footfall_error_max_cycles: finite(s.footfall_error_cycles.iter().fold(0.0f64, |a, e| if e.is_nan() || a.is_nan() { f64::NAN } else { a.max(e.abs()) })),
                touchdowns_per_cycle_min: finite(m.touchdowns_per_cycle.iter().copied().fold(f64::INFINITY, f64::min)),
                touchdowns_per_cycle_max: finite(m.touchdowns_per_cycle.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
                gait_warnings: s.gait_warnings.join("; "),
                cost_of_transport_positive: m.cost_of_transport_positive.filter(|v| v.is_finite()),
                mean_hip_height_m: finite(m.mean_hip_height_m),
            })
        }
        Err(Error::Physics { t, reason }) => Some(failed(locked_hz, t, true, format!("physics diverged at t = {t:.3} s: {reason}"))),
        Err(e) => Some(failed(locked_hz, sim.time(), false, e.to_string())),
    }
}
