//! Angles on the circle: the one wrap to (−π, π] ([`wrap_pi`]), and `x mod 2π` without the
//! `fmod` call where the angle is already near its range (the CPG's step loop). The analysis's
//! unwrapping keeps its own arithmetic ([`wrap_pi_shifted`]) for now: see there.

use std::f64::consts::{PI, TAU};

/// `x.rem_euclid(TAU)`, bit for bit, without the `fmod` call for |x| < 2π (the step loop's
/// angles: phases are already wrapped).
#[inline]
pub fn rem_tau(x: f64) -> f64 {
    if (0.0..TAU).contains(&x) {
        x
    } else if x > -TAU && x < 0.0 {
        // What rem_euclid computes: x % 2π = x, then + 2π (the result can round up to 2π).
        x + TAU
    } else {
        x.rem_euclid(TAU)
    }
}

/// Wrap an angle to (−π, π]; an angle already there is returned as it is, bit for bit.
pub fn wrap_pi(x: f64) -> f64 {
    if x > -PI && x <= PI {
        return x;
    }
    let y = x.rem_euclid(TAU);
    if y > PI {
        y - TAU
    } else {
        y
    }
}

/// Distance between two angles on the circle, in [0, π].
pub fn angle_dist(a: f64, b: f64) -> f64 {
    wrap_pi(a - b).abs()
}

/// `x` wrapped to [−π, π) as `(x + π) mod 2π − π`: the analysis's unwrapping of the yaw and the
/// CPG phases. It differs from [`wrap_pi`] in the last bits for most `x` (the shift through π
/// rounds), and the unwrapped yaw feeds the controller's heading hold, so changing it changes
/// every run's trajectory: it stays until a change of behaviour is wanted.
pub fn wrap_pi_shifted(x: f64) -> f64 {
    rem_tau(x + PI) - PI
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both wraps land in their ranges, agree with each other but for rounding (and the ends),
    /// and keep the angle modulo 2π.
    #[test]
    fn wraps_land_in_range_and_keep_the_angle() {
        for k in -40..=40 {
            let x = 0.37 * k as f64;
            let (a, b) = (wrap_pi(x), wrap_pi_shifted(x));
            assert!(a > -PI && a <= PI, "{x}: {a}");
            assert!((-PI..PI).contains(&b), "{x}: {b}");
            assert!(((x - a) / TAU - ((x - a) / TAU).round()).abs() < 1e-12, "{x}: {a}");
            assert!((a - b).abs() < 1e-12 || (a - b).abs() > TAU - 1e-9, "{x}: {a} vs {b}");
        }
        assert_eq!(wrap_pi(PI), PI);
        assert_eq!(wrap_pi(-PI), PI);
        assert_eq!(wrap_pi(0.3), 0.3);
        assert!((angle_dist(0.1, TAU - 0.1) - 0.2).abs() < 1e-12);
    }
}
