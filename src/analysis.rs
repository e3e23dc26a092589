//! Gait analysis from foot–floor contact forces and the base trajectory: touchdown and liftoff
//! events, duty factor and footfall phase per leg, stride frequency, speed, drift, heading,
//! posture, falls, cost of transport Σ|τ·q̇| / (m g v) and Froude number v² / (g h).
//!
//! Contact is decided with hysteresis on the normal force (on above [`Thresholds::on_n`], off
//! below [`Thresholds::off_n`]: [`ON_N`] and [`OFF_N`] on the built-in model, scaled with the
//! robot's weight elsewhere); an air phase shorter than [`MIN_AIR_S`] is a bounce, not a new step, and a contact
//! shorter than [`MIN_CONTACT_S`] is a scuff during swing (its touchdown event is reported once the
//! contact has lasted that long, stamped with its start). Metrics are
//! taken over a window that skips the start-up transient ([`Analyzer::window_start`]).
//! Pure: fed one sample per control tick, no MuJoCo access.

use serde::Serialize;
use std::f64::consts::TAU;

/// Normal force above which a foot of the built-in model is in contact, N.
pub const ON_N: f64 = crate::robot::desc::BUILTIN_CONTACT_ON_N;
/// Normal force below which a foot of the built-in model is off the ground, N.
pub const OFF_N: f64 = crate::robot::desc::BUILTIN_CONTACT_OFF_N;

/// The size- and weight-dependent thresholds of the analysis (from the robot description).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Contact on above this normal force, N.
    pub on_n: f64,
    /// Contact off below this normal force, N.
    pub off_n: f64,
    /// A fall: the trunk below this fraction of the nominal height.
    pub fall_height_fraction: f64,
}

impl Thresholds {
    /// The built-in model's.
    pub const BUILTIN: Thresholds = Thresholds { on_n: ON_N, off_n: OFF_N, fall_height_fraction: crate::robot::desc::FALL_HEIGHT_FRACTION };

    pub fn of(robot: &crate::robot::RobotDesc) -> Self {
        Thresholds { on_n: robot.contact_on_n, off_n: robot.contact_off_n, fall_height_fraction: robot.fall_height_fraction }
    }
}
/// Shortest air phase that counts as a step, s.
pub const MIN_AIR_S: f64 = 0.05;
/// Shortest ground contact that counts as a step (shorter ones are scuffs), s.
pub const MIN_CONTACT_S: f64 = 0.03;
/// Gravity, m/s².
pub const G: f64 = 9.81;

/// One sample of the robot's state.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sample {
    pub t: f64,
    /// Normal force per foot from the floor, N.
    pub foot_normal: [f64; 4],
    /// Base position in the world, m.
    pub base_pos: [f64; 3],
    /// Roll, pitch, yaw of the base, rad (yaw unwrapped by the analyzer).
    pub rpy: [f64; 3],
    /// Mechanical power Σ|τ_i q̇_i| of the leg joints, W.
    pub power: f64,
    /// A part of the robot other than the feet touches the ground.
    pub body_contact: bool,
}

#[derive(Clone, Copy, Debug, Default)]
struct Foot {
    contact: bool,
    /// Time of the last liftoff (for bounce rejection).
    last_liftoff: f64,
    /// Time the current contact began.
    since: f64,
    /// A contact began but has not lasted MIN_CONTACT_S yet.
    pending: bool,
}

/// A touchdown or liftoff event.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Event {
    pub leg: usize,
    pub t: f64,
    pub touchdown: bool,
}

/// Accumulates samples; [`Analyzer::summary`] computes the metrics.
#[derive(Clone, Debug)]
pub struct Analyzer {
    window_start: f64,
    feet: [Foot; 4],
    /// Touchdown times per leg (after bounce merging).
    touchdowns: [Vec<f64>; 4],
    contact_time: [f64; 4],
    window_time: f64,
    energy: f64,
    last_t: Option<f64>,
    first: Option<Sample>,
    at_window: Option<Sample>,
    last: Option<Sample>,
    yaw_unwrapped: f64,
    height_sum: f64,
    roll_sq: f64,
    pitch_sq: f64,
    max_tilt: f64,
    fell_at: Option<f64>,
    /// Hip height used for falls and the Froude number, m.
    nominal_height: f64,
    /// Robot mass, kg.
    mass: f64,
    thresholds: Thresholds,
}

/// Summary of the analysed part of a run (the posture and gait fields of the `run` summary).
#[derive(Clone, Debug, Default, Serialize)]
pub struct GaitMetrics {
    pub fell: bool,
    pub fell_at_s: Option<f64>,
    pub mean_forward_speed_mps: f64,
    pub distance_m: f64,
    pub lateral_drift_m: f64,
    pub yaw_change_deg: f64,
    pub duty_factor: [f64; 4],
    pub footfall_phase: [f64; 4],
    pub stride_frequency_hz: f64,
    pub strides: usize,
    pub cost_of_transport: Option<f64>,
    pub froude: f64,
    pub mean_body_height_m: f64,
    pub roll_rms_deg: f64,
    pub pitch_rms_deg: f64,
    pub analysis_window_s: [f64; 2],
}

impl Analyzer {
    /// `window_start`: sim time from which metrics are taken, s; `nominal_height`: hip height, m;
    /// `mass`: robot mass, kg; `thresholds`: contact and fall rules.
    pub fn new(window_start: f64, nominal_height: f64, mass: f64, thresholds: Thresholds) -> Self {
        // Preallocate event storage for long runs so that the step loop does not allocate
        // (about 10 strides per second per leg at most, 10 minutes).
        let cap = 8192;
        Analyzer {
            window_start,
            feet: [Foot::default(); 4],
            touchdowns: std::array::from_fn(|_| Vec::with_capacity(cap)),
            contact_time: [0.0; 4],
            window_time: 0.0,
            energy: 0.0,
            last_t: None,
            first: None,
            at_window: None,
            last: None,
            yaw_unwrapped: 0.0,
            height_sum: 0.0,
            roll_sq: 0.0,
            pitch_sq: 0.0,
            max_tilt: 0.0,
            fell_at: None,
            nominal_height,
            mass,
            thresholds,
        }
    }

    pub fn window_start(&self) -> f64 {
        self.window_start
    }

    /// Feed one sample; returns the events it caused (touchdown/liftoff per leg).
    pub fn push(&mut self, s: Sample) -> [Option<Event>; 4] {
        let mut events = [None; 4];
        let dt = self.last_t.map_or(0.0, |t| s.t - t);
        // Unwrap yaw.
        let mut s = s;
        if let Some(prev) = self.last {
            let mut dy = s.rpy[2] - prev.rpy[2];
            dy = crate::cpg::network::rem_tau(dy + std::f64::consts::PI) - std::f64::consts::PI;
            self.yaw_unwrapped += dy;
        } else {
            self.yaw_unwrapped = s.rpy[2];
        }
        s.rpy[2] = self.yaw_unwrapped;
        for (leg, foot) in self.feet.iter_mut().enumerate() {
            let f = s.foot_normal[leg];
            if !foot.contact && f > self.thresholds.on_n {
                foot.contact = true;
                foot.since = s.t;
                // A short air phase is a bounce: keep the previous touchdown.
                let bounce = !self.touchdowns[leg].is_empty() && s.t - foot.last_liftoff < MIN_AIR_S;
                foot.pending = !bounce;
            } else if foot.contact && f < self.thresholds.off_n {
                foot.contact = false;
                if foot.pending {
                    // Lifted again before MIN_CONTACT_S: a scuff during swing, not a step.
                    foot.pending = false;
                } else {
                    foot.last_liftoff = s.t;
                    events[leg] = Some(Event { leg, t: s.t, touchdown: false });
                }
            }
            if foot.pending && s.t - foot.since >= MIN_CONTACT_S {
                foot.pending = false;
                if self.touchdowns[leg].len() < self.touchdowns[leg].capacity() {
                    self.touchdowns[leg].push(foot.since);
                }
                events[leg] = Some(Event { leg, t: foot.since, touchdown: true });
            }
        }
        if s.t >= self.window_start && self.fell_at.is_none() {
            if self.at_window.is_none() {
                self.at_window = Some(s);
            }
            self.window_time += dt;
            for leg in 0..4 {
                if self.feet[leg].contact {
                    self.contact_time[leg] += dt;
                }
            }
            self.energy += s.power * dt;
            self.height_sum += s.base_pos[2] * dt;
            self.roll_sq += s.rpy[0] * s.rpy[0] * dt;
            self.pitch_sq += s.rpy[1] * s.rpy[1] * dt;
        }
        self.max_tilt = self.max_tilt.max(s.rpy[0].abs()).max(s.rpy[1].abs());
        if self.fell_at.is_none() && (s.body_contact || s.base_pos[2] < self.thresholds.fall_height_fraction * self.nominal_height || s.rpy[0].abs() > 1.0 || s.rpy[1].abs() > 1.0) {
            self.fell_at = Some(s.t);
        }
        if self.first.is_none() {
            self.first = Some(s);
        }
        self.last = Some(s);
        self.last_t = Some(s.t);
        events
    }

    /// Whether a fall was detected (trunk low, tilted over 1 rad, or touching the ground).
    pub fn fell(&self) -> bool {
        self.fell_at.is_some()
    }

    /// Whether leg `leg` is currently in contact.
    pub fn in_contact(&self, leg: usize) -> bool {
        self.feet[leg].contact
    }

    /// Current unwrapped yaw, rad.
    pub fn yaw(&self) -> f64 {
        self.yaw_unwrapped
    }

    pub fn touchdowns(&self, leg: usize) -> &[f64] {
        &self.touchdowns[leg]
    }

    /// The metrics over the window `[window_start, last sample]` (or up to the fall).
    pub fn summary(&self) -> GaitMetrics {
        let (Some(first), Some(last)) = (self.first, self.last) else {
            return GaitMetrics::default();
        };
        let start = self.at_window.unwrap_or(first);
        let end = last;
        let span = (end.t - start.t).max(1e-12);
        let yaw0 = first.rpy[2];
        // Forward/lateral in the initial heading frame.
        let (c, s) = (yaw0.cos(), yaw0.sin());
        let along = |a: [f64; 3], b: [f64; 3]| ((b[0] - a[0]) * c + (b[1] - a[1]) * s, -(b[0] - a[0]) * s + (b[1] - a[1]) * c);
        let (dist, lat) = along(first.base_pos, end.base_pos);
        let (wdist, _) = along(start.base_pos, end.base_pos);
        let speed = if self.window_time > 0.0 { wdist / span } else { 0.0 };

        let w0 = start.t;
        let w1 = end.t;
        let lf: Vec<f64> = self.touchdowns_between(0, w0, w1);
        let stride_frequency_hz = if lf.len() >= 2 { (lf.len() - 1) as f64 / (lf[lf.len() - 1] - lf[0]) } else { 0.0 };
        let footfall_phase = self.footfall_phase(w0, w1);
        let duty_factor = self.contact_time.map(|c| if self.window_time > 0.0 { c / self.window_time } else { 0.0 });
        let mean_height = if self.window_time > 0.0 { self.height_sum / self.window_time } else { end.base_pos[2] };
        let cost_of_transport = if wdist > 1e-3 && self.energy > 0.0 { Some(self.energy / (self.mass_g() * wdist)) } else { None };
        GaitMetrics {
            fell: self.fell_at.is_some(),
            fell_at_s: self.fell_at,
            mean_forward_speed_mps: speed,
            distance_m: dist,
            lateral_drift_m: lat,
            yaw_change_deg: (end.rpy[2] - yaw0).to_degrees(),
            duty_factor,
            footfall_phase,
            stride_frequency_hz,
            strides: lf.len().saturating_sub(1),
            cost_of_transport,
            froude: speed * speed / (G * self.nominal_height),
            mean_body_height_m: mean_height,
            roll_rms_deg: (self.roll_sq / self.window_time.max(1e-12)).sqrt().to_degrees(),
            pitch_rms_deg: (self.pitch_sq / self.window_time.max(1e-12)).sqrt().to_degrees(),
            analysis_window_s: [w0, w1],
        }
    }

    fn mass_g(&self) -> f64 {
        self.mass * G
    }

    /// Leg `leg`'s touchdowns in [w0, w1], s.
    fn touchdowns_between(&self, leg: usize, w0: f64, w1: f64) -> Vec<f64> {
        self.touchdowns[leg].iter().copied().filter(|&t| t >= w0 && t <= w1).collect()
    }

    /// Footfall phase of each leg over [w0, w1]: where in each LF stride the leg lands
    /// (fraction of the stride after LF's touchdown), averaged on the circle; LF = 0, NaN for a
    /// leg that never landed inside an LF stride.
    pub fn footfall_phase(&self, w0: f64, w1: f64) -> [f64; 4] {
        let lf = self.touchdowns_between(0, w0, w1);
        let mut footfall_phase = [0.0; 4];
        for (leg, phase) in footfall_phase.iter_mut().enumerate().skip(1) {
            let tds = self.touchdowns_between(leg, w0, w1);
            let (mut sx, mut sy) = (0.0, 0.0);
            for w in lf.windows(2) {
                if let Some(&t) = tds.iter().find(|&&t| t >= w[0] && t < w[1]) {
                    let f = (t - w[0]) / (w[1] - w[0]);
                    sx += (TAU * f).cos();
                    sy += (TAU * f).sin();
                }
            }
            *phase = if sx == 0.0 && sy == 0.0 { f64::NAN } else { sy.atan2(sx).rem_euclid(TAU) / TAU };
            if *phase > 1.0 - 1e-12 {
                *phase = 0.0;
            }
        }
        footfall_phase
    }

    /// The last sample fed, if any.
    pub fn last_sample(&self) -> Option<&Sample> {
        self.last.as_ref()
    }

    /// The sample at the start of the analysis window, if reached.
    pub fn window_sample(&self) -> Option<&Sample> {
        self.at_window.as_ref()
    }

    /// Distance (m) from base position `a` to `b` along the initial heading.
    pub fn forward_distance(&self, a: [f64; 3], b: [f64; 3]) -> f64 {
        let yaw0 = self.first.map_or(0.0, |f| f.rpy[2]);
        (b[0] - a[0]) * yaw0.cos() + (b[1] - a[1]) * yaw0.sin()
    }
}

/// Signed footfall error to a target, cycles, wrapped to [−0.5, 0.5) (0.987 against 0 is −0.013).
pub fn footfall_error(phase: [f64; 4], target: [f64; 4]) -> [f64; 4] {
    std::array::from_fn(|l| {
        let e = (phase[l] - target[l]).rem_euclid(1.0);
        if e >= 0.5 { e - 1.0 } else { e }
    })
}
