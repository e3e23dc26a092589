//! `quadcpg replay`, `inspect` and `recover`: the tools around the MCAP recordings of `run
//! --mcap` (see [`quadcpg::record::mcap`]). Replay reads a file back into the [`quadcpg::record::Scene`]
//! and frames and feeds them through the Rerun sink, exactly as a live run would.

use clap::Args;
use std::path::PathBuf;

use quadcpg::error::{Error, Result};
use quadcpg::record::mcap::read::{self, Mode};
use quadcpg::record::mcap::recover;
use super::run::RerunFlags;

#[derive(Args, Debug, Clone)]
pub struct ReplayArgs {
    /// MCAP file written by `quadcpg run --mcap`.
    #[arg(value_name = "RUN.mcap")]
    pub input: PathBuf,
    /// Pace the frames at the recorded speed (default: send them all at once).
    #[arg(long)]
    pub realtime: bool,
    /// Pace the frames at this multiple of real time (0.5: half speed); implies --realtime.
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Overwrite an existing --rrd file.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Where to show it (default: --spawn).
    #[command(flatten)]
    pub rerun: RerunFlags,
}

#[derive(Args, Debug, Clone)]
pub struct InspectArgs {
    /// MCAP file.
    #[arg(value_name = "RUN.mcap")]
    pub input: PathBuf,
}

#[derive(Args, Debug, Clone)]
pub struct RecoverArgs {
    /// The unfinished file of a killed run (`.NAME.mcap.partial`), or any truncated MCAP file.
    #[arg(value_name = "BROKEN.mcap")]
    pub input: PathBuf,
    /// Where to write the repaired file (default for `.NAME.partial`: NAME beside it).
    #[arg(short, long, value_name = "FIXED.mcap")]
    pub output: Option<PathBuf>,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Keep the unfinished `.NAME.partial` input after a successful repair (it is removed by
    /// default: every message it held is in the repaired file).
    #[arg(long)]
    pub keep: bool,
}

pub fn execute_replay(args: &ReplayArgs) -> Result<()> {
    if let Some(x) = args.speed {
        quadcpg::error::positive("--speed", x)?;
    }
    let pace = args.speed.or(args.realtime.then_some(1.0));
    let mut rerun = args.rerun.sinks();
    if !rerun.any() {
        rerun.spawn = true;
    }
    rerun.validate(args.force)?;
    let rec = read::read_recording(&args.input, Mode::Strict)?;
    if rec.frames.is_empty() {
        return Err(Error::input(format!("the recording holds no frames: {}", args.input.display())));
    }
    // The viewer's own warnings (e.g. it did not start) are the reason there is no sink: the
    // error says so instead of printing them first.
    let mut warnings = Vec::new();
    let sink = rerun.recorder(None, &mut warnings)?;
    let Some(mut sink) = sink else {
        return Err(Error::runtime(format!(
            "the Rerun viewer could not start (no display?); save the replay with --rrd PATH and open it later: {}",
            args.input.display()
        )));
    };
    for w in warnings {
        eprintln!("quadcpg: warning: {w}");
    }
    read::replay_into(&rec, sink.as_mut(), pace)?;
    for w in sink.take_warnings() {
        eprintln!("quadcpg: warning: {w}");
    }
    if !args.quiet {
        let (a, b) = (rec.frames[0].t, rec.frames[rec.frames.len() - 1].t);
        say(&format!("replayed {} frames ({a:.3}-{b:.3} s of sim time, gait {}) from {}\n", rec.frames.len(), rec.meta.gait, args.input.display()));
        if let Some(p) = &rerun.rrd {
            say(&format!("saved; open it with:  rerun {}\n", p.display()));
        }
    }
    Ok(())
}

/// Print to stdout; a closed pipe (`inspect | head`) is not an error worth a panic.
fn say(text: &str) {
    use std::io::Write as _;
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(text.as_bytes());
    let _ = o.flush();
}

fn secs(ns: Option<u64>) -> String {
    ns.map_or_else(|| "-".to_string(), |t| format!("{:.3}", t as f64 * 1e-9))
}

pub fn execute_inspect(args: &InspectArgs) -> Result<()> {
    let c = read::read_contents(&args.input, Mode::Strict)?;
    let mut out = String::new();
    use std::fmt::Write as _;
    let _ = writeln!(out, "{:>12}  {}", "file", c.path.display());
    let _ = writeln!(out, "{:>12}  {} bytes, written by {}", "size", c.size, if c.library.is_empty() { "?" } else { &c.library });
    let _ = writeln!(
        out,
        "{:>12}  {:.3} s of sim time ({} - {} s)",
        "duration",
        c.duration_s(),
        secs(c.first_ns),
        secs(c.last_ns)
    );
    let compression: Vec<_> = c.compression.iter().cloned().collect();
    let _ = writeln!(
        out,
        "{:>12}  {} in {} chunks ({})",
        "messages",
        c.messages,
        c.chunks.map_or_else(|| "?".to_string(), |n| n.to_string()),
        if compression.is_empty() { "-".to_string() } else { compression.join(", ") }
    );
    let _ = writeln!(out, "\nchannels:");
    let tw = c.channels.iter().map(|ch| ch.topic.len()).max().unwrap_or(5).max(5);
    let sw = c.channels.iter().map(|ch| ch.schema.len()).max().unwrap_or(6).max(6);
    let _ = writeln!(out, "  {:<tw$}  {:<sw$}  {:<8}  {:>8}  {:>9}  {:>9}", "topic", "schema", "encoding", "messages", "first [s]", "last [s]");
    for ch in &c.channels {
        let _ = writeln!(
            out,
            "  {:<tw$}  {:<sw$}  {:<8}  {:>8}  {:>9}  {:>9}",
            ch.topic,
            ch.schema,
            ch.message_encoding,
            ch.messages,
            secs(ch.first_ns),
            secs(ch.last_ns)
        );
    }
    if !c.attachments.is_empty() {
        let _ = writeln!(out, "\nattachments:");
        for a in &c.attachments {
            let _ = writeln!(out, "  {}  ({}, {} bytes)", a.name, a.media_type, a.data.len());
        }
    }
    for (name, m) in &c.metadata {
        let _ = writeln!(out, "\nmetadata {name}:");
        let kw = m.keys().map(String::len).max().unwrap_or(0);
        for (k, v) in m {
            // The JSON copies are for machines; their keys are listed one by one elsewhere.
            let shown = if v.len() > 200 { format!("({} bytes of JSON)", v.len()) } else { v.clone() };
            let _ = writeln!(out, "  {k:<kw$}  {shown}");
        }
    }
    say(&out);
    Ok(())
}

pub fn execute_recover(args: &RecoverArgs) -> Result<()> {
    let output = match &args.output {
        Some(o) => o.clone(),
        None => recover::default_output(&args.input).ok_or_else(|| {
            Error::input(format!("recover: give the repaired file's name with -o FIXED.mcap (the input is not a .NAME.partial file): {}", args.input.display()))
        })?,
    };
    let r = recover::recover(&args.input, &output, args.force)?;
    // A run's own leftover (`.NAME.partial`) has done its job once repaired; left in place it
    // would make the next run with `--mcap NAME` ask for a repair again.
    let removed = !args.keep && recover::default_output(&args.input).is_some() && std::fs::remove_file(&args.input).is_ok();
    if !args.quiet {
        let how = match &r.stopped {
            None => "the input was complete".to_string(),
            Some(why) => format!("the input ended in an unfinished record: {why}"),
        };
        say(&format!(
            "recovered {} messages on {} channels, {} - {} s of sim time ({how}) into {}\n",
            r.messages,
            r.channels,
            secs(r.first_ns),
            secs(r.last_ns),
            output.display()
        ));
        if removed {
            say(&format!("removed the unfinished file (its messages are all in the repaired one; --keep keeps it): {}\n", args.input.display()));
        }
    }
    Ok(())
}
