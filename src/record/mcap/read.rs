//! Reading MCAP files back: [`Contents`] (channels, counts, metadata; `quadcpg inspect`),
//! [`Recording`] (the [`Scene`], [`RunMeta`] and every [`Frame`] of a quadcpg run, rebuilt from
//! its messages; `quadcpg replay`) and [`recover`] (a killed run's file, rewritten complete).
//!
//! [`Mode::Strict`] refuses anything but a complete MCAP file (start and end magic, footer);
//! [`Mode::Lenient`] reads a truncated one up to its last complete record.

use foxglove::messages::{FrameTransforms, JointStates};
use foxglove::Decode;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use super::{BaseMsg, CpgMsg, FeetMsg, META_RUN, META_SUMMARY, SCENE_ATTACHMENT};
use super::{TOPIC_BASE, TOPIC_CPG, TOPIC_FEET, TOPIC_JOINT_STATES, TOPIC_JOINT_TARGETS, TOPIC_TF};
use crate::error::{Error, Result};
use crate::record::OwnedFrame;
use crate::record::{FootFrame, Recorder, RunMeta, Scene};

/// How to treat a file that does not end properly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Only complete files (footer and end magic present).
    Strict,
    /// Read up to the last complete record (a killed run's `.partial` file).
    Lenient,
}

/// One channel of a file, with what was read of it.
#[derive(Clone, Debug, Default)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// Schema name and encoding (empty when the channel has none).
    pub schema: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub messages: u64,
    /// First and last log time, ns.
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
}

#[derive(Clone, Debug)]
pub struct AttachmentInfo {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// What a linear read of a file found.
#[derive(Clone, Debug, Default)]
pub struct Contents {
    pub path: PathBuf,
    pub size: u64,
    /// The file ends with a footer and the end magic.
    pub complete: bool,
    /// Lenient reads: why reading stopped before the data end record, if it did.
    pub stopped: Option<String>,
    pub profile: String,
    pub library: String,
    /// Sorted by id.
    pub channels: Vec<ChannelInfo>,
    /// In file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub attachments: Vec<AttachmentInfo>,
    /// From the summary (complete files only).
    pub chunks: Option<usize>,
    pub compression: BTreeSet<String>,
    pub messages: u64,
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
}

impl Contents {
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata.iter().rev().find(|(n, _)| n == name).map(|(_, m)| m)
    }
    /// Sim time covered by messages, s.
    pub fn duration_s(&self) -> f64 {
        match (self.first_ns, self.last_ns) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
            _ => 0.0,
        }
    }
}

/// Read a whole file (bad paths are input errors).
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    if path.is_dir() {
        return Err(Error::input(format!("is a directory, not an MCAP file: {}", path.display())));
    }
    std::fs::read(path).map_err(|e| Error::io("cannot read MCAP file", path, e))
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{what}: {}", path.display()))
}

/// Check the magic (and for [`Mode::Strict`] the footer), then call `on_record` for every record
/// of the data section, chunks unpacked, until the data end record. Returns why a lenient read
/// stopped early, if it did.
pub(crate) fn scan<'a>(buf: &'a [u8], path: &Path, mode: Mode, mut on_record: impl FnMut(::mcap::records::Record<'a>) -> Result<()>) -> Result<Option<String>> {
    if !buf.starts_with(::mcap::MAGIC) {
        return Err(bad(path, if buf.is_empty() { "empty file, not an MCAP file" } else { "not an MCAP file (no MCAP magic at the start)" }));
    }
    if mode == Mode::Strict && ::mcap::read::footer(buf).is_err() {
        return Err(bad(path, "MCAP file is incomplete (no footer: truncated, or its run was killed; repair it with `quadcpg recover`)"));
    }
    let options = ::mcap::read::Options::IgnoreEndMagic.into();
    let reader = ::mcap::read::ChunkFlattener::new_with_options(buf, options).map_err(|e| bad(path, format!("cannot read MCAP ({e})")))?;
    for rec in reader {
        match rec {
            Ok(::mcap::records::Record::DataEnd(_)) => return Ok(None),
            Ok(r) => on_record(r)?,
            Err(e) => {
                return match mode {
                    Mode::Strict => Err(bad(path, format!("MCAP file is damaged ({e})"))),
                    Mode::Lenient => Ok(Some(e.to_string())),
                };
            }
        }
    }
    match mode {
        Mode::Strict => Err(bad(path, "MCAP file is damaged (no data end record)")),
        Mode::Lenient => Ok(Some("the file ends without a data end record".into())),
    }
}

/// Everything but the messages' contents: channels with counts and time ranges, metadata,
/// attachments and (complete files) the chunk summary.
pub fn read_contents(path: &Path, mode: Mode) -> Result<Contents> {
    let buf = read_file(path)?;
    let mut c = Contents { path: path.to_path_buf(), size: buf.len() as u64, ..Default::default() };
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let stopped = scan(&buf, path, mode, |r| {
        use ::mcap::records::Record;
        match r {
            Record::Header(h) => {
                c.profile = h.profile;
                c.library = h.library;
            }
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(ch) => {
                let (schema, schema_encoding) = schemas.get(&ch.schema_id).cloned().unwrap_or_default();
                channels.entry(ch.id).or_insert(ChannelInfo {
                    id: ch.id,
                    topic: ch.topic,
                    schema,
                    schema_encoding,
                    message_encoding: ch.message_encoding,
                    ..Default::default()
                });
            }
            Record::Message { header, .. } => {
                let Some(ch) = channels.get_mut(&header.channel_id) else {
                    return Err(bad(path, format!("MCAP file is damaged (message on unknown channel {})", header.channel_id)));
                };
                ch.messages += 1;
                let t = header.log_time;
                ch.first_ns = Some(ch.first_ns.map_or(t, |a| a.min(t)));
                ch.last_ns = Some(ch.last_ns.map_or(t, |a| a.max(t)));
                c.messages += 1;
                c.first_ns = Some(c.first_ns.map_or(t, |a| a.min(t)));
                c.last_ns = Some(c.last_ns.map_or(t, |a| a.max(t)));
            }
            Record::Metadata(m) => c.metadata.push((m.name, m.metadata)),
            Record::Attachment { header, data, .. } => c.attachments.push(AttachmentInfo { name: header.name, media_type: header.media_type, data: data.into_owned() }),
            _ => {}
        }
        Ok(())
    })?;
    c.stopped = stopped;
    c.channels = channels.into_values().collect();
    c.complete = ::mcap::read::footer(&buf).is_ok();
    if c.complete {
        if let Ok(Some(s)) = ::mcap::Summary::read(&buf) {
            c.chunks = Some(s.chunk_indexes.len());
            c.compression = s.chunk_indexes.iter().map(|i| if i.compression.is_empty() { "none".to_string() } else { i.compression.clone() }).collect();
        }
    }
    Ok(c)
}

/// A quadcpg run read back from its MCAP file.
#[derive(Clone, Debug)]
pub struct Recording {
    pub scene: Scene,
    pub meta: RunMeta,
    /// The run summary (absent when the run was killed).
    pub summary: Option<serde_json::Value>,
    /// In time order.
    pub frames: Vec<OwnedFrame>,
    /// Instants with some but not all of a frame's messages (the tail of a recovered file).
    pub incomplete_frames: usize,
    pub complete: bool,
}

#[derive(Default)]
struct Parts {
    tf: Option<FrameTransforms>,
    joints: Option<JointStates>,
    targets: Option<JointStates>,
    cpg: Option<CpgMsg<'static>>,
    feet: Option<FeetMsg<'static>>,
    base: Option<BaseMsg>,
}

#[derive(Clone, Copy)]
enum Kind {
    Tf,
    Joints,
    Targets,
    Cpg,
    Feet,
    Base,
}

fn json<T: serde::de::DeserializeOwned>(data: &[u8]) -> std::result::Result<T, String> {
    serde_json::from_slice(data).map_err(|e| e.to_string())
}

fn parse_json(path: &Path, what: &str, s: Option<&String>) -> Result<serde_json::Value> {
    match s {
        None => Ok(serde_json::Value::Null),
        Some(s) => serde_json::from_str(s).map_err(|e| bad(path, format!("bad {what} in the MCAP metadata ({e})"))),
    }
}

/// Read a quadcpg recording: the scene attachment, the run metadata and every complete frame.
pub fn read_recording(path: &Path, mode: Mode) -> Result<Recording> {
    let buf = read_file(path)?;
    let mut kinds: HashMap<u16, Kind> = HashMap::new();
    let mut parts: BTreeMap<u64, Parts> = BTreeMap::new();
    let mut scene: Option<Scene> = None;
    let mut metadata: HashMap<String, BTreeMap<String, String>> = HashMap::new();
    scan(&buf, path, mode, |r| {
        use ::mcap::records::Record;
        match r {
            Record::Channel(ch) => {
                let kind = match ch.topic.as_str() {
                    TOPIC_TF => Kind::Tf,
                    TOPIC_JOINT_STATES => Kind::Joints,
                    TOPIC_JOINT_TARGETS => Kind::Targets,
                    TOPIC_CPG => Kind::Cpg,
                    TOPIC_FEET => Kind::Feet,
                    TOPIC_BASE => Kind::Base,
                    _ => return Ok(()),
                };
                kinds.insert(ch.id, kind);
            }
            Record::Attachment { header, data, .. } if header.name == SCENE_ATTACHMENT => {
                scene = Some(serde_json::from_slice(&data).map_err(|e| bad(path, format!("bad {SCENE_ATTACHMENT} attachment ({e})")))?);
            }
            Record::Metadata(m) => {
                metadata.insert(m.name, m.metadata);
            }
            Record::Message { header, data } => {
                let Some(&kind) = kinds.get(&header.channel_id) else { return Ok(()) };
                let p = parts.entry(header.log_time).or_default();
                let res = match kind {
                    Kind::Tf => FrameTransforms::decode(&data[..]).map(|m| p.tf = Some(m)).map_err(|e| e.to_string()),
                    Kind::Joints => JointStates::decode(&data[..]).map(|m| p.joints = Some(m)).map_err(|e| e.to_string()),
                    Kind::Targets => JointStates::decode(&data[..]).map(|m| p.targets = Some(m)).map_err(|e| e.to_string()),
                    Kind::Cpg => json::<CpgMsg<'static>>(&data).map(|m| p.cpg = Some(m)),
                    Kind::Feet => json::<FeetMsg<'static>>(&data).map(|m| p.feet = Some(m)),
                    Kind::Base => json::<BaseMsg>(&data).map(|m| p.base = Some(m)),
                };
                let topic = match kind {
                    Kind::Tf => TOPIC_TF,
                    Kind::Joints => TOPIC_JOINT_STATES,
                    Kind::Targets => TOPIC_JOINT_TARGETS,
                    Kind::Cpg => TOPIC_CPG,
                    Kind::Feet => TOPIC_FEET,
                    Kind::Base => TOPIC_BASE,
                };
                res.map_err(|e| bad(path, format!("bad {topic} message at t = {:.3} s ({e})", header.log_time as f64 * 1e-9)))?;
            }
            _ => {}
        }
        Ok(())
    })?;
    let scene = scene.ok_or_else(|| bad(path, format!("not a quadcpg recording (no {SCENE_ATTACHMENT} attachment)")))?;
    let run = metadata.get(META_RUN).cloned().unwrap_or_default();
    let meta = RunMeta {
        gait: run.get("gait").map(|g| g.parse()).transpose().map_err(|e: Error| bad(path, format!("{META_RUN}: {e}")))?.unwrap_or_default(),
        model_path: run.get("model_path").cloned().unwrap_or_default(),
        config: parse_json(path, "config", run.get("config"))?,
        design: parse_json(path, "design", run.get("design"))?,
        rate_hz: run.get("rate_hz").and_then(|s| s.parse().ok()).unwrap_or(0.0),
    };
    let summary = match metadata.get(META_SUMMARY) {
        Some(m) => Some(parse_json(path, "summary", m.get("json"))?),
        None => None,
    };

    let nb = scene.bodies.len();
    let ids: HashMap<&str, usize> = scene.bodies.iter().enumerate().map(|(i, b)| (b.name.as_str(), i)).collect();
    let mut frames = Vec::with_capacity(parts.len());
    let mut incomplete = 0;
    for (ns, p) in parts {
        let (Some(tf), Some(js), Some(tg), Some(cpg), Some(feet), Some(base)) = (p.tf, p.joints, p.targets, p.cpg, p.feet, p.base) else {
            incomplete += 1;
            continue;
        };
        let mut body_pos = vec![[0.0; 3]; nb];
        let mut body_quat = vec![[1.0, 0.0, 0.0, 0.0]; nb];
        for tr in &tf.transforms {
            let Some(&b) = ids.get(tr.child_frame_id.as_str()) else { continue };
            if let Some(v) = tr.translation {
                body_pos[b] = [v.x, v.y, v.z];
            }
            if let Some(q) = tr.rotation {
                body_quat[b] = [q.w, q.x, q.y, q.z];
            }
        }
        let pick = |js: &JointStates, f: fn(&foxglove::messages::JointState) -> Option<f64>| -> [f64; 12] { std::array::from_fn(|i| js.joints.get(i).and_then(f).unwrap_or(f64::NAN)) };
        let mut ff = [FootFrame::default(); 4];
        for (dst, src) in ff.iter_mut().zip(&feet.feet) {
            *dst = FootFrame { contact: src.contact, pos: src.pos, force: src.force };
        }
        frames.push(OwnedFrame {
            t: if cpg.t.is_finite() { cpg.t } else { ns as f64 * 1e-9 },
            body_pos,
            body_quat,
            phases: cpg.phases,
            phase_diffs: cpg.phase_diffs,
            target_diffs: cpg.target_diffs,
            osc: cpg.osc,
            q_des: pick(&tg, |j| j.position),
            q: pick(&js, |j| j.position),
            qd: pick(&js, |j| j.velocity),
            tau: pick(&js, |j| j.effort),
            feet: ff,
            forward_speed: base.forward_speed,
            omega1: cpg.omega1,
            gait: cpg.gait.parse().map_err(|e: Error| bad(path, format!("bad {TOPIC_CPG} message at t = {:.3} s ({e})", cpg.t)))?,
            feedback: cpg.feedback,
            measured_phase: cpg.measured_phase.map(|p| p.unwrap_or(f64::NAN)),
            lateral_speed: base.lateral_speed,
            yaw_rate: base.yaw_rate,
            cmd: base.cmd.unwrap_or([f64::NAN; 3]),
            push_force: base.push_force,
        });
    }
    Ok(Recording { scene, meta, summary, frames, incomplete_frames: incomplete, complete: ::mcap::read::footer(&buf).is_ok() })
}

/// Feed a recording through a recorder as the simulation would: `begin`, every frame, `finish`.
/// `speed` paces the frames against the wall clock (1 = real time); `None` sends them at once.
pub fn replay_into(rec: &Recording, sink: &mut dyn Recorder, speed: Option<f64>) -> Result<()> {
    sink.begin(&rec.scene, &rec.meta)?;
    let wall = std::time::Instant::now();
    let t0 = rec.frames.first().map_or(0.0, |f| f.t);
    let mut result = Ok(());
    for f in &rec.frames {
        if let Some(s) = speed.filter(|s| *s > 0.0 && s.is_finite()) {
            let due = (f.t - t0) / s;
            let now = wall.elapsed().as_secs_f64();
            if due > now {
                std::thread::sleep(std::time::Duration::from_secs_f64(due - now));
            }
        }
        if let Err(e) = sink.record(&f.as_frame()) {
            result = Err(e);
            break;
        }
    }
    let summary = rec.summary.clone().unwrap_or(serde_json::Value::Null);
    let fin = sink.finish(&summary);
    result?;
    fin
}
