//! The full Stuart–Landau network at a phase lock, beyond the paper's phase reduction (docs/paper.md §4).
//!
//! A locked state is `z_j = r_j e^{i(Ωt + θ_j)}`. Dividing row j of (10)–(13) by `r_j e^{iθ_j}`:
//!
//! ```text
//! real:  0 = μ − r_j² + Σ_l Re[c_jl ((r_l/r_j) e^{i(θ_l−θ_j)} − 1)]
//! imag:  Ω = ω_j − b r_j² + Σ_l Im[c_jl ((r_l/r_j) e^{i(θ_l−θ_j)} − 1)]
//! ```
//!
//! with `c_jl = k_e e^{iα_e}` and θ_j = φ*_j + b log r_j. Given a target, the real parts fix the
//! amplitudes r (Newton, analytic 4×4 Jacobian); the imaginary parts then give the exact ω_j for
//! any Ω. Stability is measured on the full model: the real 8×8 Jacobian in the frame rotating at Ω,
//! where the lock is an equilibrium; one eigenvalue is zero (the phase-shift symmetry z → z e^{iψ})
//! and is dropped; the margin is −max Re of the other seven (1/s).

use nalgebra::{Matrix4, SMatrix, SVector, Vector4};

use super::network::{diffs, wrap, Params, C64, LEGS};

/// Phases (φ1..φ4) with φ1 = 0 realising the phase differences `d` (rad).
pub fn phases_from_diffs(d: [f64; 3]) -> [f64; LEGS] {
    let p2 = -d[0];
    let p3 = p2 - d[1];
    [0.0, p2, p3, p3 - d[2]]
}

fn couplings(p: &Params) -> impl Iterator<Item = (usize, usize, C64)> + '_ {
    p.graph.edges().iter().map(|e| (e.i, e.j, C64::from_polar(e.k, e.alpha)))
}

/// Residual of the real parts (times r_j) and its Jacobian, for amplitudes `r` at target phases.
fn amplitude_residual(p: &Params, phi: &[f64; LEGS], r: &[f64; LEGS]) -> (Vector4<f64>, Matrix4<f64>) {
    let th: [f64; LEGS] = std::array::from_fn(|n| phi[n] + p.b * r[n].ln());
    let mut g = Vector4::zeros();
    let mut jac = Matrix4::zeros();
    for n in 0..LEGS {
        g[n] = p.mu * r[n] - r[n].powi(3);
        jac[(n, n)] = p.mu - 3.0 * r[n] * r[n];
    }
    for (i, j, c) in couplings(p) {
        for (a, o) in [(i, j), (j, i)] {
            // Term of node a from its neighbour o: Re[c e^{i(θ_o − θ_a)}] r_o − Re[c] r_a.
            let e = c * C64::from_polar(1.0, th[o] - th[a]);
            g[a] += e.re * r[o] - c.re * r[a];
            jac[(a, a)] += r[o] * e.im * p.b / r[a] - c.re;
            jac[(a, o)] += e.re - p.b * e.im;
        }
    }
    (g, jac)
}

/// Amplitudes r of the full network locked at phase differences `target` (rad), by Newton from
/// r = √μ with continuation in the gains. `None` when no positive
/// solution is found: the coupling drives an amplitude to zero.
pub fn amplitudes_at(p: &Params, target: [f64; 3]) -> Option<[f64; LEGS]> {
    amplitudes_near(p, target, None)
}

/// As [`amplitudes_at`], trying Newton from `guess` first (a nearby design's amplitudes).
pub fn amplitudes_near(p: &Params, target: [f64; 3], guess: Option<[f64; LEGS]>) -> Option<[f64; LEGS]> {
    let phi = phases_from_diffs(target);
    if let Some(g) = guess {
        if let Some(r) = newton_amplitudes(p, &phi, g, 8) {
            return Some(r);
        }
    }
    let r0 = [p.mu.sqrt(); LEGS];
    // Continuation from the uncoupled solution: scale every gain from 1/n to 1, each stage
    // starting from the last, so the branch found is the one connected to r = √μ. (Newton straight
    // from r = √μ at full gain can run off to a branch with an amplitude near zero.)
    'stages: for n in [4, 16, 64] {
        let mut r = r0;
        for stage in 1..=n {
            let mut q = *p;
            let s = stage as f64 / n as f64;
            for (m, e) in p.graph.edges().iter().enumerate() {
                q.graph.set_gain(m, e.k * s, e.alpha);
            }
            match newton_amplitudes(&q, &phi, r, 40) {
                Some(next) => r = next,
                None => continue 'stages,
            }
        }
        return Some(r);
    }
    None
}

fn newton_amplitudes(p: &Params, phi: &[f64; LEGS], mut r: [f64; LEGS], max_iter: usize) -> Option<[f64; LEGS]> {
    let scale = p.mu.powf(1.5).max(1e-300);
    for _ in 0..max_iter {
        let (g, jac) = amplitude_residual(p, phi, &r);
        if g.amax() <= 1e-13 * scale {
            return Some(r);
        }
        let step = jac.lu().solve(&g)?;
        // Damp so that no amplitude more than halves or goes non-positive.
        let mut lambda = 1.0;
        while (0..LEGS).any(|n| r[n] - lambda * step[n] <= 0.5 * r[n]) && lambda > 1e-6 {
            lambda *= 0.5;
        }
        for n in 0..LEGS {
            r[n] -= lambda * step[n];
        }
        if r.iter().any(|x| !x.is_finite()) {
            return None;
        }
    }
    let (g, _) = amplitude_residual(p, phi, &r);
    (g.amax() <= 1e-10 * scale).then_some(r)
}

/// ω_j − Ω for the lock at `target` with amplitudes `r` (rad/s): b r_j² − Σ_l Im[c_jl((r_l/r_j)e^{iΔ} − 1)].
pub fn frequency_offsets(p: &Params, target: [f64; 3], r: &[f64; LEGS]) -> [f64; LEGS] {
    let phi = phases_from_diffs(target);
    let th: [f64; LEGS] = std::array::from_fn(|n| phi[n] + p.b * r[n].ln());
    let mut off: [f64; LEGS] = std::array::from_fn(|n| p.b * r[n] * r[n]);
    for (i, j, c) in couplings(p) {
        for (a, o) in [(i, j), (j, i)] {
            let e = c * (C64::from_polar(r[o] / r[a], th[o] - th[a]) - 1.0);
            off[a] -= e.im;
        }
    }
    off
}

/// The locked state at t = 0: z_j = r_j e^{iθ_j}, θ_j = φ*_j + b log r_j.
pub fn locked_state(b: f64, target: [f64; 3], r: &[f64; LEGS]) -> [C64; LEGS] {
    let phi = phases_from_diffs(target);
    std::array::from_fn(|n| C64::from_polar(r[n], phi[n] + b * r[n].ln()))
}

/// Real 8×8 Jacobian of the network in the frame rotating at `big_omega`, at state `w`
/// (ordering x1, y1, …, x4, y4).
pub fn rotating_jacobian(p: &Params, w: &[C64; LEGS], big_omega: f64) -> SMatrix<f64, 8, 8> {
    let mut jac = SMatrix::<f64, 8, 8>::zeros();
    let one_ib = C64::new(1.0, p.b);
    let put = |jac: &mut SMatrix<f64, 8, 8>, r: usize, c: usize, a: C64, bb: C64| {
        // d f = a dw + bb dw̄ in real coordinates.
        jac[(2 * r, 2 * c)] += a.re + bb.re;
        jac[(2 * r, 2 * c + 1)] += -a.im + bb.im;
        jac[(2 * r + 1, 2 * c)] += a.im + bb.im;
        jac[(2 * r + 1, 2 * c + 1)] += a.re - bb.re;
    };
    for n in 0..LEGS {
        let a = C64::new(p.mu, p.omega[n] - big_omega) - one_ib * (2.0 * w[n].norm_sqr());
        let bb = -one_ib * w[n] * w[n];
        put(&mut jac, n, n, a, bb);
    }
    let zero = C64::new(0.0, 0.0);
    for (i, j, c) in couplings(p) {
        put(&mut jac, i, j, c, zero);
        put(&mut jac, i, i, -c, zero);
        put(&mut jac, j, i, c, zero);
        put(&mut jac, j, j, -c, zero);
    }
    jac
}

/// Eigenvalues of the full model at the lock, with the symmetry's zero eigenvalue removed, sorted
/// by real part descending (1/s): `[(re, im); 7]`.
pub fn lock_eigenvalues(p: &Params, w: &[C64; LEGS], big_omega: f64) -> [(f64, f64); 7] {
    let Some(ev) = eigenvalues8(rotating_jacobian(p, w, big_omega)) else {
        return [(f64::NAN, 0.0); 7];
    };
    let mut all: [(f64, f64); 8] = std::array::from_fn(|n| (ev[n].re, ev[n].im));
    let zero = (0..8).min_by(|&a, &b| (all[a].0.hypot(all[a].1)).total_cmp(&all[b].0.hypot(all[b].1))).unwrap_or(0);
    all.swap(zero, 7);
    let mut out: [(f64, f64); 7] = std::array::from_fn(|n| all[n]);
    out.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.total_cmp(&y.1)));
    out
}

/// Eigenvalues of a real square matrix through a real Schur form with an iteration cap.
/// (`Matrix::complex_eigenvalues` iterates without a cap and can hang on rare inputs.)
pub fn eigenvalues8(m: SMatrix<f64, 8, 8>) -> Option<SVector<C64, 8>> {
    nalgebra::Schur::try_new(m, f64::EPSILON, 1000).map(|s| s.complex_eigenvalues())
}



/// Full-model margin −max Re λ over the seven non-symmetry eigenvalues (1/s); NaN if the
/// eigenvalue iteration fails.
pub fn lock_margin(p: &Params, w: &[C64; LEGS], big_omega: f64) -> f64 {
    -lock_eigenvalues(p, w, big_omega)[0].0
}

/// A phase lock of the full network with given ω.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lock {
    /// Phase differences (d12, d23, d34) of the lock (rad).
    pub phase_diffs: [f64; 3],
    pub amplitudes: [f64; LEGS],
    /// Rhythm Ω (rad/s).
    pub frequency: f64,
    /// State at t = 0 (leg 1 at θ = 0).
    pub state: [C64; LEGS],
}

/// Find the lock of the full network nearest a guess (phase differences in rad, Ω in rad/s), by
/// damped Newton on the 8 real equations in (r1..r4, θ2..θ4, Ω). The amplitude guess is the exact
/// amplitudes at the guessed phases (the branch connected to r = √μ).
pub fn find_lock(p: &Params, guess: [f64; 3], omega_guess: f64) -> Option<Lock> {
    type V8 = SVector<f64, 8>;
    let r0 = amplitudes_at(p, guess).unwrap_or([p.mu.sqrt(); LEGS]);
    let phi = phases_from_diffs(guess);
    let th0: [f64; LEGS] = std::array::from_fn(|n| phi[n] + p.b * r0[n].ln() - p.b * r0[0].ln());
    let mut x = V8::from_column_slice(&[r0[0], r0[1], r0[2], r0[3], th0[1], th0[2], th0[3], omega_guess]);
    let resid = |x: &V8| -> V8 {
        let r = [x[0], x[1], x[2], x[3]];
        let th = [0.0, x[4], x[5], x[6]];
        let mut f: [C64; LEGS] = std::array::from_fn(|n| {
            C64::new(p.mu - r[n] * r[n], p.omega[n] - x[7] - p.b * r[n] * r[n]) * r[n]
        });
        for (i, j, c) in couplings(p) {
            for (a, o) in [(i, j), (j, i)] {
                f[a] += c * (C64::from_polar(r[o], th[o] - th[a]) - r[a]);
            }
        }
        V8::from_column_slice(&[f[0].re, f[0].im, f[1].re, f[1].im, f[2].re, f[2].im, f[3].re, f[3].im])
    };
    let scale = p.mu.powf(1.5).max(1e-300);
    for _ in 0..80 {
        let f = resid(&x);
        if f.amax() <= 1e-12 * scale {
            break;
        }
        let mut jac = SMatrix::<f64, 8, 8>::zeros();
        for c in 0..8 {
            let h = 1e-7 * x[c].abs().max(1.0);
            let mut xp = x;
            xp[c] += h;
            let mut xm = x;
            xm[c] -= h;
            let col = (resid(&xp) - resid(&xm)) / (2.0 * h);
            jac.set_column(c, &col);
        }
        let step = jac.lu().solve(&f)?;
        let mut lambda = 1.0;
        while (0..4).any(|n| x[n] - lambda * step[n] <= 0.5 * x[n]) && lambda > 1e-6 {
            lambda *= 0.5;
        }
        x -= step * lambda;
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
    }
    if resid(&x).amax() > 1e-9 * scale {
        return None;
    }
    let r = [x[0], x[1], x[2], x[3]];
    let th = [0.0, x[4], x[5], x[6]];
    let ph: [f64; LEGS] = std::array::from_fn(|n| wrap(th[n] - p.b * r[n].ln()));
    Some(Lock {
        phase_diffs: diffs(ph),
        amplitudes: r,
        frequency: x[7],
        state: std::array::from_fn(|n| C64::from_polar(r[n], th[n])),
    })
}
