//! `quadcpg sweep`: flags → [`SweepSpec`] → [`experiment::sweep`](quadcpg::experiment::sweep) →
//! table, CSV and plot. A trial that falls or diverges is a row, not a crash. SIGINT/SIGTERM
//! stops the sweep: the rows finished so far are printed and written, and the exit code is 1.

use clap::Args;
use std::path::PathBuf;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::plot;
use quadcpg::experiment::sweep::{self as xsweep, monotone_ranges, to_csv, SweepReport, SweepSpec};
use quadcpg::record::output;
use quadcpg::spec::{parse_gaits, Grid, RunSpec};

/// `quadcpg sweep` arguments.
#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// Gait preset(s), comma-separated: walk, walk-diagonal, trot, pace, bound, gallop-transverse,
    /// gallop-rotary, pronk, paper.
    #[arg(long, value_name = "NAME[,NAME…]", default_value = "trot")]
    pub gait: String,
    /// Grid of CPG base frequencies ω₁, rad/s: START:STOP:STEP, STOP included (within 1e-9 STEP)
    /// (required).
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true, value_parser = clap::value_parser!(Grid))]
    pub omega1: Option<Grid>,
    /// Simulated time per trial, s [default: the config's, else 20].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Write the rows as CSV (docs/cli.md lists the columns).
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Plot speed and cost of transport against ω₁ per gait; PNG or SVG by extension.
    #[arg(long, value_name = "PATH")]
    pub plot: Option<PathBuf>,
    /// Allow more than 10,000 trials.
    #[arg(long)]
    pub yes: bool,
    /// Run part I of N interleaved parts of the grid [default: from SLURM_ARRAY_TASK_ID and
    /// SLURM_ARRAY_TASK_COUNT (minus SLURM_ARRAY_TASK_MIN) when set, else the whole grid].
    #[arg(long, value_name = "I/N", allow_hyphen_values = true, value_parser = clap::value_parser!(quadcpg::experiment::shard::Shard))]
    pub shard: Option<quadcpg::experiment::shard::Shard>,
    /// Append one JSON line per finished trial (key, seed, shard and the row) to PATH.
    #[arg(long, value_name = "PATH")]
    pub jsonl: Option<PathBuf>,
    /// With --jsonl: skip the trials whose keys are already in the file (continue a killed sweep).
    #[arg(long)]
    pub resume: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Do not print the table.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub models: super::ModelFlags,
    #[command(flatten)]
    pub trials: super::TrialFlags,
    #[command(flatten)]
    pub world: super::WorldFlags,
}

impl SweepArgs {
    /// The library's specification of this sweep.
    pub fn spec(&self) -> Result<SweepSpec> {
        let gaits = parse_gaits(&self.gait).map_err(|e| Error::input(format!("--gait: {e}")))?;
        let omega1 = self.omega1.ok_or_else(|| Error::input("--omega1 START:STOP:STEP (rad/s) is required"))?;
        let run = self.world.apply(self.trials.apply(self.models.apply(RunSpec { duration: self.duration, ..RunSpec::default() })));
        Ok(SweepSpec { gaits, omega1, run, jobs: self.trials.jobs, allow_many: self.yes })
    }
}

/// Check the output paths before any trial runs.
pub fn check_outputs(args: &SweepArgs) -> Result<()> {
    if let Some(p) = &args.csv {
        output::check_writable("--csv", p, args.force)?;
    }
    if let Some(p) = &args.plot {
        output::not_stdout("--plot", p)?;
        plot::plot_is_svg(p)?;
        output::check_writable("--plot", p, args.force)?;
    }
    let outputs: Vec<(&str, &std::path::Path)> =
        [("--csv", &args.csv), ("--plot", &args.plot), ("--jsonl", &args.jsonl)].into_iter().filter_map(|(f, p)| p.as_deref().map(|p| (f, p))).collect();
    output::check_distinct(&outputs)?;
    if let Some(p) = &args.jsonl {
        output::not_stdout("--jsonl", p)?;
    }
    Ok(())
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// The rows as a fixed-width table, then the monotone range of each gait.
pub fn print_table(report: &SweepReport) {
    out!(
        "{:<18} {:>9} {:>7} {:>8} {:>7} {:>8} {:>6} {:>7} {:>7} {:>7}  status",
        "gait",
        "ω₁ rad/s",
        "Ω Hz",
        "speed",
        "CoT",
        "stride",
        "duty",
        "Froude",
        "yaw°",
        "drift"
    );
    for r in &report.rows {
        let status = if r.diverged {
            "DIVERGED".to_string()
        } else if let Some(e) = &r.error {
            format!("ERROR: {e}")
        } else if r.fell {
            format!("FELL at {:.2} s", r.fell_at_s.unwrap_or(r.duration_s))
        } else if let Some(why) = r.unsteady() {
            format!("unsteady ({why})")
        } else {
            "ok".to_string()
        };
        out!(
            "{:<18} {:>9.3} {:>7.3} {:>8} {:>7} {:>8} {:>6} {:>7} {:>7} {:>7}  {status}",
            r.gait,
            r.omega1,
            r.locked_frequency_hz,
            cell(r.mean_forward_speed_mps, 3),
            cell(r.cost_of_transport, 3),
            cell(r.stride_frequency_hz, 3),
            cell(r.duty_factor_mean, 3),
            cell(r.froude, 3),
            cell(r.yaw_change_deg, 1),
            cell(r.lateral_drift_m, 3),
        );
    }
    for (gait, run) in monotone_ranges(&report.rows) {
        match run {
            Some(m) => out!(
                "{gait}: speed rises monotonically from {:.3} m/s at ω₁ = {:.3} rad/s to {:.3} m/s at {:.3} rad/s ({} points)",
                m.speed_mps[0],
                m.omega1[0],
                m.speed_mps[1],
                m.omega1[1],
                m.last - m.first + 1
            ),
            None => out!("{gait}: no monotone rising stretch of two or more steady trials"),
        }
    }
    let fell = report.rows.iter().filter(|r| r.fell).count();
    let diverged = report.rows.iter().filter(|r| r.diverged).count();
    let unsteady = report.rows.iter().filter(|r| r.unsteady().is_some()).count();
    out!(
        "{} of {} trials on {} jobs in {:.2} s wall; {fell} fell, {diverged} diverged, {unsteady} unsteady",
        report.rows.len(),
        report.planned,
        report.jobs,
        report.wall_s
    );
}

/// Run `quadcpg sweep`.
pub fn execute(args: &SweepArgs) -> Result<()> {
    let plan = xsweep::plan(&args.spec()?)?;
    check_outputs(args)?;
    if args.resume && args.jsonl.is_none() {
        return Err(Error::input("--resume needs --jsonl PATH (the file to continue)"));
    }
    let shard = match args.shard {
        Some(s) => Some(s),
        None => quadcpg::experiment::shard::Shard::from_env(|k| std::env::var(k).ok())?,
    };
    if let Some(s) = shard {
        let n = plan.trials();
        if !(0..n).any(|k| s.owns(k)) {
            eprintln!("quadcpg: note: shard {s} holds no trial of this {n}-trial grid: nothing to run");
        }
    }
    let (sink, done) = match &args.jsonl {
        Some(p) => {
            let (s, d) = quadcpg::experiment::shard::JsonlSink::open(p, args.resume, args.force)?;
            (Some(s), d)
        }
        None => (None, Vec::new()),
    };
    // `--csv -` is the CSV on standard output: the table stays off it.
    let quiet = args.quiet || args.csv.as_deref().is_some_and(output::is_stdout);
    if let (Some(s), false) = (shard, quiet) {
        eprintln!("quadcpg: note: shard {s}: every {}th trial of the grid from trial {}", s.count, s.index);
    }
    let stop = super::stop_flag();
    let bar = super::Bar::new("trials");
    let opts = xsweep::RunOptions { shard, jsonl: sink.as_ref(), done };
    let report = xsweep::run_with(&plan, &stop, &bar, &opts);
    bar.finish();
    let report = report?;
    if !quiet {
        print_table(&report);
    }
    if let Some(p) = &args.csv {
        output::write_atomic("CSV", p, to_csv(&report.rows).as_bytes())?;
        if !quiet {
            out!("wrote {} rows: {}", report.rows.len(), p.display());
        }
    }
    if let Some(p) = &args.plot {
        if !report.rows.is_empty() {
            plot::sweep_plot(p, &report.rows)?;
            if !quiet {
                out!("wrote plot: {}", p.display());
            }
        }
    }
    if report.interrupted {
        return Err(Error::runtime(format!(
            "interrupted: {} of {} trials finished (partial results above{})",
            report.rows.len(),
            report.planned,
            if args.csv.is_some() || args.plot.is_some() { " and in the output files" } else { "" }
        )));
    }
    Ok(())
}
