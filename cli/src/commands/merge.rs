//! `quadcpg merge A.jsonl B.jsonl … --csv OUT`: the parts of a sharded sweep (`sweep --shard
//! I/N --jsonl PATH`) joined into the CSV that one `sweep --csv` over the whole grid writes.

use clap::Args;
use std::path::PathBuf;

use quadcpg::error::{Error, Result};
use quadcpg::experiment::shard::merge;
use quadcpg::experiment::sweep::to_csv;
use quadcpg::record::output;

#[derive(Args, Debug, Clone)]
pub struct MergeArgs {
    /// JSONL files written by `sweep --jsonl`.
    #[arg(value_name = "JSONL", required = true)]
    pub parts: Vec<PathBuf>,
    /// Write the merged rows as the sweep CSV (required).
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Overwrite an existing CSV.
    #[arg(long)]
    pub force: bool,
    /// Merge parts that do not make the whole sweep (shards missing, a last line cut off by a
    /// kill), saying what is missing [default: refused].
    #[arg(long)]
    pub allow_partial: bool,
}

pub fn execute(args: &MergeArgs) -> Result<()> {
    let csv = args.csv.as_ref().ok_or_else(|| Error::input("--csv PATH is required"))?;
    output::check_writable("--csv", csv, args.force)?;
    // The output is never one of the inputs (with --force it would overwrite the part it reads).
    let mut outputs: Vec<(&str, &std::path::Path)> = args.parts.iter().map(|p| ("a JSONL input", p.as_path())).collect();
    outputs.push(("--csv", csv));
    output::check_distinct(&outputs)?;
    let m = merge(&args.parts, args.allow_partial)?;
    for n in &m.notes {
        eprintln!("quadcpg: warning: {n}");
    }
    output::write_atomic("CSV", csv, to_csv(&m.rows).as_bytes())?;
    let whole = if m.missing_shards.is_empty() { "" } else { " (part of the sweep)" };
    let line = format!("merged {} trials{whole} from {} files: {}", m.rows.len(), args.parts.len(), csv.display());
    if output::is_stdout(csv) {
        eprintln!("quadcpg: {line}");
    } else {
        out!("{line}");
    }
    Ok(())
}
