//! `quadcpg design`: choose CPG gains and frequencies for a gait (paper section 5, (44)–(49), and
//! the amplitude-exact full-model design of `cpg::design`) and report the margin and every
//! equilibrium of the reduced model (26)–(28) with its eigenvalues of (43). `--json` prints one
//! object (the `Design` fields plus `other_locks`).

use serde::Serialize;
use std::f64::consts::PI;

use crate::cpg::{self, Design, DesignSpec, Method};
use crate::gait::{Gait, GaitOrCustom};
use crate::error::{Error, Result};

/// The flags that define a design; shared by `design` and `cpg`.
#[derive(clap::Args, Debug, Clone)]
pub struct SpecArgs {
    /// Gait preset: walk, walk-diagonal, trot, pace, bound, gallop-transverse, gallop-rotary,
    /// pronk, paper. Default trot. With --target the preset only supplies defaults (μ, ω₁, k)
    /// and the gait is reported as "custom".
    #[arg(long, value_name = "NAME")]
    pub gait: Option<String>,
    /// Custom target phase differences d12,d23,d34 in rad; `pi` is understood (e.g. pi,pi/2,pi).
    #[arg(long, allow_hyphen_values = true, value_name = "D12,D23,D34")]
    pub target: Option<String>,
    /// Chain gains k1,k2,k3 (1/s) instead of the automatic choice.
    #[arg(long, allow_hyphen_values = true, value_name = "K1,K2,K3")]
    pub k: Option<String>,
    /// ω₁ (rad/s); Ω = ω₁ + a constant of the design. Without --omega1 and --frequency, the
    /// design asks for Ω = the gait's rhythm, the one `run` steps at (walk 1.75 Hz, trot and
    /// paper 2.5, pace 3.5, bound 4.5, gallops 4, pronk 3). The paper's own example is
    /// `--gait paper --omega1 0.5` (its dimensionless time).
    #[arg(long, allow_hyphen_values = true, value_name = "RAD_PER_S")]
    pub omega1: Option<f64>,
    /// Locked rhythm Ω wanted (rad/s); ω₁ is derived. Conflicts with --omega1.
    #[arg(long, allow_hyphen_values = true, value_name = "RAD_PER_S", conflicts_with = "omega1")]
    pub frequency: Option<f64>,
    /// Gain bound for the automatic choice (1/s) [default: 20; paper: 0.5].
    #[arg(long, allow_hyphen_values = true, value_name = "PER_S")]
    pub kmax: Option<f64>,
    /// Stuart–Landau μ (1/s) [default: 10; paper: 1].
    #[arg(long, allow_hyphen_values = true, value_name = "PER_S")]
    pub mu: Option<f64>,
    /// Stuart–Landau b (dimensionless) [default: 0].
    #[arg(long, allow_hyphen_values = true)]
    pub b: Option<f64>,
    /// exact (full-network lock on target, default) or paper (reduced design (44)–(49)).
    #[arg(long, default_value = "exact", value_name = "exact|paper")]
    pub method: String,
}

/// `quadcpg design` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct DesignArgs {
    #[command(flatten)]
    pub spec: SpecArgs,
    /// Print one JSON object instead of the report.
    #[arg(long)]
    pub json: bool,
    /// Random starts of the basin check: the full network is integrated from each (|z| <= 2)
    /// and must end on the target; with automatic gains, the best-margin gains that pass are
    /// chosen. 0 skips the check.
    #[arg(long, default_value_t = cpg::design::DEFAULT_CERTIFY_STARTS, value_name = "N")]
    pub starts: usize,
}

/// A number, or a multiple of π: `pi`, `-pi/2`, `0.25pi`, `3*pi/4`.
pub fn parse_number(s: &str) -> Option<f64> {
    let s = s.trim();
    if let Ok(v) = s.parse::<f64>() {
        return Some(v);
    }
    let (pre, post) = s.split_once("pi")?;
    let pre = pre.trim().trim_end_matches('*').trim();
    let factor = match pre {
        "" | "+" => 1.0,
        "-" => -1.0,
        p => p.parse::<f64>().ok()?,
    };
    let post = post.trim();
    let div = if post.is_empty() { 1.0 } else { post.strip_prefix('/')?.trim().parse::<f64>().ok()? };
    Some(factor * PI / div)
}

/// Three comma-separated numbers for flag `flag`.
pub fn parse_triple(flag: &str, s: &str, unit: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').collect();
    let bad = || Error::input(format!("--{flag}: expected three comma-separated numbers in {unit}, e.g. 3.1416,0,3.1416; got '{s}'"));
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = parse_number(p).ok_or_else(bad)?;
        if !o.is_finite() {
            return Err(Error::input(format!("--{flag}: every value must be finite, got '{s}'")));
        }
    }
    Ok(out)
}

impl SpecArgs {
    /// Merge the flags over the preset's defaults (no design yet).
    pub fn spec(&self) -> Result<DesignSpec> {
        let gait: Gait = match &self.gait {
            Some(name) => name.parse()?,
            None => Gait::Trot,
        };
        let mut spec = DesignSpec::for_gait(gait);
        if let Some(t) = &self.target {
            let t = parse_triple("target", t, "rad")?;
            spec.gait = GaitOrCustom::Custom;
            spec.target = t;
        }
        if let Some(k) = &self.k {
            spec.k = Some(parse_triple("k", k, "1/s")?);
        }
        if let Some(w) = self.omega1 {
            spec.omega1 = w;
            spec.rhythm = None;
        }
        if let Some(w) = self.frequency {
            spec.rhythm = Some(w);
        }
        if let Some(v) = self.kmax {
            spec.kmax = v;
        }
        if let Some(v) = self.mu {
            spec.mu = v;
        }
        if let Some(v) = self.b {
            spec.b = v;
        }
        spec.method = self.method.parse::<Method>()?;
        spec.certify_starts = cpg::design::DEFAULT_CERTIFY_STARTS;
        Ok(spec)
    }

    /// Merge and design.
    pub fn design(&self) -> Result<Design> {
        cpg::design(&self.spec()?)
    }
}

#[derive(Serialize)]
struct JsonOut<'a> {
    #[serde(flatten)]
    design: &'a Design,
    other_locks: Vec<cpg::OtherLock>,
    /// What the certificate covers once sensory feedback is on (a run's `[feedback]`).
    with_feedback: &'static str,
}

/// What the certificate (stability, margin, basin) still says with load feedback on.
pub const WITH_FEEDBACK: &str = "the certificate is for the network alone (feedback off: a run's network is exactly this one); \
with load feedback each leg's extra phase velocity is a function of its own phase and load: when every leg's load is the same \
function of its own phase the pattern stays locked on average, wobbling within a cycle (tested on stance-load profiles: trot \
and pace at gain 0.2, the transverse gallop at 1.5, within 0.015 rad of the target on average and 0.1 rad at any instant); \
larger gains and unequal loads can shift it (a walk at 0.5: 0.028 rad); on the robot the footfalls are measured, not guaranteed";

fn v3(v: [f64; 3]) -> String {
    format!("({:9.4}, {:9.4}, {:9.4})", v[0], v[1], v[2])
}

fn v4(v: [f64; 4]) -> String {
    format!("({:9.4}, {:9.4}, {:9.4}, {:9.4})", v[0], v[1], v[2], v[3])
}

fn over_pi(v: [f64; 3]) -> String {
    format!("({:6.3}, {:6.3}, {:6.3})", v[0] / PI, v[1] / PI, v[2] / PI)
}

/// The human-readable report.
pub fn report(d: &Design, others: &[cpg::OtherLock]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let how = match d.method {
        Method::Exact => "exact: the full Stuart-Landau network locks on the target",
        Method::Paper => "paper: reduced phase model, (44)-(49)",
    };
    let _ = writeln!(s, "gait {} — method {how}", d.gait);
    let _ = writeln!(s, "target d12,d23,d34    {} rad = {} π", v3(d.target), over_pi(d.target));
    let _ = writeln!(s, "footfall LF,RF,LH,RH  {}", v4(d.footfall));
    let _ = writeln!(s, "mu = {} 1/s, b = {}, kmax = {} 1/s", d.mu, d.b, d.kmax);
    let _ = writeln!(s, "gains k               {} 1/s   (k_phase {} rad)", v3(d.k), v3(d.k_phase));
    let _ = writeln!(s, "delta_omega           {} rad/s", v3(d.delta_omega));
    let _ = writeln!(s, "omega                 {} rad/s", v4(d.omega));
    let _ = writeln!(
        s,
        "locked frequency      Ω = {:.4} rad/s ({:.4} Hz) = ω1 {:+.4} rad/s",
        d.locked_frequency,
        d.locked_frequency / std::f64::consts::TAU,
        d.frequency_offset()
    );
    let _ = writeln!(s, "amplitudes r          {}", v4(d.amplitudes));
    if d.stable {
        let strides = d.locked_frequency / std::f64::consts::TAU / d.margin;
        let _ = writeln!(s, "margin (full model)   {:.4} 1/s  (1/margin = {:.4} s = {:.2} strides)", d.margin, 1.0 / d.margin, strides);
    } else {
        let _ = writeln!(s, "margin (full model)   {:.4} 1/s  (not stable: a perturbation grows or does not decay)", d.margin);
    }
    let _ = writeln!(s, "margin (reduced, 43)  {:.4} 1/s", d.margin_reduced);
    let _ = writeln!(s, "full-model lock       {} rad, error {:.2e} rad", v3(d.lock_phase_diffs), d.lock_error);
    let ev: Vec<String> = d.full_eigenvalues.iter().map(|[re, im]| if *im == 0.0 { format!("{re:.4}") } else { format!("{re:.4}{im:+.4}i") }).collect();
    let _ = writeln!(s, "full-model eigenvalues (phase-symmetry zero dropped): {}", ev.join(", "));
    let _ = writeln!(s, "equilibria of the reduced model (26)-(28), eigenvalues of (43):");
    for q in &d.equilibria {
        let stab = match q.stability {
            cpg::Stability::Saddle => format!("saddle, {} unstable", q.unstable_directions),
            other => other.to_string(),
        };
        let _ = writeln!(
            s,
            "  d/π = {}  λ = {}  {}{}",
            over_pi(q.phase_diffs),
            v3(q.eigenvalues_re),
            stab,
            if q.is_target { "   <- target" } else { "" }
        );
    }
    if others.is_empty() {
        let _ = writeln!(s, "other locks of the full network near those equilibria: none found");
    } else {
        let _ = writeln!(s, "other locks of the full network near those equilibria:");
        for o in others {
            let _ = writeln!(s, "  d/π = {}  margin {:.4} 1/s  {}", over_pi(o.phase_diffs), o.margin, if o.stable { "STABLE" } else { "unstable" });
        }
    }
    let verdict = match (d.stable, d.unique_stable_reduced) {
        (true, true) => "target lock exponentially stable in the full network; unique stable equilibrium of the reduced model",
        (true, false) => "target lock exponentially stable in the full network (the reduced model alone does not decide it)",
        (false, _) => "WARNING: the target lock is NOT stable in the full network",
    };
    let mut verdict = verdict.to_string();
    if let Some(b) = &d.basin {
        let _ = writeln!(
            s,
            "basin check           {}/{} random starts (|z| <= 2, {:.1} s each) locked within {:.0e} rad; worst error {:.2e} rad{}",
            b.locked,
            b.starts,
            b.duration_s,
            cpg::design::BASIN_TOL,
            b.worst_error,
            if b.locked < b.starts { format!(", at d/π = {}", over_pi(b.worst_phase_diffs)) } else { String::new() }
        );
        if d.stable && b.locked < b.starts {
            verdict = format!(
                "WARNING: the target lock is stable but does not attract every start: {} of {} went to another attractor (e.g. d/π = {})",
                b.starts - b.locked,
                b.starts,
                over_pi(b.worst_phase_diffs)
            );
        } else if d.stable {
            verdict.push_str("; attracts every random start tried");
        }
    }
    let _ = writeln!(s, "verdict: {verdict}");
    let _ = writeln!(s, "with feedback: {WITH_FEEDBACK}");
    s
}

/// Run `quadcpg design`.
pub fn execute(args: &DesignArgs) -> Result<()> {
    let (d, others) = designed(args)?;
    if args.json {
        // Straight from the struct: the fields in its order (a `Value` would sort them).
        let text = serde_json::to_string_pretty(&JsonOut { design: &d, other_locks: others, with_feedback: WITH_FEEDBACK })
            .map_err(|e| Error::runtime(format!("cannot encode the design as JSON: {e}")))?;
        out!("{text}");
    } else {
        out!("{}", report(&d, &others).trim_end_matches('\n'));
    }
    Ok(())
}

fn designed(args: &DesignArgs) -> Result<(Design, Vec<cpg::OtherLock>)> {
    if args.starts > 100_000 {
        return Err(Error::input(format!("--starts: at most 100000, got {}", args.starts)));
    }
    let mut spec = args.spec.spec()?;
    spec.certify_starts = args.starts;
    let d = cpg::design(&spec)?;
    let others = cpg::other_locks(&d);
    Ok((d, others))
}

/// The `design --json` object of `args` (what the Python package's `design` returns).
pub fn design_json(args: &DesignArgs) -> Result<serde_json::Value> {
    let (d, others) = designed(args)?;
    serde_json::to_value(JsonOut { design: &d, other_locks: others, with_feedback: WITH_FEEDBACK })
        .map_err(|e| Error::runtime(format!("cannot encode the design as JSON: {e}")))
}
