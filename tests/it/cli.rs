//! The command line as glue over the library: a closed standard output is not a crash, clap's
//! typo suggestions reach the one-line error, and the CLI and the library give the same run.

use quadcpg::{prepare, RunSpec};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;

const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `quadcpg … | head -1` with the reader gone before anything is written: every command stops
/// quietly (no panic message, exit code of the work: 0), and files it was asked for are written.
#[test]
fn a_closed_stdout_is_not_a_crash() {
    let dir = scratch("pipe");
    let csv = dir.join("s.csv");
    let cases: Vec<Vec<String>> = [
        "design --gait walk --json",
        "design --gait walk",
        "cpg --gait trot --duration 2",
        "run --no-record --duration 1",
        "sweep --omega1 15:16:1 --duration 1 --jobs 2 --force --csv CSV",
        "tune --gait trot --speed 1.1 --duration 12 --points 9 --json",
        "tune --gait trot --speed 1.1 --duration 12 --points 9",
        "bench --duration 0.5 --repeat 1 --no-recording",
        "bench --duration 0.5 --repeat 1 --no-recording --json",
        "robot",
        "robot --json",
    ]
    .iter()
    .map(|c| c.split_whitespace().map(|a| if a == "CSV" { csv.display().to_string() } else { a.to_string() }).collect())
    .collect();
    for args in cases {
        let mut child = Command::new(BIN).args(&args).current_dir(&dir).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        drop(child.stdout.take()); // the reader goes away before the first line
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let what = args.join(" ");
        assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{what}: {stderr}");
        assert_eq!(out.status.code(), Some(0), "{what}: {stderr}");
    }
    assert!(std::fs::read_to_string(&csv).unwrap().lines().count() == 3, "the sweep still wrote its CSV");
}

/// A misspelled flag or subcommand gets clap's suggestion on the one error line.
#[test]
fn typos_get_a_suggestion_on_one_line() {
    for (args, want) in [(vec!["run", "--duraton", "3"], "`--duration`"), (vec!["runn"], "`run`"), (vec!["sweep", "--omega", "1:2:1"], "`--omega1`")] {
        let out = Command::new(BIN).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(&format!("did you mean {want}?")), "{args:?}: {stderr}");
    }
}

/// The same run through the binary (`--summary-json`) and through the library (a [`RunSpec`]
/// read from JSON, as a script would write it) gives the same summary, bit for bit, but for the
/// wall-clock fields.
#[test]
fn cli_and_library_give_the_same_summary() {
    let dir = scratch("same");
    let json = dir.join("s.json");
    let out = Command::new(BIN)
        .args(["run", "--gait", "walk", "--duration", "3", "--seed", "7", "--omega1", "12", "--no-record", "-q", "--summary-json"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cli = std::fs::read_to_string(&json).unwrap();
    let spec: RunSpec = serde_json::from_str(r#"{"gait": "walk", "duration": 3, "seed": 7, "omega1": 12}"#).unwrap();
    let (summary, _) = prepare(&spec).unwrap().simulate(&mut (), &AtomicBool::new(false)).unwrap();
    // Compared as text: serde_json prints the shortest round-trip form of every number, so equal
    // lines mean bitwise-equal values (its default float parser is not exact, so no parsing).
    let lib = serde_json::to_string_pretty(&summary).unwrap();
    let keep = |text: &str| text.lines().filter(|l| !l.contains("\"wall_s\"") && !l.contains("\"realtime_factor\"")).map(String::from).collect::<Vec<_>>();
    assert_eq!(keep(&cli), keep(&lib));
    assert!(keep(&lib).len() > 30);
}

/// A folder holding a fake `rerun` that prints like a viewer and exits at once (no display):
/// what a machine without a working viewer looks like to quadcpg.
fn fake_viewer(dir: &std::path::Path) -> String {
    use std::os::unix::fs::PermissionsExt;
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = bin.join("rerun");
    std::fs::write(&exe, "#!/bin/sh\necho '[INFO re_viewer] starting viewer (fake)'\necho 'WARN no display (fake)' >&2\nexit 1\n").unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default())
}

/// `--spawn`: the viewer's own log lines go to a file (named on stderr), not the terminal; a
/// viewer that cannot start leaves the run going, with one warning.
#[test]
fn a_spawned_viewers_output_goes_to_a_log_file() {
    let dir = scratch("spawn");
    let path = fake_viewer(&dir);
    let out = Command::new(BIN)
        .args(["run", "--duration", "0.5", "--spawn", "--rrd", "r.rrd"])
        .current_dir(&dir)
        .env("PATH", &path)
        .env("TMPDIR", &dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("(fake)"), "the viewer's lines reached the terminal: {stderr}");
    let log = dir.join("quadcpg-rerun-viewer.log");
    assert!(stderr.contains(&log.display().to_string()), "{stderr}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("starting viewer (fake)") && text.contains("no display (fake)"), "{text}");
    assert!(stderr.contains("did not start"), "{stderr}");
    assert!(dir.join("r.rrd").is_file());
}

/// `replay` with a viewer that cannot start says so and points at `--rrd` (not "the Rerun sink
/// is not available in this build").
#[test]
fn replay_without_a_viewer_suggests_rrd() {
    let dir = scratch("replay");
    let mcap = dir.join("t.mcap");
    let rec = Command::new(BIN).args(["run", "--duration", "0.5", "-q", "--mcap"]).arg(&mcap).output().unwrap();
    assert!(rec.status.success(), "{}", String::from_utf8_lossy(&rec.stderr));
    let out = Command::new(BIN).args(["replay"]).arg(&mcap).env("PATH", fake_viewer(&dir)).env("TMPDIR", &dir).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("could not start") && stderr.contains("--rrd"), "{stderr}");
    assert!(!stderr.contains("not available in this build"), "{stderr}");
}

/// `--connect` to an address where nothing listens is a one-line input error before the run
/// (it used to add seconds to the run, waiting for a viewer at the end).
#[test]
fn connect_to_nobody_fails_before_the_run() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = Command::new(BIN).args(["run", "--duration", "0.2", "--connect", &url]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("--connect") && stderr.contains("no Rerun viewer is listening") && stderr.contains(&url), "{stderr}");
    assert!(out.stdout.is_empty(), "the run went ahead");
}

/// `--force` is what lets every output flag replace a file (the one overwrite rule).
#[test]
fn force_lets_outputs_be_replaced() {
    let dir = scratch("force");
    for args in [vec!["cpg", "--gait", "trot", "--duration", "1", "--csv", "o.csv", "--plot", "o.svg"], vec!["run", "--no-record", "--duration", "0.5", "--summary-json", "o.json"]] {
        let first = Command::new(BIN).args(&args).current_dir(&dir).output().unwrap();
        assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
        let again = Command::new(BIN).args(&args).current_dir(&dir).output().unwrap();
        assert_eq!(again.status.code(), Some(2), "{args:?} overwrote without --force");
        let forced = Command::new(BIN).args(&args).arg("--force").current_dir(&dir).output().unwrap();
        assert!(forced.status.success(), "{}", String::from_utf8_lossy(&forced.stderr));
    }
}

/// `run --help` names every gait (the paper's included) and shows the defaults.
#[test]
fn run_help_lists_every_gait_and_the_defaults() {
    let out = Command::new(BIN).args(["run", "--help"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for g in quadcpg::Gait::names() {
        assert!(text.contains(g), "{g} missing from run --help");
    }
    assert!(text.contains("[default: trot]") && text.contains("else 20]") && text.contains("[default: 0.5; with --auto-gait 0.2]"), "{text}");
}

/// `quadcpg robot --json` reports what was bound: four legs in order with three joints each,
/// lengths that add up to the description's leg length, signs of ±1, and the built-in rows.
#[test]
fn robot_report_says_what_was_bound() {
    let out = Command::new(BIN).args(["robot", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let legs = v["legs"].as_array().unwrap();
    assert_eq!(legs.iter().map(|l| l["leg"].as_str().unwrap()).collect::<Vec<_>>(), ["LF", "RF", "LH", "RH"]);
    let mean: f64 = legs.iter().map(|l| l["thigh_m"].as_f64().unwrap() + l["calf_m"].as_f64().unwrap()).sum::<f64>() / 4.0;
    assert!((mean - v["description"]["leg_length_m"].as_f64().unwrap()).abs() < 1e-12);
    assert!(legs.iter().all(|l| l["signs"].as_array().unwrap().iter().all(|s| s.as_f64().unwrap().abs() == 1.0)));
    assert!(v["description"]["similarity"].is_null());
    assert_eq!(v["base"], "trunk");
}

/// `run --realtime`: a 3 s run at 10 × real time takes at least 0.3 s of wall clock (measured
/// here, not by the run), and its pacing line reports the sim clock with the wall clock; a run
/// until stopped (no --duration) ends on SIGINT with exit 0 and a summary of what it ran;
/// `--rate` alone and a bad rate are refused; a machine too slow for the rate says so.
#[test]
fn realtime_runs_follow_the_wall_clock() {
    let t0 = std::time::Instant::now();
    let out = Command::new(BIN).args(["run", "--realtime", "--rate", "10", "--duration", "3", "--no-record"]).output().unwrap();
    let wall = t0.elapsed().as_secs_f64();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(wall >= 0.3 && wall < 3.0, "wall {wall} s");
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err.lines().find(|l| l.contains("paced at 10× real time")).unwrap_or_else(|| panic!("{err}"));
    let drift: f64 = line.split("drift ").nth(1).unwrap().split(" ms").next().unwrap().parse().unwrap();
    // A correctness bound (the schedule is absolute, so no drift accumulates); the accuracy on
    // an idle machine is a benchmark (BENCHMARKS.md, `run --realtime`), not a timed test.
    assert!(drift.abs() < 100.0, "{line}");

    let d = scratch("realtime");
    let json = d.join("s.json");
    let mut child = Command::new(BIN)
        .args(["run", "--realtime", "--rate", "4", "--no-record", "--summary-json"])
        .arg(&json)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let status = child.wait().unwrap();
    assert!(status.success(), "until stopped, SIGINT is the end of the run: {status:?}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let t = s["duration_s"].as_f64().unwrap();
    // 1.5 s of wall clock at 4 × (minus the set-up): a few seconds of sim, far from the 1e6 s bound.
    assert!(t > 2.0 && t < 8.0, "{t}");

    for bad in [vec!["run", "--rate", "2", "--duration", "1"], vec!["run", "--realtime", "--rate", "0", "--duration", "1"]] {
        let out = Command::new(BIN).args(&bad).arg("--no-record").output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
    }
    let out = Command::new(BIN).args(["run", "--realtime", "--rate", "1000", "--duration", "30", "--no-record"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot keep 1000× real time") && err.contains("kept only"), "{err}");
}
