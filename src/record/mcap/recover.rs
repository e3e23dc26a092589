//! `quadcpg recover`: rewrite the MCAP file of a killed run (the `.NAME.partial` left by a
//! SIGKILL, a crash or a full disk) as a complete, indexed file. Every record up to the last
//! complete one is kept: schemas, channels and their ids, messages, metadata, attachments. The
//! recorder writes whole chunks at least every [`super::FLUSH_INTERVAL_S`] of sim time, so what
//! is lost is at most that much of the end of the run.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::read::{read_file, scan, Mode};
use super::{to_nanos, write_options, FLUSH_INTERVAL_S};
use crate::error::{Error, Result};

/// Metadata record added to a repaired file.
pub const META_RECOVERED: &str = "quadcpg.recovered";

/// What [`recover`] kept.
#[derive(Clone, Debug, Default)]
pub struct Recovered {
    pub messages: u64,
    /// Messages on channels never declared (dropped).
    pub dropped: u64,
    pub channels: usize,
    pub metadata: usize,
    pub attachments: usize,
    /// First and last log time kept, ns.
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
    /// Why the input's data section ended early (`None`: it was complete).
    pub stopped: Option<String>,
}

/// The default output for a recorder's temporary file `.NAME.partial`: `NAME` beside it.
pub fn default_output(input: &Path) -> Option<PathBuf> {
    let name = input.file_name()?.to_str()?;
    let stem = name.strip_prefix('.')?.strip_suffix(".partial")?;
    (!stem.is_empty()).then(|| input.with_file_name(stem))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Check `output` before any work: not the input, not a folder, its folder exists, and it
/// does not exist unless `force`.
pub fn check_output(input: &Path, output: &Path, force: bool) -> Result<()> {
    if output.as_os_str().is_empty() {
        return Err(Error::input("-o: empty path"));
    }
    if same_file(input, output) {
        return Err(Error::input(format!("-o: would overwrite the input; write the repaired file elsewhere: {}", output.display())));
    }
    if output.is_dir() {
        return Err(Error::input(format!("-o: is a directory: {}", output.display())));
    }
    if !force && output.exists() {
        return Err(Error::input(format!("-o: file exists (use --force to overwrite): {}", output.display())));
    }
    let dir = match output.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(Error::input(format!("-o: folder does not exist: {}", dir.display())));
    }
    Ok(())
}

fn temp_path(output: &Path) -> PathBuf {
    let name = output.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    output.with_file_name(format!(".{name}.recovering"))
}

/// Rewrite `input` (complete or truncated) as a complete MCAP file at `output`, written under
/// a temporary name and renamed when done. The input is left as it is.
pub fn recover(input: &Path, output: &Path, force: bool) -> Result<Recovered> {
    check_output(input, output, force)?;
    let buf = read_file(input)?;
    let tmp = temp_path(output);
    let werr = |e: ::mcap::McapError| match e {
        ::mcap::McapError::Io(io) => Error::io("cannot write repaired MCAP", output, io),
        other => Error::runtime(format!("cannot write repaired MCAP ({other}): {}", output.display())),
    };
    let mut w: Option<::mcap::Writer<BufWriter<File>>> = None;
    let open = |profile: &str| -> Result<::mcap::Writer<BufWriter<File>>> {
        let f = File::create(&tmp).map_err(|e| Error::io("cannot create repaired MCAP", &tmp, e))?;
        write_options().profile(profile).create(BufWriter::with_capacity(1 << 16, f)).map_err(werr)
    };
    let mut r = Recovered::default();
    let mut last_flush = 0u64;
    let flush_ns = to_nanos(FLUSH_INTERVAL_S);
    let res = scan(&buf, input, Mode::Lenient, |rec| {
        use ::mcap::records::Record;
        if w.is_none() {
            let profile = match &rec {
                Record::Header(h) => h.profile.clone(),
                _ => String::new(),
            };
            w = Some(open(&profile)?);
        }
        let Some(w) = w.as_mut() else { return Ok(()) };
        match rec {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data).map_err(werr)?;
            }
            Record::Channel(c) => {
                w.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata).map_err(werr)?;
                r.channels += 1;
            }
            Record::Message { header, data } => {
                // Chunks end between instants, as the recorder's do.
                let t = header.log_time;
                if r.last_ns.is_some_and(|prev| prev != t) && t.saturating_sub(last_flush) >= flush_ns {
                    w.flush().map_err(werr)?;
                    last_flush = t;
                }
                match w.write_to_known_channel(&header, &data) {
                    Ok(()) => {}
                    Err(::mcap::McapError::UnknownChannel(..)) => {
                        r.dropped += 1;
                        return Ok(());
                    }
                    Err(e) => return Err(werr(e)),
                }
                r.messages += 1;
                r.first_ns = Some(r.first_ns.map_or(t, |a| a.min(t)));
                r.last_ns = Some(r.last_ns.map_or(t, |a| a.max(t)));
            }
            Record::Metadata(m) => {
                w.write_metadata(&m).map_err(werr)?;
                r.metadata += 1;
            }
            Record::Attachment { header, data, .. } => {
                w.attach(&::mcap::Attachment { log_time: header.log_time, create_time: header.create_time, name: header.name, media_type: header.media_type, data })
                    .map_err(werr)?;
                r.attachments += 1;
            }
            _ => {}
        }
        Ok(())
    });
    let finish = |res: Result<Option<String>>, w: Option<::mcap::Writer<BufWriter<File>>>, r: &mut Recovered| -> Result<()> {
        r.stopped = res?;
        if r.channels == 0 && r.messages == 0 && r.metadata == 0 && r.attachments == 0 {
            return Err(Error::input(format!(
                "nothing to recover: no channel, message or metadata in the file{}: {}",
                r.stopped.as_ref().map_or(String::new(), |s| format!(" ({s})")),
                input.display()
            )));
        }
        let mut w = match w {
            Some(w) => w,
            None => open("")?,
        };
        let mut note = BTreeMap::new();
        note.insert("source".to_string(), input.display().to_string());
        note.insert("input_complete".to_string(), r.stopped.is_none().to_string());
        if let Some(s) = &r.stopped {
            note.insert("input_ended".to_string(), s.clone());
        }
        note.insert("recovered_by".to_string(), format!("quadcpg {}", env!("CARGO_PKG_VERSION")));
        w.write_metadata(&::mcap::records::Metadata { name: META_RECOVERED.into(), metadata: note }).map_err(werr)?;
        w.finish().map_err(werr)?;
        let f = w.into_inner().into_inner().map_err(|e| Error::io("cannot write repaired MCAP", &tmp, e.into_error()))?;
        f.sync_all().map_err(|e| Error::io("cannot write repaired MCAP", &tmp, e))?;
        drop(f);
        std::fs::rename(&tmp, output).map_err(|e| Error::io("cannot rename repaired MCAP", output, e))
    };
    let out = finish(res, w, &mut r);
    if out.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    out.map(|()| r)
}
