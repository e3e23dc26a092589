//! `quadcpg cpg`: integrate the full Stuart–Landau network (10)–(13) of a design from seeded random
//! initial states (uniform in the disc |z| ≤ 2) with RK4, write the phases φ (15) and phase
//! differences (23)–(25) as CSV and a plot like the paper's Fig. 3, and summarise the lock.
//! Files are written under a temporary name and renamed when complete.

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use super::design::SpecArgs;
use quadcpg::cpg::integrate::{integrate, Integration, Sample, Trajectory};
use quadcpg::cpg::{wrap, Design};
use quadcpg::error::{Error, Result};

/// `quadcpg cpg` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct CpgArgs {
    #[command(flatten)]
    pub spec: SpecArgs,
    /// Integration time (s) [default: 20/margin, between 5 and 200 strides].
    #[arg(long, allow_hyphen_values = true, value_name = "S")]
    pub duration: Option<f64>,
    /// RK4 step (s) [default: min(1 ms, 0.05/fastest rate)].
    #[arg(long, allow_hyphen_values = true, value_name = "S")]
    pub dt: Option<f64>,
    /// Seed of the random initial state.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Radius of the disc the initial states are drawn from.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub radius: f64,
    /// Record every N-th step in the CSV and plot.
    #[arg(long, default_value_t = 10)]
    pub every: usize,
    /// CSV output: t,phi1..phi4,d12,d23,d34,r1..r4 (s, rad).
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Plot output, PNG or SVG by extension.
    #[arg(long, value_name = "PATH")]
    pub plot: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// Check that `path` can be created, before the integration runs.
fn preflight(what: &str, path: &Path, force: bool) -> Result<()> {
    if path.file_name().is_none() || path.is_dir() {
        return Err(Error::input(format!("{what}: not a file path: {}", path.display())));
    }
    quadcpg::record::output::check_writable(what, path, force)
}

fn write_csv(path: &Path, rows: &[Sample]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::with_capacity(rows.len() * 160 + 64));
    let io = |e: csv::Error| Error::runtime(format!("cannot write CSV ({e}): {}", path.display()));
    w.write_record(["t", "phi1", "phi2", "phi3", "phi4", "d12", "d23", "d34", "r1", "r2", "r3", "r4"]).map_err(io)?;
    for r in rows {
        // Rust's shortest round-trip form of every number.
        let fields = std::iter::once(r.t).chain(r.phi).chain(r.d).chain(r.r).map(|v| v.to_string());
        w.write_record(fields).map_err(io)?;
    }
    let bytes = w.into_inner().map_err(|e| Error::runtime(format!("cannot write CSV ({e}): {}", path.display())))?;
    quadcpg::record::output::write_atomic("CSV", path, &bytes)
}

/// Run `quadcpg cpg`.
pub fn execute(args: &CpgArgs) -> Result<()> {
    let design = quadcpg::cpg::design(&args.spec.spec()?)?;
    let defaults = Integration::defaults(&design);
    let how = Integration { duration: args.duration.unwrap_or(defaults.duration), dt: args.dt.unwrap_or(defaults.dt), seed: args.seed, radius: args.radius, every: args.every };
    // The numbers first (their errors name the flag), then the files, before the integration.
    how.check()?;
    if let Some(p) = &args.csv {
        preflight("--csv", p, args.force)?;
    }
    if let Some(p) = &args.plot {
        if !matches!(p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref(), Some("png" | "svg")) {
            return Err(Error::input(format!("--plot: the file name must end in .png or .svg: {}", p.display())));
        }
        preflight("--plot", p, args.force)?;
    }
    let run = integrate(&design, &how)?;
    let rows = &run.samples;
    if let Some(p) = &args.csv {
        write_csv(p, rows)?;
    }
    if let Some(p) = &args.plot {
        let samples: Vec<(f64, [f64; 3])> = rows.iter().map(|r| (r.t, r.d)).collect();
        let title = format!("{} ({} design): phase differences, seed {}", design.gait, design.method, args.seed);
        quadcpg::experiment::plot::phase_plot(p, &title, design.target, &samples)?;
    }
    print_summary(&design, args, &run, rows.len());
    Ok(())
}

fn print_summary(d: &Design, args: &CpgArgs, run: &Trajectory, rows: usize) {
    let stride = TAU / d.locked_frequency;
    let when = |t: Option<f64>| match t {
        Some(t) => format!("from t = {t:.3} s ({:.1} strides)", t / stride),
        None => "not reached".to_string(),
    };
    out!(
        "{} ({} design): {} RK4 steps of {:.3e} s from seed {} (|z0| <= {})",
        d.gait, d.method, run.steps, run.dt, args.seed, args.radius
    );
    // Each difference shown within ±π of its target (−π and π are one angle), with its signed error.
    let err: [f64; 3] = std::array::from_fn(|e| wrap(run.final_diffs[e] - d.target[e]));
    let shown: [f64; 3] = std::array::from_fn(|e| d.target[e] + err[e]);
    out!(
        "final d12,d23,d34 = ({:.4}, {:.4}, {:.4}) rad; target ({:.4}, {:.4}, {:.4}); signed error ({:+.2e}, {:+.2e}, {:+.2e}) rad",
        shown[0], shown[1], shown[2], d.target[0], d.target[1], d.target[2], err[0], err[1], err[2]
    );
    out!("within 0.05 rad {}; within 1e-3 rad {}", when(run.lock_005), when(run.lock_1e3));
    out!("rhythm Ω measured {:.4} rad/s, designed {:.4} rad/s; margin {:.4} 1/s", run.rhythm, d.locked_frequency, d.margin);
    if let Some(p) = &args.csv {
        out!("wrote {} rows: {}", rows, p.display());
    }
    if let Some(p) = &args.plot {
        out!("wrote plot: {}", p.display());
    }
}
