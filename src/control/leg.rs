//! Leg mapping: a leg's CPG phase → a foot trajectory in the hip's sagittal plane → hip and knee
//! targets by planar two-link inverse kinematics. Abduction is held.
//!
//! Conventions (those of the Go1 and of `models/quadruped.xml`): x forward, z up, the thigh
//! pitches about +y, so a positive hip angle swings the foot backward and the knee is negative
//! (folded backward). With thigh length l1, calf length l2, hip angle q1 and knee angle q2 the foot
//! sits at
//!
//! ```text
//! x = −l1 sin q1 − l2 sin(q1 + q2),    z = −l1 cos q1 − l2 cos(q1 + q2)
//! ```
//!
//! Phase convention (docs/paper.md §5): leg i touches down when its phase φ_i ≡ 0 (mod 2π). The stride
//! fraction s = φ/2π ∈ [0, 1) is stance for s < D (duty factor) and swing after.

use std::f64::consts::{PI, TAU};

use crate::angle::wrap_pi;

/// Foot trajectory parameters, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory {
    /// Stride length of the foot relative to the hip, m (stance sweeps +L/2 → −L/2).
    pub step_length: f64,
    /// Peak swing height above the stance line, m.
    pub step_height: f64,
    /// Vertical distance from the hip joint to the ground during stance, m.
    pub body_height: f64,
    /// Fraction of the stride the foot is on the ground, in (0, 1).
    pub duty_factor: f64,
    /// Foot sphere radius, m (the foot centre sits this far above the ground).
    pub foot_radius: f64,
    /// Forward offset of the foot path centre from the hip, m.
    pub x_offset: f64,
}

/// A foot target in the hip frame: position (x, z) and its rate with respect to phase (per rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootTarget {
    pub x: f64,
    pub z: f64,
    /// dx/dφ, m/rad.
    pub dx: f64,
    /// dz/dφ, m/rad.
    pub dz: f64,
    /// Whether the phase is in stance.
    pub stance: bool,
}

impl Trajectory {
    /// The foot target at phase `phi` (rad, any value), scaled by `amplitude` in [0, 1]
    /// (the soft start: step length and height grow with the oscillator's amplitude).
    pub fn foot(&self, phi: f64, amplitude: f64) -> FootTarget {
        let s = crate::cpg::network::rem_tau(phi) / TAU;
        let d = self.duty_factor;
        let len = self.step_length * amplitude;
        let h = self.step_height * amplitude;
        let z0 = -(self.body_height - self.foot_radius);
        if s < d {
            // Stance: straight line backwards at constant speed.
            let u = s / d;
            FootTarget {
                x: self.x_offset + len * (0.5 - u),
                z: z0,
                dx: -len / (d * TAU),
                dz: 0.0,
                stance: true,
            }
        } else {
            // Swing: cycloid forward (zero speed at lift-off and touchdown), half-sine arc (a
            // definite descent at touchdown, so that small posture errors shift it little).
            let u = (s - d) / (1.0 - d);
            let du = 1.0 / ((1.0 - d) * TAU);
            // One sincos of πu gives those of 2πu as well.
            let (sh, ch) = (PI * u).sin_cos();
            let (sw, cw) = (2.0 * sh * ch, 1.0 - 2.0 * sh * sh);
            FootTarget {
                x: self.x_offset + len * (-0.5 + u - sw / TAU),
                z: z0 + h * sh,
                dx: len * (1.0 - cw) * du,
                dz: h * PI * ch * du,
                stance: false,
            }
        }
    }
}

/// Planar two-link leg: thigh and calf lengths, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoLink {
    pub thigh: f64,
    pub calf: f64,
}

impl TwoLink {
    /// Forward kinematics: foot (x, z) in the hip frame from hip and knee angles.
    pub fn forward(&self, q1: f64, q2: f64) -> (f64, f64) {
        let (l1, l2) = (self.thigh, self.calf);
        (-l1 * q1.sin() - l2 * (q1 + q2).sin(), -l1 * q1.cos() - l2 * (q1 + q2).cos())
    }

    /// Jacobian d(x, z)/d(q1, q2) as [[dx/dq1, dx/dq2], [dz/dq1, dz/dq2]].
    pub fn jacobian(&self, q1: f64, q2: f64) -> [[f64; 2]; 2] {
        let (l1, l2) = (self.thigh, self.calf);
        let c12 = (q1 + q2).cos();
        let s12 = (q1 + q2).sin();
        [
            [-l1 * q1.cos() - l2 * c12, -l2 * c12],
            [l1 * q1.sin() + l2 * s12, l2 * s12],
        ]
    }

    /// Inverse kinematics with the knee bent backward (q2 < 0). A target out of reach is moved to
    /// the nearest reachable distance; the flag says so.
    pub fn inverse(&self, x: f64, z: f64) -> ([f64; 2], bool) {
        let (l1, l2) = (self.thigh, self.calf);
        let d_min = (l1 - l2).abs() + 1e-6;
        let d_max = l1 + l2 - 1e-6;
        let d = x.hypot(z);
        let clamped = d.clamp(d_min, d_max);
        let cos_q2 = ((clamped * clamped - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let q2 = -cos_q2.acos();
        // The foot vector (−x, −z) makes angle q1 + atan2(l2 sin q2, l1 + l2 cos q2) with −z.
        let q1 = (-x).atan2(-z) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        ([wrap_pi(q1), q2], clamped != d)
    }

    /// [`TwoLink::inverse`] and [`TwoLink::joint_rates`] in one, sharing the trigonometry (the
    /// hot path of the control tick): joint angles for foot (x, z), their rates for foot velocity
    /// (vx, vz), and whether the target was out of reach.
    /// [`TwoLink::inverse_with_rates`] for a knee that bends backward (`forward` false: q2 < 0)
    /// or forward (q2 > 0; the hind knees of HyQ and ANYmal's X configuration): the forward
    /// branch is the backward one of the leg mirrored fore and aft, FK(−q) at (x, z) being
    /// FK(q) at (−x, z).
    pub fn inverse_dir(&self, x: f64, z: f64, vx: f64, vz: f64, forward: bool) -> ([f64; 2], [f64; 2], bool) {
        if !forward {
            return self.inverse_with_rates(x, z, vx, vz);
        }
        let (q, r, c) = self.inverse_with_rates(-x, z, -vx, vz);
        ([-q[0], -q[1]], [-r[0], -r[1]], c)
    }

    pub fn inverse_with_rates(&self, x: f64, z: f64, vx: f64, vz: f64) -> ([f64; 2], [f64; 2], bool) {
        let (l1, l2) = (self.thigh, self.calf);
        let d = (x * x + z * z).sqrt();
        let clamped = d.clamp((l1 - l2).abs() + 1e-6, l1 + l2 - 1e-6);
        let c2 = ((clamped * clamped - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let s2 = -(1.0 - c2 * c2).max(0.0).sqrt();
        let q2 = -c2.acos();
        // q1 = atan2(−x, −z) − atan2(l2 s2, l1 + l2 c2) as the angle of one rotated vector: one
        // atan2 instead of two, and its normalized components are sin q1 and cos q1 (no sincos).
        let (ya, xa) = (-x, -z);
        let (yb, xb) = (l2 * s2, l1 + l2 * c2);
        let (y1, x1) = (ya * xb - xa * yb, xa * xb + ya * yb);
        let q1 = wrap_pi(y1.atan2(x1));
        let n = (y1 * y1 + x1 * x1).sqrt();
        let (s1, c1) = if n > 0.0 { (y1 / n, x1 / n) } else { q1.sin_cos() };
        // Jacobian from the angles: rows d(x, z)/d(q1, q2) with s12, c12 of q1 + q2.
        let (s12, c12) = (s1 * c2 + c1 * s2, c1 * c2 - s1 * s2);
        let j = [[-l1 * c1 - l2 * c12, -l2 * c12], [l1 * s1 + l2 * s12, l2 * s12]];
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let rates = if det.abs() < 1e-9 {
            [0.0, 0.0]
        } else {
            [(j[1][1] * vx - j[0][1] * vz) / det, (-j[1][0] * vx + j[0][0] * vz) / det]
        };
        ([q1, q2], rates, clamped != d)
    }

    /// Joint velocities for a foot velocity (vx, vz) at joint angles q: J⁻¹ v (zero if singular).
    pub fn joint_rates(&self, q: [f64; 2], vx: f64, vz: f64) -> [f64; 2] {
        let j = self.jacobian(q[0], q[1]);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det.abs() < 1e-9 {
            return [0.0, 0.0];
        }
        [(j[1][1] * vx - j[0][1] * vz) / det, (-j[1][0] * vx + j[0][0] * vz) / det]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEG: TwoLink = TwoLink { thigh: 0.213, calf: 0.213 };

    #[test]
    fn home_pose_is_foot_under_hip() {
        let (x, z) = LEG.forward(0.9, -1.8);
        assert!(x.abs() < 1e-12);
        assert!((z + 2.0 * 0.213 * 0.9f64.cos()).abs() < 1e-12);
        let (q, clamped) = LEG.inverse(x, z);
        assert!(!clamped);
        assert!((q[0] - 0.9).abs() < 1e-9 && (q[1] + 1.8).abs() < 1e-9, "{q:?}");
    }

    #[test]
    fn inverse_then_forward_round_trips() {
        let leg = TwoLink { thigh: 0.2, calf: 0.25 };
        for i in 0..50 {
            for j in 0..50 {
                let x = -0.15 + 0.3 * i as f64 / 49.0;
                let z = -0.12 - 0.28 * j as f64 / 49.0;
                let (q, clamped) = leg.inverse(x, z);
                if clamped {
                    continue;
                }
                assert!(q[1] < 0.0);
                let (fx, fz) = leg.forward(q[0], q[1]);
                assert!((fx - x).abs() < 1e-9 && (fz - z).abs() < 1e-9, "{x} {z} -> {fx} {fz}");
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let (q1, q2) = (0.7, -1.5);
        let j = LEG.jacobian(q1, q2);
        let h = 1e-6;
        let (xp, zp) = LEG.forward(q1 + h, q2);
        let (xm, zm) = LEG.forward(q1 - h, q2);
        assert!((j[0][0] - (xp - xm) / (2.0 * h)).abs() < 1e-8);
        assert!((j[1][0] - (zp - zm) / (2.0 * h)).abs() < 1e-8);
        let (xp, zp) = LEG.forward(q1, q2 + h);
        let (xm, zm) = LEG.forward(q1, q2 - h);
        assert!((j[0][1] - (xp - xm) / (2.0 * h)).abs() < 1e-8);
        assert!((j[1][1] - (zp - zm) / (2.0 * h)).abs() < 1e-8);
    }

    #[test]
    fn trajectory_is_continuous_and_its_rate_is_its_derivative() {
        let t = Trajectory { step_length: 0.2, step_height: 0.06, body_height: 0.27, duty_factor: 0.6, foot_radius: 0.02, x_offset: 0.01 };
        let n = 20000;
        let mut prev = t.foot(0.0, 1.0);
        for i in 1..=n {
            let phi = TAU * i as f64 / n as f64;
            let f = t.foot(phi, 1.0);
            // Position is continuous across the whole cycle (stance/swing joins included).
            assert!((f.x - prev.x).abs() < 2e-4 && (f.z - prev.z).abs() < 2e-4, "jump at {phi}");
            let h = 1e-7;
            let (a, b) = (t.foot(phi - h, 1.0), t.foot(phi + h, 1.0));
            if a.stance == b.stance {
                assert!(((b.x - a.x) / (2.0 * h) - f.dx).abs() < 1e-5);
                assert!(((b.z - a.z) / (2.0 * h) - f.dz).abs() < 1e-5);
            }
            prev = f;
        }
        // Stance covers D of the cycle, on the ground, moving backward by L.
        let s0 = t.foot(0.0, 1.0);
        let s1 = t.foot(TAU * 0.6 - 1e-9, 1.0);
        assert!((s0.x - s1.x - 0.2).abs() < 1e-6);
        assert!((s0.z + 0.25).abs() < 1e-12 && s0.stance);
        let top = t.foot(TAU * 0.8, 1.0);
        assert!((top.z - (-0.25 + 0.06)).abs() < 1e-12 && !top.stance);
    }

    #[test]
    fn combined_inverse_agrees_with_the_separate_functions() {
        let leg = TwoLink { thigh: 0.2, calf: 0.25 };
        for i in 0..40 {
            let x = -0.15 + 0.3 * i as f64 / 39.0;
            for zz in [-0.15, -0.25, -0.35, -0.5] {
                let (q, c) = leg.inverse(x, zz);
                let (q2, r2, c2) = leg.inverse_with_rates(x, zz, 0.4, -0.2);
                assert_eq!(c, c2);
                assert!((q[0] - q2[0]).abs() < 1e-12 && (q[1] - q2[1]).abs() < 1e-12);
                let r = leg.joint_rates(q, 0.4, -0.2);
                assert!((r[0] - r2[0]).abs() < 1e-9 * (1.0 + r[0].abs()) && (r[1] - r2[1]).abs() < 1e-9 * (1.0 + r[1].abs()));
            }
        }
    }

    #[test]
    fn joint_rates_invert_the_jacobian() {
        let q = [0.8, -1.6];
        let j = LEG.jacobian(q[0], q[1]);
        let r = LEG.joint_rates(q, 0.3, -0.1);
        assert!((j[0][0] * r[0] + j[0][1] * r[1] - 0.3).abs() < 1e-12);
        assert!((j[1][0] * r[0] + j[1][1] * r[1] + 0.1).abs() < 1e-12);
    }

    #[test]
    fn wrap_pi_range() {
        assert_eq!(wrap_pi(PI), PI);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-15);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }
}
