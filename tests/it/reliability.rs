//! Reliability: whatever a user feeds quadcpg, it answers with a clear error or a
//! correct result, and it never loses a recording.
//!
//! - [`catalogue`]: bad inputs through the real binary, table-driven: exit code 2 (input) or 1,
//!   one stderr line naming the flag, field or file, no panic, nothing left under an output name.
//! - [`faults`]: gains, timesteps and rhythms that make the simulation diverge end the run with
//!   an error stating the sim time, with `--mcap` and `--rrd` finalized up to that point.
//! - [`signals`]: SIGTERM/SIGINT during `run` (`--rrd`, `--mcap`) and `sweep` finish the outputs and
//!   print the partial summary (the MCAP SIGINT case is in `tests/it/mcap.rs`).
//! - [`determinism`]: identical summaries and MCAP bytes from two runs; proptest: random valid
//!   configs and design targets never panic.
//! - [`long_run`]: a 10-minute simulated trot does not fall.

mod catalogue;
mod determinism;
mod faults;
mod hostile;
mod long_run;
mod signals;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

/// A fresh, empty folder for one test or case (unique per process and name).
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-reliability-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every path under `dir`, relative to it (folders included), sorted.
pub fn tree(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeSet<String>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        for e in rd.flatten() {
            let p = e.path();
            out.insert(p.strip_prefix(root).unwrap().display().to_string());
            if p.is_dir() && !p.is_symlink() {
                walk(root, &p, out);
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

/// `quadcpg ARGS` with `dir` as the working folder (where MuJoCo would drop `MUJOCO_LOG.TXT`
/// and `run` its default recording), no stdin.
pub fn quadcpg(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(dir).stdin(Stdio::null()).output().expect("start quadcpg")
}

/// Text that must never reach the user.
pub fn assert_no_panic(stderr: &str, what: &str) {
    for bad in ["panicked", "RUST_BACKTRACE", "stack backtrace"] {
        assert!(!stderr.contains(bad), "{what}: {bad:?} on stderr:\n{stderr}");
    }
}

/// Every stderr line is ours (`quadcpg: …`): nothing from MuJoCo's own printer or from Rust.
pub fn assert_all_lines_ours(stderr: &str, what: &str) {
    for l in stderr.lines().filter(|l| !l.trim().is_empty()) {
        assert!(l.starts_with("quadcpg: "), "{what}: foreign stderr line {l:?}:\n{stderr}");
    }
}

/// The seconds of CPU time `pid` has used (Linux `/proc/PID/stat`, utime + stime).
pub fn cpu_seconds(pid: u32) -> f64 {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return 0.0 };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|x| x.parse().ok()).unwrap_or(0.0) + f.get(12).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// The largest log time (ns) of the messages of an MCAP file, read with the `mcap` crate, and
/// the file's `quadcpg.summary` metadata (as JSON) if present. Panics if the file is not a
/// complete MCAP file (footer, summary section).
pub fn mcap_last_time_and_summary(path: &Path) -> (u64, usize, Option<serde_json::Value>) {
    let buf = std::fs::read(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    mcap::read::footer(&buf).unwrap_or_else(|e| panic!("no MCAP footer in {}: {e}", path.display()));
    let s = mcap::Summary::read(&buf).unwrap().expect("MCAP summary section");
    assert!(s.stats.is_some(), "MCAP statistics missing: {}", path.display());
    let mut last = 0;
    let mut n = 0;
    for m in mcap::MessageStream::new(&buf).expect("MCAP message stream") {
        let m = m.expect("MCAP message");
        last = last.max(m.log_time);
        n += 1;
    }
    let mut summary = None;
    for r in mcap::read::LinearReader::new(&buf).unwrap() {
        if let Ok(mcap::records::Record::Metadata(md)) = r {
            if md.name == quadcpg::record::mcap::META_SUMMARY {
                summary = md.metadata.get("json").map(|j| serde_json::from_str(j).unwrap());
            }
        }
    }
    (last, n, summary)
}

/// The sim times (ns) at which an `.rrd` recording holds a trunk pose, sorted; panics if the
/// file does not decode to the end.
pub fn rrd_trunk_times(path: &Path) -> Vec<i64> {
    use ::rerun::log::{Chunk, LogMsg};
    use ::rerun::{StoreKind, TimelineName};
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let tl = TimelineName::from_static_str("sim_time");
    let tr = ::rerun::Transform3D::descriptor_translation().component;
    let mut times = Vec::new();
    for m in ::rerun::external::re_log_encoding::DecoderApp::decode_lazy(file) {
        let m = m.unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
        if let LogMsg::ArrowMsg(store, arrow) = m {
            if store.kind() != StoreKind::Recording {
                continue;
            }
            let c = Chunk::from_arrow_msg(&arrow).unwrap();
            if c.entity_path().to_string() == "/world/robot/trunk" && !c.is_static() {
                times.extend(c.iter_component_indices(tl, tr).map(|(t, _)| t.as_i64()));
            }
        }
    }
    times.sort_unstable();
    times
}
