//! `quadcpg map`: flags → [`MapSpec`] → [`experiment::map`] → table (or `--json`), CSV and a
//! Hoyt & Taylor plot. Progress on stderr.

use clap::Args;
use std::path::PathBuf;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::map::{map, to_csv, MapSpec, DEFAULT_SCAN_POINTS};
use quadcpg::record::output;
use quadcpg::spec::{Grid, RunSpec};

/// `quadcpg map` arguments.
#[derive(Args, Debug, Clone)]
pub struct MapArgs {
    /// Gaits, comma-separated, in the order of the report.
    #[arg(long, value_name = "NAME[,NAME…]", default_value = "walk,trot,pace,bound,gallop-rotary")]
    pub gaits: String,
    /// Wanted speeds, m/s: START:STOP:STEP (required).
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true, value_parser = clap::value_parser!(Grid))]
    pub speeds: Option<Grid>,
    /// Simulated time per trial, s.
    #[arg(long, value_name = "S", default_value_t = 20.0, allow_negative_numbers = true)]
    pub duration: f64,
    /// ω₁ points in each gait's scan (its locked rhythm 0.5–2 × the gait's own).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_SCAN_POINTS)]
    pub scan_points: usize,
    /// Write the rows as CSV.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Plot cost of transport against speed; PNG or SVG by extension.
    #[arg(long, value_name = "PATH")]
    pub plot: Option<PathBuf>,
    /// Print the report as JSON (rows, cheapest, crossings, scan) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Each gait at each speed in its cheapest form (`quadcpg optimize` per cell, figures from
    /// the report seeds) instead of its preset along ω₁.
    #[arg(long)]
    pub optimize: bool,
    /// With --optimize: CMA-ES generations per cell.
    #[arg(long, value_name = "N", default_value_t = 8, requires = "optimize")]
    pub generations: usize,
    /// With --optimize: the search's seeds (A-B or a list).
    #[arg(long, value_name = "SEEDS", default_value = "1-2", requires = "optimize")]
    pub search_seeds: String,
    /// With --optimize: the reported figures' seeds, none a search seed.
    #[arg(long, value_name = "SEEDS", default_value = "101-103", requires = "optimize")]
    pub report_seeds: String,
    /// With --optimize: a folder for each cell's trial log (a map started again resumes).
    #[arg(long, value_name = "DIR", requires = "optimize")]
    pub log_dir: Option<PathBuf>,
    /// With --optimize: the cost each cell minimizes and the map compares: mechanical
    /// (Σ|τ·q̇|), positive, or electrical (positive work + copper losses: needs [motor]).
    #[arg(long, value_name = "COST", default_value = "mechanical", requires = "optimize")]
    pub cost: quadcpg::experiment::optimize::Cost,
    /// With --optimize: also search elastic legs in every cell (hip and knee springs, 0 to half
    /// the stance kp; such a map cannot drive --auto-gait, whose runs cannot change springs).
    #[arg(long, requires = "optimize")]
    pub springs: bool,
    #[command(flatten)]
    pub models: super::ModelFlags,
    #[command(flatten)]
    pub trials: super::TrialFlags,
}

impl MapArgs {
    pub fn spec(&self) -> Result<MapSpec> {
        let speeds = self.speeds.ok_or_else(|| Error::input("--speeds START:STOP:STEP (m/s) is required"))?;
        let mut gaits = Vec::new();
        for g in self.gaits.split(',').map(str::trim) {
            let gait = g.parse::<quadcpg::gait::Gait>().map_err(|e| Error::input(format!("--gaits: {e}")))?;
            if !gaits.contains(&gait) {
                gaits.push(gait);
            }
        }
        quadcpg::error::positive("--duration", self.duration)?;
        let run = self.trials.apply(self.models.apply(RunSpec { duration: Some(self.duration), ..RunSpec::default() }));
        Ok(MapSpec { gaits, speeds, run, jobs: self.trials.jobs, scan_points: self.scan_points })
    }
}

/// Run `quadcpg map`.
pub fn execute(args: &MapArgs) -> Result<()> {
    let spec = args.spec()?;
    if let Some(p) = &args.csv {
        output::check_writable("--csv", p, args.force)?;
    }
    if let Some(p) = &args.plot {
        output::not_stdout("--plot", p)?;
        output::check_writable("--plot", p, args.force)?;
        quadcpg::experiment::plot::plot_is_svg(p)?;
    }
    let csv_out = args.csv.as_deref().is_some_and(output::is_stdout);
    if csv_out && args.json {
        return Err(Error::input("--csv - and --json both write to standard output: give --csv a file name"));
    }
    let outputs: Vec<(&str, &std::path::Path)> = [("--csv", &args.csv), ("--plot", &args.plot)].into_iter().filter_map(|(f, p)| p.as_deref().map(|p| (f, p))).collect();
    output::check_distinct(&outputs)?;
    let stop = super::stop_flag();
    let bar = super::Bar::new("trials");
    let r = if args.optimize {
        let seeds = |flag: &str, text: &str| super::robustness::parse_seeds(text).map_err(|e| Error::input(e.to_string().replace("--seeds", flag)));
        let budget = quadcpg::experiment::optimize::MapBudget {
            search_seeds: seeds("--search-seeds", &args.search_seeds)?,
            report_seeds: seeds("--report-seeds", &args.report_seeds)?,
            generations: args.generations,
            population: None,
            sigma: 0.2,
            seed: 1,
            log_dir: args.log_dir.clone(),
            cost: args.cost,
            springs: args.springs,
        };
        quadcpg::experiment::optimize::optimized_map(&spec, &budget, &stop, &bar)
    } else {
        map(&spec, &stop, &bar)
    };
    bar.finish();
    let r = r?;
    if let Some(p) = &args.csv {
        output::write_atomic("--csv", p, to_csv(&r.rows).as_bytes())?;
    }
    if let Some(p) = &args.plot {
        quadcpg::experiment::plot::map_plot(p, &r)?;
    }
    if csv_out {
        // `--csv -`: the CSV is standard output's, the table stays off it.
        return Ok(());
    }
    if args.json {
        out!("{}", serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?);
        return Ok(());
    }
    let o = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |x| format!("{x:.d$}"));
    out!("{:>8}  {}", "speed", spec.gaits.iter().map(|g| format!("{g:>18}")).collect::<String>() + "  cheapest");
    for c in &r.cheapest {
        let cells: String = spec
            .gaits
            .iter()
            .map(|g| {
                let row = r.rows.iter().find(|x| x.gait == *g && x.speed_mps == c.speed_mps);
                match row {
                    Some(x) if x.reached => format!("{:>18}", o(x.cost(r.cost), 3)),
                    Some(x) if x.cost(r.cost).is_some() => {
                        format!("{:>18}", format!("({})", o(x.cost(r.cost), 3)))
                    }
                    _ => format!("{:>18}", "–"),
                }
            })
            .collect();
        out!("{:>6.2} m/s{cells}  {}", c.speed_mps, c.gait.map_or("none", |g| g.name()));
    }
    for x in &r.crossings {
        let why = if x.kind == quadcpg::experiment::map::CrossingKind::Crossing { "the cost curves cross" } else { "a speed range ends" };
        out!("cheapest gait changes: {} -> {} at {:.3} m/s (Froude {:.3}): {why}", x.from, x.to, x.speed_mps, x.froude);
    }
    out!(
        "{} cost of transport per gait and speed; (…) not reached (see --csv or --json for why); {} trials in {:.1} s on {} jobs",
        r.cost,
        r.trials,
        r.wall_s,
        r.jobs
    );
    Ok(())
}
