//! Integration tests of the CPG core and the `design` / `cpg` commands: the paper's numbers
//! (52)–(54) and eigenvalues of A*, A⁺ against closed forms; the RK4 oscillator against the
//! analytic radius and frequency (2)–(3); Jacobians against finite differences; the sign rule;
//! locking of the full network from random starts; the ω₁ symmetry; bad input through the binary.

use proptest::prelude::*;
use quadcpg::Gait;
use quadcpg::cpg::{self, design, full, phase_error, reduced, DesignSpec, Edge, Graph, Method, Network, Params, SplitMix64, C64};
use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI, SQRT_2, TAU};

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// Eigenvalues of A = −L·diag(1/2, s, 1/2), the paper's A* (s = √2/4) and A⁺ (s = −√2/4).
fn paper_closed_form(s: f64) -> Vec<f64> {
    // D = diag(1/2, s, 1/2). Antisymmetric (1,0,−1): −L D v = −(1/2)(2,0,−2)… = −1 · v.
    // Symmetric (x, y, x): L D (x, y, x) = (x − s y, −x + 2 s y, ·) → matrix [[1, −s], [−1, 2s]],
    // eigenvalues of −that: −(1 + 2s ± √((1 + 2s)² − 4s))/2.
    let tr = 1.0 + 2.0 * s;
    let disc = (tr * tr - 4.0 * s).sqrt();
    sorted(vec![-1.0, -(tr + disc) / 2.0, -(tr - disc) / 2.0])
}

#[test]
fn paper_numbers_52_to_54() {
    let mut spec = DesignSpec::paper_example();
    spec.method = Method::Paper;
    let d = design(&spec).unwrap();
    let h = 1.0 / (2.0 * SQRT_2);
    assert_eq!(d.k, [-0.5, 0.5, -0.5]);
    for (a, b) in d.delta_omega.iter().zip([-h, FRAC_1_SQRT_2, -h]) {
        assert!((a - b).abs() < 1e-12, "δω {:?}", d.delta_omega);
    }
    for (a, b) in d.omega.iter().zip([0.5, 0.5 + h, 0.5 - h, 0.5]) {
        assert!((a - b).abs() < 1e-12, "ω {:?}", d.omega);
    }
    assert!((d.locked_frequency - 0.5).abs() < 1e-9);
    // The paper's example has no reduction error (r2 = r3, sin d12* = sin d34* = 0): the exact
    // design must give the same ω.
    let e = design(&DesignSpec::paper_example()).unwrap();
    for (a, b) in e.omega.iter().zip(d.omega) {
        assert!((a - b).abs() < 1e-9, "exact ω {:?}", e.omega);
    }
    assert!((e.amplitudes[1] - e.amplitudes[2]).abs() < 1e-12 && (e.amplitudes[0] - e.amplitudes[3]).abs() < 1e-12);
}

#[test]
fn paper_eigenvalues_a_star_and_a_plus() {
    let k = [-0.5, 0.5, -0.5];
    let s = SQRT_2 / 4.0; // k2 cos(π/4)
    let star = reduced::eigenvalues3(&reduced::jacobian([-PI, PI / 4.0, -PI], k));
    let plus = reduced::eigenvalues3(&reduced::jacobian([-PI, 3.0 * PI / 4.0, -PI], k));
    let got_star = sorted(star.iter().map(|e| e.0).collect());
    let got_plus = sorted(plus.iter().map(|e| e.0).collect());
    for (a, b) in got_star.iter().zip(paper_closed_form(s)) {
        assert!((a - b).abs() < 1e-9, "A* {got_star:?}");
    }
    for (a, b) in got_plus.iter().zip(paper_closed_form(-s)) {
        assert!((a - b).abs() < 1e-9, "A+ {got_plus:?}");
    }
    assert!(star.iter().chain(plus.iter()).all(|e| e.1 == 0.0));
    // The paper's printed 4-digit values, as a sanity check of the closed form.
    for (a, b) in got_star.iter().zip([-1.4659, -1.0, -0.2412]) {
        assert!((a - b).abs() < 6e-5);
    }
    for (a, b) in got_plus.iter().zip([-1.0, -0.7588, 0.4659]) {
        assert!((a - b).abs() < 6e-5);
    }
    // In the design report: the target is the only stable equilibrium, A⁺ a 1-saddle.
    let d = design(&DesignSpec::paper_example()).unwrap();
    assert_eq!(d.equilibria.len(), 8);
    assert!(d.unique_stable_reduced);
    let ap = d.equilibria.iter().find(|q| phase_error(q.phase_diffs, [-PI, 0.75 * PI, -PI]) < 1e-12).unwrap();
    assert_eq!(ap.stability, cpg::Stability::Saddle);
    assert_eq!(ap.unstable_directions, 1);
}

#[test]
fn single_oscillator_radius_and_frequency() {
    // Fig. 1's oscillator μ = 4, a = 2, b = 1: r → √μ, angular velocity a − bμ = −2.
    let (mu, a, b) = (4.0, 2.0, 1.0);
    let p = Params { mu, b, omega: [a; 4], graph: Graph::new(&[]).unwrap() };
    let mut net = Network::from_params(p);
    let r0 = [0.3, 1.0, 2.0, 3.5];
    net.set_state(std::array::from_fn(|n| C64::from_polar(r0[n], 0.7 * n as f64)));
    let dt = 1e-3;
    for _ in 0..1000 {
        net.step(dt);
    }
    let t = net.time();
    for (r, r0) in net.amplitudes().iter().zip(r0) {
        let exact = (mu / (1.0 + (mu / (r0 * r0) - 1.0) * (-2.0 * mu * t).exp())).sqrt();
        assert!((r - exact).abs() < 1e-9 * exact, "r {r} vs {exact}");
    }
    // Angular velocity on the cycle: unwrap θ over 2 s.
    for _ in 0..5000 {
        net.step(dt);
    }
    let th0: Vec<f64> = net.state().iter().map(|z| z.arg()).collect();
    let mut acc = [0.0; 4];
    let mut prev = th0.clone();
    for _ in 0..2000 {
        net.step(dt);
        for n in 0..4 {
            let th = net.state()[n].arg();
            acc[n] += cpg::wrap(th - prev[n]);
            prev[n] = th;
        }
    }
    for w in acc.map(|x| x / 2.0) {
        assert!((w - (a - b * mu)).abs() < 1e-9, "ω {w}");
    }
}

#[test]
fn reduced_jacobian_matches_finite_differences() {
    let mut rng = SplitMix64::new(3);
    for _ in 0..200 {
        let d: [f64; 3] = std::array::from_fn(|_| rng.uniform(-PI, PI));
        let k: [f64; 3] = std::array::from_fn(|_| rng.uniform(-3.0, 3.0));
        let dw: [f64; 3] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
        let a = reduced::jacobian(d, k);
        let h = 1e-6;
        for c in 0..3 {
            let (mut p, mut m) = (d, d);
            p[c] += h;
            m[c] -= h;
            let (fp, fm) = (reduced::rhs(p, dw, k), reduced::rhs(m, dw, k));
            for r in 0..3 {
                assert!(((fp[r] - fm[r]) / (2.0 * h) - a[(r, c)]).abs() < 1e-7);
            }
        }
    }
}

#[test]
fn full_jacobian_matches_finite_differences() {
    let mut rng = SplitMix64::new(4);
    for _ in 0..50 {
        let k: [f64; 3] = std::array::from_fn(|_| rng.uniform(-3.0, 3.0));
        let al: [f64; 3] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
        let p = Params {
            mu: rng.uniform(0.5, 3.0),
            b: rng.uniform(-1.0, 1.0),
            omega: std::array::from_fn(|_| rng.uniform(-2.0, 2.0)),
            graph: Graph::chain(k, al),
        };
        let big = rng.uniform(-1.0, 1.0);
        let w: [C64; 4] = std::array::from_fn(|_| rng.in_disc(2.0));
        let j = full::rotating_jacobian(&p, &w, big);
        let mut net = Network::from_params(p);
        let f = |x: &[f64; 8], net: &mut Network| -> [f64; 8] {
            let z: [C64; 4] = std::array::from_fn(|n| C64::new(x[2 * n], x[2 * n + 1]));
            net.set_state(z);
            let dz = net.derivative();
            let mut out = [0.0; 8];
            for n in 0..4 {
                let v = dz[n] - C64::new(0.0, big) * z[n];
                out[2 * n] = v.re;
                out[2 * n + 1] = v.im;
            }
            out
        };
        let x: [f64; 8] = std::array::from_fn(|i| if i % 2 == 0 { w[i / 2].re } else { w[i / 2].im });
        let h = 1e-6;
        for c in 0..8 {
            let (mut xp, mut xm) = (x, x);
            xp[c] += h;
            xm[c] -= h;
            let (fp, fm) = (f(&xp, &mut net), f(&xm, &mut net));
            for r in 0..8 {
                assert!(((fp[r] - fm[r]) / (2.0 * h) - j[(r, c)]).abs() < 1e-6, "({r},{c})");
            }
        }
    }
}

proptest! {
    /// The step loop's fast angle reductions agree with the library's definitions.
    #[test]
    fn fast_angle_reductions_match_rem_euclid(x in prop_oneof![-7.0..7.0f64, -1e4..1e4f64, Just(-1e-300), Just(-TAU), Just(TAU), Just(PI), Just(-PI)]) {
        let r = quadcpg::cpg::network::rem_tau(x);
        prop_assert_eq!(r.to_bits(), x.rem_euclid(TAU).to_bits());
        let w = quadcpg::cpg::wrap(x);
        prop_assert!(w > -PI && w <= PI, "wrap({}) = {}", x, w);
        // Same angle: a whole number of turns apart (to the rounding of x).
        let turns = (x - w) / TAU;
        prop_assert!((turns - turns.round()).abs() < 1e-12 * (1.0 + x.abs()), "wrap({}) = {}", x, w);
    }

    #[test]
    fn sign_rule(k in prop::array::uniform3(prop_oneof![-3.0..-0.1f64, 0.1..3.0f64]),
                 d in prop::array::uniform3(-PI..PI)) {
        prop_assume!(d.iter().all(|x| x.cos().abs() > 0.05));
        let ev = reduced::eigenvalues3(&reduced::jacobian(d, k));
        let unstable = ev.iter().filter(|e| e.0 > 0.0).count();
        let bad_edges = (0..3).filter(|&e| k[e] * d[e].cos() < 0.0).count();
        prop_assert_eq!(unstable, bad_edges);
        prop_assert!(ev.iter().all(|e| e.1.abs() < 1e-9 * (1.0 + e.0.abs())), "real spectrum {:?}", ev);
    }

    /// The closed-form 3×3 eigenvalues (Cardano, Newton-polished) against nalgebra's Schur
    /// decomposition, on random matrices and on the reduced model's own Jacobians.
    #[test]
    fn closed_form_eigenvalues_match_nalgebra(
        m in prop::array::uniform9(-5.0..5.0f64),
        k in prop::array::uniform3(prop_oneof![-20.0..-0.1f64, 0.1..20.0f64]),
        d in prop::array::uniform3(-PI..PI),
    ) {
        let random = nalgebra::Matrix3::from_row_slice(&m);
        for a in [random, reduced::jacobian(d, k)] {
            let ours = reduced::eigenvalues3(&a);
            let theirs: Vec<(f64, f64)> = a.complex_eigenvalues().iter().map(|z| (z.re, z.im)).collect();
            let scale = 1.0 + a.norm();
            // As multisets: each of ours is near one of theirs, matched one to one.
            let mut free = theirs.clone();
            for &(re, im) in &ours {
                let (i, dist) = free
                    .iter()
                    .enumerate()
                    .map(|(i, &(r, j))| (i, ((r - re).powi(2) + (j - im).powi(2)).sqrt()))
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .unwrap();
                // Near-double roots are only determined to about √ε of the scale.
                prop_assert!(dist < 1e-6 * scale, "{:?} vs {:?} for {}", ours, theirs, a);
                free.remove(i);
            }
            let trace: f64 = ours.iter().map(|e| e.0).sum();
            prop_assert!((trace - a.trace()).abs() < 1e-9 * scale);
        }
    }

    #[test]
    fn sign_rule_design_is_unique_stable(d in prop::array::uniform3(-PI..PI), kmax in 0.1..30.0f64) {
        prop_assume!(d.iter().all(|x| x.cos().abs() > 1e-3));
        let mut spec = DesignSpec::from_target(d);
        spec.method = Method::Paper;
        spec.kmax = kmax;
        spec.rhythm = Some(10.0);
        let des = design(&spec).unwrap();
        prop_assert!(des.unique_stable_reduced);
        prop_assert!(des.equilibria[0].is_target && des.equilibria[0].stable);
    }
}

/// Integrate from `starts` random starts; return the worst final phase error.
fn worst_lock_error(d: &cpg::Design, starts: usize, seed: u64) -> f64 {
    let rate = d.omega.iter().chain(d.k.iter()).fold(d.mu, |m, x| m.max(x.abs()));
    let dt = 0.05 / rate;
    let steps = (20.0 / d.margin / dt).ceil() as usize;
    let mut net = Network::new(d);
    let mut rng = SplitMix64::new(seed);
    let mut worst = 0.0f64;
    for _ in 0..starts {
        net.randomize_with(&mut rng, 2.0);
        for _ in 0..steps {
            net.step(dt);
        }
        worst = worst.max(phase_error(net.phase_diffs(), d.target));
    }
    worst
}

#[test]
fn every_preset_locks_from_200_random_starts() {
    for g in Gait::all() {
        let d = design(&DesignSpec::for_gait(*g)).unwrap();
        assert!(d.stable && d.margin > 0.0, "{}", g.name());
        assert!(d.lock_error == 0.0);
        let worst = worst_lock_error(&d, 200, 11);
        assert!(worst < 1e-3, "{}: worst error {worst}", g.name());
    }
}

#[test]
fn random_targets_lock_from_200_random_starts() {
    let mut rng = SplitMix64::new(2024);
    let mut tested = 0;
    while tested < 6 {
        let t: [f64; 3] = std::array::from_fn(|_| rng.uniform(-PI, PI));
        let mut spec = DesignSpec::from_target(t);
        spec.certify_starts = 64;
        let Ok(d) = design(&spec) else { continue };
        if d.margin < 0.5 {
            continue; // keeps the test short
        }
        // The claims checked: the designer found gains that pass its own basin check (seeded
        // starts), and they also attract 200 other starts.
        let b = d.basin.as_ref().unwrap();
        assert_eq!(b.locked, b.starts, "target {t:?}: basin {b:?}");
        let worst = worst_lock_error(&d, 200, tested);
        assert!(worst < 1e-3, "target {t:?}: worst error {worst}");
        tested += 1;
    }
}

/// Amplitude death is not a gait: gains that quench the oscillators (their margin is the decay
/// to rest) are rejected, and every accepted design oscillates at its reported amplitudes.
#[test]
fn designs_never_quench_the_oscillators() {
    use quadcpg::cpg::design::MIN_AMPLITUDE_FRAC;
    let t = [FRAC_PI_2, 0.0, FRAC_PI_2];
    // These gains (with the δω that would hold the target) kill every oscillator: check it by
    // simulation, independently of the designer.
    let mut spec = DesignSpec::from_target(t);
    spec.method = Method::Paper;
    spec.k = Some([20.0, 17.5, 20.0]);
    spec.rhythm = Some(15.0);
    let quenched = design(&spec).unwrap();
    let mut net = Network::new(&quenched);
    net.randomize(3);
    for _ in 0..20_000 {
        net.step(1e-4);
    }
    assert!(net.amplitudes().iter().all(|&r| r < 1e-3), "{:?}", net.amplitudes());
    // The exact method must not offer them (or any other degenerate lock) as a design.
    let mut spec = DesignSpec::from_target(t);
    spec.k = Some([20.0, 17.5, 20.0]);
    assert!(design(&spec).is_err());
    let msg = design(&DesignSpec::from_target(t)).unwrap_err().to_string();
    assert!(msg.contains("cannot be made stable"), "{msg}");
    // Random targets, many near a quarter cycle on some edge: accepted designs oscillate.
    let mut rng = SplitMix64::new(77);
    let mut tested = 0;
    for _ in 0..200 {
        if tested == 8 {
            break;
        }
        let t: [f64; 3] = std::array::from_fn(|_| if rng.uniform(0.0, 1.0) < 0.4 { FRAC_PI_2.copysign(rng.uniform(-1.0, 1.0)) + rng.uniform(-0.05, 0.05) } else { rng.uniform(-PI, PI) });
        let mut spec = DesignSpec::from_target(t);
        spec.certify_starts = 64;
        let Ok(d) = design(&spec) else { continue };
        let floor = MIN_AMPLITUDE_FRAC * d.mu.sqrt();
        assert!(d.amplitudes.iter().all(|&r| r >= floor), "{t:?}: {:?}", d.amplitudes);
        if d.margin < 0.5 || d.basin.as_ref().is_none_or(|b| b.locked < b.starts) {
            continue;
        }
        let rate = d.omega.iter().chain(d.k.iter()).fold(d.mu, |m, x| m.max(x.abs()));
        let dt = 0.05 / rate;
        let mut net = Network::new(&d);
        net.randomize(tested);
        for _ in 0..(30.0 / d.margin / dt).ceil() as usize {
            net.step(dt);
        }
        let r = net.amplitudes();
        for n in 0..4 {
            assert!((r[n] - d.amplitudes[n]).abs() < 1e-6 * d.amplitudes[n].max(1.0), "{t:?}: simulated {r:?}, designed {:?}", d.amplitudes);
        }
        tested += 1;
    }
    assert_eq!(tested, 8, "too few random targets had a fast design");
}

/// A positive margin is local. For this target the largest-margin gains also have a second
/// attractor; the basin check finds it and picks gains whose lock attracts every start.
#[test]
fn basin_check_rejects_gains_with_a_second_attractor() {
    let t = [2.6390761580138413, 1.3844634174475958, -1.5794796585311617];
    let plain = design(&DesignSpec::from_target(t)).unwrap();
    assert!(plain.stable && plain.basin.is_none());
    // Independent of the designer's own check: 200 other starts of the uncertified design.
    let worst_plain = worst_lock_error(&plain, 200, 4242);
    assert!(worst_plain > 0.1, "expected a second attractor, worst error {worst_plain}");
    let mut spec = DesignSpec::from_target(t);
    spec.certify_starts = 64;
    let d = design(&spec).unwrap();
    let b = d.basin.clone().unwrap();
    assert_eq!(b.locked, b.starts);
    assert!(d.stable && d.k != plain.k && d.margin <= plain.margin);
    assert_eq!(d.lock_error, 0.0);
    let worst = worst_lock_error(&d, 200, 4242);
    assert!(worst < 1e-3, "certified design: worst error {worst}");
    // The certified choice of a preset that already passes is the preset's design.
    let mut spec = DesignSpec::for_gait(Gait::Walk);
    spec.certify_starts = 64;
    let w = design(&spec).unwrap();
    assert_eq!(w.k, design(&DesignSpec::for_gait(Gait::Walk)).unwrap().k);
}

#[test]
fn full_model_margin_is_the_decay_rate() {
    let specs = [Gait::Walk, Gait::Trot, Gait::GallopTransverse].map(DesignSpec::for_gait);
    for spec in specs.into_iter().chain([DesignSpec::paper_example()]) {
        let d = design(&spec).unwrap();
        let rate = d.omega.iter().chain(d.k.iter()).fold(d.mu, |m, x| m.max(x.abs()));
        let dt = 0.02 / rate;
        let mut a = Network::new(&d);
        let mut b = a;
        let mut z = b.state();
        z[1] *= C64::from_polar(1.0 + 1e-4, 1e-4);
        z[2] *= C64::from_polar(1.0 - 1e-4, -2e-4);
        b.set_state(z);
        let dist = |a: &Network, b: &Network| phase_error(a.phase_diffs(), b.phase_diffs());
        let (t1, t2) = (6.0 / d.margin, 10.0 / d.margin);
        let (n1, n2) = ((t1 / dt) as usize, (t2 / dt) as usize);
        let mut e1 = 0.0;
        for n in 1..=n2 {
            a.step(dt);
            b.step(dt);
            if n == n1 {
                e1 = dist(&a, &b);
            }
        }
        let rate_measured = -(dist(&a, &b) / e1).ln() / ((n2 - n1) as f64 * dt);
        assert!((rate_measured / d.margin - 1.0).abs() < 0.03, "{}: {rate_measured} vs {}", d.gait, d.margin);
    }
}

#[test]
fn paper_method_lock_matches_simulation() {
    // For the transverse gallop the reduced design misses the target in the full network; the
    // design reports where the full network really locks.
    let mut spec = DesignSpec::for_gait(Gait::GallopTransverse);
    spec.method = Method::Paper;
    let d = design(&spec).unwrap();
    assert!(d.lock_error > 0.1);
    let mut net = Network::new(&d);
    net.randomize(5);
    for _ in 0..20_000 {
        net.step(2.5e-4);
    }
    assert!(phase_error(net.phase_diffs(), d.lock_phase_diffs) < 1e-6);
}

#[test]
fn shifting_omega1_leaves_phase_differences() {
    for g in [Gait::Walk, Gait::GallopRotary, Gait::Paper] {
        let base = design(&DesignSpec::for_gait(g)).unwrap();
        let mut spec = DesignSpec::for_gait(g);
        spec.rhythm = None;
        spec.omega1 = base.omega1 + 7.0;
        let moved = design(&spec).unwrap();
        for e in 0..3 {
            assert!((moved.k[e] - base.k[e]).abs() < 1e-12);
            assert!((moved.delta_omega[e] - base.delta_omega[e]).abs() < 1e-9);
        }
        assert!((moved.locked_frequency - base.locked_frequency - 7.0).abs() < 1e-9);
        let (mut a, mut b) = (Network::new(&base), Network::new(&moved));
        a.randomize(9);
        b.randomize(9);
        let dt = 2e-4;
        for _ in 0..((20.0 / base.margin / dt) as usize) {
            a.step(dt);
            b.step(dt);
        }
        assert!(phase_error(a.phase_diffs(), b.phase_diffs()) < 1e-6, "{}", g.name());
        // Closed-loop adjustment in place: same lock.
        a.shift_omega(-3.0);
        for _ in 0..20_000 {
            a.step(dt);
        }
        assert!(phase_error(a.phase_diffs(), base.target) < 1e-6);
    }
}

#[test]
fn runs_are_bitwise_deterministic_and_params_change_in_place() {
    let d = design(&DesignSpec::for_gait(Gait::Trot)).unwrap();
    let (mut a, mut b) = (Network::new(&d), Network::new(&d));
    a.randomize(77);
    b.randomize(77);
    for _ in 0..5000 {
        a.step(1e-3);
        b.step(1e-3);
    }
    assert_eq!(a.state(), b.state());
    // Switch to a pace in place: state kept, then locks to the pace.
    let pace = design(&DesignSpec::for_gait(Gait::Pace)).unwrap();
    let z = a.state();
    a.set_design(&pace);
    assert_eq!(a.state(), z);
    for _ in 0..5000 {
        a.step(1e-3);
    }
    assert!(phase_error(a.phase_diffs(), pace.target) < 1e-6);
}

#[test]
fn presets_match_the_notes_table() {
    let table: [(&str, [f64; 4], [f64; 3]); 8] = [
        ("walk", [0.0, 0.5, 0.75, 0.25], [1.0, 0.5, 1.0]),
        ("walk-diagonal", [0.0, 0.5, 0.25, 0.75], [1.0, -0.5, 1.0]),
        ("trot", [0.0, 0.5, 0.5, 0.0], [1.0, 0.0, 1.0]),
        ("pace", [0.0, 0.5, 0.0, 0.5], [1.0, 1.0, 1.0]),
        ("bound", [0.0, 0.0, 0.5, 0.5], [0.0, 1.0, 0.0]),
        ("pronk", [0.0; 4], [0.0; 3]),
        ("gallop-transverse", [0.0, 0.1, 0.5, 0.6], [0.2, 0.8, 0.2]),
        ("gallop-rotary", [0.0, 0.1, 0.6, 0.5], [0.2, 1.0, -0.2]),
    ];
    for (name, p, d) in table {
        let g: Gait = name.parse().unwrap();
        assert_eq!(g.name(), name);
        assert_eq!(g.footfall(), p);
        assert!(phase_error(g.target(), d.map(|x| x * PI)) < 1e-12, "{name}");
        assert!(g.rhythm() > TAU && g.rhythm() <= 4.5 * TAU, "{name}: a stride of 1 to 4.5 Hz");
    }
    let err = "gallop".parse::<Gait>().unwrap_err().to_string();
    assert!(err.contains("walk-diagonal") && err.contains("paper"), "{err}");
    assert_eq!(Gait::Paper.target(), [-PI, PI / 4.0, -PI]);
}

#[test]
fn designer_rejects_bad_input() {
    let mut spec = DesignSpec::for_gait(Gait::Walk);
    spec.method = Method::Paper;
    let msg = design(&spec).unwrap_err().to_string();
    assert!(msg.contains("cos d23* = 0") && msg.contains("--method exact"), "{msg}");
    let mut spec = DesignSpec::for_gait(Gait::Trot);
    spec.kmax = 0.0;
    assert!(design(&spec).is_err());
    let mut spec = DesignSpec::for_gait(Gait::Trot);
    spec.target[1] = f64::NAN;
    assert!(design(&spec).is_err());
    let mut spec = DesignSpec::for_gait(Gait::Trot);
    spec.rhythm = None;
    spec.omega1 = -1.0;
    assert!(design(&spec).unwrap_err().to_string().contains("must be > 0"));
    let mut spec = DesignSpec::for_gait(Gait::Trot);
    spec.k = Some([1.0, 0.0, 1.0]);
    assert!(design(&spec).is_err());
    assert!(Graph::new(&[Edge { i: 0, j: 0, k: 1.0, alpha: 0.0 }]).is_err());
}

// ---- the binary ----

fn run(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_quadcpg")).args(args).output().expect("run quadcpg")
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-it-cpg-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let dir = tempdir("bad");
    let png = dir.join("x.png");
    let txt = dir.join("x.txt");
    let missing = dir.join("no/such/dir/x.csv");
    let cases: Vec<Vec<String>> = vec![
        vec!["design", "--gait", "gallop"],
        vec!["design", "--target", "1,2"],
        vec!["design", "--target", "1,x,3"],
        vec!["design", "--target", "1,nan,3"],
        vec!["design", "--k", "1,2"],
        vec!["design", "--k", "1,0,1"],
        vec!["design", "--kmax", "0"],
        vec!["design", "--kmax", "-1"],
        vec!["design", "--kmax", "nan"],
        vec!["design", "--mu", "inf"],
        vec!["design", "--omega1", "inf"],
        vec!["design", "--omega1", "-100"],
        vec!["design", "--frequency", "0"],
        vec!["design", "--gait", "walk", "--method", "paper"],
        vec!["design", "--method", "magic"],
        vec!["cpg", "--gait", "nope"],
        vec!["cpg", "--duration", "0"],
        vec!["cpg", "--dt", "nan"],
        vec!["cpg", "--plot", txt.to_str().unwrap()],
        vec!["cpg", "--csv", missing.to_str().unwrap()],
        vec!["cpg", "--plot", dir.join("no/x.png").to_str().unwrap()],
        vec!["cpg", "--gait", "trot", "--omega1", "-50", "--plot", png.to_str().unwrap()],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect();
    for args in cases {
        let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let out = run(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{a:?}: {err}");
        assert!(!err.contains("panicked"), "{a:?}: {err}");
    }
    let err = String::from_utf8_lossy(&run(&["design", "--gait", "gallop"]).stderr).into_owned();
    assert!(err.contains("known gaits") && err.contains("gallop-rotary"), "{err}");
    assert!(!png.exists() && !txt.exists());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn design_json_and_cpg_outputs() {
    let out = run(&["design", "--gait", "walk", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["gait", "target", "mu", "b", "k", "k_phase", "delta_omega", "omega", "locked_frequency", "margin", "equilibria"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["gait"], "walk");
    assert_eq!(v["omega"].as_array().unwrap().len(), 4);
    let eq = &v["equilibria"][0];
    assert!(eq["phase_diffs"].as_array().unwrap().len() == 3 && eq["eigenvalues_re"].as_array().unwrap().len() == 3);
    assert!(eq["stable"].is_boolean());
    assert!(v["margin"].as_f64().unwrap() > 0.0);
    let out = run(&["design", "--gait", "paper", "--method", "paper"]);
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("saddle, 1 unstable"));
    let out = run(&["design", "--target", "pi,pi/4,-pi", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));

    let dir = tempdir("ok");
    let csv = dir.join("run.csv");
    let png = dir.join("fig.png");
    let svg = dir.join("fig.svg");
    let out = run(&["cpg", "--gait", "trot", "--seed", "3", "--csv", csv.to_str().unwrap(), "--plot", png.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.starts_with("t,phi1,phi2,phi3,phi4,d12,d23,d34"));
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!(phase_error([last[5], last[6], last[7]], Gait::Trot.target()) < 1e-3);
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    let out = run(&["cpg", "--gait", "paper", "--plot", svg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 3, "no temporary files left");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Load feedback (Tegotae), in closed form on uncoupled oscillators: with a constant load the
/// phase obeys φ̇ = ω − σ sin(φ − φ_c), which for σ > ω stops at φ* = φ_c + asin(ω/σ) (the
/// leg held in stance while it carries weight), and for σ < ω rotates with mean frequency
/// √(ω² − σ²) (Adler's equation).
#[test]
fn load_feedback_holds_a_loaded_phase_and_slows_it_in_closed_form() {
    let omega = 10.0;
    let params = Params { mu: 10.0, b: 0.0, omega: [omega; 4], graph: Graph::chain([0.0; 3], [0.0; 3]) };
    let phi_c = 0.4;
    // Held: σ = 2ω.
    let mut net = Network::from_params(params);
    for _ in 0..5000 {
        net.step_with_feedback(0.001, [2.0 * omega; 4], phi_c);
    }
    let want = phi_c + (0.5f64).asin();
    for p in net.phases() {
        assert!((p - want).abs() < 1e-6, "{p} vs {want}");
    }
    // Slowed: σ = 0.6 ω → mean frequency 0.8 ω: the time of 20 full turns.
    let mut net = Network::from_params(params);
    let dt = 0.0002;
    let (mut turned, mut t) = (0.0, 0.0);
    let mut last = net.phases()[0];
    while turned < 20.0 * TAU {
        net.step_with_feedback(dt, [0.6 * omega; 4], phi_c);
        let p = net.phases()[0];
        turned += cpg::network::rem_tau(p - last + PI) - PI;
        last = p;
        t += dt;
    }
    let mean = 20.0 * TAU / t;
    assert!((mean / (0.8 * omega) - 1.0).abs() < 1e-3, "mean frequency {mean} vs {}", 0.8 * omega);
    // No load, no change: bit for bit the designed network's step.
    let d = design(&DesignSpec::for_gait(Gait::Trot)).unwrap();
    let (mut a, mut b) = (Network::new(&d), Network::new(&d));
    for _ in 0..1000 {
        a.step(0.002);
        b.step_with_feedback(0.002, [0.0; 4], phi_c);
    }
    assert_eq!(a.state(), b.state());
}

/// What the designer still guarantees with load feedback on: when every leg's load is the same
/// function of its own phase (a symmetric robot on the gait's pattern), the feedback adds the
/// same term to each oscillator along the designed pattern, so the pattern stays a phase-locked
/// solution on average (the term is a function of each leg's own phase, so within a cycle the
/// phase differences wobble: legs are slowed at different moments). Here, from perturbed
/// starts, the networks of the trot and the pace at their load-feedback gains and rhythms, with a
/// stance-load profile N(φ) = 1/(4D) in stance (φ < 2πD), 0 in swing, end on their tables: the
/// phase differences averaged over the last cycles within 0.015 rad, the wobble within 0.1 rad.
/// Not a guarantee for every gain: the transverse gallop at its gain 1.5 and 4 Hz rhythm settles
/// 0.078 rad off its table with a 0.94 rad wobble within a cycle (measured here; its preset's
/// footfalls are held by the run's feedback and checked by the acceptance runs), a walk at gain
/// 0.5 settles 0.028 rad off with a 0.17 rad wobble, a bound at 1.0 wobbles 0.4 rad.
#[test]
fn designed_pattern_stays_the_attractor_with_symmetric_load_feedback() {
    for (g, duty, gain) in [(Gait::Trot, 0.5, 0.2), (Gait::Pace, 0.5, 0.2)] {
        let d = design(&DesignSpec::for_gait(g)).unwrap();
        let omega = d.locked_frequency;
        let mut rng = SplitMix64::new(7);
        for start in 0..5 {
            let mut net = Network::new(&d);
            let z = net.state().map(|z| z * C64::from_polar(1.0, 0.6 * (rng.next_f64() - 0.5)));
            net.set_state(z);
            let (mut sum, mut wobble) = ([C64::new(0.0, 0.0); 3], 0.0f64);
            for k in 0..20_000 {
                let sigma = net.phases().map(|p| {
                    let s = (p.rem_euclid(TAU)) / TAU;
                    if s < duty { gain * omega / (4.0 * duty) } else { 0.0 }
                });
                net.step_with_feedback(0.001, sigma, PI * duty);
                if k >= 15_000 {
                    let diffs = net.phase_diffs();
                    for e in 0..3 {
                        sum[e] += C64::from_polar(1.0, diffs[e]);
                    }
                    wobble = wobble.max(phase_error(diffs, d.target));
                }
            }
            let mean = sum.map(|z| z.arg());
            let err = phase_error(mean, d.target);
            assert!(err < 0.015, "{g:?} start {start}: mean phase error {err} rad");
            assert!(wobble < 0.1, "{g:?} start {start}: wobble {wobble} rad");
        }
    }
}

/// `design` and `run` design the same network for every gait: the CLI's and the library's
/// default design ([`DesignSpec::for_gait`], at the gait's one rhythm) is the run's, gains and
/// frequencies bit for bit.
#[test]
fn design_and_run_design_the_same_network_for_every_gait() {
    for &g in Gait::all() {
        let run = quadcpg::prepare(&quadcpg::RunSpec::for_gait(g, 1.0)).unwrap().plan.design;
        let d = design(&DesignSpec::for_gait(g)).unwrap();
        assert_eq!((run.k, run.omega, run.locked_frequency), (d.k, d.omega, d.locked_frequency), "{g}");
        assert_eq!(d.locked_frequency, g.rhythm(), "{g}: locked at the gait's rhythm");
    }
}
