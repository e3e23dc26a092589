//! The full Stuart–Landau network, equations (1) and (10)–(13) of the paper generalised to any
//! coupling graph: for leg i (1 = LF, 2 = RF, 3 = LH, 4 = RH, stored 0-based),
//!
//! ```text
//! ż_i = (μ + i ω_i) z_i − (1 + i b)|z_i|² z_i + Σ_{edges e = (i, j)} k_e e^{i α_e} (z_j − z_i)
//! ```
//!
//! with the symmetric term in ż_j. Phase (15) is φ = θ − b log r for z = r e^{iθ}; phase
//! differences (23)–(25) are d12 = φ1 − φ2, d23 = φ2 − φ3, d34 = φ3 − φ4 wrapped to (−π, π].
//! Integrated by classical fixed-step RK4. Everything is a fixed-size array: a [`Network`] is
//! `Copy`, and [`Network::step`] never allocates. Units: t in s, μ, k in 1/s, ω, b·r² in rad/s.

use super::rng::SplitMix64;
use crate::error::{Error, Result};
use serde::Serialize;

/// A complex number (num-complex, re-exported by nalgebra).
pub type C64 = nalgebra::Complex<f64>;

/// Number of oscillators (legs).
pub const LEGS: usize = 4;
/// Most edges a graph can hold: all-to-all on four legs.
pub const MAX_EDGES: usize = 6;

pub use crate::angle::{angle_dist, rem_tau, wrap_pi as wrap};

/// Largest componentwise circle distance between two sets of phase differences (rad).
pub fn phase_error(d: [f64; 3], target: [f64; 3]) -> f64 {
    (0..3).map(|e| angle_dist(d[e], target[e])).fold(0.0, f64::max)
}

/// One coupling edge between legs `i` and `j` (0-based): the term `k e^{iα} (z_j − z_i)` in ż_i and
/// `k e^{iα} (z_i − z_j)` in ż_j. `k` in 1/s, `alpha` in rad (0 for the paper's real gains).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Edge {
    pub i: usize,
    pub j: usize,
    pub k: f64,
    pub alpha: f64,
}

/// A coupling graph as a value: at most [`MAX_EDGES`] edges in a fixed array.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Graph {
    edges: [Edge; MAX_EDGES],
    len: usize,
}

impl Graph {
    /// The paper's chain 1–2 (k1), 2–3 (k2), 3–4 (k3), with phase rotations α (rad).
    pub fn chain(k: [f64; 3], alpha: [f64; 3]) -> Self {
        let mut g = Graph { edges: [Edge { i: 0, j: 1, k: 0.0, alpha: 0.0 }; MAX_EDGES], len: 3 };
        for e in 0..3 {
            g.edges[e] = Edge { i: e, j: e + 1, k: k[e], alpha: alpha[e] };
        }
        g
    }

    /// Any graph on the four legs: each edge joins two different legs (0-based), gains finite.
    pub fn new(edges: &[Edge]) -> Result<Self> {
        if edges.len() > MAX_EDGES {
            return Err(Error::input(format!("a coupling graph has at most {MAX_EDGES} edges, got {}", edges.len())));
        }
        let mut g = Graph { edges: [Edge { i: 0, j: 1, k: 0.0, alpha: 0.0 }; MAX_EDGES], len: edges.len() };
        for (n, e) in edges.iter().enumerate() {
            if e.i >= LEGS || e.j >= LEGS || e.i == e.j {
                return Err(Error::input(format!("edge {n} joins legs {} and {}: need two different legs in 0..4", e.i, e.j)));
            }
            if !e.k.is_finite() || !e.alpha.is_finite() {
                return Err(Error::input(format!("edge {n} has a non-finite gain k = {} or phase α = {}", e.k, e.alpha)));
            }
            g.edges[n] = *e;
        }
        Ok(g)
    }

    /// The edges, in the order given.
    pub fn edges(&self) -> &[Edge] {
        &self.edges[..self.len]
    }

    /// Change the gain of edge `e` in place (k in 1/s, α in rad). Panics if `e` is out of range.
    pub fn set_gain(&mut self, e: usize, k: f64, alpha: f64) {
        assert!(e < self.len, "edge index {e} out of range 0..{}", self.len);
        self.edges[e].k = k;
        self.edges[e].alpha = alpha;
    }
}

/// Every parameter of the network. μ in 1/s, b dimensionless (frequency shift b·r² in rad/s),
/// ω in rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub mu: f64,
    pub b: f64,
    pub omega: [f64; LEGS],
    pub graph: Graph,
}

impl Params {
    /// The vector field at state `z` (allocation-free).
    #[inline]
    pub fn field(&self, coupling: &[C64; MAX_EDGES], z: &[C64; LEGS]) -> [C64; LEGS] {
        let one_ib = C64::new(1.0, self.b);
        let mut dz = [C64::new(0.0, 0.0); LEGS];
        for n in 0..LEGS {
            let zn = z[n];
            dz[n] = C64::new(self.mu, self.omega[n]) * zn - one_ib * zn.norm_sqr() * zn;
        }
        for (e, c) in self.graph.edges().iter().zip(coupling.iter()) {
            let diff = *c * (z[e.j] - z[e.i]);
            dz[e.i] += diff;
            dz[e.j] -= diff;
        }
        dz
    }

    fn coupling(&self) -> [C64; MAX_EDGES] {
        let mut c = [C64::new(0.0, 0.0); MAX_EDGES];
        for (n, e) in self.graph.edges().iter().enumerate() {
            c[n] = C64::from_polar(e.k, e.alpha);
        }
        c
    }
}

/// Phase φ = θ − b log r of one oscillator (15), in (−π, π]; 0 at the origin.
pub fn phase_of(z: C64, b: f64) -> f64 {
    if z.re == 0.0 && z.im == 0.0 {
        return 0.0;
    }
    if b == 0.0 {
        // atan2 is already in [−π, π]; only −π needs moving (the hot path of the step loop).
        let a = z.im.atan2(z.re);
        return if a <= -std::f64::consts::PI { std::f64::consts::PI } else { a };
    }
    wrap(z.arg() - b * z.norm().ln())
}

/// Phase differences (d12, d23, d34) of four phases, wrapped to (−π, π].
pub fn diffs(phi: [f64; LEGS]) -> [f64; 3] {
    [wrap(phi[0] - phi[1]), wrap(phi[1] - phi[2]), wrap(phi[2] - phi[3])]
}

/// The four-oscillator network: parameters, complex state and time. `Copy`, no heap.
#[derive(Clone, Copy, Debug)]
pub struct Network {
    params: Params,
    coupling: [C64; MAX_EDGES],
    z: [C64; LEGS],
    t: f64,
}

impl Network {
    /// A network with these parameters, every oscillator at rest on its limit cycle radius √μ with
    /// phase 0 (call [`Network::randomize`] or [`Network::set_state`] for other starts).
    pub fn from_params(params: Params) -> Self {
        let r0 = params.mu.max(0.0).sqrt();
        Network { params, coupling: params.coupling(), z: [C64::new(r0, 0.0); LEGS], t: 0.0 }
    }

    /// The network a [`super::Design`] specifies (chain graph), started on the designed lock.
    pub fn new(design: &super::Design) -> Self {
        let mut net = Self::from_params(design.params());
        net.z = design.locked_state();
        net
    }

    /// Parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Replace every parameter in place; the state and time are kept (smooth transitions).
    pub fn set_params(&mut self, params: Params) {
        self.params = params;
        self.coupling = params.coupling();
    }

    /// Take μ, b, ω and the gains of a design; the state and time are kept.
    pub fn set_design(&mut self, design: &super::Design) {
        self.set_params(design.params());
    }

    /// Set the four natural frequencies ω (rad/s), keeping the state.
    pub fn set_omega(&mut self, omega: [f64; LEGS]) {
        self.params.omega = omega;
    }

    /// Add `delta` (rad/s) to every ω: an exact symmetry that changes the rhythm Ω by `delta` and
    /// leaves the phase differences alone (closed-loop speed control).
    pub fn shift_omega(&mut self, delta: f64) {
        for w in &mut self.params.omega {
            *w += delta;
        }
    }

    /// Change gain `k` (1/s) and phase `alpha` (rad) of edge `e`, keeping the state.
    pub fn set_gain(&mut self, e: usize, k: f64, alpha: f64) {
        self.params.graph.set_gain(e, k, alpha);
        self.coupling[e] = C64::from_polar(k, alpha);
    }

    /// Current time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Complex states z_i.
    pub fn state(&self) -> [C64; LEGS] {
        self.z
    }

    /// Set the complex states (time unchanged).
    pub fn set_state(&mut self, z: [C64; LEGS]) {
        self.z = z;
    }

    /// Set the time (s).
    pub fn set_time(&mut self, t: f64) {
        self.t = t;
    }

    /// Independent uniform random states in the disc |z| ≤ 2, seeded; time reset to 0.
    pub fn randomize(&mut self, seed: u64) {
        let mut rng = SplitMix64::new(seed);
        self.randomize_with(&mut rng, 2.0);
    }

    /// Uniform random states in the disc |z| ≤ `radius` from `rng`; time reset to 0.
    pub fn randomize_with(&mut self, rng: &mut SplitMix64, radius: f64) {
        for z in &mut self.z {
            *z = rng.in_disc(radius);
        }
        self.t = 0.0;
    }

    /// ż at the current state.
    pub fn derivative(&self) -> [C64; LEGS] {
        self.params.field(&self.coupling, &self.z)
    }

    /// One classical RK4 step of `dt` seconds. No allocation.
    #[inline]
    pub fn step(&mut self, dt: f64) {
        let p = self.params;
        let c = self.coupling;
        self.rk4(dt, |z| p.field(&c, z));
    }

    /// One classical RK4 step of `dt` seconds of ż = `field`(z).
    #[inline]
    fn rk4(&mut self, dt: f64, field: impl Fn(&[C64; LEGS]) -> [C64; LEGS]) {
        let z0 = self.z;
        let axpy = |a: &[C64; LEGS], h: f64, k: &[C64; LEGS]| {
            let mut out = *a;
            for n in 0..LEGS {
                out[n] += k[n] * h;
            }
            out
        };
        let k1 = field(&z0);
        let k2 = field(&axpy(&z0, 0.5 * dt, &k1));
        let k3 = field(&axpy(&z0, 0.5 * dt, &k2));
        let k4 = field(&axpy(&z0, dt, &k3));
        for n in 0..LEGS {
            self.z[n] = z0[n] + (k1[n] + (k2[n] + k3[n]) * 2.0 + k4[n]) * (dt / 6.0);
        }
        self.t += dt;
    }

    /// [`Network::step`] with sensory feedback: each oscillator's phase velocity gets
    /// δω_i = −σ_i sin(φ_i − φ_c) added (Owaki & Ishiguro's local load feedback, "Tegotae"; with
    /// σ_i ∝ the leg's load, a loaded leg's phase is drawn to φ_c, mid-stance, and held there
    /// while the leg carries weight, and a leg loaded early in its swing is drawn into stance).
    /// The term is i δω_i z_i in ż_i: it rotates z_i, so the amplitude dynamics are untouched.
    /// `sigma` (rad/s) is held over the step.
    pub fn step_with_feedback(&mut self, dt: f64, sigma: [f64; LEGS], phi_c: f64) {
        self.step_modulated(dt, None, sigma, phi_c);
    }

    /// [`Network::step_with_feedback`] with, when `modulation` = (δμ, δω) is given, each
    /// oscillator's own growth rate and natural frequency moved by δμ_i (1/s) and δω_i (rad/s):
    /// ż_i gains (δμ_i + i δω_i) z_i, so an uncoupled oscillator's amplitude settles at
    /// √(μ + δμ_i) and its phase turns δω_i faster (CPG-RL's per-leg amplitude and frequency,
    /// Bellegarda & Ijspeert 2022). With `sigma` all zero there is no load feedback. The
    /// coupling, and so the designed phase locking, is untouched.
    pub fn step_modulated(&mut self, dt: f64, modulation: Option<([f64; LEGS], [f64; LEGS])>, sigma: [f64; LEGS], phi_c: f64) {
        let p = self.params;
        let c = self.coupling;
        let rot = C64::from_polar(1.0, -phi_c);
        let m: Option<[C64; LEGS]> = modulation.map(|(d_mu, d_omega)| std::array::from_fn(|n| C64::new(d_mu[n], d_omega[n])));
        self.rk4(dt, |z| {
            let mut dz = p.field(&c, z);
            for n in 0..LEGS {
                if let Some(m) = &m {
                    dz[n] += m[n] * z[n];
                }
                if sigma[n] != 0.0 {
                    let r = z[n].norm();
                    if r > 0.0 {
                        // sin(φ − φ_c) for b = 0; with b, φ = θ − b ln r.
                        let s = if p.b == 0.0 { (z[n] * rot).im / r } else { (phase_of(z[n], p.b) - phi_c).sin() };
                        dz[n] += C64::new(0.0, -sigma[n] * s) * z[n];
                    }
                }
            }
            dz
        });
    }

    /// Phases φ_i = θ_i − b log r_i (rad, wrapped to (−π, π]).
    pub fn phases(&self) -> [f64; LEGS] {
        let b = self.params.b;
        [phase_of(self.z[0], b), phase_of(self.z[1], b), phase_of(self.z[2], b), phase_of(self.z[3], b)]
    }

    /// Phase differences (d12, d23, d34) in (−π, π].
    pub fn phase_diffs(&self) -> [f64; 3] {
        diffs(self.phases())
    }

    /// Amplitudes r_i = |z_i|.
    pub fn amplitudes(&self) -> [f64; LEGS] {
        self.z.map(|z| (z.re * z.re + z.im * z.im).sqrt())
    }

    /// True when every state component is finite.
    pub fn is_finite(&self) -> bool {
        self.z.iter().all(|z| z.re.is_finite() && z.im.is_finite())
    }
}
