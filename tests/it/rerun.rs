//! Rerun sink: a short run recorded into memory and into a file checked against the model and
//! against MuJoCo; bad `--rrd` / `--connect` / `--spawn` input through the real binary; viewers
//! that stall or hang up do not stop the run or its file.

use quadcpg::{prepare, simulate, RunSpec};
use quadcpg::record::rerun::RerunOptions;
use quadcpg::record::MemoryRecorder;
use quadcpg::sim::Sim;
use ::rerun::log::{Chunk, LogMsg};
use ::rerun::{StoreKind, TimelineName};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;



fn recording_chunks(msgs: impl IntoIterator<Item = LogMsg>) -> Vec<Chunk> {
    msgs.into_iter()
        .filter_map(|m| match m {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == StoreKind::Recording => Some(Chunk::from_arrow_msg(&arrow).unwrap()),
            _ => None,
        })
        .collect()
}

fn read_msgs(path: &Path) -> Vec<LogMsg> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    ::rerun::external::re_log_encoding::DecoderApp::decode_lazy(file).map(|m| m.unwrap()).collect()
}

fn read_rrd(path: &Path) -> Vec<Chunk> {
    recording_chunks(read_msgs(path))
}

fn entities(chunks: &[Chunk]) -> BTreeSet<String> {
    chunks.iter().map(|c| c.entity_path().to_string()).collect()
}

/// Entities that carry a static shape (one per MuJoCo geom).
fn shape_entities(chunks: &[Chunk]) -> BTreeSet<String> {
    use ::rerun::{Boxes3D, Capsules3D, Cylinders3D, Ellipsoids3D, Mesh3D};
    let shapes = [
        Boxes3D::descriptor_half_sizes().component,
        Capsules3D::descriptor_lengths().component,
        Cylinders3D::descriptor_lengths().component,
        Ellipsoids3D::descriptor_half_sizes().component,
        Mesh3D::descriptor_vertex_positions().component,
    ];
    chunks
        .iter()
        .filter(|c| c.is_static() && c.components_identifiers().any(|id| shapes.contains(&id)))
        .map(|c| c.entity_path().to_string())
        .collect()
}

/// The logged pose of `entity` per sim time (ns): (translation, quaternion x y z w).
fn poses(chunks: &[Chunk], entity: &str) -> BTreeMap<i64, ([f32; 3], [f32; 4])> {
    use ::rerun::components::{RotationQuat, Translation3D};
    let tl = TimelineName::from_static_str("sim_time");
    let (tr, qu) = (::rerun::Transform3D::descriptor_translation().component, ::rerun::Transform3D::descriptor_quaternion().component);
    let mut out = BTreeMap::new();
    for c in chunks.iter().filter(|c| c.entity_path().to_string() == entity && !c.is_static()) {
        let times = c.iter_component_indices(tl, tr).map(|(t, _)| t.as_i64());
        let ts = c.iter_component::<Translation3D>(tr);
        let qs = c.iter_component::<RotationQuat>(qu);
        for ((t, p), q) in times.zip(ts).zip(qs) {
            out.insert(t, (p[0].0 .0, q[0].0 .0));
        }
    }
    out
}

/// Rows of a scalar entity on `sim_time`.
fn scalar_rows(chunks: &[Chunk], entity: &str) -> usize {
    let id = ::rerun::Scalars::descriptor_scalars().component;
    chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == entity)
        .map(|c| c.iter_component_indices(TimelineName::from_static_str("sim_time"), id).count())
        .sum()
}

const DURATION: f64 = 1.5;

#[test]
fn records_the_model_geometry_every_frame_and_mujocos_base_pose() {
    let p = prepare(&RunSpec::for_gait(quadcpg::Gait::Trot, DURATION)).unwrap();
    let opts = RerunOptions { recording_id: Some("quadcpg-test".into()), ..RerunOptions::default() };
    let (mut rr, storage) = quadcpg::record::rerun::memory(&opts).unwrap();
    let mut mem = MemoryRecorder::default();
    simulate(&p, &mut (&mut mem, &mut rr), &AtomicBool::new(false)).unwrap();
    let chunks = recording_chunks(storage.take());
    let scene = mem.scene.as_ref().unwrap();

    // Entity paths.
    let ents = entities(&chunks);
    let base = format!("/world/robot/{}", scene.bodies[scene.base_body].name);
    let mut expected = vec![
        base.clone(),
        "/world/trail".into(),
        "/world/contacts/points".into(),
        "/world/contacts/forces".into(),
        "/cpg/osc".into(),
        "/cpg/omega1".into(),
        "/base/forward_speed".into(),
        "/run/config".into(),
        "/run/summary".into(),
    ];
    for e in ["phase", "diff", "target"] {
        expected.push(format!("/cpg/{e}"));
    }
    for leg in ["LF", "RF", "LH", "RH"] {
        expected.push(format!("/gait/footfall/{}_{leg}", quadcpg::robot::LEGS.iter().position(|l| *l == leg).unwrap() + 1));
        for s in ["q_des", "q", "tau"] {
            expected.push(format!("/joints/{leg}/{s}"));
        }
    }
    for b in &scene.bodies[1..] {
        expected.push(format!("/world/robot/{}", b.name));
    }
    let missing: Vec<_> = expected.iter().filter(|e| !ents.contains(*e)).collect();
    assert!(missing.is_empty(), "missing entities {missing:?}; logged {ents:?}");

    // One static shape per geom of the model, except the infinite floor at z = 0, which the 3D
    // view's ground grid draws (its entity is there, with its pose, and no shape: as geometry it
    // made the default camera frame 20 m of floor with the robot a speck).
    let shapes = shape_entities(&chunks);
    assert_eq!(shapes.len() + 1, scene.geoms.len(), "{shapes:?}");
    assert_eq!(shapes.len() + 1, p.model.ngeom() as usize);
    assert!(!shapes.contains("/world/static/floor") && ents.contains("/world/static/floor"), "{shapes:?}");

    // Frames: one at t = 0, then one per period.
    let logged = poses(&chunks, &base);
    let n_expected = (DURATION * p.plan.record_rate_hz).round() as usize + 1;
    assert!(logged.len().abs_diff(n_expected) <= 1, "{} frames, expected {n_expected}", logged.len());
    assert_eq!(logged.len(), mem.frames.len());
    assert_eq!(scalar_rows(&chunks, "/cpg/phase"), mem.frames.len());
    assert_eq!(scalar_rows(&chunks, "/joints/LF/q"), mem.frames.len());

    // The logged base pose is the one the simulation handed over, frame by frame...
    let b = scene.base_body;
    for f in &mem.frames {
        let t = (f.t * 1e9).round() as i64;
        let (tr, q) = logged.get(&t).unwrap_or_else(|| panic!("no pose at t = {}", f.t));
        let want = f.body_pos[b].map(|v| v as f32);
        let [w, x, y, z] = f.body_quat[b].map(|v| v as f32);
        assert_eq!(*tr, want, "t = {}", f.t);
        assert_eq!(*q, [x, y, z, w], "t = {}", f.t);
    }
    // ... and it is MuJoCo's: a fresh simulation stepped to the last frame has its base there.
    let (&t_last, &(tr_last, q_last)) = logged.iter().next_back().unwrap();
    let mut sim = Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
    while sim.time() * 1e9 + 1.0 < t_last as f64 {
        sim.tick().unwrap();
    }
    sim.data.forward_kinematics();
    let pos = sim.data.xpos()[b].map(|v| v as f32);
    let [w, x, y, z] = sim.data.xquat()[b].map(|v| v as f32);
    assert_eq!(tr_last, pos);
    assert_eq!(q_last, [x, y, z, w]);
    assert!(pos[0].abs() > 0.05, "the trot should have moved the base: {pos:?}");

    // No wall-clock timeline by default.
    assert!(chunks.iter().all(|c| !c.timelines().contains_key(&TimelineName::from_static_str("log_time"))));
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-rerun-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn quadcpg(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_quadcpg"));
    c.args(args);
    c
}

/// Runs the binary, expecting a one-line input error and no simulation.
fn expect_input_error(dir: &Path, args: &[&str], needle: &str) {
    let summary = dir.join("summary.json");
    let mut all = vec!["run", "--duration", "1", "--summary-json", summary.to_str().unwrap()];
    all.extend_from_slice(args);
    let out = quadcpg(&all).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "args {args:?}: stderr {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "args {args:?}: stderr {stderr}");
    assert!(stderr.contains(needle), "args {args:?}: stderr {stderr}");
    assert!(out.stdout.is_empty(), "a simulation ran: {}", String::from_utf8_lossy(&out.stdout));
    assert!(!summary.exists());
}

#[test]
fn bad_rrd_paths_are_one_line_input_errors_before_the_run() {
    let d = tmp_dir("badrrd");
    let missing = d.join("no/such/folder/x.rrd");
    expect_input_error(&d, &["--rrd", missing.to_str().unwrap()], "--rrd");
    expect_input_error(&d, &["--rrd", d.to_str().unwrap()], "--rrd");
    let existing = d.join("exists.rrd");
    std::fs::write(&existing, b"keep me").unwrap();
    expect_input_error(&d, &["--rrd", existing.to_str().unwrap()], "--force");
    assert_eq!(std::fs::read(&existing).unwrap(), b"keep me");
    let ro = d.join("ro");
    std::fs::create_dir(&ro).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    // root ignores folder permissions; only check when they are enforced.
    if std::fs::write(ro.join("probe"), b"").is_err() {
        expect_input_error(&d, &["--rrd", ro.join("x.rrd").to_str().unwrap()], "--rrd");
    }
}

#[test]
fn bad_connect_urls_and_a_missing_viewer_are_one_line_input_errors_before_the_run() {
    let d = tmp_dir("badurl");
    expect_input_error(&d, &["--connect", "not a url"], "--connect");
    expect_input_error(&d, &["--connect", "http://127.0.0.1:9876/proxy"], "--connect");
    expect_input_error(&d, &["--connect", "rerun+http://127.0.0.1:9876/catalog"], "--connect");
    expect_input_error(&d, &["--connect", "rerun+http://127.0.0.1:99999/proxy"], "--connect");
    let summary = d.join("summary.json");
    let out = quadcpg(&["run", "--duration", "1", "--spawn", "--summary-json", summary.to_str().unwrap()])
        .env("PATH", d.join("empty"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("pip install rerun-sdk==0.36.3"), "{stderr}");
    assert!(!summary.exists());
}

#[test]
fn rrd_file_is_complete_under_its_name_and_matches_the_run() {
    let d = tmp_dir("file");
    let rrd = d.join("trot.rrd");
    let out = quadcpg(&["run", "--duration", "2", "-q", "--recording-id", "fixed", "--rrd", rrd.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(rrd.exists());
    let leftovers: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n != "trot.rrd").collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let msgs = read_msgs(&rrd);
    let ids: BTreeSet<String> = msgs
        .iter()
        .filter(|m| m.store_id().kind() == StoreKind::Recording)
        .map(|m| m.store_id().recording_id().as_str().to_string())
        .collect();
    assert_eq!(ids, BTreeSet::from(["fixed".to_string()]));
    let chunks = recording_chunks(msgs);
    assert!(entities(&chunks).contains("/world/robot/trunk"));
    assert!(chunks.iter().all(|c| c.timelines().keys().all(|t| t.as_str() == "sim_time")));
    let frames = poses(&chunks, "/world/robot/trunk").len();
    assert!(frames.abs_diff(101) <= 1, "{frames} frames");
    // Existing file: refused without --force, replaced with it.
    let again = quadcpg(&["run", "--duration", "1", "-q", "--rrd", rrd.to_str().unwrap()]).output().unwrap();
    assert_eq!(again.status.code(), Some(2));
    let forced = quadcpg(&["run", "--duration", "1", "-q", "--force", "--rrd", rrd.to_str().unwrap()]).output().unwrap();
    assert!(forced.status.success(), "{}", String::from_utf8_lossy(&forced.stderr));
    assert!(poses(&read_rrd(&rrd), "/world/robot/trunk").len().abs_diff(51) <= 1);
}

/// A fake viewer on a local port: `hang_up` closes each connection at once, otherwise it holds
/// connections open and never reads (a frozen viewer).
fn fake_viewer(hang_up: bool) -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for s in l.incoming().flatten() {
            if !hang_up {
                held.push(s);
            }
        }
    });
    port
}

#[test]
fn a_viewer_that_stalls_or_hangs_up_does_not_stop_the_run_or_its_file() {
    for hang_up in [false, true] {
        let d = tmp_dir(if hang_up { "hangup" } else { "stall" });
        let rrd = d.join("x.rrd");
        let url = format!("rerun+http://127.0.0.1:{}/proxy", fake_viewer(hang_up));
        let start = std::time::Instant::now();
        let out = quadcpg(&["run", "--duration", "4", "-q", "--connect", &url, "--rrd", rrd.to_str().unwrap()]).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(start.elapsed().as_secs_f64() < 60.0);
        let frames = poses(&read_rrd(&rrd), "/world/robot/trunk").len();
        assert!(frames.abs_diff(201) <= 1, "hang_up {hang_up}: {frames} frames");
    }
}

/// The `.rrd` ends with Rerun's stream footer (the `FOOT` record that `rerun rrd verify` looks
/// for) unless `--rrd-no-footer` asks for the footer-less stream of very long runs.
#[test]
fn rrd_files_carry_the_footer_unless_asked_not_to() {
    let d = std::env::temp_dir().join(format!("quadcpg-rerun-footer-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let tail_has_footer = |p: &Path| {
        let b = std::fs::read(p).unwrap();
        b[b.len().saturating_sub(64)..].windows(4).any(|w| w == b"FOOT")
    };
    for (extra, want) in [(None, true), (Some("--rrd-no-footer"), false)] {
        let rrd = d.join(format!("r{want}.rrd"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_quadcpg"));
        cmd.args(["run", "--duration", "1", "-q", "--rrd"]).arg(&rrd);
        if let Some(x) = extra {
            cmd.arg(x);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(tail_has_footer(&rrd), want, "{extra:?}");
    }
}
