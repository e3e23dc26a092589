//! `quadcpg design`: choose CPG gains and frequencies for a gait (paper section 5, (44)–(49), and
//! the amplitude-exact full-model design of `cpg::design`) and report the margin and every
//! equilibrium of the reduced model (26)–(28) with its eigenvalues of (43). `--json` prints one
//! object (the `Design` fields plus `other_locks`).

use std::f64::consts::PI;

use quadcpg::cpg::request::{parse_triple, WITH_FEEDBACK};
use quadcpg::cpg::{self, Design, DesignRequest, DesignSpec, Method};
use quadcpg::error::{Error, Result};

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
    #[arg(long, default_value_t = cpg::design::DEFAULT_CERTIFY_STARTS, value_name = "N", allow_negative_numbers = true)]
    pub starts: usize,
}

impl SpecArgs {
    /// The library's request of these flags.
    pub fn request(&self, starts: usize) -> Result<DesignRequest> {
        Ok(DesignRequest {
            gait: self.gait.as_deref().map(str::parse).transpose()?,
            target: self.target.as_deref().map(|t| parse_triple("target", t, "rad")).transpose()?,
            k: self.k.as_deref().map(|k| parse_triple("k", k, "1/s")).transpose()?,
            omega1: self.omega1,
            frequency: self.frequency,
            kmax: self.kmax,
            mu: self.mu,
            b: self.b,
            method: self.method.parse::<Method>()?,
            starts,
        })
    }

    /// Merge the flags over the preset's defaults (no design yet), with the default basin check.
    pub fn spec(&self) -> Result<DesignSpec> {
        self.request(cpg::design::DEFAULT_CERTIFY_STARTS)?.spec()
    }
}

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
    let r = args.spec.request(args.starts)?.report()?;
    if args.json {
        // Straight from the struct: the fields in its order (a `Value` would sort them).
        let text = serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(format!("cannot encode the design as JSON: {e}")))?;
        out!("{text}");
    } else {
        out!("{}", report(&r.design, &r.other_locks).trim_end_matches('\n'));
    }
    Ok(())
}
