//! Angles on the circle: the one wrap to (−π, π] every room uses, and `x mod 2π` without the
//! `fmod` call where the angle is already near its range (the CPG's step loop).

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
