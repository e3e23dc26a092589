//! The gait designer: from a target (d12*, d23*, d34*) choose the chain gains k and the natural
//! frequencies ω so that the network locks to the target.
//!
//! * [`Method::Paper`] is section 5 of the paper: gains by the sign rule (docs/paper.md §4)
//!   `k_e = sign(cos d*_e)·kmax` — the corner of the box |k_e| ≤ kmax, where the margin of (43) is
//!   largest — then δω by (44)–(46) and ω by (47)–(49); Ω = ω1 − k1 sin d12*. Exact for the
//!   reduced model (26)–(28) only.
//! * [`Method::Exact`] (the default) puts the lock of the *full* network (10)–(13) exactly on the
//!   target: amplitudes from the real parts of the locked-state equations, ω from the imaginary
//!   parts (see [`super::full`]), and reports the margin measured on the full model.
//!
//! **Walks.** Both walks have d23* = ±π/2, where cos d23* = 0 and (43) has a zero eigenvalue for
//! every k. Two routes exist in the full model: asymmetric real gains (k1 ≠ k3) or phase-rotated
//! coupling k_e e^{iα_e}. We use *real* gains. The first-order (phase-reduced) Jacobian with
//! rotations has columns (−(a_e + c_e); a_e above, c_e below) with a_e = k_e cos(α_e − d_e),
//! c_e = k_e cos(α_e + d_e); at d = (π, ±π/2, π) its determinant is −2κ1κ3(a2 + c2) with
//! a2 + c2 = 2 k2 cos α2 cos d23 = 0, so rotation does not lift the degeneracy at first order
//! either: both routes rely on the amplitude dynamics, with margins of order k²/μ. In a quick
//! search at kmax = μ the best rotated coupling gave 0.133 μ against 0.099 μ for real gains —
//! not worth a fourth design parameter per edge, losing the paper's sign rule, and complex δω
//! bookkeeping. Real gains keep `k_phase = 0`, the reduced analysis (43) meaningful for every
//! other edge, and the search small.
//!
//! **Gain search (exact method, no user k).** Start from the sign-rule corner (both signs for an
//! edge with cos d*_e = 0). If every |cos d*_e| ≥ 0.5 and the corner is stable, keep it (the
//! reduced margin is maximal there and the full model agrees to first order). Otherwise seed with
//! the corner and three "one edge at half gain" points per sign pattern, then a greedy pattern
//! search on the magnitudes |k_e|/kmax ∈ [1/16, 1] with step 1/4 halved to 1/32, maximising the
//! full-model margin. Deterministic, ≈ 30 evaluations of ≈ 8 µs for a walk, one for the others.
//!
//! **Units and scaling.** t in s; μ, k, margins in 1/s; ω, Ω in rad/s. The defaults μ = 10 1/s,
//! kmax = 20 1/s do not depend on ω₁: shifting every ω by a constant is an exact symmetry, so k,
//! δω, the amplitudes and the margin are the same for every ω₁ and only Ω = ω₁ + const moves.
//! Scaling μ, kmax (and Ω) by s scales every margin by s (t → t/s); at the defaults the trot
//! locks with a margin ≈ 10 1/s and the walks ≈ 2.7 1/s: a few strides at 1–4 Hz.

use serde::Serialize;
use std::str::FromStr;

use super::full;
use crate::gait::{footfall_of, Gait, GaitOrCustom};
use super::network::{phase_error, Graph, Params, C64, LEGS};
use super::reduced::{self, Equilibrium};
use crate::error::{finite, positive, Error, Result};

/// A lock counts as exponentially stable when its margin exceeds this fraction of μ: smaller
/// positive values are round-off on a zero eigenvalue (a degenerate lock), not a decay.
pub const MIN_MARGIN_FRAC: f64 = 1e-6;

/// Whether a full-model margin (1/s) means an exponentially stable lock for growth rate `mu`.
pub fn is_stable_margin(margin: f64, mu: f64) -> bool {
    margin > MIN_MARGIN_FRAC * mu
}

/// The smallest locked amplitude a design may have, as a fraction of the uncoupled √μ.
pub const MIN_AMPLITUDE_FRAC: f64 = 0.05;
/// Default Stuart–Landau growth rate μ (1/s): amplitudes relax at ≈ 2μ = 20 1/s.
pub const DEFAULT_MU: f64 = 10.0;
/// Default gain bound kmax (1/s).
pub const DEFAULT_KMAX: f64 = 20.0;
/// |cos d*_e| below this counts as zero (the edge is degenerate in (43)).
pub const COS_EPS: f64 = 1e-9;

/// Which design to compute.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Amplitude-corrected design of the full network; margin measured on it.
    #[default]
    Exact,
    /// The paper's reduced design (44)–(49).
    Paper,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Paper => "paper",
        }
    }
}

impl FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "exact" => Ok(Method::Exact),
            "paper" => Ok(Method::Paper),
            _ => Err(Error::input(format!("unknown design method '{s}'; known methods: exact, paper"))),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What to design. All fields public; start from [`DesignSpec::for_gait`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesignSpec {
    /// The gait (gives the name; `target` is authoritative).
    pub gait: GaitOrCustom,
    /// Target phase differences (d12*, d23*, d34*) in rad.
    pub target: [f64; 3],
    /// Gain bound for the automatic choice, 1/s (default 20; unused when `k` is given).
    pub kmax: f64,
    /// ω₁ in rad/s; ignored when `rhythm` is set (see [`DesignSpec::with_omega1`]).
    pub omega1: f64,
    /// The locked rhythm Ω wanted (rad/s): when set, ω₁ is chosen to give it (Ω − ω₁ is a
    /// constant of the design) and `omega1` is ignored. Default `None`: `omega1` as given. Set it
    /// when you mean a stride frequency: for the gallops (d12* ∉ {0, π}) Ω ≠ ω₁ — at the defaults
    /// Ω = ω₁ − 18.3 rad/s (transverse) and ω₁ − 18.7 rad/s (rotary).
    pub rhythm: Option<f64>,
    /// μ in 1/s (default 10).
    pub mu: f64,
    /// b, dimensionless (default 0).
    pub b: f64,
    /// User gains k (1/s); `None` = choose them.
    pub k: Option<[f64; 3]>,
    pub method: Method,
    /// Random starts for the basin check ([`certify`]); 0 = skip it (default). With the exact
    /// method and no user k, a design whose lock does not attract every start is replaced by
    /// the next-best gains that do, if the search found any.
    pub certify_starts: usize,
}

impl DesignSpec {
    /// The defaults for a gait: μ = 10 1/s, kmax = 20 1/s, b = 0, exact method, locked at the
    /// gait's one rhythm ([`Gait::rhythm`], as `run` steps at it: `rhythm` set; `omega1` is
    /// where the designer solves, [`crate::gait::GaitRow::design_omega1`]). A gait with a fixed
    /// design (the paper's) gets its μ, kmax and k; its own ω₁ is [`DesignSpec::paper_example`]'s.
    pub fn for_gait(gait: Gait) -> Self {
        let row = gait.row();
        let mut spec = DesignSpec {
            gait: GaitOrCustom::Preset(gait),
            target: row.target,
            kmax: DEFAULT_KMAX,
            omega1: row.design_omega1,
            rhythm: Some(row.preset.rhythm),
            mu: DEFAULT_MU,
            b: 0.0,
            k: None,
            method: Method::Exact,
            certify_starts: 0,
        };
        if let Some(f) = row.design {
            spec.mu = f.mu;
            spec.kmax = f.kmax;
            spec.k = Some(f.k);
        }
        spec
    }

    /// The paper's example (33)–(35) exactly, in its dimensionless time: μ = 1, b = 0,
    /// k = (−0.5, 0.5, −0.5), ω₁ = 0.5.
    pub fn paper_example() -> Self {
        DesignSpec::for_gait(Gait::Paper).with_omega1(Gait::Paper.row().design_omega1)
    }

    /// A custom target (rad) with the default parameters (at the trot's rhythm).
    pub fn from_target(target: [f64; 3]) -> Self {
        DesignSpec { gait: GaitOrCustom::Custom, target, ..Self::for_gait(Gait::Trot) }
    }

    /// This spec at ω₁ = `omega1` rad/s (the rhythm then follows from the design).
    pub fn with_omega1(mut self, omega1: f64) -> Self {
        self.omega1 = omega1;
        self.rhythm = None;
        self
    }

    fn validate(&self) -> Result<()> {
        for (n, d) in ["d12*", "d23*", "d34*"].iter().zip(self.target) {
            finite(&format!("target {n}"), d)?;
        }
        positive("kmax", self.kmax)?;
        positive("mu", self.mu)?;
        finite("b", self.b)?;
        finite("omega1", self.omega1)?;
        if let Some(w) = self.rhythm {
            positive("locked frequency Ω", w)?;
        }
        // The certificate integrates with a step of 0.05 / (the fastest rate): its cost grows
        // with ω, without bound as ω does (ω₁ = 1e308 once never ended).
        for (name, w) in [("omega1", Some(self.omega1)), ("locked frequency Ω", self.rhythm)] {
            if let Some(w) = w.filter(|w| w.abs() > MAX_RATE) {
                return Err(Error::field(name, format!("must be within ±{MAX_RATE} rad/s (1.6 kHz, beyond any stride), got {w}")));
            }
        }
        if let Some(k) = self.k {
            for (e, v) in k.iter().enumerate() {
                finite(&format!("k{}", e + 1), *v)?;
                if *v == 0.0 {
                    return Err(Error::input(format!(
                        "k{} = 0 leaves the chain disconnected (det(LK) = 4 k1 k2 k3 = 0): every gain must be nonzero",
                        e + 1
                    )));
                }
            }
        }
        Ok(())
    }
}

impl Default for DesignSpec {
    fn default() -> Self {
        Self::for_gait(Gait::Trot)
    }
}

/// A finished design: every number needed to run the network, and its analysis.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Design {
    pub gait: GaitOrCustom,
    pub method: Method,
    /// Target phase differences (rad), as given.
    pub target: [f64; 3],
    /// Footfall fractions (LF, RF, LH, RH) of the target.
    pub footfall: [f64; 4],
    /// μ (1/s).
    pub mu: f64,
    pub b: f64,
    /// Gain bound used by the search (1/s).
    pub kmax: f64,
    /// Chain gains k1, k2, k3 (1/s).
    pub k: [f64; 3],
    /// Coupling phase α_e (rad): the term is k_e e^{iα_e}(z_j − z_i); zero for this designer.
    pub k_phase: [f64; 3],
    /// δω12, δω23, δω34 = ω1 − ω2, ω2 − ω3, ω3 − ω4 (rad/s).
    pub delta_omega: [f64; 3],
    /// ω1..ω4 (rad/s).
    pub omega: [f64; 4],
    /// ω₁ (rad/s).
    pub omega1: f64,
    /// Ω, the locked rhythm (rad/s): of the full network's lock (both methods).
    pub locked_frequency: f64,
    /// Full-model margin at the lock: −max Re λ over the non-symmetry eigenvalues (1/s); NaN
    /// (JSON null) if the paper design has no lock near its target.
    pub margin: f64,
    /// Reduced-model margin at the target: −max Re λ(A*) of (43) (1/s).
    pub margin_reduced: f64,
    /// Amplitudes r1..r4 of the full network's lock.
    pub amplitudes: [f64; 4],
    /// Phase differences of the full network's lock (rad): the target for the exact method.
    pub lock_phase_diffs: [f64; 3],
    /// Largest |lock − target| (rad, on the circle).
    pub lock_error: f64,
    /// Full-model eigenvalues at the lock without the symmetry's zero, `[re, im]`, by Re descending.
    pub full_eigenvalues: Vec<[f64; 2]>,
    /// Every equilibrium of the reduced model (26)–(28) for these k (target first).
    pub equilibria: Vec<Equilibrium>,
    /// The target is the only stable equilibrium of the reduced model.
    pub unique_stable_reduced: bool,
    /// The full network's lock is exponentially stable (margin > 0).
    pub stable: bool,
    /// Locked state at t = 0 (leg 1 at θ = 0), `[re, im]` per leg.
    pub locked_state: [[f64; 2]; 4],
    /// The basin check, when asked for (`certify_starts > 0`): how many random starts the full
    /// network carried to the target.
    pub basin: Option<Basin>,
}

/// Result of [`certify`]: the full network integrated from random starts (uniform in the disc
/// |z| ≤ 2, as `quadcpg cpg`), each for 20 e-folding times of the margin (at most 200 s).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Basin {
    pub starts: usize,
    /// Starts that ended within [`BASIN_TOL`] rad of the target.
    pub locked: usize,
    /// locked / starts.
    pub fraction: f64,
    /// Largest final phase error over the starts (rad).
    pub worst_error: f64,
    /// Final phase differences of the worst start (rad): another attractor, if it did not lock.
    pub worst_phase_diffs: [f64; 3],
    /// Integration time per start (s).
    pub duration_s: f64,
}

/// Largest |ω₁| and |Ω| a design takes, rad/s: 1.6 kHz, far beyond any stride (a trot steps at
/// 2.5 Hz) and beyond what a control loop samples (the run's rhythm bound at a 1e-6 s timestep
/// is 6.3e5 rad/s / 10); it keeps the certificate's integration bounded.
pub const MAX_RATE: f64 = 1.0e4;

/// A start counts as locked when its final phase error is below this (rad).
pub const BASIN_TOL: f64 = 1e-3;

/// Integrate the designed network from `starts` random starts (seeded) and count those that lock.
/// A positive margin only says the lock attracts its neighbourhood; this measures how far.
pub fn certify(d: &Design, starts: usize, seed: u64) -> Basin {
    let rate = d.omega.iter().chain(d.k.iter()).fold(d.mu, |m, x| m.max(x.abs()));
    let dt = (0.05 / rate).min(1e-2);
    let duration = if d.margin.is_finite() && d.margin > 0.0 { (20.0 / d.margin).min(200.0) } else { 200.0 };
    let steps = (duration / dt).ceil() as usize;
    let mut net = super::Network::new(d);
    let mut rng = super::SplitMix64::new(seed);
    let (mut locked, mut worst, mut worst_d) = (0, 0.0f64, d.target);
    for _ in 0..starts {
        net.randomize_with(&mut rng, 2.0);
        for _ in 0..steps {
            net.step(dt);
        }
        let pd = net.phase_diffs();
        let err = phase_error(pd, d.target);
        let err = if err.is_finite() { err } else { f64::INFINITY };
        if err < BASIN_TOL {
            locked += 1;
        }
        if err >= worst {
            worst = err;
            worst_d = pd;
        }
    }
    Basin {
        starts,
        locked,
        fraction: if starts > 0 { locked as f64 / starts as f64 } else { f64::NAN },
        worst_error: worst,
        worst_phase_diffs: worst_d,
        duration_s: steps as f64 * dt,
    }
}

impl Design {
    /// Network parameters (chain graph).
    pub fn params(&self) -> Params {
        Params { mu: self.mu, b: self.b, omega: self.omega, graph: Graph::chain(self.k, self.k_phase) }
    }

    /// The full network's locked state at t = 0.
    pub fn locked_state(&self) -> [C64; LEGS] {
        self.locked_state.map(|[re, im]| C64::new(re, im))
    }

    /// Ω − ω₁: constant for a design, whatever ω₁ (rad/s).
    pub fn frequency_offset(&self) -> f64 {
        self.locked_frequency - self.omega1
    }

    /// The ω₁ that gives locked rhythm `big_omega` (rad/s).
    pub fn omega1_for(&self, big_omega: f64) -> f64 {
        big_omega - self.frequency_offset()
    }

    /// The same design at another ω₁ (every ω and Ω shifted; exact symmetry). Rejects Ω ≤ 0.
    pub fn with_omega1(&self, omega1: f64) -> Result<Design> {
        finite("omega1", omega1)?;
        let shift = omega1 - self.omega1;
        let mut d = self.clone();
        d.omega1 = omega1;
        d.omega = self.omega.map(|w| w + shift);
        d.locked_frequency += shift;
        check_rhythm(&d)?;
        Ok(d)
    }
}

fn check_rhythm(d: &Design) -> Result<()> {
    if d.locked_frequency > 0.0 {
        return Ok(());
    }
    Err(Error::input(format!(
        "locked frequency Ω = {:.4} rad/s must be > 0: with these gains Ω = ω1 {:+.4} rad/s, so ω1 must exceed {:.4} rad/s (got {:.4})",
        d.locked_frequency,
        d.frequency_offset(),
        -d.frequency_offset(),
        d.omega1
    )))
}

fn edge_name(e: usize) -> &'static str {
    ["d12*", "d23*", "d34*"][e]
}

/// Design k and ω for `spec`. Errors are bad input (exit 2): non-finite numbers, kmax or μ ≤ 0,
/// a target the method cannot make stable (with the reason), or Ω ≤ 0.
pub fn design(spec: &DesignSpec) -> Result<Design> {
    spec.validate()?;
    let d = match spec.method {
        Method::Paper => design_paper(spec)?,
        Method::Exact => design_exact(spec)?,
    };
    let mut d = match spec.rhythm {
        Some(w) => d.with_omega1(d.omega1_for(w))?,
        None => {
            check_rhythm(&d)?;
            d
        }
    };
    if spec.certify_starts > 0 && d.basin.is_none() {
        d.basin = Some(certify(&d, spec.certify_starts, CERTIFY_SEED));
    }
    Ok(d)
}

fn sign_rule(spec: &DesignSpec) -> Result<[f64; 3]> {
    let mut k = [0.0; 3];
    for e in 0..3 {
        let c = spec.target[e].cos();
        if c.abs() < COS_EPS {
            return Err(Error::input(format!(
                "{} = {:.4} rad makes cos {} = 0: the reduced design has a zero eigenvalue for every k; use --method exact",
                edge_name(e),
                spec.target[e],
                edge_name(e)
            )));
        }
        k[e] = c.signum() * spec.kmax;
    }
    Ok(k)
}

fn design_paper(spec: &DesignSpec) -> Result<Design> {
    let k = match spec.k {
        Some(k) => k,
        None => sign_rule(spec)?,
    };
    let dw = reduced::delta_omega(spec.target, k);
    let omega = reduced::omegas(spec.omega1, dw);
    let big_omega = reduced::locked_frequency(spec.omega1, spec.target, k);
    let params = Params { mu: spec.mu, b: spec.b, omega, graph: Graph::chain(k, [0.0; 3]) };
    let (lock_d, amps, freq, state, eig) = match full::find_lock(&params, spec.target, big_omega) {
        Some(l) => (l.phase_diffs, l.amplitudes, l.frequency, l.state, full::lock_eigenvalues(&params, &l.state, l.frequency)),
        None => {
            let r = [spec.mu.sqrt(); LEGS];
            (spec.target, r, big_omega, full::locked_state(spec.b, spec.target, &r), [(f64::NAN, f64::NAN); 7])
        }
    };
    Ok(finish(spec, k, dw, omega, freq, amps, lock_d, state, eig))
}

/// Full-model evaluation of real chain gains k at the target: amplitudes, ω − Ω, margin.
#[derive(Clone)]
struct Eval {
    k: [f64; 3],
    r: [f64; LEGS],
    offsets: [f64; LEGS],
    margin: f64,
}

fn evaluate(spec: &DesignSpec, k: [f64; 3], guess: Option<[f64; LEGS]>) -> Option<Eval> {
    let mut p = Params { mu: spec.mu, b: spec.b, omega: [0.0; LEGS], graph: Graph::chain(k, [0.0; 3]) };
    let r = full::amplitudes_near(&p, spec.target, guess)?;
    // A "lock" with an amplitude near zero is amplitude death (the coupling quenches that
    // oscillator), not a gait: its margin measures the decay to rest.
    if r.iter().any(|&x| !(x >= MIN_AMPLITUDE_FRAC * spec.mu.sqrt())) {
        return None;
    }
    let offsets = full::frequency_offsets(&p, spec.target, &r);
    p.omega = offsets; // the frame rotating at Ω: ω_j − Ω
    let w = full::locked_state(spec.b, spec.target, &r);
    let margin = full::lock_margin(&p, &w, 0.0);
    margin.is_finite().then_some(Eval { k, r, offsets, margin })
}

fn better(a: &Option<Eval>, b: &Option<Eval>) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => x.margin > y.margin,
        (Some(_), None) => true,
        _ => false,
    }
}

/// The gain search documented at the top of this module.
fn search_gains(spec: &DesignSpec, tried: &mut Vec<Eval>) -> Option<Eval> {
    let mut evaluate = |spec: &DesignSpec, k: [f64; 3], guess: Option<[f64; LEGS]>| {
        let e = evaluate(spec, k, guess);
        if let Some(x) = e.as_ref().filter(|x| is_stable_margin(x.margin, spec.mu)) {
            tried.push(x.clone());
        }
        e
    };
    let cos = spec.target.map(f64::cos);
    let free: Vec<usize> = (0..3).filter(|&e| cos[e].abs() < COS_EPS).collect();
    let mut best: Option<Eval> = None;
    let mut best_signs = [1.0; 3];
    let patterns = 1usize << free.len();
    for pat in 0..patterns {
        let mut s = cos.map(f64::signum);
        for (n, &e) in free.iter().enumerate() {
            s[e] = if pat & (1 << n) == 0 { 1.0 } else { -1.0 };
        }
        let cand = evaluate(spec, s.map(|x| x * spec.kmax), None);
        if better(&cand, &best) {
            best = cand;
            best_signs = s;
        }
    }
    let near_degenerate = cos.iter().any(|c| c.abs() < 0.5);
    if !near_degenerate && best.as_ref().is_some_and(|b| is_stable_margin(b.margin, spec.mu)) {
        return best;
    }
    // Seeds: one edge at half gain, for the best sign pattern (every pattern if none has a lock).
    let pats: Vec<[f64; 3]> = if best.is_some() {
        vec![best_signs]
    } else {
        (0..patterns)
            .map(|pat| {
                let mut s = cos.map(f64::signum);
                for (n, &e) in free.iter().enumerate() {
                    s[e] = if pat & (1 << n) == 0 { 1.0 } else { -1.0 };
                }
                s
            })
            .collect()
    };
    for s in pats {
        for half in 0..3 {
            let mut m = [1.0; 3];
            m[half] = 0.5;
            let cand = evaluate(spec, std::array::from_fn(|e| s[e] * m[e] * spec.kmax), None);
            if better(&cand, &best) {
                best = cand;
                best_signs = s;
            }
        }
    }
    let mut cur = best?;
    let mut m = std::array::from_fn::<f64, 3, _>(|e| cur.k[e].abs() / spec.kmax);
    let mut h = 0.25;
    while h >= 1.0 / 32.0 {
        let mut improved = false;
        for e in 0..3 {
            for dir in [-1.0, 1.0] {
                let mut t = m;
                t[e] = (t[e] + dir * h).clamp(1.0 / 16.0, 1.0);
                if t[e] == m[e] {
                    continue;
                }
                if let Some(c) = evaluate(spec, std::array::from_fn(|q| best_signs[q] * t[q] * spec.kmax), Some(cur.r)) {
                    if c.margin > cur.margin {
                        cur = c;
                        m = t;
                        improved = true;
                    }
                }
            }
        }
        if !improved {
            h *= 0.5;
        }
    }
    Some(cur)
}

fn design_exact(spec: &DesignSpec) -> Result<Design> {
    let ev = match spec.k {
        Some(k) => evaluate(spec, k, None).ok_or_else(|| {
            Error::input(format!(
                "gains k = ({}, {}, {}) admit no full-network lock at the target (an amplitude is driven to zero or below {:.2} sqrt(mu)); lower |k| or raise mu",
                k[0], k[1], k[2], MIN_AMPLITUDE_FRAC
            ))
        })?,
        None => {
            let mut tried = Vec::new();
            let best = search_gains(spec, &mut tried);
            match best {
                Some(b) if is_stable_margin(b.margin, spec.mu) => {
                    if spec.certify_starts > 0 {
                        // `tried` holds every stable evaluation of the search, `b` among them.
                        return Ok(certified_choice(spec, tried));
                    }
                    b
                }
                other => {
                    let why = match other {
                        None => "no gain tried gives a lock with oscillating legs".to_string(),
                        Some(b) if b.margin.abs() <= MIN_MARGIN_FRAC * spec.mu => format!(
                            "the best lock found is degenerate (margin {:.1e} 1/s: a zero eigenvalue, which more gain does not lift)",
                            b.margin
                        ),
                        Some(b) => format!("best full-model margin {:.3e} 1/s; raise kmax or mu", b.margin),
                    };
                    return Err(Error::input(format!(
                        "target ({:.4}, {:.4}, {:.4}) rad cannot be made stable with real gains |k| <= kmax = {}: {why}",
                        spec.target[0], spec.target[1], spec.target[2], spec.kmax
                    )));
                }
            }
        }
    };
    Ok(build_exact(spec, &ev))
}

/// Random starts of the basin check where one is asked for by default (`quadcpg design`, `cpg`).
pub const DEFAULT_CERTIFY_STARTS: usize = 64;
/// Candidates certified at most, best margin first.
const CERTIFY_CANDIDATES: usize = 8;
/// Seed of the basin check's random starts.
pub const CERTIFY_SEED: u64 = 0x5eed;

/// Of the stable gains the search evaluated (`tried`, the best among them), those with the
/// largest margin whose lock attracts every random start; if none of the best
/// [`CERTIFY_CANDIDATES`] does, the one that attracts most (its basin says so).
fn certified_choice(spec: &DesignSpec, mut tried: Vec<Eval>) -> Design {
    tried.sort_by(|a, b| b.margin.total_cmp(&a.margin));
    tried.dedup_by(|a, b| a.k == b.k);
    let mut chosen: Option<Design> = None;
    for ev in tried.iter().take(CERTIFY_CANDIDATES) {
        let mut d = build_exact(spec, ev);
        let basin = certify(&d, spec.certify_starts, CERTIFY_SEED);
        let full = basin.locked == basin.starts;
        let better = chosen.as_ref().and_then(|c| c.basin.as_ref()).is_none_or(|c| basin.locked > c.locked);
        d.basin = Some(basin);
        if better {
            chosen = Some(d);
        }
        if full {
            break;
        }
    }
    chosen.expect("at least one candidate")
}

fn build_exact(spec: &DesignSpec, ev: &Eval) -> Design {
    // Ω from ω1: ω1 = Ω + offset1.
    let big_omega = spec.omega1 - ev.offsets[0];
    let omega = ev.offsets.map(|o| big_omega + o);
    let dw = [omega[0] - omega[1], omega[1] - omega[2], omega[2] - omega[3]];
    let params = Params { mu: spec.mu, b: spec.b, omega, graph: Graph::chain(ev.k, [0.0; 3]) };
    let state = full::locked_state(spec.b, spec.target, &ev.r);
    let eig = full::lock_eigenvalues(&params, &state, big_omega);
    finish(spec, ev.k, dw, omega, big_omega, ev.r, spec.target, state, eig)
}

#[allow(clippy::too_many_arguments)]
fn finish(
    spec: &DesignSpec,
    k: [f64; 3],
    dw: [f64; 3],
    omega: [f64; 4],
    big_omega: f64,
    amplitudes: [f64; 4],
    lock_d: [f64; 3],
    state: [C64; 4],
    eig: [(f64, f64); 7],
) -> Design {
    let equilibria = reduced::equilibria(spec.target, k);
    let unique = equilibria.iter().all(|q| q.stable == q.is_target);
    let margin = -eig[0].0;
    Design {
        gait: spec.gait,
        method: spec.method,
        target: spec.target,
        footfall: footfall_of(spec.target),
        mu: spec.mu,
        b: spec.b,
        kmax: spec.kmax,
        k,
        k_phase: [0.0; 3],
        delta_omega: dw,
        omega,
        omega1: spec.omega1,
        locked_frequency: big_omega,
        margin,
        margin_reduced: reduced::margin(spec.target, k),
        amplitudes,
        lock_phase_diffs: lock_d,
        lock_error: phase_error(lock_d, spec.target),
        full_eigenvalues: eig.iter().map(|&(re, im)| [re, im]).collect(),
        equilibria,
        unique_stable_reduced: unique,
        stable: is_stable_margin(margin, spec.mu),
        locked_state: state.map(|z| [z.re, z.im]),
        basin: None,
    }
}

/// A lock of the full network other than the target, found from a reduced equilibrium.
#[derive(Clone, Debug, Serialize)]
pub struct OtherLock {
    /// Phase differences (rad).
    pub phase_diffs: [f64; 3],
    /// Locked rhythm (rad/s).
    pub frequency: f64,
    /// Full-model margin (1/s); negative = unstable.
    pub margin: f64,
    pub stable: bool,
}

/// Locks of the full network near each reduced equilibrium except the target's, deduplicated.
pub fn other_locks(d: &Design) -> Vec<OtherLock> {
    let p = d.params();
    let mut out: Vec<OtherLock> = Vec::new();
    for q in d.equilibria.iter().filter(|q| !q.is_target) {
        let Some(l) = full::find_lock(&p, q.phase_diffs, d.locked_frequency) else { continue };
        if phase_error(l.phase_diffs, d.lock_phase_diffs) < 1e-6
            || out.iter().any(|o| phase_error(o.phase_diffs, l.phase_diffs) < 1e-6)
        {
            continue;
        }
        let margin = full::lock_margin(&p, &l.state, l.frequency);
        out.push(OtherLock { phase_diffs: l.phase_diffs, frequency: l.frequency, margin, stable: is_stable_margin(margin, p.mu) });
    }
    out
}
