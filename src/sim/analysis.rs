//! Gait analysis from foot–floor contact forces and the base trajectory: touchdown and liftoff
//! events, duty factor, footfall phase and touchdowns per CPG cycle per leg, stride frequency,
//! speed, drift, heading, posture, falls, cost of transport Σ|τ·q̇| / (m g v) and Froude number
//! v² / (g h).
//!
//! **Contacts** (docs/gaits.md, "Gait analysis"; in this order):
//! 1. *raw contact*: hysteresis on the normal force, on above [`Thresholds::on_n`] and off below
//!    [`Thresholds::off_n`] ([`ON_N`] and [`OFF_N`] on the built-in model, scaled with the
//!    robot's weight elsewhere), from the on crossing or, when the force took longer than
//!    [`SLOW_RISE_S`] to get there from the off threshold, from the off crossing;
//! 2. *bounces*: raw contacts separated by an air phase shorter than [`MIN_AIR_S`] are one
//!    contact, from the first piece's start to the last piece's end (at 500 Hz a landing is often
//!    a string of short pieces with one- or two-tick gaps at zero force);
//! 3. *scuffs*: a contact (after merging) shorter than [`MIN_CONTACT_S`] is not a step.
//!
//! The three durations are the built-in model's, × s^½ on a robot s times its size
//! ([`Thresholds`]). A step's touchdown is its first touch; its liftoff is the end of its last piece. Events are
//! reported when they are certain: a touchdown once the contact has lasted [`MIN_CONTACT_S`]
//! (stamped with its start), a liftoff once the air phase has lasted [`MIN_AIR_S`] (stamped with
//! its start). The duty factor is the time from touchdown to liftoff over the window's time.
//!
//! Metrics are taken over a window that skips the start-up transient
//! ([`Analyzer::window_start`]) and ends at the last sample or at a fall. Pure: fed one sample
//! per control tick, no MuJoCo access.

use serde::Serialize;
use std::f64::consts::TAU;

use crate::angle::wrap_pi_shifted;
use crate::robot::reference::{self, MIN_AIR_S, MIN_CONTACT_S, SLOW_RISE_S};

/// The size- and weight-dependent thresholds of the analysis (from the robot description).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Contact on above this normal force, N.
    pub on_n: f64,
    /// Contact off below this normal force, N.
    pub off_n: f64,
    /// A fall: the trunk below this fraction of the nominal height.
    pub fall_height_fraction: f64,
    /// Air phases shorter than this are bounces, s ([`MIN_AIR_S`] on the built-in model).
    pub min_air_s: f64,
    /// Contacts shorter than this are scuffs, s ([`MIN_CONTACT_S`] on the built-in model).
    pub min_contact_s: f64,
    /// A slower rise is dated from the off threshold, s ([`SLOW_RISE_S`] on the built-in model).
    pub slow_rise_s: f64,
}

impl Thresholds {
    /// The built-in model's.
    pub const BUILTIN: Thresholds = Thresholds {
        on_n: reference::CONTACT_ON_N,
        off_n: reference::CONTACT_OFF_N,
        fall_height_fraction: reference::FALL_HEIGHT_FRACTION,
        min_air_s: MIN_AIR_S,
        min_contact_s: MIN_CONTACT_S,
        slow_rise_s: SLOW_RISE_S,
    };

    pub fn of(robot: &crate::robot::RobotDesc) -> Self {
        Thresholds {
            on_n: robot.contact_on_n,
            off_n: robot.contact_off_n,
            fall_height_fraction: robot.fall_height_fraction,
            min_air_s: robot.min_air_s,
            min_contact_s: robot.min_contact_s,
            slow_rise_s: robot.slow_rise_s,
        }
    }
}
/// Slack on the durations above for the sum of float timesteps, s.
const TIME_EPS: f64 = 1e-9;
/// Gravity, m/s².
pub const G: f64 = 9.81;

/// Where the analysis window starts, s: after a third of the run and at most 3 s (the soft start
/// and the first strides), or half of it under speed control (the integrator's settling).
pub fn settle_s(duration: f64, speed_control: bool) -> f64 {
    if speed_control { duration / 2.0 } else { (duration / 3.0).min(3.0) }
}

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
    /// Positive mechanical power Σ max(τ_i q̇_i, 0) of the leg joints, W.
    pub power_positive: f64,
    /// Σ τ_i² of the leg joints, N²·m² (the copper losses' R / k² × this, W).
    pub tau_sq: f64,
    /// A part of the robot other than the feet touches the ground.
    pub body_contact: bool,
    /// Each leg's oscillator phase, rad (wrapped or not; the analyzer unwraps it into cycles).
    pub cpg_phase: [f64; 4],
    /// Mean height of the hip (thigh) joints above the ground, m.
    pub hip_height: f64,
    /// Height of the ground under the base, m (0 on flat ground; the fall rule's base height is
    /// measured above it).
    pub ground_z: f64,
}

/// Contact state of one foot.
#[derive(Clone, Copy, Debug, Default)]
struct Foot {
    /// Raw contact (hysteresis on the normal force).
    raw: bool,
    /// A contact (a string of raw pieces with air gaps under MIN_AIR_S) is open.
    open: bool,
    /// Its first touch, s.
    start: f64,
    /// The CPG cycles of the leg at `start`.
    start_cycles: f64,
    /// It has lasted MIN_CONTACT_S: a step, reported.
    confirmed: bool,
    /// End of its latest raw piece (start of the current air gap), s.
    gap_since: f64,
    /// Out of raw contact, since when the force has been at or above the off threshold, and the
    /// leg's CPG cycles then (a landing that loads slowly: see [`SLOW_RISE_S`]).
    rising: Option<(f64, f64)>,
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
    /// Touchdown times per leg.
    touchdowns: [Vec<f64>; 4],
    /// The leg's CPG cycles (unwrapped phase / 2π) at each touchdown.
    touchdown_cycles: [Vec<f64>; 4],
    /// Liftoff times per leg (of confirmed steps, in order; one per touchdown but the open one).
    liftoffs: [Vec<f64>; 4],
    /// Unwrapped CPG phase per leg, cycles.
    cycles: [f64; 4],
    window_time: f64,
    energy: f64,
    energy_positive: f64,
    /// ∫ Σ τ² dt over the window, N²·m²·s.
    tau_sq_integral: f64,
    /// R / k² of the motors (0: no motor constants), Ω/(N·m/A)².
    copper: f64,
    last_t: Option<f64>,
    first: Option<Sample>,
    at_window: Option<Sample>,
    last: Option<Sample>,
    yaw_unwrapped: f64,
    height_sum: f64,
    hip_height_sum: f64,
    roll_sq: f64,
    pitch_sq: f64,
    max_tilt: f64,
    fell_at: Option<f64>,
    /// Hip height used for falls, m.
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
    /// Distance over the window along the initial heading / the window's duration, m/s.
    pub mean_forward_speed_mps: f64,
    /// Over the window, along the initial heading, m.
    pub distance_m: f64,
    /// Over the window, across the initial heading (left positive), m.
    pub lateral_drift_m: f64,
    /// Over the window, deg.
    pub yaw_change_deg: f64,
    /// Per leg, time from touchdown to liftoff over the window's time.
    pub duty_factor: [f64; 4],
    pub footfall_phase: [f64; 4],
    /// LF's touchdowns per second over the window (first to last touchdown), Hz.
    pub stride_frequency_hz: f64,
    pub strides: usize,
    /// Per leg, touchdowns per CPG cycle over the window (first to last touchdown, cycles of the
    /// leg's own oscillator): 1.0 when the leg steps once per cycle; 0 with fewer than two.
    pub touchdowns_per_cycle: [f64; 4],
    /// Per leg, the leg's CPG phase at its touchdowns (circular mean, cycles in [−0.5, 0.5)):
    /// 0 when the feet land when the foot path says (φ ≡ 0), negative when early. NaN without one.
    pub touchdown_phase_cycles: [f64; 4],
    /// The oscillators' mean frequency over the window (LF's, first to last touchdown), Hz.
    pub cpg_frequency_hz: f64,
    pub cost_of_transport: Option<f64>,
    /// Σ max(τ·q̇, 0) over the window / (m g distance): positive work only.
    pub cost_of_transport_positive: Option<f64>,
    /// Σ max(−τ·q̇, 0) / (m g distance): the negative work (absorbed by the joints), the
    /// absolute cost's other part (`cost_of_transport` − `cost_of_transport_positive`).
    pub cost_of_transport_negative: Option<f64>,
    /// With motor constants (`[motor]`): the copper losses Σ τ² R / k² / (m g distance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_copper: Option<f64>,
    /// With motor constants: the electrical cost, positive work plus copper losses (no
    /// regeneration).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_of_transport_electrical: Option<f64>,
    /// v² / (g h) with h the mean measured hip height over the window.
    pub froude: f64,
    pub mean_body_height_m: f64,
    /// Mean height of the hip joints above the ground over the window, m.
    pub mean_hip_height_m: f64,
    pub roll_rms_deg: f64,
    pub pitch_rms_deg: f64,
    pub analysis_window_s: [f64; 2],
}

impl Analyzer {
    /// `window_start`: sim time from which metrics are taken, s; `nominal_height`: hip height, m
    /// (the fall rule); `mass`: robot mass, kg; `thresholds`: contact and fall rules.
    pub fn new(window_start: f64, nominal_height: f64, mass: f64, thresholds: Thresholds) -> Self {
        // Preallocate event storage for long runs so that the step loop does not allocate
        // (about 10 strides per second per leg at most, 10 minutes).
        let cap = 8192;
        let vecs = || std::array::from_fn(|_| Vec::with_capacity(cap));
        Analyzer {
            window_start,
            feet: [Foot::default(); 4],
            touchdowns: vecs(),
            touchdown_cycles: vecs(),
            liftoffs: vecs(),
            cycles: [0.0; 4],
            window_time: 0.0,
            energy: 0.0,
            energy_positive: 0.0,
            tau_sq_integral: 0.0,
            copper: 0.0,
            last_t: None,
            first: None,
            at_window: None,
            last: None,
            yaw_unwrapped: 0.0,
            height_sum: 0.0,
            hip_height_sum: 0.0,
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

    /// Feed one sample; returns the events it made certain (touchdown/liftoff per leg).
    pub fn push(&mut self, s: Sample) -> [Option<Event>; 4] {
        let mut events = [None; 4];
        let dt = self.last_t.map_or(0.0, |t| s.t - t);
        let mut s = s;
        // Unwrap yaw and the CPG phases.
        if let Some(prev) = self.last {
            self.yaw_unwrapped += wrap_pi_shifted(s.rpy[2] - prev.rpy[2]);
            for l in 0..4 {
                self.cycles[l] += wrap_pi_shifted(s.cpg_phase[l] - prev.cpg_phase[l]) / TAU;
            }
        } else {
            self.yaw_unwrapped = s.rpy[2];
            self.cycles = s.cpg_phase.map(|p| p / TAU);
        }
        let raw_phase = s.cpg_phase;
        s.rpy[2] = self.yaw_unwrapped;
        for leg in 0..4 {
            let foot = &mut self.feet[leg];
            // An air phase that has lasted `min_air_s` ends the contact before it: a liftoff (not
            // while the foot is loading again: that landing, if it passes the on threshold, is
            // dated from its first load and so followed a shorter air phase).
            if foot.open && !foot.raw && foot.rising.is_none() && s.t - foot.gap_since >= self.thresholds.min_air_s - TIME_EPS {
                foot.open = false;
                if foot.confirmed && self.liftoffs[leg].len() < self.liftoffs[leg].capacity() {
                    self.liftoffs[leg].push(foot.gap_since);
                    events[leg] = Some(Event { leg, t: foot.gap_since, touchdown: false });
                }
            }
            let f = s.foot_normal[leg];
            let raw = if foot.raw { f >= self.thresholds.off_n } else { f > self.thresholds.on_n };
            if !foot.raw {
                foot.rising = if f >= self.thresholds.off_n { foot.rising.or(Some((s.t, self.cycles[leg]))) } else { None };
            }
            if raw && !foot.raw && !foot.open {
                // A first touch after a real air phase: a new contact (a step if it lasts), from
                // where its force passed the off threshold if it rose slowly.
                let (start, start_cycles) = match foot.rising {
                    Some((t0, c0)) if s.t - t0 > self.thresholds.slow_rise_s + TIME_EPS => (t0, c0),
                    _ => (s.t, self.cycles[leg]),
                };
                *foot = Foot { raw, open: true, start, start_cycles, confirmed: false, gap_since: s.t, rising: None };
            } else if !raw && foot.raw {
                foot.gap_since = s.t;
            }
            foot.raw = raw;
            if raw {
                foot.rising = None;
            }
            if foot.open && !foot.confirmed {
                let end = if raw { s.t } else { foot.gap_since };
                if end - foot.start >= self.thresholds.min_contact_s - TIME_EPS {
                    foot.confirmed = true;
                    if self.touchdowns[leg].len() < self.touchdowns[leg].capacity() {
                        self.touchdowns[leg].push(foot.start);
                        self.touchdown_cycles[leg].push(foot.start_cycles);
                    }
                    events[leg] = Some(Event { leg, t: foot.start, touchdown: true });
                }
            }
        }
        if s.t >= self.window_start && self.fell_at.is_none() {
            if self.at_window.is_none() {
                self.at_window = Some(s);
            }
            self.window_time += dt;
            self.energy += s.power * dt;
            self.energy_positive += s.power_positive * dt;
            self.tau_sq_integral += s.tau_sq * dt;
            self.height_sum += (s.base_pos[2] - s.ground_z) * dt;
            self.hip_height_sum += s.hip_height * dt;
            self.roll_sq += s.rpy[0] * s.rpy[0] * dt;
            self.pitch_sq += s.rpy[1] * s.rpy[1] * dt;
        }
        self.max_tilt = self.max_tilt.max(s.rpy[0].abs()).max(s.rpy[1].abs());
        if self.fell_at.is_none() && (s.body_contact || s.base_pos[2] - s.ground_z < self.thresholds.fall_height_fraction * self.nominal_height || s.rpy[0].abs() > 1.0 || s.rpy[1].abs() > 1.0) {
            self.fell_at = Some(s.t);
        }
        // The stored sample keeps the phases as fed (the next tick unwraps against them).
        s.cpg_phase = raw_phase;
        if self.first.is_none() {
            self.first = Some(s);
        }
        self.last = Some(s);
        self.last_t = Some(s.t);
        events
    }

    /// Whether a fall was detected (trunk low, tilted over 1 rad, or touching the ground).
    /// Count the copper losses with `r_over_k2` = R / k² of the joints' motors (Ω per (N·m/A)²).
    pub fn set_copper(&mut self, r_over_k2: f64) {
        self.copper = r_over_k2;
    }

    pub fn fell(&self) -> bool {
        self.fell_at.is_some()
    }

    /// Whether leg `leg` is in a step now (touched down, not lifted off; bounces merged, not
    /// counting a contact until it has lasted [`MIN_CONTACT_S`]).
    pub fn in_stance(&self, leg: usize) -> bool {
        self.feet[leg].open && self.feet[leg].confirmed
    }

    /// Current unwrapped yaw, rad.
    pub fn yaw(&self) -> f64 {
        self.yaw_unwrapped
    }

    /// Leg `leg`'s touchdown times, s.
    pub fn touchdowns(&self, leg: usize) -> &[f64] {
        &self.touchdowns[leg]
    }

    /// Leg `leg`'s liftoff times, s.
    pub fn liftoffs(&self, leg: usize) -> &[f64] {
        &self.liftoffs[leg]
    }

    /// The end of the window: the fall, or the last sample.
    fn window_end(&self) -> f64 {
        let last = self.last.map_or(0.0, |s| s.t);
        self.fell_at.map_or(last, |f| f.min(last))
    }

    /// The metrics over the window `[window_start, last sample]` (or up to the fall).
    pub fn summary(&self) -> GaitMetrics {
        let (Some(first), Some(last)) = (self.first, self.last) else {
            return GaitMetrics::default();
        };
        let start = self.at_window.unwrap_or(first);
        let end = last;
        let span = (end.t - start.t).max(1e-12);
        let (dist, lat) = self.along(start.base_pos, end.base_pos);
        let speed = if self.window_time > 0.0 { dist / span } else { 0.0 };

        let (w0, w1) = (start.t, self.window_end());
        let lf = self.touchdown_range(0, w0, w1);
        let (stride_frequency_hz, cpg_frequency_hz) = self.stride_frequency(w0, w1);
        let touchdowns_per_cycle = self.touchdowns_per_cycle(w0, w1);
        let footfall_phase = self.footfall_phase(w0, w1);
        let duty_factor = self.duty_factor(w0, w1);
        let mean = |sum: f64, now: f64| if self.window_time > 0.0 { sum / self.window_time } else { now };
        let mean_hip_height_m = mean(self.hip_height_sum, end.hip_height);
        let cost_of_transport = if dist > 1e-3 && self.energy > 0.0 { Some(self.energy / (self.mass * G * dist)) } else { None };
        let cost_of_transport_positive = if dist > 1e-3 && self.energy_positive > 0.0 { Some(self.energy_positive / (self.mass * G * dist)) } else { None };
        let cost_of_transport_negative = cost_of_transport.map(|_| (self.energy - self.energy_positive).max(0.0) / (self.mass * G * dist));
        let cost_of_transport_copper = (self.copper > 0.0 && dist > 1e-3).then(|| self.copper * self.tau_sq_integral / (self.mass * G * dist));
        let cost_of_transport_electrical = cost_of_transport_copper.map(|c| c + self.energy_positive / (self.mass * G * dist));
        GaitMetrics {
            fell: self.fell_at.is_some(),
            fell_at_s: self.fell_at,
            mean_forward_speed_mps: speed,
            distance_m: dist,
            lateral_drift_m: lat,
            yaw_change_deg: (end.rpy[2] - start.rpy[2]).to_degrees(),
            duty_factor,
            footfall_phase,
            stride_frequency_hz,
            strides: lf.len().saturating_sub(1),
            touchdowns_per_cycle,
            touchdown_phase_cycles: self.touchdown_phase(w0, w1),
            cpg_frequency_hz,
            cost_of_transport,
            cost_of_transport_positive,
            cost_of_transport_negative,
            cost_of_transport_copper,
            cost_of_transport_electrical,
            froude: if mean_hip_height_m > 0.0 { speed * speed / (G * mean_hip_height_m) } else { f64::NAN },
            mean_body_height_m: mean(self.height_sum, end.base_pos[2] - end.ground_z),
            mean_hip_height_m,
            roll_rms_deg: (self.roll_sq / self.window_time.max(1e-12)).sqrt().to_degrees(),
            pitch_rms_deg: (self.pitch_sq / self.window_time.max(1e-12)).sqrt().to_degrees(),
            analysis_window_s: [w0, w1],
        }
    }

    /// LF's touchdowns per second over [w0, w1] (first to last touchdown in it), and LF's
    /// oscillator cycles per second over the same span, Hz; zeros with fewer than two.
    pub fn stride_frequency(&self, w0: f64, w1: f64) -> (f64, f64) {
        let r = self.touchdown_range(0, w0, w1);
        if r.len() < 2 {
            return (0.0, 0.0);
        }
        let (t, c) = (&self.touchdowns[0], &self.touchdown_cycles[0]);
        let span = t[r.end - 1] - t[r.start];
        ((r.len() - 1) as f64 / span, (c[r.end - 1] - c[r.start]) / span)
    }

    /// Indices of leg `leg`'s touchdowns in [w0, w1].
    fn touchdown_range(&self, leg: usize, w0: f64, w1: f64) -> std::ops::Range<usize> {
        let td = &self.touchdowns[leg];
        td.partition_point(|&t| t < w0)..td.partition_point(|&t| t <= w1)
    }

    /// Per leg, touchdowns per CPG cycle over [w0, w1]: from the first touchdown in it to the
    /// last, (n − 1) / (the leg's oscillator cycles between them); 0 with fewer than two.
    pub fn touchdowns_per_cycle(&self, w0: f64, w1: f64) -> [f64; 4] {
        std::array::from_fn(|leg| {
            let r = self.touchdown_range(leg, w0, w1);
            if r.len() < 2 {
                return 0.0;
            }
            let c = &self.touchdown_cycles[leg];
            let cycles = c[r.end - 1] - c[r.start];
            if cycles > 0.0 { (r.len() - 1) as f64 / cycles } else { 0.0 }
        })
    }

    /// Per leg, the circular mean of its CPG phase at its touchdowns in [w0, w1], cycles in
    /// [−0.5, 0.5); NaN without a touchdown.
    pub fn touchdown_phase(&self, w0: f64, w1: f64) -> [f64; 4] {
        std::array::from_fn(|leg| {
            let r = self.touchdown_range(leg, w0, w1);
            let (sx, sy) = self.touchdown_cycles[leg][r].iter().fold((0.0, 0.0), |(x, y), c| (x + (TAU * c).cos(), y + (TAU * c).sin()));
            if sx == 0.0 && sy == 0.0 { f64::NAN } else { sy.atan2(sx) / TAU }
        })
    }

    /// Per leg, the time from touchdown to liftoff inside [w0, w1] over w1 − w0.
    pub fn duty_factor(&self, w0: f64, w1: f64) -> [f64; 4] {
        if w1 <= w0 {
            return [0.0; 4];
        }
        let last = self.last.map_or(w1, |s| s.t);
        std::array::from_fn(|leg| {
            let (td, lo) = (&self.touchdowns[leg], &self.liftoffs[leg]);
            let mut time = 0.0;
            for (i, &a) in td.iter().enumerate() {
                // The step still open at the end lasts until its latest raw contact.
                let b = match lo.get(i) {
                    Some(&b) => b,
                    None => {
                        let f = &self.feet[leg];
                        if f.raw { last } else { f.gap_since }
                    }
                };
                time += (b.min(w1) - a.max(w0)).max(0.0);
            }
            time / (w1 - w0)
        })
    }

    /// Footfall phase of each leg over [w0, w1]: where in each LF stride the leg lands
    /// (fraction of the stride after LF's touchdown), averaged on the circle; LF = 0, NaN for a
    /// leg that never landed inside an LF stride.
    pub fn footfall_phase(&self, w0: f64, w1: f64) -> [f64; 4] {
        let lf = &self.touchdowns[0][self.touchdown_range(0, w0, w1)];
        let mut footfall_phase = [0.0; 4];
        for (leg, phase) in footfall_phase.iter_mut().enumerate().skip(1) {
            let tds = &self.touchdowns[leg][self.touchdown_range(leg, w0, w1)];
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

    /// Displacement from base position `a` to `b` along and across the initial heading, m.
    fn along(&self, a: [f64; 3], b: [f64; 3]) -> (f64, f64) {
        let yaw0 = self.first.map_or(0.0, |f| f.rpy[2]);
        let (c, s) = (yaw0.cos(), yaw0.sin());
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        (dx * c + dy * s, -dx * s + dy * c)
    }

    /// Distance (m) from base position `a` to `b` along the initial heading.
    pub fn forward_distance(&self, a: [f64; 3], b: [f64; 3]) -> f64 {
        self.along(a, b).0
    }
}


/// Signed footfall error to a target, cycles, wrapped to [−0.5, 0.5) (0.987 against 0 is −0.013).
pub fn footfall_error(phase: [f64; 4], target: [f64; 4]) -> [f64; 4] {
    std::array::from_fn(|l| {
        let e = (phase[l] - target[l]).rem_euclid(1.0);
        if e >= 0.5 { e - 1.0 } else { e }
    })
}

/// Largest footfall error (cycles) of a gait that is the one commanded.
pub const FOOTFALL_TOL: f64 = 0.05;
/// Largest relative difference of a leg's touchdowns per CPG cycle from 1, and of the stride
/// frequency from the oscillators' frequency, of a gait that is the one commanded.
pub const CYCLE_TOL: f64 = 0.03;

/// What the feet did, for the gait verdict: a part of the run with one gait in force.
#[derive(Clone, Copy, Debug)]
pub struct GaitEvidence {
    /// Signed footfall error per leg to the gait table, cycles (NaN: the leg never landed
    /// inside an LF stride).
    pub footfall_error: [f64; 4],
    pub touchdowns_per_cycle: [f64; 4],
    pub stride_frequency_hz: f64,
    pub cpg_frequency_hz: f64,
}

/// The gait verdict: the reasons (one short clause each) why the feet did not walk the gait
/// commanded; empty when they did. Footfalls within [`FOOTFALL_TOL`] of the table, every leg
/// stepping once per CPG cycle within [`CYCLE_TOL`], the stride at the oscillators' frequency
/// within [`CYCLE_TOL`]. A fall is reported by the caller.
pub fn gait_verdict(e: &GaitEvidence) -> Vec<String> {
    let legs = crate::robot::bind::LEGS;
    /// What a clause says of its legs (its verb).
    #[derive(Clone, Copy, PartialEq)]
    enum Kind {
        /// "… never landed inside an LF stride".
        NeverLanded,
        /// "… land(s) 0.07 cycle early".
        Lands,
        /// "… step(s) 1.55 times per CPG cycle".
        Steps,
    }
    // (kind, what, legs): legs with the same clause are named together ("LF, RF step 0.74 times …").
    let mut clauses: Vec<(Kind, String, Vec<&str>)> = Vec::new();
    fn add(clauses: &mut Vec<(Kind, String, Vec<&'static str>)>, kind: Kind, what: String, leg: &'static str) {
        match clauses.iter_mut().find(|(k, w, _)| *k == kind && *w == what) {
            Some((_, _, ls)) => ls.push(leg),
            None => clauses.push((kind, what, vec![leg])),
        }
    }
    for l in 1..4 {
        let err = e.footfall_error[l];
        if err.is_nan() {
            add(&mut clauses, Kind::NeverLanded, "never landed inside an LF stride".into(), legs[l]);
        } else if err.abs() > FOOTFALL_TOL {
            add(&mut clauses, Kind::Lands, format!("{:.3} cycle {} (tolerance {FOOTFALL_TOL})", err.abs(), if err < 0.0 { "early" } else { "late" }), legs[l]);
        }
    }
    for (l, &n) in e.touchdowns_per_cycle.iter().enumerate() {
        if n == 0.0 {
            add(&mut clauses, Kind::Steps, "fewer than two times in the window".into(), legs[l]);
        } else if (n - 1.0).abs() > CYCLE_TOL {
            add(&mut clauses, Kind::Steps, format!("{n:.2} times per CPG cycle"), legs[l]);
        }
    }
    let mut out: Vec<String> = clauses
        .into_iter()
        .map(|(kind, what, ls)| {
            let one = ls.len() == 1;
            let verb = match kind {
                Kind::NeverLanded => "",
                Kind::Lands => if one { "lands " } else { "land " },
                Kind::Steps => if one { "steps " } else { "step " },
            };
            format!("{} {verb}{what}", ls.join(", "))
        })
        .collect();
    if e.cpg_frequency_hz > 0.0 && (e.stride_frequency_hz / e.cpg_frequency_hz - 1.0).abs() > CYCLE_TOL {
        out.push(format!("stride {:.2} Hz against the CPG's {:.2} Hz", e.stride_frequency_hz, e.cpg_frequency_hz));
    }
    out
}

/// Which cost of transport a search minimizes (and a map compares).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cost {
    /// Σ|τ·q̇| / (m g d): the summary's `cost_of_transport`.
    #[default]
    Mechanical,
    /// Σ max(τ·q̇, 0) / (m g d): `cost_of_transport_positive`.
    Positive,
    /// Positive work plus the copper losses Σ τ² R / k² (`[motor]` constants), / (m g d):
    /// `cost_of_transport_electrical`.
    Electrical,
}

impl Cost {
    pub const ALL: [Cost; 3] = [Cost::Mechanical, Cost::Positive, Cost::Electrical];

    pub fn name(self) -> &'static str {
        match self {
            Cost::Mechanical => "mechanical",
            Cost::Positive => "positive",
            Cost::Electrical => "electrical",
        }
    }

    /// The summary's (and a map row's) field that holds this cost.
    pub fn field(self) -> &'static str {
        match self {
            Cost::Mechanical => "cost_of_transport",
            Cost::Positive => "cost_of_transport_positive",
            Cost::Electrical => "cost_of_transport_electrical",
        }
    }

    /// This cost in a run's metrics (`None`: no progress, or no motor constants).
    pub fn of(self, m: &GaitMetrics) -> Option<f64> {
        self.pick(m.cost_of_transport, m.cost_of_transport_positive, m.cost_of_transport_electrical)
    }

    /// Of the three figures (mechanical, positive, electrical) of anything that has them (a
    /// run's metrics, a map row, a search's figures), this cost's.
    pub fn pick(self, mechanical: Option<f64>, positive: Option<f64>, electrical: Option<f64>) -> Option<f64> {
        match self {
            Cost::Mechanical => mechanical,
            Cost::Positive => positive,
            Cost::Electrical => electrical,
        }
    }
}

impl std::str::FromStr for Cost {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Cost::ALL.into_iter().find(|c| c.name() == s).ok_or_else(|| format!("expected mechanical, positive or electrical, got `{s}`"))
    }
}

impl std::fmt::Display for Cost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

