//! `quadcpg robustness`: flags → [`RobustnessSpec`] → [`experiment::robustness`] → a table per
//! gait × condition (and `--csv` rows per trial, `--json` everything). SIGINT stops it: the
//! trials finished so far are reported, exit code 1.

use clap::Args;
use std::path::PathBuf;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::robustness::{robustness, to_csv, Condition, RobustnessSpec};
use quadcpg::record::output;
use quadcpg::spec::{parse_gaits, RunSpec};

/// The conditions run when none is given (docs/world.md, the robustness table): the first table's,
/// then issue #26's (kicks of 1.0 and 1.5 m/s every 3 s, 10 cm stairs up and down, ±20° slopes,
/// 6 cm rough ground, a payload of 125 %).
pub const DEFAULT_CONDITIONS: [&str; 15] = [
    "flat",
    "slope:10",
    "slope:-10",
    "rough:0.03",
    "stairs:0.05:0.3",
    "push:2:0.5",
    "payload:50%",
    "push:3:1.0",
    "push:3:1.5",
    "stairs:0.1:0.3",
    "stairs:-0.1:0.3",
    "slope:20",
    "slope:-20",
    "rough:0.06",
    "payload:125%",
];

/// `quadcpg robustness` arguments.
#[derive(Args, Debug, Clone)]
pub struct RobustnessArgs {
    /// Gait preset(s), comma-separated.
    #[arg(long, value_name = "NAME[,NAME…]", default_value = "trot,walk")]
    pub gait: String,
    /// A condition (repeatable): flat, slope:DEG, rough:A[:SEED], stairs:RISE:TREAD,
    /// push:PERIOD:DV[:DURATION], payload:KG or payload:P%, friction:MU, cmd:VX[,VY[,YAW_RATE]];
    /// join several with + [default: flat, slope:10, slope:-10, rough:0.03, stairs:0.05:0.3,
    /// push:2:0.5, payload:50%, push:3:1.0, push:3:1.5, stairs:0.1:0.3, stairs:-0.1:0.3, slope:20,
    /// slope:-20, rough:0.06, payload:125%].
    #[arg(long, value_name = "COND", allow_hyphen_values = true, value_parser = clap::value_parser!(Condition))]
    pub condition: Vec<Condition>,
    /// Seeds: A-B or a comma-separated list.
    #[arg(long, value_name = "A-B|S,S…", default_value = "1-5", allow_hyphen_values = true)]
    pub seeds: String,
    /// Simulated time per trial, s.
    #[arg(long, value_name = "S", default_value_t = 60.0, allow_negative_numbers = true)]
    pub duration: f64,
    /// Write one CSV row per trial.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Print the report as JSON (rows and cells) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Instead of the table: bisect, per gait and seed, the largest kick (velocity change, m/s,
    /// every --kick-period s for --kick-duration s) the robot survives for --duration s.
    #[arg(long)]
    pub max_kick: bool,
    /// With --max-kick: seconds between kicks.
    #[arg(long, value_name = "S", default_value_t = 3.0, requires = "max_kick", allow_negative_numbers = true)]
    pub kick_period: f64,
    /// With --max-kick: how long each kick pushes, s.
    #[arg(long, value_name = "S", default_value_t = 0.1, requires = "max_kick", allow_negative_numbers = true)]
    pub kick_duration: f64,
    /// With --max-kick: the top of the range searched, m/s.
    #[arg(long, value_name = "DV", default_value_t = 4.0, requires = "max_kick", allow_negative_numbers = true)]
    pub kick_max: f64,
    /// With --max-kick: bisection steps after the top (each halves the bracket).
    #[arg(long, value_name = "N", default_value_t = 6, requires = "max_kick")]
    pub kick_steps: u32,
    #[command(flatten)]
    pub models: super::ModelFlags,
    #[command(flatten)]
    pub trials: super::TrialFlags,
}

/// `A-B` or `S,S,…`.
/// Most seeds one table runs.
const MAX_SEEDS: u64 = 10_000;

pub fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let bad = || Error::input(format!("--seeds expects A-B or a comma-separated list of non-negative integers, got '{text}'"));
    let seeds: Vec<u64> = match text.split_once('-') {
        Some((a, b)) => {
            let (a, b): (u64, u64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
            if b < a {
                return Err(Error::input(format!("--seeds {text}: the range ends before it starts")));
            }
            if b - a >= MAX_SEEDS {
                return Err(Error::input(format!("--seeds {text} gives {} seeds: at most {MAX_SEEDS}", (b - a).saturating_add(1))));
            }
            (a..=b).collect()
        }
        None => text.split(',').map(|s| s.trim().parse::<u64>().map_err(|_| bad())).collect::<Result<_>>()?,
    };
    if seeds.is_empty() {
        return Err(bad());
    }
    Ok(seeds)
}

impl RobustnessArgs {
    pub fn spec(&self) -> Result<RobustnessSpec> {
        let gaits = parse_gaits(&self.gait).map_err(|e| Error::input(format!("--gait: {e}")))?;
        quadcpg::error::positive("--duration", self.duration)?;
        let conditions = if self.condition.is_empty() {
            DEFAULT_CONDITIONS.iter().map(|c| c.parse()).collect::<Result<Vec<Condition>>>()?
        } else {
            self.condition.clone()
        };
        let run = self.trials.apply(self.models.apply(RunSpec { duration: Some(self.duration), ..RunSpec::default() }));
        Ok(RobustnessSpec { gaits, conditions, seeds: parse_seeds(&self.seeds)?, run, jobs: self.trials.jobs })
    }
}

/// `quadcpg robustness --max-kick`: the largest kick per gait and seed.
fn execute_max_kick(args: &RobustnessArgs) -> Result<()> {
    use quadcpg::experiment::robustness::{max_kick, KickSpec};
    let spec = args.spec()?;
    if args.csv.is_some() || !args.condition.is_empty() {
        return Err(Error::input("--max-kick runs its own kicks: it takes no --condition or --csv (use --json)"));
    }
    if args.kick_steps > 20 {
        return Err(Error::input(format!("--kick-steps must be at most 20, got {}", args.kick_steps)));
    }
    let k = KickSpec {
        gaits: spec.gaits,
        seeds: spec.seeds,
        run: spec.run,
        period_s: args.kick_period,
        duration_s: args.kick_duration,
        max_mps: args.kick_max,
        steps: args.kick_steps,
        jobs: spec.jobs,
    };
    let stop = super::stop_flag();
    let bar = super::Bar::new("gait × seed");
    let r = max_kick(&k, &stop, &bar);
    bar.finish();
    let r = r?;
    if args.json {
        out!("{}", serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?);
    } else {
        out!(
            "largest kick survived, m/s (a {:.2} s push every {:.2} s, {} s per trial, searched up to {} m/s, bracket ±{:.3})",
            r.duration_s,
            r.period_s,
            args.duration,
            r.max_mps,
            r.max_mps / f64::from(1u32 << args.kick_steps.min(20))
        );
        out!("| gait | per seed | smallest | median |");
        out!("|---|---|---|---|");
        for g in &k.gaits {
            let rows: Vec<_> = r.rows.iter().filter(|x| x.gait == *g && x.error.is_none()).collect();
            if rows.is_empty() {
                continue;
            }
            let mut v: Vec<f64> = rows.iter().map(|x| x.survived_mps).collect();
            let per = rows.iter().map(|x| format!("{}: {:.2}", x.seed, x.survived_mps)).collect::<Vec<_>>().join(", ");
            v.sort_by(f64::total_cmp);
            out!("| {g} | {per} | {:.2} | {:.2} |", v[0], v[v.len() / 2]);
        }
        for row in r.rows.iter().filter(|x| x.error.is_some()) {
            out!("{} seed {}: {}", row.gait, row.seed, row.error.as_deref().unwrap_or(""));
        }
        out!("{} trials in {:.1} s", r.rows.iter().map(|x| x.trials).sum::<u32>(), r.wall_s);
    }
    if r.interrupted {
        return Err(Error::runtime("interrupted: the table holds the gaits and seeds finished so far"));
    }
    Ok(())
}

/// Run `quadcpg robustness`.
pub fn execute(args: &RobustnessArgs) -> Result<()> {
    if args.max_kick {
        return execute_max_kick(args);
    }
    let spec = args.spec()?;
    if let Some(p) = &args.csv {
        output::check_writable("--csv", p, args.force)?;
    }
    let csv_out = args.csv.as_deref().is_some_and(output::is_stdout);
    if csv_out && args.json {
        return Err(Error::input("--csv - and --json both write to standard output: give --csv a file name"));
    }
    let stop = super::stop_flag();
    let bar = super::Bar::new("trials");
    let r = robustness(&spec, &stop, &bar);
    bar.finish();
    let r = r?;
    if let Some(p) = &args.csv {
        output::write_atomic("--csv", p, to_csv(&r.rows).as_bytes())?;
    }
    if csv_out {
        // `--csv -`: the CSV is standard output's, the table stays off it.
    } else if args.json {
        out!("{}", serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?);
    } else {
        out!("| gait | condition | survived | earliest fall | speed along the ground | footfall error max | gait verdict ok |");
        out!("|---|---|---|---|---|---|---|");
        for c in &r.cells {
            let fall = c.earliest_fall_s.map_or("–".to_string(), |t| format!("{t:.2} s"));
            let speed = c.mean_ground_speed_mps.map_or("–".to_string(), |v| format!("{v:.3} m/s"));
            let ff = c.footfall_error_max_cycles.map_or("–".to_string(), |e| format!("{e:.3}"));
            out!("| {} | {} | {}/{} | {fall} | {speed} | {ff} | {}/{} |", c.gait, c.condition, c.survived, c.seeds, c.gait_ok, c.seeds);
        }
        for row in r.rows.iter().filter(|x| x.error.is_some()) {
            out!("{} {} seed {}: {}", row.gait, row.condition, row.seed, row.error.as_deref().unwrap_or(""));
        }
        out!("{} trials in {:.1} s", r.rows.len(), r.wall_s);
    }
    if r.interrupted {
        return Err(Error::runtime("interrupted: the table holds the trials finished so far"));
    }
    Ok(())
}
