//! `quadcpg optimize`: flags → [`OptimizeSpec`] → [`experiment::optimize`](quadcpg::experiment::optimize)
//! → a table (or `--json`), and the winner as a run configuration (`--save`).

use clap::Args;
use std::path::PathBuf;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::optimize::{default_space, optimize, to_toml, OptimizeSpec};
use quadcpg::record::output;
use quadcpg::spec::RunSpec;

#[derive(Args, Debug, Clone)]
pub struct OptimizeArgs {
    /// Gait preset.
    #[arg(long, value_name = "NAME", default_value = "trot", value_parser = clap::value_parser!(quadcpg::gait::Gait))]
    pub gait: quadcpg::gait::Gait,
    /// Forward speed to hold, m/s (required; ω₁ in closed loop, as `run --speed`).
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Simulated time per trial, s [default: the config's, else 20].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Seeds the search runs on (A-B or a list).
    #[arg(long, value_name = "SEEDS", default_value = "1-2")]
    pub search_seeds: String,
    /// Seeds of the reported figures, none of them a search seed (A-B or a list).
    #[arg(long, value_name = "SEEDS", default_value = "101-103")]
    pub report_seeds: String,
    /// CMA-ES generations.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub generations: usize,
    /// CMA-ES population [default: 4 + 3 ln(parameters)].
    #[arg(long, value_name = "N")]
    pub population: Option<usize>,
    /// CMA-ES step size, a fraction of each parameter's range.
    #[arg(long, value_name = "F", default_value_t = 0.2, allow_negative_numbers = true)]
    pub sigma: f64,
    /// CMA-ES seed (the same seed and log, the same search).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// The trial log (JSON lines): trials already in it are replayed, not run (resume), new
    /// ones appended.
    #[arg(long, value_name = "PATH")]
    pub log: Option<PathBuf>,
    /// Also search elastic legs: hip and knee spring stiffness (`[springs]`), 0 to half the stance kp.
    #[arg(long)]
    pub springs: bool,
    /// The cost of transport to minimize: mechanical (Σ|τ·q̇|), positive (positive work only) or
    /// electrical (positive work + copper losses τ²R/k²: needs a config's [motor] constants).
    #[arg(long, value_name = "COST", default_value = "mechanical")]
    pub cost: quadcpg::experiment::optimize::Cost,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write the winner as a run configuration (TOML).
    #[arg(long, value_name = "PATH")]
    pub save: Option<PathBuf>,
    /// Overwrite an existing --save file.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub models: super::ModelFlags,
    /// The conditions every trial runs in (terrain, pushes, payload, friction): the search then
    /// penalizes falls under them.
    #[command(flatten)]
    pub world: super::WorldFlags,
    #[command(flatten)]
    pub trials: super::TrialFlags,
}

pub fn execute(args: &OptimizeArgs) -> Result<()> {
    let stop = super::stop_flag();
    let speed = args.speed.ok_or_else(|| Error::input("--speed V (m/s) is required"))?;
    if let Some(p) = &args.save {
        output::check_writable("--save", p, args.force)?;
    }
    let run = args.world.apply(args.trials.apply(args.models.apply(RunSpec { gait: args.gait, duration: args.duration, ..RunSpec::default() })));
    let seeds = |flag: &str, text: &str| super::robustness::parse_seeds(text).map_err(|e| Error::input(e.to_string().replace("--seeds", flag)));
    let spec = OptimizeSpec {
        run: run.clone(),
        speed,
        search_seeds: seeds("--search-seeds", &args.search_seeds)?,
        report_seeds: seeds("--report-seeds", &args.report_seeds)?,
        generations: args.generations,
        population: args.population,
        sigma: args.sigma,
        seed: args.seed,
        jobs: args.trials.jobs,
        log: args.log.clone(),
        cost: args.cost,
    };
    let base = RunSpec { speed: Some(speed), ..run };
    let mut space = default_space(&base)?;
    if args.springs {
        space.extend(quadcpg::experiment::optimize::spring_space(&base)?);
    }
    let bar = super::Bar::new("runs");
    let r = optimize(&spec, &space, &stop, &bar);
    bar.finish();
    let r = r?;
    let command = std::iter::once("quadcpg".to_string()).chain(std::env::args().skip(1)).collect::<Vec<_>>().join(" ");
    if let Some(p) = &args.save {
        output::write_atomic("--save", p, to_toml(&r, &command).as_bytes())?;
    }
    if args.json {
        let text = serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?;
        out!("{text}");
    } else {
        let c = |x: Option<f64>| x.map_or("n/a".to_string(), |c| format!("{c:.3}"));
        out!("{} at {} m/s: {} generations of {} ({} runs, {} replayed from the log), {:.0} s", r.gait, r.speed_mps, r.generations, r.population, r.trials_run * r.search_seeds.len(), r.trials_replayed, r.wall_s);
        out!("{:>20}  {:>10}  {:>10}  range", "parameter", "preset", "optimized");
        for p in &r.space {
            out!("{:>20}  {:>10.4}  {:>10.4}  {:.4}-{:.4}", p.key, p.start, r.params[&p.key], p.lo, p.hi);
        }
        let what = match r.cost {
            quadcpg::experiment::optimize::Cost::Mechanical => "cost of transport (Σ|τ·q̇|/mgd)",
            quadcpg::experiment::optimize::Cost::Positive => "positive-work cost of transport (Σ max(τ·q̇, 0)/mgd)",
            quadcpg::experiment::optimize::Cost::Electrical => "electrical cost of transport ((positive work + Σ τ²R/k²)/mgd)",
        };
        out!(
            "{what} on report seeds {:?}: {} (the preset: {}); search seeds {:?}: {}",
            r.report_seeds,
            c(r.report.cost(r.cost)),
            c(r.baseline.cost(r.cost)),
            r.search_seeds,
            c(r.search.cost(r.cost))
        );
        if r.cost != quadcpg::experiment::optimize::Cost::Mechanical {
            out!("mechanical cost of transport (Σ|τ·q̇|/mgd) on the report seeds: {} (the preset: {})", c(r.cost_of_transport), c(r.baseline.cost_of_transport));
        }
        out!(
            "speed {} m/s (the preset: {}); verdict {} (the preset: {})",
            c(r.achieved_speed_mps),
            c(r.baseline.achieved_speed_mps),
            if r.gait_ok { "ok on every report seed" } else { "NOT ok on every report seed" },
            if r.baseline.gait_ok { "ok" } else { "not ok" }
        );
        if let Some(p) = &args.save {
            out!("saved: {}  (run it: quadcpg run --gait {} --config {} --speed {})", p.display(), r.gait, p.display(), r.speed_mps);
        }
    }
    if r.interrupted {
        return Err(Error::runtime("interrupted: the best so far is above (resume with the same --log)"));
    }
    if !r.gait_ok {
        eprintln!("quadcpg: warning: the winner did not keep the {} (or fell) on every report seed", r.gait);
    }
    Ok(())
}
