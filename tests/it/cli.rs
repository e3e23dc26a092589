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
