//! The paper's reduced phase model: phase-difference dynamics (26)–(28)
//! `ḋ = δω − L K sin d` with `L = [[2,−1,0],[−1,2,−1],[0,−1,2]]`, `K = diag(k)` (real gains,
//! μ = 1, b = 0 in the paper; the same form holds for any μ to first order in k), its Jacobian (43)
//! `A = −L diag(k_e cos d_e)`, the design relations (44)–(46) for δω and (47)–(49) for ω, and all
//! eight equilibria (each component d*_e or π − d*_e, since det(LK) = 4 k1 k2 k3 ≠ 0 fixes sin d),
//! classified by the eigenvalues of A. Units: d in rad, k and eigenvalues in 1/s, ω in rad/s.

use nalgebra::Matrix3;
use serde::Serialize;
use std::f64::consts::PI;

use super::network::{angle_dist, wrap};

/// The chain Laplacian L of (26)–(28).
pub const LAPLACIAN: [[f64; 3]; 3] = [[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]];

/// Right-hand side of (26)–(28): ḋ = δω − L K sin d (rad/s).
pub fn rhs(d: [f64; 3], delta_omega: [f64; 3], k: [f64; 3]) -> [f64; 3] {
    let s = [k[0] * d[0].sin(), k[1] * d[1].sin(), k[2] * d[2].sin()];
    let mut out = delta_omega;
    for (row, o) in LAPLACIAN.iter().zip(out.iter_mut()) {
        *o -= row[0] * s[0] + row[1] * s[1] + row[2] * s[2];
    }
    out
}

/// Jacobian (43) of (26)–(28): A = −L diag(k1 cos d12, k2 cos d23, k3 cos d34) (1/s).
pub fn jacobian(d: [f64; 3], k: [f64; 3]) -> Matrix3<f64> {
    let l = Matrix3::from_fn(|r, c| LAPLACIAN[r][c]);
    let dg = Matrix3::from_diagonal(&nalgebra::Vector3::new(k[0] * d[0].cos(), k[1] * d[1].cos(), k[2] * d[2].cos()));
    -(l * dg)
}

/// Frequency differences (44)–(46) that make `target` an equilibrium of (26)–(28) (rad/s):
/// δω = L K sin d*.
pub fn delta_omega(target: [f64; 3], k: [f64; 3]) -> [f64; 3] {
    let zero = rhs(target, [0.0; 3], k);
    [-zero[0], -zero[1], -zero[2]]
}

/// Natural frequencies (47)–(49) from ω1 and δω: ω2 = ω1 − δω12, ω3 = ω2 − δω23, ω4 = ω3 − δω34.
pub fn omegas(omega1: f64, delta_omega: [f64; 3]) -> [f64; 4] {
    let w2 = omega1 - delta_omega[0];
    let w3 = w2 - delta_omega[1];
    [omega1, w2, w3, w3 - delta_omega[2]]
}

/// Locked rhythm of the reduced model at `target`: Ω = φ̇1 = ω1 − k1 sin d12* = mean(ω) (rad/s).
pub fn locked_frequency(omega1: f64, target: [f64; 3], k: [f64; 3]) -> f64 {
    omega1 - k[0] * target[0].sin()
}

/// How an equilibrium behaves under (26)–(28).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stability {
    /// Every eigenvalue has Re λ < 0.
    Stable,
    /// Some eigenvalues with Re λ > 0 and some with Re λ < 0.
    Saddle,
    /// Every eigenvalue has Re λ > 0.
    Unstable,
    /// An eigenvalue with |Re λ| within the tolerance: linearisation decides nothing.
    Degenerate,
}

impl std::fmt::Display for Stability {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stability::Stable => "stable",
            Stability::Saddle => "saddle",
            Stability::Unstable => "unstable",
            Stability::Degenerate => "degenerate",
        })
    }
}

/// One equilibrium of (26)–(28) with the eigenvalues of its Jacobian, sorted by real part.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Equilibrium {
    /// (d12, d23, d34) in (−π, π] (rad).
    pub phase_diffs: [f64; 3],
    /// Real parts of the eigenvalues of A, ascending (1/s).
    pub eigenvalues_re: [f64; 3],
    /// Imaginary parts, same order (1/s; zero for real gains).
    pub eigenvalues_im: [f64; 3],
    pub stability: Stability,
    /// Eigenvalues with Re λ > tolerance.
    pub unstable_directions: usize,
    /// `stability == Stable`.
    pub stable: bool,
    /// This is the design target.
    pub is_target: bool,
}

/// Eigenvalues of a 3×3 real matrix (any symmetry) as `(re, im)`, sorted by real part then
/// imaginary part: roots of the characteristic cubic λ³ − tr λ² + c₂ λ − det (Cardano /
/// trigonometric form, real roots polished by Newton). ~30× faster than a Schur iteration, which
/// matters because the designer classifies eight equilibria per design.
pub fn eigenvalues3(a: &Matrix3<f64>) -> [(f64, f64); 3] {
    let tr = a.trace();
    let c2 = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)] + a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(2, 0)]
        + a[(1, 1)] * a[(2, 2)]
        - a[(1, 2)] * a[(2, 1)];
    let mut out = cubic_roots(-tr, c2, -a.determinant());
    out.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    out
}

/// Roots of x³ + a x² + b x + c as `(re, im)`.
pub fn cubic_roots(a: f64, b: f64, c: f64) -> [(f64, f64); 3] {
    let polish = |mut x: f64| {
        for _ in 0..3 {
            let f = ((x + a) * x + b) * x + c;
            let df = (3.0 * x + 2.0 * a) * x + b;
            if df == 0.0 {
                break;
            }
            let nx = x - f / df;
            if !nx.is_finite() || (((nx + a) * nx + b) * nx + c).abs() > f.abs() {
                break;
            }
            x = nx;
        }
        x
    };
    let shift = a / 3.0;
    let p = b - a * a / 3.0;
    let q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c;
    let disc = (q / 2.0).powi(2) + (p / 3.0).powi(3);
    if disc <= 0.0 {
        if p == 0.0 {
            let x = polish(-shift);
            return [(x, 0.0); 3];
        }
        let m = 2.0 * (-p / 3.0).sqrt();
        let arg = (3.0 * q / (p * m)).clamp(-1.0, 1.0);
        let th = arg.acos() / 3.0;
        let t = std::f64::consts::TAU / 3.0;
        [0.0, 1.0, 2.0].map(|n| (polish(m * (th - n * t).cos() - shift), 0.0))
    } else {
        let sq = disc.sqrt();
        let u = (-q / 2.0 + sq).cbrt();
        let v = (-q / 2.0 - sq).cbrt();
        let x = polish(u + v - shift);
        // Deflate: x³ + a x² + b x + c = (x − x0)(x² + (a + x0) x + e), e = b + x0(a + x0).
        let s = a + x;
        let e = b + x * s;
        let d2 = s * s / 4.0 - e;
        if d2 >= 0.0 {
            let r = d2.sqrt();
            [(x, 0.0), (polish(-s / 2.0 + r), 0.0), (polish(-s / 2.0 - r), 0.0)]
        } else {
            let im = (-d2).sqrt();
            [(x, 0.0), (-s / 2.0, im), (-s / 2.0, -im)]
        }
    }
}

/// Classify eigenvalues; |Re λ| ≤ `tol` counts as zero.
pub fn classify(eig_re: &[f64], tol: f64) -> (Stability, usize) {
    let unstable = eig_re.iter().filter(|&&x| x > tol).count();
    let stability = if eig_re.iter().any(|x| x.abs() <= tol) {
        Stability::Degenerate
    } else if unstable == 0 {
        Stability::Stable
    } else if unstable == eig_re.len() {
        Stability::Unstable
    } else {
        Stability::Saddle
    };
    (stability, unstable)
}

/// Tolerance for a "zero" eigenvalue given the gains: relative 1e-9 of the largest |k|.
pub fn zero_tol(k: [f64; 3]) -> f64 {
    1e-9 * k.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(f64::MIN_POSITIVE)
}

/// Analyse one point of (26)–(28).
pub fn equilibrium(d: [f64; 3], k: [f64; 3], is_target: bool) -> Equilibrium {
    let ev = eigenvalues3(&jacobian(d, k));
    let re = [ev[0].0, ev[1].0, ev[2].0];
    let (stability, unstable_directions) = classify(&re, zero_tol(k));
    Equilibrium {
        phase_diffs: d,
        eigenvalues_re: re,
        eigenvalues_im: [ev[0].1, ev[1].1, ev[2].1],
        stability,
        unstable_directions,
        stable: stability == Stability::Stable,
        is_target,
    }
}

/// All equilibria of (26)–(28) when δω is designed for `target` with gains `k` (all k_e ≠ 0):
/// the 2³ choices of d*_e or π − d*_e, target first, then in binary order of the flipped edges
/// (bit e set = edge e flipped); coincident points (d*_e = ±π/2) are listed once.
pub fn equilibria(target: [f64; 3], k: [f64; 3]) -> Vec<Equilibrium> {
    let mut out: Vec<Equilibrium> = Vec::with_capacity(8);
    for mask in 0..8u32 {
        let mut d = [0.0; 3];
        for e in 0..3 {
            d[e] = if mask & (1 << e) == 0 { wrap(target[e]) } else { wrap(PI - target[e]) };
        }
        let dup = out.iter().any(|q| (0..3).all(|e| angle_dist(q.phase_diffs[e], d[e]) < 1e-12));
        if !dup {
            out.push(equilibrium(d, k, mask == 0));
        }
    }
    out
}

/// Stability margin of the reduced model at `d`: −max Re λ(A) (1/s).
pub fn margin(d: [f64; 3], k: [f64; 3]) -> f64 {
    -eigenvalues3(&jacobian(d, k))[2].0
}
