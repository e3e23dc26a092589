//! Joint PD: τ = kp (q* − q) + kd (q̇* − q̇) + τ_ff, clamped to the actuator's torque range.
//! One joint command per joint, as in legged_control and the MIT Cheetah software.

/// A joint command: target position (rad) and velocity (rad/s), gains (N·m/rad, N·m·s/rad) and a
/// feed-forward torque (N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointCommand {
    pub q_des: f64,
    pub qd_des: f64,
    pub kp: f64,
    pub kd: f64,
    pub tau_ff: f64,
}

impl JointCommand {
    /// The torque for measured position `q` and velocity `qd`, clamped to `[lo, hi]` N·m.
    #[inline]
    pub fn torque(&self, q: f64, qd: f64, range: [f64; 2]) -> f64 {
        (self.kp * (self.q_des - q) + self.kd * (self.qd_des - qd) + self.tau_ff).clamp(range[0], range[1])
    }
}

/// The gains a joint can take at a control period, from its inertia: the PD law is computed once
/// per control tick and held over the tick (an explicit law), and MuJoCo integrates the joint
/// with semi-implicit Euler. For one joint of inertia `I` under τ = −kp q − kd q̇ held over a step
/// h, with a = h kd / I and b = h² kp / I, the step maps (q, h q̇) by a matrix whose
/// characteristic polynomial is z² − (2 − a − b) z + (1 − a); by Jury's test both roots lie inside
/// the unit circle iff 0 < a < 2 and b + 2a < 4 (the triangle (0, 0), (2, 0), (0, 4) in (a, b)).
/// Past it the joint's motion grows every step (a light lower leg with the stiffness and damping
/// scaled from a heavier robot: NaN within a tenth of a second). The limit keeps a quarter of the
/// triangle in reserve for what the one-joint view leaves out (the coupling between joints
/// through the mass matrix, the contacts): b + 2a ≤ [`PD_SUM_LIMIT`] = 3, which also gives
/// a < 1.5. The model's passive joint damping, which MuJoCo integrates implicitly, would widen the
/// region (to b + 2a < 4 + 2 h d / I); it is left out, on the safe side.
///
/// Gains outside are scaled back to its edge keeping their damping ratio (kp × c², kd × c: the
/// natural frequency × c), so a limited joint is a slower version of the one asked for, not a
/// damper without stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdLimit {
    /// [`PD_SUM_LIMIT`] · I / h², N·m/rad: the budget of kp + (2/h) kd.
    pub budget: f64,
    /// 2 / h, 1/s.
    pub two_over_h: f64,
}

/// The largest b + 2a allowed, a = h kd / I, b = h² kp / I (the exact bound is 4).
pub const PD_SUM_LIMIT: f64 = 3.0;

impl PdLimit {
    /// The limit of a joint of effective inertia `inertia` (kg·m²) at control period `h` (s).
    pub fn new(inertia: f64, h: f64) -> Self {
        PdLimit { budget: PD_SUM_LIMIT * inertia / (h * h), two_over_h: 2.0 / h }
    }

    /// No limit (a joint whose inertia is unknown).
    pub const NONE: PdLimit = PdLimit { budget: f64::INFINITY, two_over_h: 0.0 };

    /// Whether gains `kp`, `kd` are outside the limit.
    #[inline]
    pub fn limits(&self, kp: f64, kd: f64) -> bool {
        kp + self.two_over_h * kd > self.budget
    }

    /// `c` with its gains within the limit (see the type's docs); unchanged, bit for bit, when
    /// they are.
    #[inline]
    pub fn apply(&self, mut c: JointCommand) -> JointCommand {
        if self.limits(c.kp, c.kd) {
            let f = self.factor(c.kp, c.kd);
            c.kp *= f * f;
            c.kd *= f;
        }
        c
    }

    /// The c in (0, 1] with c² kp + c (2/h) kd = the budget.
    pub fn factor(&self, kp: f64, kd: f64) -> f64 {
        let t = self.two_over_h * kd;
        let c = if kp > 0.0 { (-t + (t * t + 4.0 * kp * self.budget).sqrt()) / (2.0 * kp) } else { self.budget / t };
        c.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The joint's state after `n` steps of the held PD under semi-implicit Euler (as MuJoCo
    /// integrates it), from q = 1, q̇ = 0: the largest |q| over the last ten steps.
    fn simulate(inertia: f64, h: f64, kp: f64, kd: f64, n: usize) -> f64 {
        let (mut q, mut qd, mut peak) = (1.0f64, 0.0f64, 0.0f64);
        for k in 0..n {
            let tau = -kp * q - kd * qd;
            qd += h * tau / inertia;
            q += h * qd;
            if k + 10 >= n {
                peak = peak.max(q.abs());
            }
        }
        peak
    }

    #[test]
    fn the_limit_is_inside_the_stability_region_and_the_region_is_exact() {
        let (inertia, h) = (2e-4, 0.002);
        // Jury's boundary, checked by simulation on both sides: a = 2 − ε decays, a = 2 + ε grows;
        // b = 4 − 2a − ε decays, b = 4 − 2a + ε grows.
        let kd_of = |a: f64| a * inertia / h;
        let kp_of = |b: f64| b * inertia / (h * h);
        assert!(simulate(inertia, h, kp_of(0.01), kd_of(1.95), 4000) < 1e-3);
        assert!(simulate(inertia, h, kp_of(0.01), kd_of(2.05), 4000) > 1e3);
        assert!(simulate(inertia, h, kp_of(4.0 - 2.0 * 0.5 - 0.05), kd_of(0.5), 4000) < 1e-3);
        assert!(simulate(inertia, h, kp_of(4.0 - 2.0 * 0.5 + 0.05), kd_of(0.5), 4000) > 1e3);
        // Limited gains decay whatever was asked, keep their damping ratio, and sit on the
        // limit's edge.
        let lim = PdLimit::new(inertia, h);
        for (kp, kd) in [(30.0, 0.4), (1e4, 10.0), (500.0, 0.0), (1.0, 0.19), (0.0, 1.0)] {
            let c = lim.apply(JointCommand { kp, kd, ..Default::default() });
            assert!(c.kd <= kd && c.kp <= kp);
            // Without damping the joint neither grows nor decays (|z| = 1: semi-implicit Euler
            // keeps q within 1 / √(1 − b/4) of its start, 2 at the limit's b = 3); a pure damper
            // holds its angle; anything else decays.
            let peak = simulate(inertia, h, c.kp, c.kd, 4000);
            let ok = match (c.kp > 0.0, c.kd > 0.0) {
                (true, true) => peak < 1e-2,
                (true, false) => peak < 2.0 + 1e-9,
                _ => peak <= 1.0,
            };
            assert!(ok, "{kp} {kd} -> {} {}: {peak}", c.kp, c.kd);
            assert_eq!(lim.limits(kp, kd), c.kp != kp || c.kd != kd);
            if lim.limits(kp, kd) {
                let (a, b) = (h * c.kd / inertia, h * h * c.kp / inertia);
                assert!((b + 2.0 * a - PD_SUM_LIMIT).abs() < 1e-9, "{a} {b}");
                if kp > 0.0 && kd > 0.0 {
                    let zeta = |kp: f64, kd: f64| kd / (2.0 * (kp * inertia).sqrt());
                    assert!((zeta(c.kp, c.kd) - zeta(kp, kd)).abs() < 1e-9 * zeta(kp, kd));
                }
            }
        }
        // Gains well inside pass unchanged, bit for bit.
        let c = JointCommand { kp: 20.0, kd: 0.1, q_des: 0.3, ..Default::default() };
        assert_eq!(lim.apply(c), c);
        assert_eq!(PdLimit::NONE.apply(c), c);
    }

    #[test]
    fn torque_is_pd_law_and_clamps() {
        let c = JointCommand { q_des: 1.0, qd_des: 0.5, kp: 10.0, kd: 2.0, tau_ff: 0.25 };
        assert_eq!(c.torque(0.5, 0.0, [-100.0, 100.0]), 10.0 * 0.5 + 2.0 * 0.5 + 0.25);
        assert_eq!(c.torque(-10.0, 0.0, [-3.0, 3.0]), 3.0);
        assert_eq!(c.torque(10.0, 0.0, [-3.0, 3.0]), -3.0);
    }
}
