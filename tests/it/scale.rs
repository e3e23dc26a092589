//! Scale-out: sharded sweeps merged, a killed sweep resumed, Slurm's array variables,
//! and `eval`'s one JSON line, all through the command line.

use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-scale-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sweep(dir: &std::path::Path, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(BIN);
    c.args(["sweep", "--gait", "trot,walk", "--omega1", "14:17:1", "--duration", "2", "--jobs", "2", "-q"]).args(extra).current_dir(dir);
    for k in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN"] {
        c.env_remove(k);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().unwrap();
    assert!(out.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Two shards merged are the unsharded sweep's CSV byte for byte; so is a sweep killed after
/// half its trials (and a line cut off) and resumed; Slurm's variables pick the shard.
#[test]
fn shards_merge_and_a_resumed_sweep_give_the_whole_sweeps_csv() {
    let d = scratch("merge");
    sweep(&d, &["--csv", "full.csv"], &[]);
    let full = std::fs::read(d.join("full.csv")).unwrap();
    assert_eq!(String::from_utf8_lossy(&full).lines().count(), 1 + 8);
    sweep(&d, &["--shard", "0/2", "--jsonl", "a.jsonl"], &[]);
    // Part 1 from a Slurm array of tasks 5 and 6: task 6 is part 1.
    sweep(&d, &["--jsonl", "b.jsonl"], &[("SLURM_ARRAY_TASK_ID", "6"), ("SLURM_ARRAY_TASK_COUNT", "2"), ("SLURM_ARRAY_TASK_MIN", "5")]);
    let lines = |p: &str| std::fs::read_to_string(d.join(p)).unwrap().lines().count();
    assert_eq!((lines("a.jsonl"), lines("b.jsonl")), (4, 4));
    let m = Command::new(BIN).args(["merge", "a.jsonl", "b.jsonl", "--csv", "merged.csv"]).current_dir(&d).output().unwrap();
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    assert!(std::fs::read(d.join("merged.csv")).unwrap() == full, "merged.csv differs from full.csv");
    // Killed halfway: half the trials done, then a line cut off by the kill.
    std::fs::copy(d.join("a.jsonl"), d.join("c.jsonl")).unwrap();
    let mut f = std::fs::OpenOptions::new().append(true).open(d.join("c.jsonl")).unwrap();
    std::io::Write::write_all(&mut f, b"{\"key\":\"0123").unwrap();
    drop(f);
    // The parts must be the whole sweep: a shard missing, a line cut off, parts of two sweeps,
    // and the CSV onto an input are refused (one line, exit 2); --allow-partial merges what is
    // there and says what is missing.
    let merge = |args: &[&str]| Command::new(BIN).arg("merge").args(args).current_dir(&d).output().unwrap();
    let refused = |out: &std::process::Output, want: &str| {
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{e}");
        assert!(e.lines().count() == 1 && e.contains(want), "{want}: {e}");
    };
    refused(&merge(&["a.jsonl", "--csv", "part.csv"]), "shard(s) 1/2");
    refused(&merge(&["c.jsonl", "b.jsonl", "--csv", "part.csv"]), "cut off");
    refused(&merge(&["a.jsonl", "b.jsonl", "--csv", "a.jsonl", "--force"]), "name the same file");
    sweep(&d, &["--shard", "0/3", "--jsonl", "third.jsonl"], &[]);
    refused(&merge(&["a.jsonl", "third.jsonl", "--csv", "part.csv"]), "not one sweep");
    let partial = merge(&["a.jsonl", "--csv", "part.csv", "--allow-partial"]);
    assert!(partial.status.success() && String::from_utf8_lossy(&partial.stderr).contains("1/2 are missing"));
    assert_eq!(std::fs::read_to_string(d.join("part.csv")).unwrap().lines().count(), 1 + 4);
    sweep(&d, &["--jsonl", "c.jsonl", "--resume", "--csv", "resumed.csv"], &[]);
    assert!(std::fs::read(d.join("resumed.csv")).unwrap() == full, "resumed.csv differs from full.csv");
    assert_eq!(lines("c.jsonl"), 8, "each trial once, the cut-off line gone");
    // Without --resume or --force an existing file is not touched.
    let again = Command::new(BIN).args(["sweep", "--gait", "trot", "--omega1", "14:15:1", "--duration", "1", "--jsonl", "c.jsonl"]).current_dir(&d).output().unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
}

/// `eval`: one JSON line whose speed is the CLI run's bit for bit; bad input a JSON error line
/// and exit code 2.
#[test]
fn eval_prints_one_json_line_per_spec() {
    let d = scratch("eval");
    let mut child = Command::new(BIN).args(["eval", "--spec", "-"]).stdin(Stdio::piped()).stdout(Stdio::piped()).spawn().unwrap();
    std::io::Write::write_all(child.stdin.as_mut().unwrap(), br#"{"gait": "trot", "duration": 3, "seed": 2, "overrides": {"gait": {"kp": 180}}}"#).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    std::fs::write(d.join("kp.toml"), "[gait]\nkp = 180\n").unwrap();
    let run = Command::new(BIN)
        .args(["run", "--duration", "3", "--seed", "2", "--config", "kp.toml", "--no-record", "-q", "--summary-json", "s.json"])
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(run.status.success());
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(v["mean_forward_speed_mps"], s["mean_forward_speed_mps"]);
    assert_eq!(v["cost_of_transport"], s["cost_of_transport"]);
    let mut child = Command::new(BIN).args(["eval", "--spec", "-"]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    std::io::Write::write_all(child.stdin.as_mut().unwrap(), br#"{"gait": "trot", "duraton": 3}"#).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(e["error"].as_str().unwrap().contains("duraton"), "{e}");
    assert_eq!(e["exit_code"], 2);
}

/// A config given as a pipe (`--config <(…)`, readable once) reaches every trial of a sweep of
/// two gaits: the CSV equals the one made with the same config as a file (and differs from
/// none at all).
#[test]
fn a_config_pipe_serves_every_trial() {
    let d = scratch("pipe");
    std::fs::write(d.join("kp.toml"), "[gait]\nkp = 150\n").unwrap();
    let sweep = |config: &str, csv: &str| {
        let cmd = format!("'{BIN}' sweep --gait trot,walk --omega1 15:15:1 --duration 3 -q --jobs 2 --csv {csv} {config}");
        let out = Command::new("bash").arg("-c").arg(cmd).current_dir(&d).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::fs::read(d.join(csv)).unwrap()
    };
    let piped = sweep(r#"--config <(printf '[gait]\nkp = 150\n')"#, "piped.csv");
    let file = sweep("--config kp.toml", "file.csv");
    let none = sweep("", "none.csv");
    assert!(piped == file, "the piped config did not reach every trial");
    assert!(file != none);
}

/// A command schedule given as a pipe (`--cmd-schedule <(…)`, readable once) serves the auto
/// gait, which needs it for the drive and for its first gait's run (it used to read it twice:
/// the second read found the pipe empty): the summary equals the one made with the same
/// schedule as a file.
#[test]
fn a_command_schedule_pipe_serves_the_auto_gait() {
    let d = scratch("cmdpipe");
    let rows = "t,vx,vy,yaw_rate\\n0,0.2,0,0\\n4,0.4,0,0.2\\n";
    std::fs::write(d.join("cmd.csv"), rows.replace("\\n", "\n")).unwrap();
    let map = crate::support::root().join("tests/data/map-builtin.json");
    let run = |schedule: &str, json: &str| {
        let cmd = format!("'{BIN}' run --auto-gait --map '{}' --cmd-schedule {schedule} --cmd-ramp --duration 6 --no-record -q --summary-json {json}", map.display());
        let out = Command::new("bash").arg("-c").arg(cmd).current_dir(&d).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join(json)).unwrap()).unwrap();
        for k in ["wall_s", "realtime_factor"] {
            v.as_object_mut().unwrap().remove(k);
        }
        // The schedule's source names the path it came from.
        v["cmd"].as_object_mut().unwrap().remove("source");
        v
    };
    let piped = run(&format!("<(printf '{rows}')"), "piped.json");
    let file = run("cmd.csv", "file.json");
    assert_eq!(piped, file);
    assert_eq!(file["cmd"]["rows"].as_array().unwrap().len(), 2);
}
