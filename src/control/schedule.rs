//! Changing the rhythm and the gait during a run (the paper's section 7; docs/gaits.md, "Gait transitions and speed").
//!
//! - **ω₁ schedules**: a linear ramp of ω₁ over the run, with gait changes at chosen ω₁ values.
//! - **Gait transitions**: the paper proposes gain dynamics k̇ = f(k; ω₁) with a bifurcation. We
//!   use the simplest such f with the right qualitative shape: the *target* parameter set is a
//!   step function of ω₁ (the designed set of the gait whose ω₁ interval contains the current ω₁:
//!   that switch is the bifurcation), and every parameter relaxes to it at first order,
//!   `ṗ = (p*(ω₁) − p) / τ`. All CPG parameters (gains k, the frequency offsets ω_j − ω₁, the
//!   normalising amplitudes) and all leg-mapping and PD parameters move continuously, so the
//!   oscillators carry their phases across the change and the legs never jump. τ (default 0.5 s,
//!   one to two strides) trades the speed of the change against its smoothness. Both ends are
//!   exact designs, so the network ends locked exactly on the new gait's phase differences.
//! - **Speed tracking**: ω₁ adjusted in closed loop to hold a commanded forward speed: an
//!   integral controller on the low-pass-filtered speed error, ω̇₁ = K_i (v* − v̄), which works
//!   because speed rises monotonically with ω₁ over the useful range; ω₁ is clamped to a band.
//!
//! Pure: no MuJoCo access. [`crate::sim::Sim`] applies the blended parameters once per tick.

use serde::Serialize;

use crate::gait::{Gait, GaitPreset};
use crate::sim::analysis::Event;
use crate::cpg::{Design, Graph, Params};

/// Every parameter that moves during a transition.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Blend {
    /// Coupling gains, 1/s.
    pub k: [f64; 3],
    /// Coupling phases, rad.
    pub k_phase: [f64; 3],
    /// ω_j − ω₁, rad/s.
    pub omega_offset: [f64; 4],
    /// Ω − ω₁, rad/s.
    pub rhythm_offset: f64,
    /// Locked amplitudes r_j (normalise the soft start).
    pub amplitudes: [f64; 4],
    /// Target phase differences of the gait in force, rad (switches, does not blend).
    pub target: [f64; 3],
    /// Leg mapping and PD (all fields blend).
    pub preset: GaitPreset,
}

/// In a transition the load feedback's gain relaxes with this many times the time constant of
/// the other parameters (1 s against 0.2 s for the auto gait). The oscillators take the new
/// pattern within a stride or two, the body's motion takes longer to change; feedback brought in
/// at the network's pace feeds the old gait's loads into the new pattern: with one time constant
/// for all, the trot → transverse gallop change (load gain 0.2 → 1.5) reached its pattern within
/// 0.6 s and then drifted 0.18 rad off it for a second (6 strides to lock on seven of seeds 1–8;
/// 5 on all eight with this factor, 3 to 5 working alike).
pub const FEEDBACK_TAU_FACTOR: f64 = 5.0;

impl Blend {
    pub fn new(design: &Design, preset: &GaitPreset) -> Self {
        Blend {
            k: design.k,
            k_phase: design.k_phase,
            omega_offset: design.omega.map(|w| w - design.omega1),
            rhythm_offset: design.locked_frequency - design.omega1,
            amplitudes: design.amplitudes,
            target: design.target,
            preset: *preset,
        }
    }

    /// One first-order relaxation step towards `to` with fraction `a` = dt/τ in (0, 1]; the load
    /// feedback's gain relaxes [`FEEDBACK_TAU_FACTOR`] times slower (see there).
    pub fn relax(&mut self, to: &Blend, a: f64) {
        let a_feedback = (a / FEEDBACK_TAU_FACTOR).clamp(0.0, 1.0);
        let a = a.clamp(0.0, 1.0);
        let mix = |x: &mut f64, y: f64| *x += (y - *x) * a;
        for e in 0..3 {
            mix(&mut self.k[e], to.k[e]);
            mix(&mut self.k_phase[e], to.k_phase[e]);
        }
        for j in 0..4 {
            mix(&mut self.omega_offset[j], to.omega_offset[j]);
            mix(&mut self.amplitudes[j], to.amplitudes[j]);
        }
        mix(&mut self.rhythm_offset, to.rhythm_offset);
        self.target = to.target;
        let (p, q) = (&mut self.preset, &to.preset);
        mix(&mut p.duty_factor, q.duty_factor);
        mix(&mut p.step_length, q.step_length);
        mix(&mut p.step_height, q.step_height);
        mix(&mut p.body_height, q.body_height);
        mix(&mut p.foot_x_offset, q.foot_x_offset);
        mix(&mut p.kp, q.kp);
        mix(&mut p.kd, q.kd);
        mix(&mut p.heading_gain, q.heading_gain);
        mix(&mut p.sway, q.sway);
        mix(&mut p.footfall_gain, q.footfall_gain);
        mix(&mut p.posture_gain, q.posture_gain);
        mix(&mut p.placement_gain, q.placement_gain);
        for j in 0..3 {
            mix(&mut p.stiffness_scale[j], q.stiffness_scale[j]);
        }
        mix(&mut p.weight_feedforward, q.weight_feedforward);
        // The balance switches the stance's code path: it reaches its target exactly once the
        // relaxation is within 1e-9 of it (a trot after a walk runs without it, as a trot).
        mix(&mut p.stumble_height, q.stumble_height);
        mix(&mut p.balance, q.balance);
        if (p.balance - q.balance).abs() < 1e-9 {
            p.balance = q.balance;
        }
        p.load_gain += (q.load_gain - p.load_gain) * a_feedback;
    }

    /// Network parameters at base frequency `omega1` (rad/s).
    pub fn params(&self, mu: f64, b: f64, omega1: f64) -> Params {
        Params { mu, b, omega: self.omega_offset.map(|o| omega1 + o), graph: Graph::chain(self.k, self.k_phase) }
    }
}

/// One gait of a schedule, in force from ω₁ = `from_omega1` upwards (an ω₁ ramp), or when the
/// speed drive chooses it.
#[derive(Clone, Debug, Serialize)]
pub struct Stage {
    pub gait: Gait,
    /// rad/s
    pub from_omega1: f64,
    #[serde(skip)]
    pub blend: Blend,
    /// The leg mapping as a function of ω₁ (the trot's speed anchors), followed under a speed
    /// drive; `None`: `blend.preset` at every ω₁.
    #[serde(skip)]
    pub anchors: Option<PresetSchedule>,
    /// An optimized map's parameters for this gait as a function of the commanded speed,
    /// applied over the leg mapping under a speed drive; `None`: the mapping as it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tuned: Option<TunedRows>,
}

/// The gait's parameters that `quadcpg optimize` tuned at each speed of an optimized map
/// (`map --optimize`), by `[gait]` key: linear interpolation in the commanded speed between the
/// rows, the nearest row's beyond them. Each value replaces the leg mapping's, as the row's
/// winning run had it (`[gait]` overrides applied over every anchor).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TunedRows {
    /// The rows' speeds, m/s, ascending.
    speeds: Vec<f64>,
    /// The tuned keys (`gait.kp` …) and, per key, its value at each speed.
    values: Vec<(String, Vec<f64>)>,
    /// Each row's values as a `[gait]` section, resolved once from `values` so that a control
    /// tick applies them without looking keys up.
    #[serde(skip)]
    sections: Vec<crate::spec::config::GaitSection>,
}

impl TunedRows {
    /// `values[k].1[i]` at `speeds[i]`; `None` without rows. The keys must be `[gait]` keys that
    /// [`crate::spec::config::ConfigFile::slot_mut`] knows (the caller checks).
    pub fn new(speeds: Vec<f64>, values: Vec<(String, Vec<f64>)>) -> Option<Self> {
        let sections = (0..speeds.len()).map(|i| Self::section(&values, |col| col[i]).gait).collect();
        (!speeds.is_empty()).then_some(TunedRows { speeds, values, sections })
    }

    /// The rows' speeds, m/s, ascending.
    pub fn speeds(&self) -> &[f64] {
        &self.speeds
    }

    /// A config holding, for each tuned key, `pick` of its column.
    fn section(values: &[(String, Vec<f64>)], pick: impl Fn(&[f64]) -> f64) -> crate::spec::config::ConfigFile {
        let mut cfg = crate::spec::config::ConfigFile::default();
        for (key, col) in values {
            if let Some(slot) = cfg.slot_mut(key) {
                *slot = Some(pick(col));
            }
        }
        cfg
    }

    /// The row below `v` and how far `v` is towards the next, in [0, 1) (0 beyond the ends).
    fn bracket(&self, v: f64) -> (usize, f64) {
        let s = &self.speeds;
        match s.iter().position(|&x| x > v) {
            Some(0) => (0, 0.0),
            None => (s.len() - 1, 0.0),
            Some(j) => (j - 1, (v - s[j - 1]) / (s[j] - s[j - 1]).max(1e-12)),
        }
    }

    /// The tuned values at speed `v` as a `[gait]` section.
    pub fn at(&self, v: f64) -> crate::spec::config::ConfigFile {
        let (i, u) = self.bracket(v);
        Self::section(&self.values, |col| if u > 0.0 { col[i] + u * (col[i + 1] - col[i]) } else { col[i] })
    }

    /// `preset` with the tuned values at speed `v` in place of its own: the two rows around `v`
    /// applied to it and interpolated ([`GaitPreset::lerp`], which leaves the untuned fields as
    /// they are).
    pub fn apply(&self, v: f64, preset: &mut GaitPreset) {
        let (i, u) = self.bracket(v);
        let mut lo = *preset;
        lo.apply(&self.sections[i]);
        *preset = if u > 0.0 {
            let mut hi = *preset;
            hi.apply(&self.sections[i + 1]);
            lo.lerp(&hi, u)
        } else {
            lo
        };
    }
}

/// `--speed-ramp A:B --auto-gait`: the commanded speed ramps from A to B over the run and the
/// gait in force is the cheapest at the commanded speed, from an energy map (`quadcpg map`):
/// per stage, the (speed, ω₁, cost of transport) of the map's reached rows. ω₁ is the map's for
/// the gait in force at the commanded speed (feedforward: the map measured the speed there).
/// Hysteresis: the gait in force stays while it can go the speed and costs at most
/// `hysteresis` more than the cheapest, so that a change does not chatter at a crossing.
#[derive(Clone, Debug, Serialize)]
pub struct SpeedDrive {
    pub v_start: f64,
    pub v_end: f64,
    pub ramp_s: f64,
    /// The speed from a velocity command instead of the ramp (`--cmd`/`--cmd-schedule` with
    /// `--auto-gait`): its planar speed √(vx² + vy²) at each instant.
    pub command: Option<crate::world::command::CommandTimeline>,
    /// Per stage (index as in [`Schedule::stages`]): (speed m/s, ω₁ rad/s, cost), by speed.
    pub curves: Vec<Vec<(f64, f64, f64)>>,
    pub hysteresis: f64,
}

/// Linear interpolation of column `k` of `curve` at speed `v`; `None` outside its speeds.
fn along(curve: &[(f64, f64, f64)], v: f64, k: usize) -> Option<f64> {
    let col = |p: &(f64, f64, f64)| if k == 1 { p.1 } else { p.2 };
    curve.windows(2).find(|w| w[0].0 <= v && v <= w[1].0).map(|w| {
        let u = if w[1].0 > w[0].0 { (v - w[0].0) / (w[1].0 - w[0].0) } else { 0.0 };
        col(&w[0]) + u * (col(&w[1]) - col(&w[0]))
    }).or_else(|| curve.iter().find(|p| p.0 == v).map(col))
}

impl SpeedDrive {
    /// The commanded speed at sim time t, m/s.
    pub fn speed(&self, t: f64) -> f64 {
        if let Some(c) = &self.command {
            let c = c.at(t);
            return c.vx_mps.hypot(c.vy_mps);
        }
        let u = if self.ramp_s > 0.0 { (t / self.ramp_s).clamp(0.0, 1.0) } else { 1.0 };
        self.v_start + (self.v_end - self.v_start) * u
    }

    /// The cost of stage `s` at speed `v` (`None` outside its reached speeds).
    pub fn cost(&self, s: usize, v: f64) -> Option<f64> {
        self.curves.get(s).and_then(|c| along(c, v, 2))
    }

    /// ω₁ of stage `s` at speed `v` (the nearest end of its curve outside it).
    pub fn omega1(&self, s: usize, v: f64) -> Option<f64> {
        let c = self.curves.get(s).filter(|c| !c.is_empty())?;
        along(c, v, 1).or_else(|| Some(if v < c[0].0 { c[0].1 } else { c[c.len() - 1].1 }))
    }

    /// The stage for speed `v` with `current` in force (see the type's docs).
    pub fn choose(&self, v: f64, current: usize) -> usize {
        let best = (0..self.curves.len()).filter_map(|s| self.cost(s, v).map(|c| (s, c))).min_by(|a, b| a.1.total_cmp(&b.1));
        match (best, self.cost(current, v)) {
            (Some((_, cb)), Some(cc)) if cc <= (1.0 + self.hysteresis) * cb => current,
            (Some((s, _)), _) => s,
            (None, _) => current,
        }
    }
}

/// An ω₁ ramp with gait changes.
#[derive(Clone, Debug, Serialize)]
pub struct Schedule {
    /// ω₁ at t = 0 and at the end of the ramp, rad/s.
    pub omega1_start: f64,
    pub omega1_end: f64,
    /// Duration of the ramp, s (ω₁ stays at `omega1_end` afterwards).
    pub ramp_s: f64,
    /// Relaxation time of the parameters, s.
    pub tau_s: f64,
    /// Sorted by `from_omega1`; the first stage is the initial gait (from −∞).
    pub stages: Vec<Stage>,
    /// The speed drive (`--speed-ramp --auto-gait`) instead of the ω₁ ramp.
    pub drive: Option<SpeedDrive>,
    /// A drive's gait changes (`quadcpg drive`, or its timeline replayed) instead of the ω₁
    /// ramp.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub events: Option<GaitEvents>,
}

/// Gait changes at given times: from each (t, stage) on, that stage is in force, at its own ω₁
/// (ω₁ and the parameters relax to it as in any transition).
#[derive(Clone, Debug, Serialize)]
pub struct GaitEvents {
    /// (t s, stage index), in time order; before the first, stage 0.
    pub at: Vec<(f64, usize)>,
    /// Per stage, its ω₁, rad/s.
    pub omega1: Vec<f64>,
}

impl GaitEvents {
    /// The stage in force at `t`.
    pub fn stage(&self, t: f64) -> usize {
        self.at.iter().rev().find(|e| e.0 <= t).map_or(0, |e| e.1)
    }
}

impl Schedule {
    /// ω₁ at sim time t, rad/s.
    pub fn omega1(&self, t: f64) -> f64 {
        let u = if self.ramp_s > 0.0 { (t / self.ramp_s).clamp(0.0, 1.0) } else { 1.0 };
        self.omega1_start + (self.omega1_end - self.omega1_start) * u
    }

    /// The ω₁ and the stage wanted at sim time t with stage `current` in force: the ω₁ ramp's
    /// and its threshold's, or the speed drive's choice and its ω₁.
    pub fn target(&self, t: f64, current: usize) -> (f64, usize) {
        if let Some(e) = &self.events {
            let s = e.stage(t);
            return (e.omega1[s], s);
        }
        match &self.drive {
            None => {
                let w = self.omega1(t);
                (w, self.stage_at(w))
            }
            Some(d) => {
                let v = d.speed(t);
                let s = d.choose(v, current);
                (d.omega1(s, v).unwrap_or(self.omega1_start), s)
            }
        }
    }

    /// Index of the stage in force at `omega1`: the last whose threshold it has reached. The
    /// thresholds work in both directions, so a falling ramp changes gaits back.
    pub fn stage_at(&self, omega1: f64) -> usize {
        let mut s = 0;
        for (i, st) in self.stages.iter().enumerate().skip(1) {
            if omega1 >= st.from_omega1 {
                s = i;
            }
        }
        s
    }
}

/// A gait change as it happened.
#[derive(Clone, Debug, Serialize)]
pub struct Transition {
    pub from: Gait,
    pub to: Gait,
    /// ω₁ at the switch, rad/s.
    pub omega1: f64,
    /// Sim time of the switch, s.
    pub t_start: f64,
    /// Sim time at which the phase differences were within [`LOCK_TOL`] of the new target
    /// (and stayed so for a stride); `None` if that never happened.
    pub t_locked: Option<f64>,
    /// LF strides (touchdowns) between the switch and the lock.
    pub strides: Option<usize>,
    /// The commanded speed at the switch (a speed drive), m/s.
    pub speed_mps: Option<f64>,
    /// Its Froude number v² / (g h), h the run's mean hip height (set in the summary).
    pub froude: Option<f64>,
}

/// Phase-difference tolerance that ends a transition, rad.
pub const LOCK_TOL: f64 = 0.1;

/// The ω₁ band that speed control and the velocity commands' ω₁ follow keep to, as fractions of
/// the gait's rhythm: from 0.3 to 2.5 × (a trot of the built-in model from 0.75 to 6.25 Hz).
pub const OMEGA1_BAND: [f64; 2] = [0.3, 2.5];

/// [`OMEGA1_BAND`] around `rhythm` (rad/s): (lowest, highest) ω₁, rad/s.
pub fn omega1_band(rhythm: f64) -> (f64, f64) {
    (OMEGA1_BAND[0] * rhythm, OMEGA1_BAND[1] * rhythm)
}

/// Speed control started at the ω₁ of the commanded speed holds ω₁ this long, s (the soft
/// start's first strides; see [`SpeedControl::hold_s`]).
pub const SPEED_START_HOLD_S: f64 = 2.0;

/// Closed-loop ω₁ for a commanded forward speed.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SpeedControl {
    /// Commanded speed, m/s.
    pub target_mps: f64,
    /// Integral gain, (rad/s) per (m/s) per s.
    pub ki: f64,
    /// Low-pass time constant of the measured speed, s.
    pub filter_s: f64,
    /// ω₁ band, rad/s.
    pub omega1_min: f64,
    pub omega1_max: f64,
    /// Filtered speed, m/s.
    pub speed_filtered: f64,
    /// ω₁ is held (the speed only filtered) for this long from the start, s: when the run
    /// starts at the ω₁ of the commanded speed, so that the soft start's slow first strides do
    /// not wind the integrator up. 0 for the others.
    pub hold_s: f64,
    /// Time since the start, s (the hold and the ramp read it).
    pub elapsed_s: f64,
    /// `--speed-ramp A:B`: the target ramps from A to B over the given time (v0, v1, s).
    pub ramp: Option<(f64, f64, f64)>,
    /// The legs' guard on the rhythm ([`SpeedControl::guard`]).
    #[serde(skip)]
    pub steps: StepGuard,
}

/// Rhythm cycles over which the step guard counts each leg's touchdowns.
pub const STEP_GUARD_CYCLES: f64 = 10.0;
/// The fraction by which the step guard lowers ω₁'s ceiling each time it finds missed steps.
pub const STEP_GUARD_CUT: f64 = 0.05;
/// The step guard acts when the speed is short of the target by more than this fraction (an
/// integral loop's speed hovers about its target: a trot on target at 2.3 m/s, one foot
/// scuffing instead of landing, was cut down to 23 rad/s and 1.4 m/s by shortfalls of 1 %).
pub const STEP_GUARD_SHORTFALL: f64 = 0.05;

/// What the step guard counts: the rhythm's cycles and each leg's touchdowns in the current
/// window, and the ceiling on ω₁ it has found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepGuard {
    cycles: f64,
    touchdowns: [u32; 4],
    /// The window's highest ω₁, rad/s.
    window_omega1: f64,
    /// The highest ω₁ of a window in which every leg kept up, rad/s.
    pub kept_up: Option<f64>,
    /// The highest ω₁ speed control may ask for, rad/s: `None` until a leg missed steps.
    pub ceiling: Option<f64>,
}

impl SpeedControl {
    pub fn new(target_mps: f64, (omega1_min, omega1_max): (f64, f64)) -> Self {
        SpeedControl { target_mps, ki: 8.0, filter_s: 0.8, omega1_min, omega1_max, speed_filtered: 0.0, hold_s: 0.0, elapsed_s: 0.0, ramp: None, steps: StepGuard::default() }
    }

    /// The step guard, after [`SpeedControl::update`]: ω₁ kept below the rhythm the legs can
    /// follow. A leg that lands at most N − 2 times in N = [`STEP_GUARD_CYCLES`] cycles of the
    /// rhythm (`rhythm`, rad/s: at most 1 − 1/N steps per cycle, which a leg stepping once a
    /// cycle cannot show whatever the window's phase) while the speed is short of the target by
    /// more than [`STEP_GUARD_SHORTFALL`] means that a faster rhythm no longer makes the robot
    /// faster: the feet cannot keep up (the torque limits, the swing's time), the gait breaks up
    /// and the speed falls, so that an integral loop would wind ω₁ up to the top of its band.
    /// The guard then caps ω₁ at (1 − [`STEP_GUARD_CUT`]) × its value, again each window that
    /// the legs still miss steps, but never below the highest ω₁ of a window in which they kept
    /// up (below that, missed steps are not the rhythm's pace); the ceiling holds for the rest of
    /// the run. `events`: the touchdowns found in the last tick.
    /// The guard counts from [`SPEED_START_HOLD_S`] (or the end of the hold). Returns ω₁
    /// (unchanged while the legs keep up: the same run as without the guard).
    pub fn guard(&mut self, omega1: f64, rhythm: f64, events: &[Option<Event>; 4], dt: f64) -> f64 {
        // Not in the soft start's first strides, whose steps are short and may be missed.
        if self.elapsed_s < self.hold_s.max(SPEED_START_HOLD_S) {
            return omega1;
        }
        let g = &mut self.steps;
        for e in events.iter().flatten().filter(|e| e.touchdown) {
            g.touchdowns[e.leg] += 1;
        }
        g.cycles += rhythm.max(0.0) * dt / std::f64::consts::TAU;
        // (The cycles above are counted at the rhythm `update` asked for, before this ceiling:
        // when ω₁ is pinned at it, a hair fast; the maps of docs/energy.md were made so.)
        let mut w = match g.ceiling {
            Some(c) => omega1.min(c),
            None => omega1,
        };
        g.window_omega1 = g.window_omega1.max(w);
        if g.cycles >= STEP_GUARD_CYCLES {
            let fewest = g.touchdowns.iter().copied().min().unwrap_or(0) as f64;
            let top = g.window_omega1;
            if fewest <= STEP_GUARD_CYCLES - 2.0 {
                // Steps missed below a rhythm the legs kept up with are not the rhythm's pace
                // (a slow bound loses its pattern too): the ceiling stays above that rhythm.
                if self.speed_filtered < (1.0 - STEP_GUARD_SHORTFALL) * self.target_mps && g.kept_up.is_none_or(|k| top > k) {
                    w = (w * (1.0 - STEP_GUARD_CUT)).max(g.kept_up.unwrap_or(self.omega1_min));
                    g.ceiling = Some(w);
                }
            } else {
                g.kept_up = Some(g.kept_up.map_or(top, |k| k.max(top)));
            }
            g.cycles = 0.0;
            g.touchdowns = [0; 4];
            g.window_omega1 = 0.0;
        }
        w
    }

    /// Update with the measured speed `v` over `dt`; returns the new ω₁ from the current one.
    pub fn update(&mut self, omega1: f64, v: f64, dt: f64) -> f64 {
        self.speed_filtered += (v - self.speed_filtered) * (dt / self.filter_s).min(1.0);
        self.elapsed_s += dt;
        if let Some((v0, v1, span)) = self.ramp {
            self.target_mps = v0 + (v1 - v0) * (self.elapsed_s / span).clamp(0.0, 1.0);
        }
        if self.elapsed_s < self.hold_s {
            return omega1;
        }
        let w = omega1 + self.ki * (self.target_mps - self.speed_filtered) * dt;
        w.clamp(self.omega1_min, self.omega1_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpg::{design, DesignSpec};
    use crate::gait::Gait;

    fn blend(g: Gait) -> Blend {
        let d = design(&DesignSpec::for_gait(g)).unwrap();
        Blend::new(&d, &g.preset())
    }

    #[test]
    fn relaxation_is_first_order_and_reaches_the_target() {
        let (mut b, to) = (blend(Gait::Walk), blend(Gait::Trot));
        let k0 = b.k[0];
        let a = 0.01;
        for _ in 0..100 {
            b.relax(&to, a);
        }
        // After n steps the remaining gap is (1 − a)^n of the initial one.
        let expect = to.k[0] + (k0 - to.k[0]) * (1.0 - a).powi(100);
        assert!((b.k[0] - expect).abs() < 1e-9 * k0.abs().max(1.0));
        // The load feedback's gain (walk 0 → trot 0.2) with FEEDBACK_TAU_FACTOR times the time
        // constant: (1 − a/F)^n of its gap is left.
        let (g0, g1) = (Gait::Walk.preset().load_gain, to.preset.load_gain);
        assert!(g1 > g0);
        let expect = g1 + (g0 - g1) * (1.0 - a / FEEDBACK_TAU_FACTOR).powi(100);
        assert!((b.preset.load_gain - expect).abs() < 1e-12, "{} vs {expect}", b.preset.load_gain);
        for _ in 0..5000 {
            b.relax(&to, a);
        }
        assert!((b.preset.duty_factor - to.preset.duty_factor).abs() < 1e-12);
        assert_eq!(b.target, to.target);
    }

    #[test]
    fn stages_switch_by_omega1_both_ways() {
        let s = Schedule {
            omega1_start: 10.0,
            omega1_end: 20.0,
            ramp_s: 10.0,
            tau_s: 0.5,
            stages: vec![
                Stage { gait: Gait::Walk, from_omega1: f64::NEG_INFINITY, blend: blend(Gait::Walk), anchors: None, tuned: None },
                Stage { gait: Gait::Trot, from_omega1: 14.0, blend: blend(Gait::Trot), anchors: None, tuned: None },
            ],
            drive: None,
            events: None,
        };
        assert_eq!(s.omega1(5.0), 15.0);
        assert_eq!(s.omega1(50.0), 20.0);
        assert_eq!(s.stage_at(13.9), 0);
        assert_eq!(s.stage_at(14.0), 1);
        assert_eq!(s.target(5.0, 0), (15.0, 1));
    }

    /// The speed drive: the cheapest stage at the speed, kept within the hysteresis, left when
    /// it cannot go the speed; ω₁ interpolated along the stage's curve, its end outside it.
    #[test]
    fn the_speed_drive_picks_the_cheapest_gait_with_hysteresis() {
        let d = SpeedDrive {
            v_start: 0.2,
            v_end: 1.0,
            ramp_s: 8.0,
            command: None,
            curves: vec![vec![(0.2, 10.0, 1.0), (0.6, 14.0, 2.0)], vec![(0.3, 15.0, 1.5), (1.0, 22.0, 1.2)]],
            hysteresis: 0.1,
        };
        assert!((d.speed(4.0) - 0.6).abs() < 1e-12);
        // At 0.4 m/s the walk costs 1.5 and the trot 1.414: within 10 %, the walk stays.
        assert_eq!(d.choose(0.4, 0), 0);
        // At 0.5 m/s: 1.75 against 1.371, the trot takes over; from the trot, it stays.
        assert_eq!(d.choose(0.5, 0), 1);
        assert_eq!(d.choose(0.5, 1), 1);
        // Beyond the walk's range: the trot whatever was in force.
        assert_eq!(d.choose(0.8, 0), 1);
        assert!((d.omega1(0, 0.4).unwrap() - 12.0).abs() < 1e-12);
        assert_eq!(d.omega1(0, 0.9), Some(14.0));
        assert_eq!(d.cost(0, 0.9), None);
    }

    /// A closed loop on a plant whose speed peaks: v(ω₁) rises to 1.5 m/s at ω₁ = 30 rad/s and
    /// falls above it, where the legs land only 0.7 times a cycle. Each leg's touchdowns come
    /// from its own phase, which turns at the rhythm × its stepping rate, from `offset` cycles.
    /// Returns the last ω₁, speed and the controller.
    fn peaked_plant(target: f64, offset: f64, guarded: bool, seconds: f64) -> (f64, f64, SpeedControl) {
        const PEAK: f64 = 30.0;
        let speed = |w: f64| if w <= PEAK { 0.05 * w } else { 1.5 - 0.1 * (w - PEAK) };
        let mut c = SpeedControl::new(target, (10.0, 60.0));
        let (dt, mut w, mut t) = (0.002, 20.0, 0.0);
        let mut phase = [offset, offset + 0.25, offset + 0.5, offset + 0.75];
        while t < seconds {
            let rate = if w <= PEAK { 1.0 } else { 0.7 };
            let mut events = [None; 4];
            for (l, p) in phase.iter_mut().enumerate() {
                let before = p.floor();
                *p += rate * w * dt / std::f64::consts::TAU;
                if p.floor() > before {
                    events[l] = Some(Event { leg: l, t, touchdown: true });
                }
            }
            w = c.update(w, speed(w), dt);
            if guarded {
                w = c.guard(w, w, &events, dt);
            }
            t += dt;
        }
        (w, speed(w), c)
    }

    /// Past its peak the plant's speed falls as ω₁ rises: an integral loop alone winds ω₁ up to
    /// the top of its band, where the speed is least; the step guard stops it within one cut of
    /// the peak, where the legs step once a cycle, and the speed there is the peak's.
    #[test]
    fn the_step_guard_holds_omega1_where_the_legs_keep_up() {
        let (w, _, c) = peaked_plant(2.0, 0.0, false, 120.0);
        assert_eq!(w, 60.0);
        assert_eq!(c.steps.ceiling, None);
        for offset in [0.0, 0.13, 0.5, 0.87] {
            let (w, v, c) = peaked_plant(2.0, offset, true, 120.0);
            let ceiling = c.steps.ceiling.unwrap();
            assert!(ceiling <= 30.0 && ceiling > 30.0 * (1.0 - STEP_GUARD_CUT), "ceiling {ceiling} for offset {offset}");
            assert!((w - ceiling).abs() < 1e-9, "ω₁ {w} below its ceiling {ceiling}");
            assert!(v > 1.5 * (1.0 - STEP_GUARD_CUT), "speed {v}");
        }
    }

    /// Legs that step once a cycle never trip the guard, whatever their phase against the
    /// window's start (a window of N cycles holds N − 1 to N + 1 of their touchdowns), and a
    /// speed it reaches is reached exactly as without the guard.
    #[test]
    fn the_step_guard_leaves_legs_that_keep_up_alone() {
        for k in 0..20 {
            let offset = k as f64 / 20.0;
            let (w, v, c) = peaked_plant(1.2, offset, true, 60.0);
            assert_eq!(c.steps.ceiling, None, "offset {offset}");
            let (w0, _, _) = peaked_plant(1.2, offset, false, 60.0);
            assert_eq!(w.to_bits(), w0.to_bits());
            assert!((v - 1.2).abs() < 1e-3, "speed {v}");
        }
    }

    /// The window's rule at its edge: over 10 cycles a leg landing 9 times keeps ω₁, one landing 8
    /// times cuts it by [`STEP_GUARD_CUT`], when the speed is short.
    #[test]
    fn the_step_guard_cuts_at_eight_steps_in_ten_cycles() {
        for (landed, cut) in [(9, false), (8, true)] {
            let mut c = SpeedControl::new(1.0, (10.0, 60.0));
            c.elapsed_s = SPEED_START_HOLD_S;
            c.speed_filtered = 0.5;
            // 20π rad/s: 10 cycles in one second, ticks of 1 ms; the other legs land every
            // cycle, RH `landed` times.
            let (w, dt) = (20.0 * std::f64::consts::PI, 1e-3);
            let mut out = w;
            for tick in 0..1001 {
                let mut events = [None; 4];
                if tick % 100 == 50 {
                    for l in 0..3 {
                        events[l] = Some(Event { leg: l, t: 0.0, touchdown: true });
                    }
                    if tick / 100 < landed {
                        events[3] = Some(Event { leg: 3, t: 0.0, touchdown: true });
                    }
                }
                out = c.guard(w, w, &events, dt);
            }
            assert_eq!(c.steps.ceiling.is_some(), cut, "{landed} landings");
            assert_eq!(out, if cut { w * (1.0 - STEP_GUARD_CUT) } else { w }, "{landed} landings");
        }
    }

    /// Missed steps at the target speed, or within [`STEP_GUARD_SHORTFALL`] of it, do not cut
    /// ω₁: the guard acts only when the loop asks for more speed than it gets.
    #[test]
    fn the_step_guard_waits_for_a_speed_shortfall() {
        let mut c = SpeedControl::new(0.5, (10.0, 60.0));
        c.elapsed_s = SPEED_START_HOLD_S;
        c.speed_filtered = 1.0;
        let none = [None; 4];
        let only_lf = [Some(Event { leg: 0, t: 0.0, touchdown: true }), None, None, None];
        let dt = 0.01;
        // 40 rad/s: 10 cycles in π/2 s; only LF lands, once.
        for i in 0..200 {
            let w = c.guard(40.0, 40.0, if i == 0 { &only_lf } else { &none }, dt);
            assert_eq!(w, 40.0);
        }
        assert_eq!(c.steps.ceiling, None);
        c.speed_filtered = 0.5 * (1.0 - STEP_GUARD_SHORTFALL) + 1e-9;
        for _ in 0..200 {
            assert_eq!(c.guard(40.0, 40.0, &none, dt), 40.0);
        }
        c.speed_filtered = 0.2;
        let mut w = 40.0;
        for _ in 0..200 {
            w = c.guard(w, w, &none, dt);
        }
        assert!(c.steps.ceiling.is_some() && w < 40.0);
    }

    #[test]
    fn speed_control_moves_omega1_towards_the_error() {
        let mut c = SpeedControl::new(1.0, (5.0, 30.0));
        let w = c.update(15.0, 0.5, 0.01);
        assert!(w > 15.0);
        let mut c = SpeedControl::new(0.2, (5.0, 30.0));
        c.speed_filtered = 0.8;
        assert!(c.update(15.0, 0.8, 0.01) < 15.0);
        assert_eq!(SpeedControl::new(100.0, (5.0, 30.0)).update(29.99, 0.0, 1.0), 30.0);
    }
}

/// A gait's leg mapping as a function of ω₁: anchors (ω₁ in rad/s, ascending, with the preset
/// there) and linear interpolation between them, held constant beyond the ends
/// ([`crate::gait::Gait::speed_anchors`], scaled to the robot, config overrides applied
/// to every anchor). Never empty.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PresetSchedule {
    anchors: Vec<(f64, GaitPreset)>,
    /// The mapping is held at the one of this ω₁ above it, rad/s ([`PresetSchedule::held_above`];
    /// +∞: not held).
    #[serde(skip)]
    cap: f64,
}

impl PresetSchedule {
    /// The schedule of `anchors` (ascending ω₁); `None` when there are none.
    pub fn new(anchors: Vec<(f64, GaitPreset)>) -> Option<Self> {
        (!anchors.is_empty()).then_some(PresetSchedule { anchors, cap: f64::INFINITY })
    }

    /// The schedule with the mapping at ω₁ `cap` (rad/s) in force at every faster ω₁ (the auto
    /// gait's stage: the fastest ω₁ its map ran the gait at).
    pub fn held_above(mut self, cap: f64) -> Self {
        self.cap = cap;
        self
    }

    /// The anchors' presets, to change in place (their number and ω₁ stay).
    pub fn presets_mut(&mut self) -> impl Iterator<Item = &mut GaitPreset> {
        self.anchors.iter_mut().map(|(_, p)| p)
    }

    /// The anchors: (ω₁ rad/s, preset), ascending.
    pub fn anchors(&self) -> &[(f64, GaitPreset)] {
        &self.anchors
    }

    /// The ω₁ in [lo, hi] (rad/s) at which the nominal speed L f / D of the preset there (stance
    /// stroke over stance time, f = ω₁ / 2π) is `v` m/s, by bisection (the nominal speed rises
    /// with ω₁ over the anchors); an end when `v` is outside.
    pub fn omega1_for_nominal_speed(&self, v: f64, lo: f64, hi: f64) -> f64 {
        let nominal = |w: f64| {
            let p = self.at(w);
            p.step_length * w / (std::f64::consts::TAU * p.duty_factor)
        };
        let (mut a, mut b) = (lo, hi);
        if nominal(a) >= v {
            return a;
        }
        if nominal(b) <= v {
            return b;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if nominal(m) < v {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    /// The preset at `omega1`; its rhythm is the first anchor's (the caller sets the designed one).
    pub fn at(&self, omega1: f64) -> GaitPreset {
        let omega1 = omega1.min(self.cap);
        let a = &self.anchors;
        let first = a[0];
        if omega1 <= first.0 {
            return first.1;
        }
        for w in a.windows(2) {
            let ((w0, p0), (w1, p1)) = (w[0], w[1]);
            if omega1 < w1 {
                return p0.lerp(&p1, (omega1 - w0) / (w1 - w0));
            }
            if omega1 == w1 {
                return p1;
            }
        }
        a[a.len() - 1].1
    }
}
