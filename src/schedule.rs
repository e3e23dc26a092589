//! Changing the rhythm and the gait during a run (issue 6; the paper's section 7).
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

use crate::config::GaitPreset;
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

    /// One first-order relaxation step towards `to` with fraction `a` = dt/τ in (0, 1].
    pub fn relax(&mut self, to: &Blend, a: f64) {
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
        mix(&mut p.load_gain, q.load_gain);
    }

    /// Network parameters at base frequency `omega1` (rad/s).
    pub fn params(&self, mu: f64, b: f64, omega1: f64) -> Params {
        Params { mu, b, omega: self.omega_offset.map(|o| omega1 + o), graph: Graph::chain(self.k, self.k_phase) }
    }
}

/// One gait of a schedule, in force from ω₁ = `from_omega1` upwards.
#[derive(Clone, Debug, Serialize)]
pub struct Stage {
    pub gait: &'static str,
    /// rad/s
    pub from_omega1: f64,
    #[serde(skip)]
    pub blend: Blend,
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
}

impl Schedule {
    /// ω₁ at sim time t, rad/s.
    pub fn omega1(&self, t: f64) -> f64 {
        let u = if self.ramp_s > 0.0 { (t / self.ramp_s).clamp(0.0, 1.0) } else { 1.0 };
        self.omega1_start + (self.omega1_end - self.omega1_start) * u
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
    pub from: &'static str,
    pub to: &'static str,
    /// ω₁ at the switch, rad/s.
    pub omega1: f64,
    /// Sim time of the switch, s.
    pub t_start: f64,
    /// Sim time at which the phase differences were within [`LOCK_TOL`] of the new target
    /// (and stayed so for a stride); `None` if that never happened.
    pub t_locked: Option<f64>,
    /// LF strides (touchdowns) between the switch and the lock.
    pub strides: Option<usize>,
}

/// Phase-difference tolerance that ends a transition, rad.
pub const LOCK_TOL: f64 = 0.1;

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
    /// Time since the start, s.
    pub elapsed_s: f64,
}

impl SpeedControl {
    pub fn new(target_mps: f64, omega1_min: f64, omega1_max: f64) -> Self {
        SpeedControl { target_mps, ki: 8.0, filter_s: 0.8, omega1_min, omega1_max, speed_filtered: 0.0, hold_s: 0.0, elapsed_s: 0.0 }
    }

    /// Update with the measured speed `v` over `dt`; returns the new ω₁ from the current one.
    pub fn update(&mut self, omega1: f64, v: f64, dt: f64) -> f64 {
        self.speed_filtered += (v - self.speed_filtered) * (dt / self.filter_s).min(1.0);
        if self.hold_s > 0.0 {
            self.elapsed_s += dt;
            if self.elapsed_s < self.hold_s {
                return omega1;
            }
        }
        let w = omega1 + self.ki * (self.target_mps - self.speed_filtered) * dt;
        w.clamp(self.omega1_min, self.omega1_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpg::{design, DesignSpec, Gait};

    fn blend(g: Gait) -> Blend {
        let d = design(&DesignSpec::for_gait(g)).unwrap();
        Blend::new(&d, &GaitPreset::for_gait(g.name()))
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
                Stage { gait: "walk", from_omega1: f64::NEG_INFINITY, blend: blend(Gait::Walk) },
                Stage { gait: "trot", from_omega1: 14.0, blend: blend(Gait::Trot) },
            ],
        };
        assert_eq!(s.omega1(5.0), 15.0);
        assert_eq!(s.omega1(50.0), 20.0);
        assert_eq!(s.stage_at(13.9), 0);
        assert_eq!(s.stage_at(14.0), 1);
    }

    #[test]
    fn speed_control_moves_omega1_towards_the_error() {
        let mut c = SpeedControl::new(1.0, 5.0, 30.0);
        let w = c.update(15.0, 0.5, 0.01);
        assert!(w > 15.0);
        let mut c = SpeedControl::new(0.2, 5.0, 30.0);
        c.speed_filtered = 0.8;
        assert!(c.update(15.0, 0.8, 0.01) < 15.0);
        assert_eq!(SpeedControl::new(100.0, 5.0, 30.0).update(29.99, 0.0, 1.0), 30.0);
    }
}

/// A gait's leg mapping as a function of ω₁: anchors (ω₁ in rad/s, ascending, with the preset
/// there) and linear interpolation between them, held constant beyond the ends
/// ([`crate::config::GaitPreset::speed_anchors`], scaled to the robot, config overrides applied
/// to every anchor).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PresetSchedule {
    pub anchors: Vec<(f64, GaitPreset)>,
}

impl PresetSchedule {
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
        let a = &self.anchors;
        let Some(first) = a.first() else { return GaitPreset::for_gait("trot") };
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
