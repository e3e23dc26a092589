//! `quadcpg bench`: flags → [`BenchSpec`] → [`experiment::bench`](quadcpg::experiment::bench) →
//! a few lines (or `--json`); one line per repetition on stderr while it runs.

use clap::Args;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::bench::{bench, BenchSpec};
use quadcpg::spec::RunSpec;

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Sim time per measurement, s.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub duration: f64,
    /// Interleaved repetitions (medians are reported).
    #[arg(long, default_value_t = 5)]
    pub repeat: u32,
    /// Gait to run.
    #[arg(long, default_value = "trot", value_parser = clap::value_parser!(quadcpg::gait::Gait))]
    pub gait: quadcpg::gait::Gait,
    /// Skip the recording measurement.
    #[arg(long)]
    pub no_recording: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

impl BenchArgs {
    /// The library's specification of this benchmark.
    pub fn spec(&self) -> BenchSpec {
        BenchSpec { run: RunSpec::for_gait(self.gait, self.duration), repeat: self.repeat, recording: !self.no_recording }
    }
}

/// Per-repetition lines on stderr (none with `--json`).
struct RepLines(bool);

impl quadcpg::experiment::Progress for RepLines {
    fn note(&self, text: &str) {
        if self.0 {
            eprintln!("{text}");
        }
    }
}

pub fn execute(args: &BenchArgs) -> Result<()> {
    let report = bench(&args.spec(), &RepLines(!args.json))?;
    let (pm, bm, rm, rtm, fm) = (
        report.pipeline_steps_per_s,
        report.bare_steps_per_s,
        report.recording_steps_per_s,
        report.recording_total_steps_per_s,
        report.recording_fixed_ms,
    );
    let replay_matches = report.replay_matches;
    if args.json {
        out!("{}", serde_json::to_string_pretty(&report).map_err(|e| Error::runtime(e.to_string()))?);
    } else {
        out!("pipeline   {:>10.0} steps/s  ({:.3} x bare mj_step)", pm, report.ratio);
        out!("bare       {:>10.0} steps/s", bm);
        if let (Some(r), Some(q)) = (rm, report.recording_ratio) {
            out!("recording  {:>10.0} steps/s  ({:.3} x pipeline; Rerun file + MCAP at default rates, the loop)", r, q);
        }
        if let (Some(r), Some(q), Some(f)) = (rtm, report.recording_total_ratio, fm) {
            out!("  end to end {:>8.0} steps/s  ({:.3} x pipeline; with {:.0} ms of recorder start-up and finalization)", r, q, f);
        }
        out!("replay matches the pipeline's trajectory bit for bit: {}", if replay_matches { "yes" } else { "NO" });
    }
    Ok(())
}
