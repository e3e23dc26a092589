//! SIGTERM and SIGINT during `run` and `sweep`: the loop stops, the recordings are finished under
//! their final names with every frame recorded, the partial summary (for a sweep: the rows
//! finished so far) is printed and written, and the exit code is 1. The MCAP + SIGINT case of
//! `run` is in `tests/it/mcap.rs`.

use super::{assert_all_lines_ours, assert_no_panic, cpu_seconds, mcap_last_time_and_summary, rrd_trunk_times, scratch, tree, BIN};
use quadcpg::record::mcap::{to_nanos, TRACE_ENV};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Kills the child when dropped, so that a failing test leaves no simulation running.
struct Guard(Child);
impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(dir: &Path, args: &[&str], trace: bool) -> Guard {
    let mut cmd = Command::new(BIN);
    cmd.args(args).current_dir(dir).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    if trace {
        cmd.env(TRACE_ENV, "1");
    }
    Guard(cmd.spawn().expect("spawn quadcpg"))
}

fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill").args([sig, &child.id().to_string()]).status().unwrap();
    assert!(st.success(), "kill {sig} failed");
}

/// Wait until the child has used `cpu` s of CPU time (it is demonstrably simulating).
fn wait_busy(g: &mut Guard, cpu: f64) {
    let start = Instant::now();
    while cpu_seconds(g.0.id()) < cpu {
        if let Some(st) = g.0.try_wait().unwrap() {
            panic!("the child ended early: {st}");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "the child did not get busy");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Collect stdout and stderr on threads; `last_t` follows the MCAP trace lines.
struct Streams {
    out: std::thread::JoinHandle<String>,
    err: std::thread::JoinHandle<String>,
    last_t: Arc<Mutex<Option<f64>>>,
}

fn streams(g: &mut Guard) -> Streams {
    let stdout = g.0.stdout.take().unwrap();
    let stderr = g.0.stderr.take().unwrap();
    let last_t = Arc::new(Mutex::new(None));
    let lt = Arc::clone(&last_t);
    let out = std::thread::spawn(move || std::io::read_to_string(stdout).unwrap_or_default());
    let err = std::thread::spawn(move || {
        let mut other = String::new();
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            match line.strip_prefix("mcap: recording t = ").and_then(|t| t.trim().parse::<f64>().ok()) {
                Some(t) => *lt.lock().unwrap() = Some(t),
                None => {
                    other.push_str(&line);
                    other.push('\n');
                }
            }
        }
        other
    });
    Streams { out, err, last_t }
}

fn finish(mut g: Guard, s: Streams) -> (std::process::ExitStatus, String, String, Option<f64>) {
    let st = g.0.wait().unwrap();
    let out = s.out.join().unwrap();
    let err = s.err.join().unwrap();
    let t = *s.last_t.lock().unwrap();
    (st, out, err, t)
}

fn names(dir: &Path) -> Vec<String> {
    tree(dir).into_iter().collect()
}

#[test]
fn sigterm_during_run_finishes_rrd_and_mcap_and_prints_the_partial_summary() {
    let dir = scratch("sigterm-run");
    let mut g = spawn(
        &dir,
        &["run", "--duration", "100000", "--rrd", "run.rrd", "--recording-id", "term", "--mcap", "run.mcap", "--summary-json", "s.json"],
        true,
    );
    let s = streams(&mut g);
    let start = Instant::now();
    while s.last_t.lock().unwrap().is_none_or(|t| t < 2.0) {
        assert!(g.0.try_wait().unwrap().is_none(), "the run ended early");
        assert!(start.elapsed() < Duration::from_secs(120), "the run did not reach t = 2 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(&g.0, "-TERM");
    let (st, stdout, stderr, last_t) = finish(g, s);
    assert_no_panic(&stderr, "SIGTERM run");
    assert_all_lines_ours(&stderr, "SIGTERM run");
    assert_eq!(st.code(), Some(1), "killed by the signal instead of stopping ({st}): {stderr}");
    assert!(stderr.contains("interrupted at t = ") && stderr.trim_end().lines().count() == 1, "{stderr}");
    // The partial summary, on stdout and as JSON.
    assert!(stdout.contains("gait  trot") && stdout.contains("forward speed") && stdout.contains("sim steps"), "{stdout}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("s.json")).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], serde_json::Value::Bool(true));
    let t_end = summary["duration_s"].as_f64().unwrap();
    let t_rec = last_t.unwrap();
    // The trace prints t to 6 decimals: 4.7 for a frame at 4.699999999999704 s.
    assert!(t_end >= 2.0 && t_end < 100000.0 && t_rec <= t_end + 1e-6, "{t_rec} {t_end}");
    // Both recordings complete under their names, nothing else left.
    assert_eq!(names(&dir), ["run.mcap", "run.rrd", "s.json"]);
    let (last, _, stored) = mcap_last_time_and_summary(&dir.join("run.mcap"));
    assert_eq!(last, to_nanos(t_rec), "every recorded frame is in the MCAP file");
    assert_eq!(stored.unwrap()["interrupted"], serde_json::Value::Bool(true));
    let rrd = rrd_trunk_times(&dir.join("run.rrd"));
    assert_eq!(*rrd.last().unwrap() as u64, to_nanos(t_rec), "every recorded frame is in the RRD file");
    assert!(rrd.len() as f64 >= 50.0 * t_rec, "{} RRD frames for {t_rec} s", rrd.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigint_during_run_finishes_the_rrd() {
    let dir = scratch("sigint-rrd");
    let mut g = spawn(&dir, &["run", "--gait", "walk", "--duration", "100000", "--rrd", "walk.rrd", "--summary-json", "s.json"], false);
    let s = streams(&mut g);
    wait_busy(&mut g, 1.0);
    assert!(dir.join(".walk.rrd.partial").is_file(), "no .partial while recording: {:?}", names(&dir));
    signal(&g.0, "-INT");
    let (st, stdout, stderr, _) = finish(g, s);
    assert_no_panic(&stderr, "SIGINT run");
    assert_eq!(st.code(), Some(1), "{st}: {stderr}");
    assert!(stderr.contains("interrupted at t = "), "{stderr}");
    assert!(stdout.contains("gait  walk"), "{stdout}");
    assert_eq!(names(&dir), ["s.json", "walk.rrd"]);
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("s.json")).unwrap()).unwrap();
    let t_end = summary["duration_s"].as_f64().unwrap();
    let rrd = rrd_trunk_times(&dir.join("walk.rrd"));
    let last = *rrd.last().unwrap() as f64 * 1e-9;
    // Frames every 20 ms up to the stop.
    assert!(t_end > 1.0 && last <= t_end + 1e-9 && t_end - last < 0.021, "last frame {last} s, stopped at {t_end} s");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_during_sweep_keeps_the_rows_finished_so_far() {
    let dir = scratch("sigterm-sweep");
    let mut g = spawn(&dir, &["sweep", "--omega1", "10:40:0.5", "--duration", "10", "--jobs", "1", "--csv", "rows.csv", "--plot", "rows.svg"], false);
    let s = streams(&mut g);
    wait_busy(&mut g, 1.0);
    signal(&g.0, "-TERM");
    let (st, stdout, stderr, _) = finish(g, s);
    assert_no_panic(&stderr, "SIGTERM sweep");
    assert_eq!(st.code(), Some(1), "{st}: {stderr}");
    let n: usize = stderr
        .split("interrupted: ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no row count in {stderr}"));
    assert!(stderr.contains(&format!("{n} of 61 trials")), "{stderr}");
    assert!(n >= 1 && n < 61, "{n} rows");
    // The table printed has the finished rows, and so has the CSV; the plot was written.
    let table_rows = stdout.lines().filter(|l| l.starts_with("trot ")).count();
    assert_eq!(table_rows, n, "{stdout}");
    let csv = std::fs::read_to_string(dir.join("rows.csv")).unwrap();
    assert_eq!(csv.lines().count(), n + 1, "{csv}");
    assert!(std::fs::metadata(dir.join("rows.svg")).unwrap().len() > 1000);
    assert_eq!(names(&dir), ["rows.csv", "rows.svg"]);
    let _ = std::fs::remove_dir_all(&dir);
}
