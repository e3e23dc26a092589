//! `quadcpg cpg`: integrate the full Stuart–Landau network (10)–(13) of a design from seeded random
//! initial states (uniform in the disc |z| ≤ 2) with RK4, write the phases φ (15) and phase
//! differences (23)–(25) as CSV and a plot like the paper's Fig. 3, and summarise the lock.
//! Files are written under a temporary name and renamed when complete.

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use super::design::SpecArgs;
use crate::cpg::{phase_error, wrap, Design, Network, SplitMix64};
use crate::error::{positive, Error, Result};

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

/// One recorded sample.
#[derive(Clone, Copy, Debug)]
struct Row {
    t: f64,
    phi: [f64; 4],
    d: [f64; 3],
    r: [f64; 4],
}

/// Check that `path` can be created, before the integration runs.
fn preflight(what: &str, path: &Path, force: bool) -> Result<()> {
    if path.file_name().is_none() || path.is_dir() {
        return Err(Error::input(format!("{what}: not a file path: {}", path.display())));
    }
    crate::output::check_writable(what, path, force)
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::with_capacity(rows.len() * 160 + 64));
    let io = |e: csv::Error| Error::runtime(format!("cannot write CSV ({e}): {}", path.display()));
    w.write_record(["t", "phi1", "phi2", "phi3", "phi4", "d12", "d23", "d34", "r1", "r2", "r3", "r4"]).map_err(io)?;
    for r in rows {
        // Rust's shortest round-trip form of every number.
        let fields = std::iter::once(r.t).chain(r.phi).chain(r.d).chain(r.r).map(|v| v.to_string());
        w.write_record(fields).map_err(io)?;
    }
    let bytes = w.into_inner().map_err(|e| Error::runtime(format!("cannot write CSV ({e}): {}", path.display())))?;
    crate::output::write_atomic("CSV", path, &bytes)
}

/// Result of an integration run.
pub struct Run {
    pub steps: usize,
    pub dt: f64,
    pub final_diffs: [f64; 3],
    pub final_error: f64,
    /// Time after which the error stayed below 0.05 rad / 1e-3 rad (None: never).
    pub lock_005: Option<f64>,
    pub lock_1e3: Option<f64>,
    /// Measured rhythm over the last 10 % (rad/s).
    pub rhythm: f64,
}

fn default_duration(d: &Design) -> f64 {
    let stride = TAU / d.locked_frequency;
    if d.margin > 0.0 {
        (20.0 / d.margin).clamp(5.0 * stride, 200.0 * stride)
    } else {
        50.0 * stride
    }
}

fn default_dt(d: &Design) -> f64 {
    let rate = d.omega.iter().chain(d.k.iter()).fold(d.mu, |m, x| m.max(x.abs()));
    (0.05 / rate).min(1e-3)
}

/// Run `quadcpg cpg`.
pub fn execute(args: &CpgArgs) -> Result<()> {
    let design = crate::cpg::design(&args.spec.spec()?)?;
    let duration = match args.duration {
        Some(t) => positive("--duration", t)?,
        None => default_duration(&design),
    };
    let dt = match args.dt {
        Some(h) => positive("--dt", h)?,
        None => default_dt(&design),
    };
    positive("--radius", args.radius)?;
    if args.every == 0 {
        return Err(Error::input("--every must be at least 1"));
    }
    let steps = (duration / dt).round();
    if !(1.0..=2e8).contains(&steps) {
        return Err(Error::input(format!("--duration / --dt gives {steps} steps; need between 1 and 2e8")));
    }
    let steps = steps as usize;
    if let Some(p) = &args.csv {
        preflight("--csv", p, args.force)?;
    }
    if let Some(p) = &args.plot {
        if !matches!(p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref(), Some("png" | "svg")) {
            return Err(Error::input(format!("--plot: the file name must end in .png or .svg: {}", p.display())));
        }
        preflight("--plot", p, args.force)?;
    }

    let mut net = Network::new(&design);
    let mut rng = SplitMix64::new(args.seed);
    net.randomize_with(&mut rng, args.radius);
    let record = |net: &Network| Row { t: net.time(), phi: net.phases(), d: net.phase_diffs(), r: net.amplitudes() };
    let mut rows = vec![record(&net)];
    let (mut last_out_005, mut last_out_1e3) = (Some(0.0), Some(0.0));
    let mut acc = 0.0;
    let mut prev = net.phases()[0];
    let t_tail = 0.9 * steps as f64 * dt;
    let mut acc_tail: Option<(f64, f64)> = None;
    for n in 1..=steps {
        net.step(dt);
        if !net.is_finite() {
            return Err(Error::runtime(format!("the CPG network diverged at t = {:.4} s; use a smaller --dt", net.time())));
        }
        let phi = net.phases();
        acc += wrap(phi[0] - prev);
        prev = phi[0];
        if acc_tail.is_none() && net.time() >= t_tail {
            acc_tail = Some((net.time(), acc));
        }
        let err = phase_error(net.phase_diffs(), design.target);
        if err >= 0.05 {
            last_out_005 = Some(net.time());
        }
        if err >= 1e-3 {
            last_out_1e3 = Some(net.time());
        }
        if n % args.every == 0 || n == steps {
            rows.push(record(&net));
        }
    }
    let t_end = net.time();
    let rhythm = match acc_tail {
        Some((t0, a0)) if t_end > t0 => (acc - a0) / (t_end - t0),
        _ => acc / t_end,
    };
    let final_diffs = net.phase_diffs();
    let final_error = phase_error(final_diffs, design.target);
    let lock = |last: Option<f64>| match last {
        Some(t) if t >= t_end - 0.5 * dt => None,
        Some(t) => Some(t),
        None => Some(0.0),
    };
    let run = Run { steps, dt, final_diffs, final_error, lock_005: lock(last_out_005), lock_1e3: lock(last_out_1e3), rhythm };

    if let Some(p) = &args.csv {
        write_csv(p, &rows)?;
    }
    if let Some(p) = &args.plot {
        let samples: Vec<(f64, [f64; 3])> = rows.iter().map(|r| (r.t, r.d)).collect();
        let title = format!("{} ({} design): phase differences, seed {}", design.gait, design.method, args.seed);
        crate::plot::phase_plot(p, &title, design.target, &samples)?;
    }
    print_summary(&design, args, &run, rows.len());
    Ok(())
}

fn print_summary(d: &Design, args: &CpgArgs, run: &Run, rows: usize) {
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
