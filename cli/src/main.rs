//! The `quadcpg` binary: parse, call the library, print one line per error, return an exit code.

use clap::{Parser, Subcommand};
use quadcpg_cli::commands;

#[derive(Parser)]
#[command(name = "quadcpg", version, about = "Quadruped locomotion driven by a Stuart–Landau CPG, simulated in MuJoCo")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design CPG gains and frequencies for a gait and report its equilibria.
    Design(commands::design::DesignArgs),
    /// Integrate the CPG network alone and write its phases as CSV and a plot.
    Cpg(commands::cpg::CpgArgs),
    /// Simulate the quadruped in MuJoCo with a CPG gait and report how it moved.
    Run(commands::run::RunArgs),
    /// Drive the robot from the keyboard in real time (the timeline it writes replays the drive).
    Drive(commands::drive::DriveArgs),
    /// Show a run recorded with `run --mcap` in Rerun, as if live (default: --spawn).
    Replay(commands::mcap_tools::ReplayArgs),
    /// Print an MCAP file's channels, message counts, duration and stored config and design.
    Inspect(commands::mcap_tools::InspectArgs),
    /// Repair the MCAP file of a killed run (its .NAME.partial) into a complete file.
    Recover(commands::mcap_tools::RecoverArgs),
    /// Measure the pipeline against bare mj_step, with and without recording.
    Bench(commands::bench::BenchArgs),
    /// Show what quadcpg binds in a model: legs, joints and signs, lengths, feet, torque limits, mass.
    Robot(commands::robot::RobotArgs),
    /// Run gaits over a grid of ω₁ in parallel; tabulate and plot speed, cost of transport, falls.
    Sweep(commands::sweep::SweepArgs),
    /// Find the ω₁ at which a gait goes a wanted forward speed, and verify it by a run.
    Tune(commands::tune::TuneArgs),
    /// Run gaits under conditions (terrain, pushes, payload, friction, commands) over seeds; tabulate survival.
    Robustness(commands::robustness::RobustnessArgs),
    /// Each gait's cost of transport against speed, the cheapest gait per speed, and where they cross.
    Map(commands::map::MapArgs),
    /// A gait's cheapest form at one speed: CMA-ES over its parameters, reported on held-out seeds.
    Optimize(commands::optimize::OptimizeArgs),
    /// Join the JSONL parts of a sharded sweep into the CSV of the whole sweep.
    Merge(commands::merge::MergeArgs),
    /// One run from a JSON specification (file or -), one JSON line of its summary out.
    Eval(commands::eval::EvalArgs),
}

/// clap's suggestion for a misspelled flag, subcommand or value, quoted: `` `--duration` ``.
fn suggestion(e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue};
    [ContextKind::SuggestedArg, ContextKind::SuggestedSubcommand, ContextKind::SuggestedValue].into_iter().find_map(|k| match e.get(k)? {
        ContextValue::String(s) => Some(format!("`{s}`")),
        ContextValue::Strings(v) if !v.is_empty() => Some(v.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(" or ")),
        _ => None,
    })
}

fn main() {
    quadcpg::sim::forward_mujoco_log();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    let _ = e.print();
                    std::process::exit(if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand { 2 } else { 0 });
                }
                _ => {
                    // clap's message is several lines (usage, hints): keep its first paragraph,
                    // which names the flag (and lists missing ones), on one line.
                    let text = e.to_string();
                    let first: Vec<&str> =
                        text.lines().skip_while(|l| l.trim().is_empty()).take_while(|l| !l.trim().is_empty()).map(str::trim).collect();
                    let mut msg = if first.is_empty() { "invalid arguments".to_string() } else { first.join(" ") };
                    // clap's "tip: a similar argument exists" paragraph, on the same line.
                    if let Some(s) = suggestion(&e) {
                        msg.push_str(&format!("; did you mean {s}?"));
                    }
                    eprintln!("quadcpg: {}", msg.trim_start_matches("error: "));
                    std::process::exit(2);
                }
            }
        }
    };
    let result = match &cli.command {
        Command::Design(args) => commands::design::execute(args),
        Command::Cpg(args) => commands::cpg::execute(args),
        Command::Run(args) => commands::run::execute(args),
        Command::Drive(args) => commands::drive::execute(args),
        Command::Bench(args) => commands::bench::execute(args),
        Command::Sweep(args) => commands::sweep::execute(args),
        Command::Robot(args) => commands::robot::execute(args),
        Command::Tune(args) => commands::tune::execute(args),
        Command::Robustness(args) => commands::robustness::execute(args),
        Command::Map(args) => commands::map::execute(args),
        Command::Optimize(args) => commands::optimize::execute(args),
        Command::Merge(args) => commands::merge::execute(args),
        Command::Eval(args) => commands::eval::execute(args),
        Command::Replay(args) => commands::mcap_tools::execute_replay(args),
        Command::Inspect(args) => commands::mcap_tools::execute_inspect(args),
        Command::Recover(args) => commands::mcap_tools::execute_recover(args),
    };
    // The library names a spec's fields; the flags are the names a command-line user gave
    // (`eval` reads a spec, whose fields are its names).
    let result = match &cli.command {
        Command::Eval(_) => result,
        _ => result.map_err(|e| e.rename_fields(commands::flag_of)),
    };
    if let Err(e) = result {
        eprintln!("quadcpg: {e}");
        std::process::exit(e.exit_code());
    }
}
