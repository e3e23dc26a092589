//! `quadcpg tune`: flags → [`TuneSpec`] → [`experiment::tune`](quadcpg::experiment::tune) → one
//! line (or `--json`), with the command that reproduces the found ω₁.

use clap::Args;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::tune::{tune, TuneSpec, DEFAULT_POINTS, DEFAULT_TOLERANCE};
use quadcpg::spec::{OmegaPair, RunSpec};

/// `quadcpg tune` arguments.
#[derive(Args, Debug, Clone)]
pub struct TuneArgs {
    /// Gait preset.
    #[arg(long, value_name = "NAME", default_value = "trot", value_parser = clap::value_parser!(quadcpg::gait::Gait))]
    pub gait: quadcpg::gait::Gait,
    /// Wanted mean forward speed, m/s (required).
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Simulated time per trial, s [default: the config's, else 20].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Scan range of ω₁, rad/s, A:B [default: 0.5–2.5 × the preset's ω₁].
    #[arg(long = "omega1-range", value_name = "A:B", allow_hyphen_values = true, value_parser = clap::value_parser!(OmegaPair))]
    pub omega1_range: Option<OmegaPair>,
    /// Trials in the bracketing scan (evenly spaced, ends included).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_POINTS)]
    pub points: usize,
    /// Stop the root finder when |v − V| ≤ this fraction of V.
    #[arg(long, value_name = "F", default_value_t = DEFAULT_TOLERANCE, allow_negative_numbers = true)]
    pub tolerance: f64,
    #[command(flatten)]
    pub models: super::ModelFlags,
    #[command(flatten)]
    pub trials: super::TrialFlags,
}

impl TuneArgs {
    /// The library's specification of this tuning problem.
    pub fn spec(&self) -> Result<TuneSpec> {
        let speed = self.speed.ok_or_else(|| Error::input("--speed V (m/s) is required"))?;
        let run = self.trials.apply(self.models.apply(RunSpec { gait: self.gait, duration: self.duration, ..RunSpec::default() }));
        Ok(TuneSpec { speed, run, omega1_range: self.omega1_range, points: self.points, tolerance: self.tolerance, jobs: self.trials.jobs })
    }
}

/// Run `quadcpg tune`.
pub fn execute(args: &TuneArgs) -> Result<()> {
    let stop = super::stop_flag();
    let bar = super::Bar::new("scan trials");
    let r = tune(&args.spec()?, &stop, &bar);
    bar.finish();
    let r = r?;
    if args.json {
        let text = serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?;
        out!("{text}");
        return Ok(());
    }
    out!(
        "{}: ω₁ = {:.4} rad/s (locked rhythm {:.3} Hz) goes {:.3} m/s; requested {} m/s ({:+.2}%)",
        r.gait,
        r.omega1,
        r.locked_frequency_hz,
        r.achieved_speed_mps,
        r.speed_mps,
        100.0 * r.relative_error
    );
    out!(
        "  monotone part used: {:.3}-{:.3} m/s over ω₁ {:.2}-{:.2} rad/s (scanned {:.2}-{:.2})",
        r.reachable_speed_mps[0],
        r.reachable_speed_mps[1],
        r.monotone_omega1[0],
        r.monotone_omega1[1],
        r.scan_omega1[0],
        r.scan_omega1[1]
    );
    out!(
        "  stride {:.3} Hz, cost of transport {}, {} runs of {:.1} s ({} root-finder steps)",
        r.stride_frequency_hz,
        r.cost_of_transport.map_or("n/a".into(), |c| format!("{c:.3}")),
        r.evaluations,
        r.duration_s,
        r.iterations
    );
    let duration = args.duration.map_or(String::new(), |d| format!(" --duration {d}"));
    out!("  reproduce: quadcpg run --gait {} --omega1 {}{duration}", r.gait, r.omega1);
    Ok(())
}
