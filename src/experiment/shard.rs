//! Sweeps past one machine (docs/cli.md): a sweep split into interleaved shards (`--shard I/N`, or
//! from a Slurm job array), each trial a JSON line with a key hashed from its parameters
//! (`--jsonl PATH`), resumable (`--resume` skips the keys already in the file), and the parts
//! merged into the CSV a single-machine sweep writes ([`merge`]).
//!
//! A trial's key is FNV-1a (64 bits) of its run specification as JSON (gait, ω₁, duration,
//! seed, model, config path and overrides, world flags: everything [`crate::plan::prepare`]
//! reads) and of the contents of the model, mapping and config files it names.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;

use super::SweepRow;
use crate::error::{Error, Result};
use crate::spec::RunSpec;

/// Part `index` of `count` interleaved parts: trial k of the grid (gaits sorted, then ω₁) belongs
/// to part k mod count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl FromStr for Shard {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let bad = || Error::input(format!("expects I/N with 0 <= I < N, got '{text}'"));
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// From a Slurm job array: `SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` (default 0) of
    /// `SLURM_ARRAY_TASK_COUNT`; `None` outside one. `get` reads a variable.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>> {
        let (Some(id), Some(count)) = (get("SLURM_ARRAY_TASK_ID"), get("SLURM_ARRAY_TASK_COUNT")) else { return Ok(None) };
        let num = |name: &str, v: &str| v.trim().parse::<usize>().map_err(|_| Error::input(format!("{name} must be a non-negative integer, got '{v}'")));
        let (id, count) = (num("SLURM_ARRAY_TASK_ID", &id)?, num("SLURM_ARRAY_TASK_COUNT", &count)?);
        let min = match get("SLURM_ARRAY_TASK_MIN") {
            Some(m) => num("SLURM_ARRAY_TASK_MIN", &m)?,
            None => 0,
        };
        if id < min || id - min >= count || count == 0 {
            return Err(Error::input(format!(
                "the Slurm array task {id} is not within SLURM_ARRAY_TASK_MIN {min} .. + SLURM_ARRAY_TASK_COUNT {count}: the array must be contiguous (--array=A-B)"
            )));
        }
        Ok(Some(Shard { index: id - min, count }))
    }

    pub fn owns(&self, k: usize) -> bool {
        k % self.count == self.index
    }
}

/// FNV-1a, 64 bits.
pub fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The key of the trial of `run` (gait and ω₁ set): see the module docs.
pub fn trial_key(run: &RunSpec) -> String {
    let mut text = serde_json::to_string(run).unwrap_or_default();
    for p in [&run.model, &run.robot, &run.config].into_iter().flatten() {
        let h = std::fs::read(p).map_or(0, |b| fnv(&b));
        text.push_str(&format!("|{}:{h:016x}", p.display()));
    }
    format!("{:016x}", fnv(text.as_bytes()))
}

/// One line of a `--jsonl` file: the trial's key, seed and shard, and its row.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JsonlRow {
    pub key: String,
    pub seed: u64,
    pub shard: Option<Shard>,
    #[serde(flatten)]
    pub row: SweepRow,
}

/// A `--jsonl` file being appended to, one flushed line per trial, from any worker thread.
pub struct JsonlSink {
    file: Mutex<std::fs::File>,
    path: PathBuf,
}

impl JsonlSink {
    /// Open `path` for appending. `resume`: keep what is there (a last line cut off by a kill is
    /// dropped) and return its rows; `force`: start it over; neither: it must not exist.
    pub fn open(path: &Path, resume: bool, force: bool) -> Result<(Self, Vec<JsonlRow>)> {
        let mut rows = Vec::new();
        if path.exists() {
            if resume {
                let (kept, valid_len) = read_lines(path)?;
                rows = kept;
                let f = std::fs::OpenOptions::new().write(true).open(path).map_err(|e| Error::io("cannot open", path, e))?;
                f.set_len(valid_len).map_err(|e| Error::io("cannot drop the cut-off last line of", path, e))?;
            } else if !force {
                return Err(Error::input(format!("--jsonl: {} exists; add --resume to continue it or --force to start it over", path.display())));
            } else {
                std::fs::write(path, b"").map_err(|e| Error::io("cannot empty", path, e))?;
            }
        }
        let file = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(|e| Error::io("cannot open", path, e))?;
        Ok((JsonlSink { file: Mutex::new(file), path: path.to_path_buf() }, rows))
    }

    /// Append one line (and flush it: a kill loses at most the trial running).
    pub fn append(&self, row: &JsonlRow) -> Result<()> {
        let mut line = serde_json::to_string(row).map_err(|e| Error::runtime(e.to_string()))?;
        line.push('\n');
        let mut f = self.file.lock().map_err(|_| Error::runtime("the --jsonl writer was poisoned"))?;
        f.write_all(line.as_bytes()).and_then(|_| f.flush()).map_err(|e| Error::io("cannot append to", &self.path, e))
    }
}

/// The complete lines of a JSONL file and the byte length they take (a last line without its
/// newline, cut off by a kill, is not counted). A complete line that does not parse is an error
/// naming the file and line.
pub fn read_lines(path: &Path) -> Result<(Vec<JsonlRow>, u64)> {
    let (rows, len, _) = read_lines_counting(path)?;
    Ok((rows, len))
}

/// [`read_lines`], and whether a cut-off last line was left out.
fn read_lines_counting(path: &Path) -> Result<(Vec<JsonlRow>, u64, bool)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io("cannot read", path, e))?;
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let mut rows = Vec::new();
    for (n, line) in text[..complete].lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: JsonlRow = serde_json::from_str(line).map_err(|e| Error::input(format!("{}:{}: not a sweep row: {e}", path.display(), n + 1)))?;
        rows.push(r);
    }
    let cut = !text[complete..].trim().is_empty();
    Ok((rows, complete as u64, cut))
}

/// The rows of a merge and what the user should hear about them (one line each).
#[derive(Clone, Debug)]
pub struct Merged {
    pub rows: Vec<SweepRow>,
    /// Shards of the sweep that are not among the parts, with `allow_partial` (else an error).
    pub missing_shards: Vec<usize>,
    pub notes: Vec<String>,
}

/// Join the rows of several JSONL files: one per key (a key seen twice must carry the same row),
/// sorted as a sweep sorts them (gait, then ω₁). The parts must be one sweep, whole: every row
/// of the same number of shards, every shard present, no line cut off (a killed shard's last
/// line); with `allow_partial` a missing shard or a cut-off line is a note instead.
pub fn merge(paths: &[PathBuf], allow_partial: bool) -> Result<Merged> {
    let mut by_key: HashMap<String, (SweepRow, PathBuf)> = HashMap::new();
    let mut notes = Vec::new();
    let mut count: Option<(usize, PathBuf)> = None;
    let mut seen = std::collections::BTreeSet::new();
    for p in paths {
        let (rows, _, cut) = read_lines_counting(p)?;
        if cut {
            let msg = format!("{}: the last line is cut off (a shard killed while writing it)", p.display());
            if !allow_partial {
                return Err(Error::input(format!("{msg}; finish the shard with `sweep --resume`, or merge what is there with --allow-partial")));
            }
            notes.push(format!("{msg}: left out"));
        }
        for r in &rows {
            let n = r.shard.map_or(1, |s| s.count);
            match &count {
                Some((c, at)) if *c != n => {
                    return Err(Error::input(format!(
                        "the parts are not one sweep: {} has rows of {c} shard(s), {} of {n}",
                        at.display(),
                        p.display()
                    )))
                }
                Some(_) => {}
                None => count = Some((n, p.clone())),
            }
            seen.insert(r.shard.map_or(0, |s| s.index));
        }
        for r in rows {
            match by_key.get(&r.key) {
                Some((old, where_)) if *old != r.row => {
                    return Err(Error::input(format!("trial {} differs between {} and {}", r.key, where_.display(), p.display())));
                }
                Some(_) => {}
                None => {
                    by_key.insert(r.key.clone(), (r.row, p.clone()));
                }
            }
        }
    }
    let mut rows: Vec<SweepRow> = by_key.into_values().map(|(r, _)| r).collect();
    rows.sort_by(|a, b| a.gait.cmp(&b.gait).then(a.omega1.total_cmp(&b.omega1)));
    let n = count.map_or(0, |c| c.0);
    let missing_shards: Vec<usize> = (0..n).filter(|i| !seen.contains(i)).collect();
    if !missing_shards.is_empty() {
        let list = missing_shards.iter().map(|i| format!("{i}/{n}")).collect::<Vec<_>>().join(", ");
        if !allow_partial {
            return Err(Error::input(format!("shard(s) {list} of the sweep are missing from the parts: give every part, or merge what is there with --allow-partial")));
        }
        notes.push(format!("shard(s) {list} are missing: the CSV holds part of the sweep"));
    }
    if rows.is_empty() {
        return Err(Error::input("the parts hold no trials"));
    }
    Ok(Merged { rows, missing_shards, notes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_come_from_slurm() {
        assert_eq!("1/4".parse::<Shard>().unwrap(), Shard { index: 1, count: 4 });
        for bad in ["4/4", "1", "a/2", "0/0", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let env = |vars: &'static [(&'static str, &'static str)]| move |k: &str| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string());
        assert_eq!(Shard::from_env(env(&[])).unwrap(), None);
        assert_eq!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "7"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "5")])).unwrap(), Some(Shard { index: 2, count: 4 }));
        assert!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "5")])).is_err());
        // Interleaved: every trial in exactly one part.
        for k in 0..20 {
            assert_eq!((0..3).filter(|i| Shard { index: *i, count: 3 }.owns(k)).count(), 1);
        }
    }

    #[test]
    fn keys_follow_every_parameter() {
        let a = RunSpec::for_gait(crate::gait::Gait::Trot, 5.0).with_omega1(15.0);
        assert_eq!(trial_key(&a), trial_key(&a.clone()));
        assert_ne!(trial_key(&a), trial_key(&a.clone().with_omega1(15.000001)));
        assert_ne!(trial_key(&a), trial_key(&RunSpec { seed: Some(2), ..a.clone() }));
        assert_ne!(trial_key(&a), trial_key(&RunSpec { duration: Some(6.0), ..a }));
    }
}
