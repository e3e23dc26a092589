//! Physics faults: runs that diverge end with `physics diverged at t = T s: …` (exit code 1), and
//! the recordings asked for are finalized under their names with everything up to T.

use super::{assert_all_lines_ours, assert_no_panic, mcap_last_time_and_summary, quadcpg, rrd_trunk_times, scratch, tree};
use quadcpg::record::MemoryRecorder;
use quadcpg::{prepare, simulate, RunSpec};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// The built-in model with the torque limits removed and the explicit Euler integrator: stiff PD
/// gains at a coarse timestep then blow up within a fraction of a second.
pub fn unlimited_model() -> String {
    let m = quadcpg::robot::model::BUILTIN_MODEL
        .replace(r#"<motor ctrllimited="true"/>"#, r#"<motor ctrllimited="false"/>"#)
        .replace(r#"integrator="implicitfast""#, r#"integrator="Euler""#);
    let re_ctrlrange = |s: &str| {
        let mut out = String::with_capacity(s.len());
        let mut rest = s;
        while let Some(i) = rest.find(" ctrlrange=\"") {
            out.push_str(&rest[..i]);
            let after = &rest[i + " ctrlrange=\"".len()..];
            rest = &after[after.find('"').unwrap() + 1..];
        }
        out.push_str(rest);
        out
    };
    let m = re_ctrlrange(&m);
    assert!(!m.contains("ctrlrange") && m.contains("Euler"));
    m
}

/// Stiff enough to diverge, soft enough that a few frames are recorded first.
const STIFF: &str = "[gait]\nkp = 300\nkd = 5\n";

/// `physics diverged at t = T s` → T.
fn failure_time(stderr: &str) -> f64 {
    let line = stderr.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    let t = line
        .strip_prefix("quadcpg: physics diverged at t = ")
        .and_then(|r| r.split(' ').next())
        .unwrap_or_else(|| panic!("no failure time in {stderr}"));
    t.parse().unwrap()
}

fn no_strays(dir: &Path, expected: &[&str]) {
    let got = tree(dir);
    let want: std::collections::BTreeSet<String> = expected.iter().map(|s| s.to_string()).collect();
    assert_eq!(got, want, "files left in {}", dir.display());
}

#[test]
fn diverging_gains_end_the_run_at_a_stated_time_with_recordings_finalized() {
    let dir = scratch("diverge");
    std::fs::write(dir.join("loose.xml"), unlimited_model()).unwrap();
    std::fs::write(dir.join("stiff.toml"), STIFF).unwrap();
    let args = ["run", "--model", "loose.xml", "--config", "stiff.toml", "--timestep", "0.005", "--duration", "10"];
    let outputs = ["--mcap", "run.mcap", "--rrd", "run.rrd", "--recording-id", "diverge", "--summary-json", "s.json"];
    let out = quadcpg(&dir, &[&args[..], &outputs[..]].concat());
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_no_panic(&stderr, "diverging run");
    assert_all_lines_ours(&stderr, "diverging run");
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let t = failure_time(&stderr);
    assert!(t > 0.05 && t < 10.0, "diverged at {t}: {stderr}");
    // The error is the last line; any others are MuJoCo's forwarded warnings.
    assert!(stderr.lines().rev().find(|l| !l.trim().is_empty()).unwrap().contains("rad/s (limit 200)") || stderr.contains("mjWARN_"), "{stderr}");

    // Both recordings complete under their final names; no summary JSON for a failed run.
    no_strays(&dir, &["loose.xml", "stiff.toml", "run.mcap", "run.rrd"]);
    let t_ns = (t + 0.0005) * 1e9;
    let (last, n, summary) = mcap_last_time_and_summary(&dir.join("run.mcap"));
    assert!(n > 8, "only {n} MCAP messages");
    assert!(last > 0 && last as f64 <= t_ns, "MCAP last frame at {last} ns, failure at t = {t}");
    let summary = summary.expect("the MCAP file holds the summary up to the failure");
    assert!(summary["duration_s"].as_f64().unwrap() <= t + 0.0005, "{summary}");
    let rrd = rrd_trunk_times(&dir.join("run.rrd"));
    assert!(rrd.len() >= 2, "{} RRD frames", rrd.len());
    assert!(*rrd.last().unwrap() as f64 <= t_ns, "RRD last frame at {:?} ns, failure at t = {t}", rrd.last());
    // Everything recorded went to both files.
    assert_eq!(*rrd.last().unwrap() as u64, last);
    let _ = std::fs::remove_dir_all(&dir);
}

/// PD gains far too stiff for the timestep (an explicit PD past its stability limit) turn the
/// controls to NaN; MuJoCo zeroes a NaN control and would carry on. That is a divergence too,
/// reported once with its time, and MuJoCo's warning comes as one `quadcpg: warning:` line, not
/// as `MUJOCO_LOG.TXT`. (A CPG driven far faster than the control rate, once the way to get
/// here, is now refused by the gate.)
#[test]
fn nan_controls_are_a_divergence_and_mujoco_warnings_are_forwarded() {
    let dir = scratch("nanctrl");
    let cfg = scratch("nanctrl-config").join("stiff.toml");
    std::fs::write(&cfg, "[sim]\ntimestep = 0.03\n[gait]\nkp = 20000.0\nkd = 500.0\n").unwrap();
    let out = quadcpg(&dir, &["run", "--omega1", "15", "--duration", "5", "--config", cfg.to_str().unwrap(), "--mcap", "fast.mcap"]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_no_panic(&stderr, "fast CPG");
    assert_all_lines_ours(&stderr, "fast CPG");
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let t = failure_time(&stderr);
    assert!(t > 0.0 && t < 1.0, "{stderr}");
    assert!(stderr.contains("mjWARN_BADCTRL"), "{stderr}");
    assert!(stderr.contains("quadcpg: warning: mujoco: "), "MuJoCo's warning not forwarded: {stderr}");
    assert!(stderr.lines().all(|l| !l.contains('\r')));
    no_strays(&dir, &["fast.mcap"]);
    let (last, _, summary) = mcap_last_time_and_summary(&dir.join("fast.mcap"));
    assert!(last as f64 <= (t + 0.0005) * 1e9);
    assert!(summary.is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

/// In-process: the library returns `Error::Physics` with the time, and the recorder was finished
/// once with the frames up to it.
#[test]
fn divergence_is_an_error_with_the_time_and_the_recorder_is_finished() {
    let dir = scratch("diverge-lib");
    let model = dir.join("loose.xml");
    std::fs::write(&model, unlimited_model()).unwrap();
    let cfg = dir.join("stiff.toml");
    std::fs::write(&cfg, STIFF).unwrap();
    let mut args = RunSpec::for_gait(quadcpg::Gait::Trot, 10.0);
    args.model = Some(model);
    args.config = Some(cfg);
    args.timestep = Some(0.005);
    let p = prepare(&args).unwrap();
    let mut rec = MemoryRecorder::default();
    let err = simulate(&p, &mut rec, &AtomicBool::new(false)).unwrap_err();
    let quadcpg::Error::Physics { t, ref reason } = err else { panic!("not a physics error: {err}") };
    assert!(t > 0.05 && t < 10.0, "{t}: {reason}");
    assert_eq!(err.exit_code(), 1);
    assert!(!err.to_string().contains('\n'));
    assert_eq!(rec.finished, 1);
    assert!(rec.frames.len() >= 2 && rec.frames.last().unwrap().t <= t);
    assert!(rec.summary.as_ref().unwrap()["duration_s"].as_f64().unwrap() <= t + 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}
