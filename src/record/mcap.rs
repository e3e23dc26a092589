//! MCAP sink: records a run as an MCAP file that Foxglove and other MCAP tools understand and
//! that [`read`] turns back into the [`Scene`] and [`Frame`]s (`quadcpg replay`).
//!
//! Content (timestamps are sim time in ns, log and publish time alike):
//!
//! | topic | schema (encoding) | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` (protobuf) | every body's world pose, parent `world`, child = body name |
//! | `/robot` | `foxglove.SceneUpdate` (protobuf) | the geometry once: a frame-locked entity per body |
//! | `/contacts` | `foxglove.SceneUpdate` (protobuf) | one arrow per foot in contact, 1 mm per N |
//! | `/joint_states` | `foxglove.JointStates` (protobuf) | measured angle, velocity and torque per joint |
//! | `/joint_targets` | `foxglove.JointStates` (protobuf) | the PD targets q* (position only) |
//! | `/cpg` | `quadcpg.CpgState` (JSON, JSON schema) | phases, phase differences, targets, z, ω₁, gait |
//! | `/feet` | `quadcpg.FeetState` (JSON) | contact flag, contact point and ground force per foot |
//! | `/base` | `quadcpg.BaseState` (JSON) | forward speed and the base pose |
//!
//! Metadata records `quadcpg.run` (gait, model path, rate, config and design as JSON),
//! `quadcpg.config` and `quadcpg.design` (the same, one key per leaf), `quadcpg.summary` (at the
//! end); the [`Scene`] is the attachment `scene.json`.
//!
//! Never lose a recording: the file is written under [`output::partial_path`] and renamed when
//! [`Recorder::finish`] completes it (also after SIGINT/SIGTERM, which end the run loop). Chunks
//! (zstd) are buffered in memory and written whole, at least every [`FLUSH_INTERVAL_S`] of sim
//! time, so a killed run leaves a file of complete chunks that `quadcpg recover` repairs.

pub mod read;
pub mod recover;
mod scene_update;

use foxglove::messages::{FrameTransform, FrameTransforms, JointState, JointStates, Quaternion, SceneUpdate, Timestamp, Vector3};
use foxglove::Encode;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::{Frame, Recorder, RunMeta, Scene};
use crate::error::{Error, Result};
use crate::record::output;

/// Body poses.
pub const TOPIC_TF: &str = "/tf";
/// Robot geometry (once).
pub const TOPIC_ROBOT: &str = "/robot";
/// Foot force arrows.
pub const TOPIC_CONTACTS: &str = "/contacts";
pub const TOPIC_JOINT_STATES: &str = "/joint_states";
pub const TOPIC_JOINT_TARGETS: &str = "/joint_targets";
pub const TOPIC_CPG: &str = "/cpg";
pub const TOPIC_FEET: &str = "/feet";
pub const TOPIC_BASE: &str = "/base";
/// The fixed frame of `/tf`.
pub const WORLD_FRAME: &str = "world";
/// Attachment holding the [`Scene`] as JSON.
pub const SCENE_ATTACHMENT: &str = "scene.json";
pub const META_RUN: &str = "quadcpg.run";
pub const META_CONFIG: &str = "quadcpg.config";
pub const META_DESIGN: &str = "quadcpg.design";
pub const META_SUMMARY: &str = "quadcpg.summary";
/// A chunk ends at least this often, s of sim time: a killed run loses less than this.
pub const FLUSH_INTERVAL_S: f64 = 0.5;
/// Leg names in binding order.
pub const LEGS: [&str; 4] = ["LF", "RF", "LH", "RH"];
/// Set to print `mcap: recording t = …` on stderr before every frame is written (tests use it to
/// know how far a child process got before it was killed).
pub const TRACE_ENV: &str = "QUADCPG_MCAP_TRACE";

/// Where a run's MCAP recording goes (the `run` flag `--mcap`, as a plain value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct McapSink {
    /// Record the run as MCAP (Foxglove schemas, zstd chunks); see `quadcpg inspect`/`replay`.
    pub mcap: Option<PathBuf>,
}

impl McapSink {
    /// Check the path before the simulation starts (`force`: overwrite an existing file).
    pub fn validate(&self, force: bool) -> Result<()> {
        self.validate_as("--mcap", force)
    }

    /// [`McapSink::validate`] with the output named `what` in errors (the Python keyword `mcap`).
    pub fn validate_as(&self, what: &str, force: bool) -> Result<()> {
        let Some(path) = &self.mcap else { return Ok(()) };
        output::not_stdout(what, path)?;
        let partial = output::partial_path(path);
        if !force && partial.is_file() {
            return Err(Error::input(format!(
                "{what}: an unfinished recording is in the way (repair it with `quadcpg recover {}`, which then removes it, or use --force to discard it): {}",
                partial.display(),
                partial.display()
            )));
        }
        output::check_writable(what, path, force)
    }

    /// The sink for a path that is set, as one that can move between threads (the learning
    /// environment's). Encoding and zstd compression run on a worker thread, off the step loop.
    pub fn recorder_send(&self, force: bool) -> Result<Box<dyn Recorder + Send>> {
        let p = self.mcap.as_ref().ok_or_else(|| crate::error::Error::runtime("internal: no MCAP path"))?;
        Ok(Box::new(super::threaded::Threaded::new("mcap", McapRecorder::new(p, force))?))
    }

    pub fn recorder(&self, force: bool) -> Result<Option<Box<dyn Recorder>>> {
        match &self.mcap {
            None => Ok(None),
            Some(_) => Ok(Some(self.recorder_send(force)?)),
        }
    }
}

/// Payload of `/cpg` (`quadcpg.CpgState`). The channel's JSON schema is derived from this
/// struct (`schemars`), so the two cannot drift apart.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "quadcpg.CpgState", description = "State of the Stuart-Landau CPG network at one instant")]
pub struct CpgMsg<'a> {
    /// sim time, s (the log time rounds it to ns)
    pub t: f64,
    /// oscillator phases phi1..phi4, rad, wrapped to (-pi, pi]
    pub phases: [f64; 4],
    /// phase differences d12, d23, d34 wrapped to (-pi, pi], rad
    pub phase_diffs: [f64; 3],
    /// design targets of the phase differences, rad
    pub target_diffs: [f64; 3],
    /// oscillator states z_i = (Re, Im)
    pub osc: [[f64; 2]; 4],
    /// CPG base frequency omega1, rad/s
    pub omega1: f64,
    /// gait in force
    pub gait: std::borrow::Cow<'a, str>,
    /// load feedback's term in each oscillator's phase velocity, rad/s (0 when off)
    #[serde(default)]
    pub feedback: [f64; 4],
    /// each leg's measured phase: time since its latest touchdown at the CPG's frequency,
    /// cycles in [0, 1) (null before the first); equals phases/2pi mod 1 when the feet land on time
    #[serde(default)]
    pub measured_phase: [Option<f64>; 4],
}

/// One foot in `/feet`.
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
pub struct FootMsg<'a> {
    /// LF, RF, LH or RH
    pub leg: std::borrow::Cow<'a, str>,
    /// the foot touches the ground
    pub contact: bool,
    /// contact point in the world (foot centre when in the air), m
    pub pos: [f64; 3],
    /// force of the ground on the foot, world frame, N
    pub force: [f64; 3],
}

/// Payload of `/feet` (`quadcpg.FeetState`).
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "quadcpg.FeetState", description = "Foot contacts, in leg order LF, RF, LH, RH")]
pub struct FeetMsg<'a> {
    /// one per leg, LF, RF, LH, RH
    pub feet: Vec<FootMsg<'a>>,
}

/// Payload of `/base` (`quadcpg.BaseState`).
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "quadcpg.BaseState", description = "The floating base")]
pub struct BaseMsg {
    /// base velocity along its heading, m/s
    pub forward_speed: f64,
    /// base velocity across its heading (left positive), m/s
    #[serde(default)]
    pub lateral_speed: f64,
    /// base yaw rate (counter-clockwise), rad/s
    #[serde(default)]
    pub yaw_rate: f64,
    /// the velocity command in force: vx, vy (m/s), yaw rate (rad/s); null without one
    #[serde(default)]
    pub cmd: Option<[f64; 3]>,
    /// force of the push acting on the base, world frame, N (zero between pushes)
    #[serde(default)]
    pub push_force: [f64; 3],
    /// world position, m
    pub position: [f64; 3],
    /// world orientation, quaternion (w, x, y, z)
    pub orientation: [f64; 4],
}

/// The JSON schema of a JSON channel's payload, derived from its struct.
pub fn json_schema<T: JsonSchema>() -> String {
    serde_json::to_string_pretty(&schemars::schema_for!(T)).unwrap_or_default()
}

/// The writer options shared by the sink and `recover`: zstd chunks buffered in memory and
/// written whole (no seeking back into a half-written chunk), single-threaded compression.
pub(crate) fn write_options() -> ::mcap::WriteOptions {
    ::mcap::WriteOptions::new()
        .compression(Some(::mcap::Compression::Zstd))
        // Level 1: about half the CPU of zstd's default in the step loop, files ~10 % larger.
        .compression_level(1)
        .compression_threads(0)
        .disable_seeking(true)
        .library(format!("quadcpg {}", env!("CARGO_PKG_VERSION")))
}

/// Sim time in s to MCAP time in ns.
pub fn to_nanos(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// Flatten a JSON value into `prefix.key = value` pairs (leaves as JSON text, strings bare).
pub(crate) fn flatten_json(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten_json(&key, v, out);
            }
        }
        serde_json::Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        other => {
            out.insert(if prefix.is_empty() { "value".into() } else { prefix.to_string() }, other.to_string());
        }
    }
}

fn mcap_err(what: &str, path: &Path, e: ::mcap::McapError) -> Error {
    match e {
        ::mcap::McapError::Io(io) => Error::io(what, path, io),
        other => Error::runtime(format!("{what}: {other}: {}", path.display())),
    }
}

/// The recording's channels, in the order the file declares them (and the live server
/// advertises them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    Tf,
    Robot,
    Contacts,
    JointStates,
    JointTargets,
    Cpg,
    Feet,
    Base,
}

/// One channel: its topic, schema (name, encoding, data) and message encoding.
pub struct ChannelDef {
    pub topic: &'static str,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: Vec<u8>,
    pub message_encoding: String,
}

fn proto_def<T: Encode>(topic: &'static str) -> std::io::Result<ChannelDef> {
    let schema = T::get_schema().ok_or_else(|| std::io::Error::other(format!("no schema for {topic}")))?;
    Ok(ChannelDef { topic, schema_name: schema.name, schema_encoding: schema.encoding, schema: schema.data.into_owned(), message_encoding: T::get_message_encoding() })
}

fn json_def(topic: &'static str, name: &str, schema: String) -> ChannelDef {
    ChannelDef { topic, schema_name: name.into(), schema_encoding: "jsonschema".into(), schema: schema.into_bytes(), message_encoding: "json".into() }
}

/// Every channel, in [`Topic`] order.
pub fn channel_defs() -> std::io::Result<Vec<ChannelDef>> {
    Ok(vec![
        proto_def::<FrameTransforms>(TOPIC_TF)?,
        proto_def::<SceneUpdate>(TOPIC_ROBOT)?,
        proto_def::<SceneUpdate>(TOPIC_CONTACTS)?,
        proto_def::<JointStates>(TOPIC_JOINT_STATES)?,
        proto_def::<JointStates>(TOPIC_JOINT_TARGETS)?,
        json_def(TOPIC_CPG, "quadcpg.CpgState", json_schema::<CpgMsg>()),
        json_def(TOPIC_FEET, "quadcpg.FeetState", json_schema::<FeetMsg>()),
        json_def(TOPIC_BASE, "quadcpg.BaseState", json_schema::<BaseMsg>()),
    ])
}

/// Turns frames into the channels' messages (the MCAP file's and the live server's): the
/// robot's geometry with the first frame (again after [`FrameEncoder::resend_robot`]), then
/// each frame's poses, joints, targets, contacts, CPG, feet and base.
pub struct FrameEncoder {
    robot: Vec<u8>,
    robot_due: bool,
    tf: FrameTransforms,
    joints: JointStates,
    targets: JointStates,
    buf: Vec<u8>,
    base_body: usize,
}

impl FrameEncoder {
    pub fn new(scene: &Scene) -> std::io::Result<Self> {
        let tf = FrameTransforms {
            transforms: scene
                .bodies
                .iter()
                .skip(1)
                .map(|b| FrameTransform {
                    timestamp: None,
                    parent_frame_id: WORLD_FRAME.into(),
                    child_frame_id: b.name.clone(),
                    translation: Some(Vector3::default()),
                    rotation: Some(Quaternion { w: 1.0, ..Default::default() }),
                })
                .collect(),
        };
        let joints = JointStates {
            timestamp: None,
            joints: (0..12)
                .map(|i| JointState {
                    name: scene.joint_names.get(i).cloned().unwrap_or_else(|| format!("joint{i}")),
                    ..Default::default()
                })
                .collect(),
        };
        let mut robot = Vec::new();
        scene_update::robot(scene).encode(&mut robot).map_err(|e| std::io::Error::other(e.to_string()))?;
        Ok(FrameEncoder { robot, robot_due: true, tf, targets: joints.clone(), joints, buf: Vec::with_capacity(4096), base_body: scene.base_body })
    }

    /// Send the robot's geometry again with the next frame (a viewer that joined late).
    pub fn resend_robot(&mut self) {
        self.robot_due = true;
    }

    fn proto<E: From<std::io::Error>>(&mut self, topic: Topic, ns: u64, msg: &impl Encode, put: &mut impl FnMut(Topic, u64, &[u8]) -> std::result::Result<(), E>) -> std::result::Result<(), E> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| std::io::Error::other(e.to_string()))?;
        put(topic, ns, &self.buf)
    }

    fn json<E: From<std::io::Error>>(&mut self, topic: Topic, ns: u64, msg: &impl Serialize, put: &mut impl FnMut(Topic, u64, &[u8]) -> std::result::Result<(), E>) -> std::result::Result<(), E> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(std::io::Error::other)?;
        put(topic, ns, &self.buf)
    }

    /// Frame `f`'s messages, each handed to `put` (topic, log time in ns, payload).
    pub fn frame<E: From<std::io::Error>>(&mut self, f: &Frame<'_>, put: &mut impl FnMut(Topic, u64, &[u8]) -> std::result::Result<(), E>) -> std::result::Result<(), E> {
        let ns = to_nanos(f.t);
        let ts = Some(stamp(ns));
        if self.robot_due {
            self.robot_due = false;
            put(Topic::Robot, ns, &self.robot)?;
        }
        let mut tf = std::mem::take(&mut self.tf);
        for (i, tr) in tf.transforms.iter_mut().enumerate() {
            let b = i + 1;
            let (Some(p), Some(q)) = (f.body_pos.get(b), f.body_quat.get(b)) else { continue };
            tr.timestamp = ts;
            tr.translation = Some(Vector3 { x: p[0], y: p[1], z: p[2] });
            tr.rotation = Some(Quaternion { w: q[0], x: q[1], y: q[2], z: q[3] });
        }
        let r = self.proto(Topic::Tf, ns, &tf, put);
        self.tf = tf;
        r?;

        let mut js = std::mem::take(&mut self.joints);
        js.timestamp = ts;
        for (i, j) in js.joints.iter_mut().enumerate() {
            j.position = Some(f.q[i]);
            j.velocity = Some(f.qd[i]);
            j.effort = Some(f.tau[i]);
        }
        let r = self.proto(Topic::JointStates, ns, &js, put);
        self.joints = js;
        r?;
        let mut js = std::mem::take(&mut self.targets);
        js.timestamp = ts;
        for (i, j) in js.joints.iter_mut().enumerate() {
            j.position = Some(f.q_des[i]);
        }
        let r = self.proto(Topic::JointTargets, ns, &js, put);
        self.targets = js;
        r?;

        let contacts = scene_update::contacts(&f.feet, ts);
        self.proto(Topic::Contacts, ns, &contacts, put)?;

        let cpg = CpgMsg {
            t: f.t,
            phases: f.phases,
            phase_diffs: f.phase_diffs,
            target_diffs: f.target_diffs,
            osc: f.osc,
            omega1: f.omega1,
            gait: f.gait.name().into(),
            feedback: f.feedback,
            measured_phase: f.measured_phase.map(|p| Some(p).filter(|p| p.is_finite())),
        };
        self.json(Topic::Cpg, ns, &cpg, put)?;
        let feet = FeetMsg { feet: f.feet.iter().zip(LEGS).map(|(ft, leg)| FootMsg { leg: leg.into(), contact: ft.contact, pos: ft.pos, force: ft.force }).collect() };
        self.json(Topic::Feet, ns, &feet, put)?;
        let b = self.base_body;
        let base = BaseMsg {
            forward_speed: f.forward_speed,
            lateral_speed: f.lateral_speed,
            yaw_rate: f.yaw_rate,
            cmd: f.cmd[0].is_finite().then_some(f.cmd),
            push_force: f.push_force,
            position: f.body_pos.get(b).copied().unwrap_or_default(),
            orientation: f.body_quat.get(b).copied().unwrap_or([1.0, 0.0, 0.0, 0.0]),
        };
        self.json(Topic::Base, ns, &base, put)
    }
}

struct Open {
    w: McapWriter,
    /// Channel ids in [`Topic`] order.
    ch: [u16; 8],
    seq: u32,
    last_flush_t: f64,
    enc: FrameEncoder,
}

/// The MCAP [`Recorder`]. Opens `.NAME.partial` in `begin`, renames it to NAME in `finish`.
pub struct McapRecorder {
    path: PathBuf,
    partial: PathBuf,
    force: bool,
    trace: bool,
    open: Option<Open>,
}

impl McapRecorder {
    pub fn new(path: &Path, force: bool) -> Self {
        McapRecorder {
            path: path.to_path_buf(),
            partial: output::partial_path(path),
            force,
            trace: std::env::var_os(TRACE_ENV).is_some_and(|v| !v.is_empty()),
            open: None,
        }
    }

    fn err(&self, e: ::mcap::McapError) -> Error {
        mcap_err("cannot write MCAP", &self.partial, e)
    }

    fn start(&self, scene: &Scene, meta: &RunMeta) -> std::result::Result<Open, ::mcap::McapError> {
        let file = File::create(&self.partial)?;
        let mut w = write_options().create(BufWriter::with_capacity(1 << 16, file))?;
        // Static records first, outside any chunk, so that even a killed run keeps them.
        let scene_json = serde_json::to_vec(scene).map_err(std::io::Error::other)?;
        w.attach(&::mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: SCENE_ATTACHMENT.into(),
            media_type: "application/json".into(),
            data: scene_json.into(),
        })?;
        let mut run = BTreeMap::new();
        run.insert("quadcpg_version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        run.insert("gait".to_string(), meta.gait.name().to_string());
        run.insert("model_path".to_string(), meta.model_path.clone());
        run.insert("rate_hz".to_string(), meta.rate_hz.to_string());
        run.insert("config".to_string(), meta.config.to_string());
        run.insert("design".to_string(), meta.design.to_string());
        run.insert("scene".to_string(), SCENE_ATTACHMENT.to_string());
        w.write_metadata(&::mcap::records::Metadata { name: META_RUN.into(), metadata: run })?;
        for (name, v) in [(META_CONFIG, &meta.config), (META_DESIGN, &meta.design)] {
            let mut m = BTreeMap::new();
            flatten_json("", v, &mut m);
            w.write_metadata(&::mcap::records::Metadata { name: name.into(), metadata: m })?;
        }

        let mut ch = [0u16; 8];
        for (i, d) in channel_defs()?.iter().enumerate() {
            let id = w.add_schema(&d.schema_name, &d.schema_encoding, &d.schema)?;
            ch[i] = w.add_channel(id, d.topic, &d.message_encoding, &BTreeMap::new())?;
        }
        w.flush()?;
        Ok(Open { w, ch, seq: 0, last_flush_t: 0.0, enc: FrameEncoder::new(scene)? })
    }
}

type McapWriter = ::mcap::Writer<BufWriter<File>>;

impl Open {
    fn frame(&mut self, f: &Frame<'_>) -> std::result::Result<(), ::mcap::McapError> {
        let (w, ch, seq) = (&mut self.w, &self.ch, &mut self.seq);
        self.enc.frame(f, &mut |topic: Topic, ns: u64, data: &[u8]| {
            *seq += 1;
            let header = ::mcap::records::MessageHeader { channel_id: ch[topic as usize], sequence: *seq, log_time: ns, publish_time: ns };
            w.write_to_known_channel(&header, data)
        })?;
        // End the chunk at least every FLUSH_INTERVAL_S of sim time: what a kill can lose.
        if f.t - self.last_flush_t >= FLUSH_INTERVAL_S - 1e-9 {
            self.w.flush()?;
            self.last_flush_t = f.t;
        }
        Ok(())
    }
}

impl Recorder for McapRecorder {
    fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> Result<()> {
        if self.open.is_some() {
            return Err(Error::runtime(format!("internal: MCAP recording begun twice: {}", self.path.display())));
        }
        match self.start(scene, meta) {
            Ok(open) => {
                self.open = Some(open);
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&self.partial);
                Err(self.err(e))
            }
        }
    }

    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        let Some(open) = &mut self.open else { return Ok(()) };
        // Before writing: a process killed at any point has written no frame after the last
        // one it announced.
        if self.trace {
            // One write(2) for the whole line: `eprintln!` writes the pieces of a formatted float
            // separately, so a process killed between them left a torn line ("t = 205" for
            // 205.500000) that read as an earlier time than the frame being written.
            use std::io::Write as _;
            let line = format!("mcap: recording t = {:.6}\n", frame.t);
            let _ = std::io::stderr().lock().write_all(line.as_bytes());
        }
        open.frame(frame).map_err(|e| self.err(e))
    }

    fn finish(&mut self, summary: &serde_json::Value) -> Result<()> {
        let Some(mut open) = self.open.take() else { return Ok(()) };
        let res = (|| -> std::result::Result<(), ::mcap::McapError> {
            if !summary.is_null() {
                // Wall-clock figures would make the files of identical runs differ.
                let mut summary = summary.clone();
                if let Some(o) = summary.as_object_mut() {
                    o.remove("wall_s");
                    o.remove("realtime_factor");
                }
                let mut m = BTreeMap::new();
                flatten_json("", &summary, &mut m);
                m.insert("json".into(), summary.to_string());
                open.w.write_metadata(&::mcap::records::Metadata { name: META_SUMMARY.into(), metadata: m })?;
            }
            open.w.finish()?;
            Ok(())
        })();
        res.map_err(|e| self.err(e))?;
        let file = open.w.into_inner().into_inner().map_err(|e| Error::io("cannot write MCAP", &self.partial, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io("cannot write MCAP", &self.partial, e))?;
        drop(file);
        if !self.force && self.path.exists() {
            return Err(Error::runtime(format!(
                "--mcap: a file appeared under the final name during the run; the recording is left at {}",
                self.partial.display()
            )));
        }
        std::fs::rename(&self.partial, &self.path).map_err(|e| Error::io("cannot rename finished MCAP", &self.path, e))
    }
}

/// A recorder dropped without `finish` (another sink failed to begin, or a panic): finish the
/// file if it holds frames, else remove it.
impl Drop for McapRecorder {
    fn drop(&mut self) {
        match &self.open {
            Some(open) if open.seq > 0 => {
                let _ = self.finish(&serde_json::Value::Null);
            }
            Some(_) => {
                self.open = None;
                let _ = std::fs::remove_file(&self.partial);
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod schema_tests {
    use super::*;

    /// The derived schemas say what the old hand-written ones said: titles, every field
    /// required, fixed array lengths, descriptions from the doc comments.
    #[test]
    fn derived_schemas_name_and_bound_every_field() {
        let v: serde_json::Value = serde_json::from_str(&json_schema::<CpgMsg>()).unwrap();
        assert_eq!(v["title"], "quadcpg.CpgState");
        let req: Vec<&str> = v["required"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
        for f in ["t", "phases", "phase_diffs", "target_diffs", "osc", "omega1", "gait"] {
            assert!(req.contains(&f), "{f} not required: {v}");
        }
        assert_eq!(v["properties"]["phases"]["minItems"], 4);
        assert_eq!(v["properties"]["phases"]["maxItems"], 4);
        assert!(v["properties"]["omega1"]["description"].as_str().unwrap().contains("rad/s"));
        let f: serde_json::Value = serde_json::from_str(&json_schema::<FeetMsg>()).unwrap();
        assert_eq!(f["title"], "quadcpg.FeetState");
        let b: serde_json::Value = serde_json::from_str(&json_schema::<BaseMsg>()).unwrap();
        assert_eq!(b["properties"]["orientation"]["maxItems"], 4);
    }
}
