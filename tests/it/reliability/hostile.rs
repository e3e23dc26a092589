//! The hostile list (`tests/data/hostile.jsonl`, written by `scripts/hostile_cases.py`): over
//! six hundred hostile and edge inputs over every subcommand, each run through the real binary in
//! its own folder under a 4 GiB address-space limit and a 60 s time limit. Whatever the input,
//! the process ends by itself with exit code 0, 1 or 2: no panic, no abort (a failed
//! allocation once ended `run --push 1e-12:1:1e-13`), no hang (stairs of tread 0 once spun),
//! and a refusal (exit 2) is one line. The list states inputs only; what each should answer is
//! the gate's rules' business (`tests/it/gate.rs`).

use std::io::Read;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use super::{scratch, BIN};

#[derive(serde::Deserialize)]
struct Case {
    args: Vec<String>,
    #[serde(default)]
    files: std::collections::BTreeMap<String, String>,
}

/// Address-space limit of each case, KiB.
const MEMORY_KIB: u64 = 4 << 20;
const TIME_LIMIT: Duration = Duration::from_secs(60);

/// What went wrong with one case, if anything.
fn check(i: usize, case: &Case) -> Option<String> {
    let dir = scratch(&format!("hostile-{i}"));
    for (name, text) in &case.files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEMORY_KIB}; exec \"$0\" \"$@\""))
        .arg(BIN)
        .args(&case.args)
        .current_dir(&dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let err = reader.join().unwrap_or_default();
    let _ = std::fs::remove_dir_all(&dir);
    let what = format!("case {i} `quadcpg {}`", case.args.join(" "));
    let Some(status) = status else { return Some(format!("{what}: no end within {TIME_LIMIT:?}")) };
    let Some(code) = status.code() else { return Some(format!("{what}: killed by a signal ({status}): {err}")) };
    if !(0..=2).contains(&code) {
        return Some(format!("{what}: exit code {code}: {err}"));
    }
    if err.contains("panicked") || err.contains("memory allocation") || err.contains("RUST_BACKTRACE") {
        return Some(format!("{what}: {err}"));
    }
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    // A refusal is one line (`quadcpg` alone prints its usage).
    if code == 2 && lines.len() != 1 && !err.contains("Usage:") {
        return Some(format!("{what}: exit 2 with {} stderr lines: {err}", lines.len()));
    }
    None
}

#[test]
fn no_input_of_the_hostile_list_crashes_hangs_or_aborts() {
    let path = crate::support::root().join("tests/data/hostile.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let cases: Vec<Case> = text.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}"))).collect();
    assert!(cases.len() >= 400, "the list holds {} cases", cases.len());
    let next = Mutex::new(0usize);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| loop {
                let i = {
                    let mut n = next.lock().unwrap();
                    *n += 1;
                    *n - 1
                };
                let Some(case) = cases.get(i) else { break };
                if let Some(f) = check(i, case) {
                    failures.lock().unwrap().push(f);
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
}
