//! MCAP recordings: read back with the `mcap` crate (channels, schemas, counts against duration ×
//! rate, monotonic timestamps, chunking), replayed into a `MemoryRecorder` against the live run,
//! a SIGKILLed recording repaired by `quadcpg recover`, a SIGINTed one complete without repair,
//! and bad input through the binary (exit 2, one stderr line, no panic).

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use quadcpg::{prepare, simulate, RunSpec};
use quadcpg::record::output::partial_path;
use quadcpg::record::mcap::read::{read_recording, replay_into, Mode};
use quadcpg::record::mcap::{self as qmcap, TRACE_ENV};
use quadcpg::record::MemoryRecorder;

const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

/// Topic, schema name, schema encoding, message encoding, one message per frame.
const CHANNELS: [(&str, &str, &str, &str, bool); 8] = [
    ("/tf", "foxglove.FrameTransforms", "protobuf", "protobuf", true),
    ("/robot", "foxglove.SceneUpdate", "protobuf", "protobuf", false),
    ("/contacts", "foxglove.SceneUpdate", "protobuf", "protobuf", true),
    ("/joint_states", "foxglove.JointStates", "protobuf", "protobuf", true),
    ("/joint_targets", "foxglove.JointStates", "protobuf", "protobuf", true),
    ("/cpg", "quadcpg.CpgState", "jsonschema", "json", true),
    ("/feet", "quadcpg.FeetState", "jsonschema", "json", true),
    ("/base", "quadcpg.BaseState", "jsonschema", "json", true),
];


/// A fresh folder for one test.
fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("mcap-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}


fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

/// JSON equality up to the last bit of a float (JSON text round trips to within an ulp).
fn json_close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => close(x.as_f64().unwrap(), y.as_f64().unwrap()),
        (V::Array(x), V::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(a, b)| json_close(a, b)),
        (V::Object(x), V::Object(y)) => x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| json_close(v, w))),
        _ => a == b,
    }
}

/// Every message of a complete file, per topic: (log time, publish time).
fn times_per_topic(buf: &[u8]) -> BTreeMap<String, Vec<(u64, u64)>> {
    let mut out: BTreeMap<String, Vec<(u64, u64)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(buf).expect("stream") {
        let m = m.expect("message");
        out.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.publish_time));
    }
    out
}

fn check_channels(s: &mcap::Summary) {
    for (topic, schema, enc, msg_enc, _) in CHANNELS {
        let ch = s.channels.values().find(|c| c.topic == topic).unwrap_or_else(|| panic!("no channel {topic}"));
        let sc = ch.schema.as_ref().unwrap_or_else(|| panic!("{topic} has no schema"));
        assert_eq!(sc.name, schema, "{topic}");
        assert_eq!(sc.encoding, enc, "{topic}");
        assert_eq!(ch.message_encoding, msg_enc, "{topic}");
        assert!(!sc.data.is_empty(), "{topic}: schema not embedded");
        if enc == "jsonschema" {
            let v: serde_json::Value = serde_json::from_slice(&sc.data).expect("JSON schema parses");
            assert_eq!(v["title"], schema);
        }
    }
    assert_eq!(s.channels.len(), CHANNELS.len());
}

/// Per-frame topics: strictly increasing log times equal to their publish times; all topics
/// carry the same instants.
fn check_monotonic(times: &BTreeMap<String, Vec<(u64, u64)>>) -> Vec<u64> {
    let tf: Vec<u64> = times["/tf"].iter().map(|t| t.0).collect();
    for (topic, _, _, _, per_frame) in CHANNELS {
        let ts = &times[topic];
        assert!(ts.iter().all(|(l, p)| l == p), "{topic}: log time != publish time");
        if per_frame {
            assert!(ts.windows(2).all(|w| w[0].0 < w[1].0), "{topic}: timestamps not strictly increasing");
            assert_eq!(ts.iter().map(|t| t.0).collect::<Vec<_>>(), tf, "{topic}: instants differ from /tf");
        } else {
            assert_eq!(ts.len(), 1, "{topic}: the geometry is sent once");
        }
    }
    tf
}

#[test]
fn mcap_file_reads_back_and_replays_the_run() {
    let dir = tmp("readback");
    let path = dir.join("trot.mcap");
    let mcap = quadcpg::record::mcap::McapSink { mcap: Some(path.clone()) };
    mcap.validate(false).unwrap();
    let prepared = prepare(&RunSpec::for_gait(quadcpg::Gait::Trot, 4.0)).unwrap();
    let mut sink = mcap.recorder(false).unwrap().expect("an MCAP sink");
    let mut live = MemoryRecorder::default();
    let stop = AtomicBool::new(false);
    let (summary, _) = simulate(&prepared, &mut (sink.as_mut(), &mut live), &stop).unwrap();
    assert!(path.is_file(), "final name missing");
    assert!(!partial_path(&path).exists(), ".partial left behind");

    let buf = std::fs::read(&path).unwrap();
    mcap::read::footer(&buf).expect("footer");
    let s = mcap::Summary::read(&buf).unwrap().expect("summary section");
    check_channels(&s);

    // Message counts against duration × rate.
    let rate = prepared.plan.record_rate_hz;
    let n = live.frames.len();
    let expected = (summary.duration_s * rate).round() as usize + 1;
    assert!(n.abs_diff(expected) <= 1, "{n} frames for {} s at {rate} Hz", summary.duration_s);
    let stats = s.stats.as_ref().expect("statistics");
    for (topic, _, _, _, per_frame) in CHANNELS {
        let id = s.channels.values().find(|c| c.topic == topic).unwrap().id;
        assert_eq!(stats.channel_message_counts[&id], if per_frame { n as u64 } else { 1 }, "{topic}");
    }
    let times = times_per_topic(&buf);
    let tf = check_monotonic(&times);
    let live_ns: Vec<u64> = live.frames.iter().map(|f| qmcap::to_nanos(f.t)).collect();
    assert_eq!(tf, live_ns, "timestamps are the frames' sim times");

    // zstd chunks, each ending within a second of sim time, and the index.
    assert!(!s.chunk_indexes.is_empty());
    for c in &s.chunk_indexes {
        assert_eq!(c.compression, "zstd");
        assert!(c.message_end_time - c.message_start_time <= 1_000_000_000, "chunk spans more than 1 s");
    }
    assert!(s.chunk_indexes.len() as f64 >= summary.duration_s, "{} chunks for {} s", s.chunk_indexes.len(), summary.duration_s);
    let meta: Vec<&str> = s.metadata_indexes.iter().map(|m| m.name.as_str()).collect();
    for name in [qmcap::META_RUN, qmcap::META_CONFIG, qmcap::META_DESIGN, qmcap::META_SUMMARY] {
        assert!(meta.contains(&name), "metadata {name} missing: {meta:?}");
    }
    assert!(s.attachment_indexes.iter().any(|a| a.name == qmcap::SCENE_ATTACHMENT));
    let config = s.metadata_indexes.iter().find(|m| m.name == qmcap::META_CONFIG).unwrap();
    let config = mcap::read::metadata(&buf, config).unwrap();
    assert_eq!(config.metadata["preset.kp"].parse::<f64>().unwrap(), prepared.plan.preset.kp);

    // The geometry: one frame-locked entity per body with geoms, framed by the body's /tf child.
    let scene = live.scene.as_ref().unwrap();
    let robot = mcap::MessageStream::new(&buf).unwrap().map(Result::unwrap).find(|m| m.channel.topic == "/robot").unwrap();
    let update = <foxglove::messages::SceneUpdate as foxglove::Decode>::decode(&robot.data[..]).unwrap();
    let with_geoms: std::collections::BTreeSet<usize> = scene.geoms.iter().map(|g| g.body).collect();
    assert_eq!(update.entities.len(), with_geoms.len());
    let count = |f: fn(&quadcpg::record::Shape) -> [usize; 3]| scene.geoms.iter().map(|g| f(&g.shape)).fold([0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
    use quadcpg::record::Shape as S;
    // [cubes, spheres, cylinders]; a capsule is a cylinder and two spheres.
    let expected = count(|s| match s {
        S::Plane { .. } | S::Box { .. } => [1, 0, 0],
        S::Sphere { .. } | S::Ellipsoid { .. } => [0, 1, 0],
        S::Cylinder { .. } => [0, 0, 1],
        S::Capsule { .. } => [0, 2, 1],
        S::Mesh { .. } => [0, 0, 0],
    });
    let got = update.entities.iter().fold([0; 3], |a, e| [a[0] + e.cubes.len(), a[1] + e.spheres.len(), a[2] + e.cylinders.len()]);
    assert_eq!(got, expected);
    let tf_children: Vec<String> = scene.bodies.iter().skip(1).map(|b| b.name.clone()).collect();
    for e in &update.entities {
        assert!(e.frame_locked);
        assert!(e.frame_id == qmcap::WORLD_FRAME || tf_children.contains(&e.frame_id), "entity frame {} is not a /tf child", e.frame_id);
    }

    // Replay: the file alone rebuilds the scene, the metadata and every frame of the live run.
    let rec = read_recording(&path, Mode::Strict).unwrap();
    assert!(rec.complete);
    assert_eq!(rec.incomplete_frames, 0);
    let mut replayed = MemoryRecorder::default();
    replay_into(&rec, &mut replayed, None).unwrap();
    assert_eq!(replayed.finished, 1);
    let (lm, rm) = (live.meta.as_ref().unwrap(), replayed.meta.as_ref().unwrap());
    assert_eq!((&lm.gait, &lm.model_path, lm.rate_hz), (&rm.gait, &rm.model_path, rm.rate_hz));
    assert!(json_close(&lm.config, &rm.config) && json_close(&lm.design, &rm.design));
    let scene = |r: &MemoryRecorder| serde_json::to_value(r.scene.as_ref().unwrap()).unwrap();
    assert!(json_close(&scene(&live), &scene(&replayed)), "scene differs");
    // The file leaves out the wall-clock fields, so that identical runs give identical files.
    let mut live_summary = serde_json::to_value(&summary).unwrap();
    for k in ["wall_s", "realtime_factor"] {
        assert!(live_summary.as_object_mut().unwrap().remove(k).is_some());
    }
    assert!(json_close(&live_summary, replayed.summary.as_ref().unwrap()));
    assert_eq!(replayed.frames.len(), n);
    let base = live.scene.as_ref().unwrap().base_body;
    for (a, b) in live.frames.iter().zip(&replayed.frames) {
        assert!(close(a.t, b.t));
        // Poses travel as protobuf doubles: bit for bit.
        assert_eq!(a.body_pos, b.body_pos, "body positions at t = {}", a.t);
        assert_eq!(a.body_quat, b.body_quat, "body orientations at t = {}", a.t);
        assert_eq!(a.body_pos[base], b.body_pos[base]);
        assert_eq!((a.q, a.qd, a.tau, a.q_des), (b.q, b.qd, b.tau, b.q_des));
        let all = |f: &quadcpg::record::OwnedFrame| {
            let mut v: Vec<f64> = f.phases.to_vec();
            v.extend(f.phase_diffs);
            v.extend(f.target_diffs);
            v.extend(f.osc.iter().flatten());
            v.extend(f.feet.iter().flat_map(|ft| ft.pos.into_iter().chain(ft.force)));
            v.extend([f.forward_speed, f.omega1]);
            v
        };
        assert!(all(a).iter().zip(all(b)).all(|(x, y)| close(*x, y)), "CPG/feet state at t = {}", a.t);
        assert_eq!(a.feet.map(|f| f.contact), b.feet.map(|f| f.contact));
        assert_eq!(a.gait, b.gait);
    }
    // The base moved: the comparison is not of a robot standing still.
    let (p0, p1) = (live.frames[0].body_pos[base], live.frames[n - 1].body_pos[base]);
    assert!((p1[0] - p0[0]).hypot(p1[1] - p0[1]) > 0.1, "the base barely moved: {p0:?} -> {p1:?}");
}

/// Kills the child when dropped (a failing test leaves no runaway simulation behind).
struct ChildGuard(Child);
impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A recording child (`run --mcap PATH`) whose trace lines give the last frame it recorded.
struct Recording {
    child: ChildGuard,
    last_t: Arc<Mutex<Option<f64>>>,
    reader: Option<std::thread::JoinHandle<Vec<String>>>,
}

fn spawn_recording(dir: &Path, path: &Path, duration: &str) -> Recording {
    let mut child = Command::new(BIN)
        .args(["run", "--quiet", "--duration", duration, "--mcap"])
        .arg(path)
        .env(TRACE_ENV, "1")
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn quadcpg run");
    let stderr = child.stderr.take().unwrap();
    let last_t = Arc::new(Mutex::new(None));
    let lt = Arc::clone(&last_t);
    let reader = std::thread::spawn(move || {
        let mut other = Vec::new();
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            match line.strip_prefix("mcap: recording t = ").and_then(|t| t.trim().parse::<f64>().ok()) {
                Some(t) => *lt.lock().unwrap() = Some(t),
                None => other.push(line),
            }
        }
        other
    });
    Recording { child: ChildGuard(child), last_t, reader: Some(reader) }
}

impl Recording {
    fn last_t(&self) -> Option<f64> {
        *self.last_t.lock().unwrap()
    }
    /// Wait until the child has recorded `t` s of sim time and `wall` has passed.
    fn wait_for(&mut self, t: f64, wall: Duration) {
        let start = Instant::now();
        loop {
            if self.last_t().is_some_and(|x| x >= t) && start.elapsed() >= wall {
                return;
            }
            if let Some(st) = self.child.0.try_wait().unwrap() {
                panic!("the recording child ended early ({st}) at t = {:?}", self.last_t());
            }
            assert!(start.elapsed() < Duration::from_secs(300), "the child did not reach t = {t} s in 300 s");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    /// Wait for the child to end; its last recorded t and other stderr lines.
    fn join(&mut self) -> (std::process::ExitStatus, Option<f64>, Vec<String>) {
        let st = self.child.0.wait().unwrap();
        let other = self.reader.take().unwrap().join().unwrap();
        (st, self.last_t(), other)
    }
}

fn quadcpg(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(BIN).args(args).current_dir(dir).stdin(Stdio::null()).output().expect("run quadcpg")
}

#[test]
fn mcap_sigkill_mid_run_is_recovered_losing_at_most_a_second() {
    let dir = tmp("sigkill");
    let path = dir.join("run.mcap");
    let partial = partial_path(&path);
    let mut child = spawn_recording(&dir, &path, "10000");
    child.wait_for(3.0, Duration::from_secs(2));
    child.child.0.kill().unwrap();
    let (_, last, _) = child.join();
    let t_child = last.expect("the child recorded frames");
    assert!(!path.exists(), "a killed run must not leave the final name");
    assert!(partial.is_file(), "the killed run left no .partial");

    // Not complete: inspect and replay refuse it; recover repairs it.
    let out = quadcpg(&["inspect", partial.to_str().unwrap()], &dir);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let fixed = dir.join("fixed.mcap");
    let out = quadcpg(&["recover", partial.to_str().unwrap(), "-o", fixed.to_str().unwrap(), "--keep"], &dir);
    assert!(out.status.success(), "recover failed: {}", String::from_utf8_lossy(&out.stderr));
    assert!(partial.is_file(), "--keep keeps the .partial");

    let buf = std::fs::read(&fixed).unwrap();
    mcap::read::footer(&buf).expect("repaired file has a footer");
    let s = mcap::Summary::read(&buf).unwrap().expect("repaired file has a summary");
    check_channels(&s);
    let times = times_per_topic(&buf);
    let tf = check_monotonic(&times);
    let last = *tf.last().unwrap() as f64 * 1e-9;
    eprintln!("killed child had recorded {t_child:.3} s; recovered {last:.3} s");
    assert!(last <= t_child + 1e-6, "recovered past what the child recorded: {last} > {t_child}");
    assert!(last >= t_child - 1.0, "lost more than a second: child recorded {t_child} s, recovered {last} s");
    // No gaps: one frame every 1/50 s from 0.
    assert_eq!(tf[0], 0);
    assert_eq!(tf.len(), (last * 50.0).round() as usize + 1, "frames missing before {last} s");

    // The default output name of a .partial is the run's final name; the result replays, and
    // the repaired .partial is removed (it says so), so the next run is not told to repair it.
    let out = quadcpg(&["recover", partial.to_str().unwrap()], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!partial.exists(), "the repaired .partial is still there");
    assert!(String::from_utf8_lossy(&out.stdout).contains("removed the unfinished file"));
    let again = quadcpg(&["run", "--duration", "0.5", "-q", "--mcap", path.to_str().unwrap()], &dir);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("file exists") && !err.contains("unfinished"), "{err}");
    let rec = read_recording(&path, Mode::Strict).unwrap();
    assert_eq!(rec.frames.len(), tf.len());
    assert!(rec.summary.is_none(), "a killed run has no summary");
    assert_eq!(rec.meta.gait, quadcpg::Gait::Trot);
}

#[test]
fn mcap_sigint_finishes_the_file_without_repair() {
    let dir = tmp("sigint");
    let path = dir.join("run.mcap");
    let mut child = spawn_recording(&dir, &path, "10000");
    child.wait_for(2.0, Duration::from_secs(1));
    let pid = child.child.0.id().to_string();
    let st = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(st.success());
    let (status, last, _) = child.join();
    assert!(status.code().is_some(), "the child died of the signal instead of stopping: {status}");
    let t_child = last.unwrap();
    assert!(path.is_file(), "no file under the final name");
    assert!(!partial_path(&path).exists(), ".partial left behind");

    let buf = std::fs::read(&path).unwrap();
    mcap::read::footer(&buf).expect("footer");
    let s = mcap::Summary::read(&buf).unwrap().expect("summary section");
    assert!(!s.chunk_indexes.is_empty() && s.stats.is_some(), "index or statistics missing");
    check_channels(&s);
    let tf = check_monotonic(&times_per_topic(&buf));
    assert_eq!(*tf.last().unwrap(), qmcap::to_nanos(t_child), "every recorded frame is in the file");
    let rec = read_recording(&path, Mode::Strict).unwrap();
    let summary = rec.summary.expect("summary metadata");
    assert_eq!(summary["interrupted"], serde_json::Value::Bool(true));
}

fn assert_input_error(out: &std::process::Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{what}: exit {:?}, stderr {err}", out.status.code());
    assert_eq!(err.trim_end().lines().count(), 1, "{what}: not one line: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert!(err.starts_with("quadcpg: "), "{what}: {err}");
    err
}

#[test]
fn mcap_bad_input_is_one_line_and_exit_2() {
    let dir = tmp("badinput");
    let good = dir.join("good.mcap");
    let out = quadcpg(&["run", "--quiet", "--duration", "1", "--mcap", "good.mcap"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    // inspect of a good file lists channels, counts, duration and the config.
    let out = quadcpg(&["inspect", "good.mcap"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in ["/tf", "foxglove.FrameTransforms", "/cpg", "quadcpg.CpgState", "51", "duration", "1.000 s", "preset.kp", "omega", "model_path"] {
        assert!(text.contains(needle), "inspect output lacks {needle}:\n{text}");
    }

    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(dir.join("half.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(dir.join("text.mcap"), b"not an mcap file\n").unwrap();
    std::fs::write(dir.join("empty.mcap"), b"").unwrap();
    {
        // Valid MCAP, but not a quadcpg recording.
        let f = std::fs::File::create(dir.join("foreign.mcap")).unwrap();
        let mut w = mcap::Writer::new(std::io::BufWriter::new(f)).unwrap();
        let ch = w.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
        let h = mcap::records::MessageHeader { channel_id: ch, sequence: 1, log_time: 1, publish_time: 1 };
        w.write_to_known_channel(&h, b"{}").unwrap();
        w.finish().unwrap();
    }
    std::fs::write(dir.join("exists.mcap"), b"x").unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["inspect", "missing.mcap"], "missing"),
        (&["inspect", "text.mcap"], "MCAP"),
        (&["inspect", "empty.mcap"], "empty"),
        (&["inspect", "half.mcap"], "recover"),
        (&["inspect", "."], "directory"),
        (&["replay", "half.mcap", "--rrd", "x.rrd"], "recover"),
        (&["replay", "text.mcap", "--rrd", "x.rrd"], "MCAP"),
        (&["replay", "foreign.mcap", "--rrd", "x.rrd"], "quadcpg recording"),
        (&["replay", "good.mcap", "--rrd", "x.rrd", "--speed", "0"], "--speed"),
        (&["run", "--duration", "0.1", "--mcap", "no/such/dir/x.mcap"], "folder"),
        (&["run", "--duration", "0.1", "--mcap", "exists.mcap"], "--force"),
        (&["recover", "text.mcap", "-o", "y.mcap"], "MCAP"),
        (&["recover", "missing.mcap", "-o", "y.mcap"], "missing"),
        (&["recover", "good.mcap", "-o", "exists.mcap"], "--force"),
        (&["recover", "good.mcap", "-o", "good.mcap"], "input"),
        (&["recover", "good.mcap"], "-o"),
        (&["recover", "good.mcap", "-o", "no/such/dir/y.mcap"], "folder"),
    ];
    for (args, needle) in cases {
        let out = quadcpg(args, &dir);
        let err = assert_input_error(&out, &args.join(" "));
        assert!(err.contains(needle), "{}: {err}", args.join(" "));
    }
    assert_eq!(std::fs::read(dir.join("exists.mcap")).unwrap(), b"x", "an existing file was touched");
    assert!(!dir.join("y.mcap").exists() && !dir.join("x.rrd").exists());

    // replay into a Rerun file, as a live run would have logged it.
    let out = quadcpg(&["replay", "good.mcap", "--rrd", "good.rrd", "--quiet"], &dir);
    assert!(out.status.success(), "replay: {}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read(dir.join("good.rrd")).unwrap().starts_with(b"RRF"), "not an .rrd file");
    let out = quadcpg(&["replay", "good.mcap", "--rrd", "good.rrd"], &dir);
    assert_input_error(&out, "replay over an existing .rrd");

    // A killed run's .partial is not silently overwritten by the next run.
    std::fs::write(dir.join(".again.mcap.partial"), &bytes[..bytes.len() / 2]).unwrap();
    let out = quadcpg(&["run", "--duration", "0.1", "--mcap", "again.mcap"], &dir);
    assert_input_error(&out, "run over a .partial");
    // --force overwrites.
    let out = quadcpg(&["run", "--quiet", "--duration", "0.2", "--mcap", "exists.mcap", "--force"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(mcap::read::footer(&std::fs::read(dir.join("exists.mcap")).unwrap()).is_ok());
}
