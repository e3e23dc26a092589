//! `quadcpg drive`: the keys become the drive's timeline (a scripted key stream, no terminal),
//! the timeline replays the drive bit for bit through `run --cmd-schedule`, the terminal is
//! restored after a drive under a pseudo-terminal (tmux), and a drive without a terminal is
//! refused.

use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_quadcpg");

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-drive-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// The summary without the wall-clock fields.
fn without_wall(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().unwrap();
    for k in ["wall_s", "realtime_factor"] {
        assert!(o.remove(k).is_some(), "{k}");
    }
    v
}

/// The rows of a drive's timeline file: (t, [vx, vy, yaw_rate], gait, event).
fn rows(text: &str) -> Vec<(f64, [f64; 3], String, String)> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("t,"))
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            assert_eq!(c.len(), 6, "{l}");
            let n = |i: usize| c[i].parse::<f64>().unwrap();
            (n(0), [n(1), n(2), n(3)], c[4].to_string(), c[5].to_string())
        })
        .collect()
}

/// A scripted key stream: each key's effect is a row at the first control tick at or after
/// its time (the built-in model's 2 ms), with the command the keys add up to (W W: 0.2 m/s;
/// Q: +0.2 rad/s; A: 0.1 m/s left; space: all zero), a gait key a gait change, P a push
/// (`--push-dv`, 0.1 s), Esc the end. The timeline replays the drive bit for bit: every summary
/// field but the wall clock's is equal, and the replay went through the walk and back, pushed.
#[test]
fn a_scripted_drive_writes_its_timeline_and_replays_bit_for_bit() {
    let d = scratch("script");
    let keys = d.join("keys.txt");
    std::fs::write(&keys, "# t key\n0.5 w\n0.5 w\n1.0 q\n1.5 a\n2.0 1\n4.0 3\n5.0 p\n6.0 space\n7.0 unbound-key-is-an-error\n").unwrap();
    let (tl, a, b) = (d.join("drive.timeline.csv"), d.join("a.json"), d.join("b.json"));
    let out = Command::new(BIN).args(["drive", "--no-record", "--rate", "1000", "--keys"]).arg(&keys).arg("--timeline").arg(&tl).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "an unknown key is refused");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("keys.txt:10: unknown key"), "{err}");
    std::fs::write(&keys, "0.5 w\n0.5 w\n1.0 q\n1.5 a\n2.0 1\n4.0 3\n5.0 p\n6.0 space\n7.5 esc\n").unwrap();
    let out = Command::new(BIN)
        .args(["drive", "--no-record", "--rate", "1000", "--push-dv", "0.3", "--keys"])
        .arg(&keys)
        .arg("--timeline")
        .arg(&tl)
        .arg("--summary-json")
        .arg(&a)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&tl).unwrap();
    let r = rows(&text);
    let dt = 0.002;
    let at = |t: f64| r.iter().filter(|row| row.0 >= t - 1e-9 && row.0 < t + dt).collect::<Vec<_>>();
    // Two W at 0.5 s: one row (the same tick), 0.2 m/s.
    assert_eq!(at(0.5).len(), 1, "{text}");
    assert_eq!(at(0.5)[0].1, [0.2, 0.0, 0.0]);
    assert_eq!(at(1.0)[0].1, [0.2, 0.0, 0.2]);
    assert_eq!(at(1.5)[0].1, [0.2, 0.1, 0.2]);
    assert_eq!((at(2.0)[0].2.as_str(), at(2.0)[0].1), ("walk", [0.2, 0.1, 0.2]));
    assert_eq!(at(4.0)[0].2, "trot");
    let push = &at(5.0)[0].3;
    let p: Vec<f64> = push.strip_prefix("push:").unwrap_or_else(|| panic!("{push}")).split(':').map(|x| x.parse().unwrap()).collect();
    assert_eq!((p[0], p[2]), (0.3, 0.1), "{push}");
    assert_eq!(at(6.0)[0].1, [0.0; 3]);
    let last = r.last().unwrap();
    assert_eq!(last.3, "end");
    assert!(last.0 >= 7.5 && last.0 < 7.5 + dt, "{text}");
    // The first row: the start, trot, standing.
    assert_eq!((r[0].0, r[0].1, r[0].2.as_str()), (0.0, [0.0; 3], "trot"));

    // The replay: the command the timeline's comment gives.
    let replay = text.lines().find_map(|l| l.strip_prefix("# replay: ")).unwrap_or_else(|| panic!("{text}"));
    assert!(replay.starts_with("quadcpg run ") && replay.ends_with(&format!("--cmd-schedule {}", tl.display())), "{replay}");
    let out = Command::new(BIN).args(["run", "--no-record", "--cmd-schedule"]).arg(&tl).arg("--summary-json").arg(&b).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("ended at the drive's end"), "{stdout}");
    let (sa, sb) = (without_wall(json(&a)), without_wall(json(&b)));
    assert_eq!(sa, sb, "the replay differs from the drive");
    // What was driven shows in the summary: the gait changes and the push.
    let trs = sb["transitions"].as_array().unwrap();
    assert_eq!(trs.iter().map(|t| (t["from"].as_str().unwrap(), t["to"].as_str().unwrap())).collect::<Vec<_>>(), [("trot", "walk"), ("walk", "trot")]);
    assert_eq!(sb["pushes_applied"].as_u64(), Some(1));
    assert!((sb["duration_s"].as_f64().unwrap() - last.0).abs() < 1e-9);

    // A replay under another gait than the drive's start is refused, naming the flag.
    let out = Command::new(BIN).args(["run", "--no-record", "--gait", "walk", "--cmd-schedule"]).arg(&tl).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--cmd-schedule") && err.contains("starts in the trot"), "{err}");
}

/// The drive's stdin is not a terminal (a pipe, CI): one line, exit 2.
#[test]
fn a_drive_without_a_terminal_is_refused() {
    let out = Command::new(BIN).args(["drive", "--no-record"]).stdin(Stdio::piped()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("standard input is not one") && err.contains("--keys"), "{err}");
}

/// Under a pseudo-terminal (tmux): `drive` starts, takes W and a gait key and Esc, ends with
/// its files complete (timeline with the keys' rows and its end; summary), and the terminal is
/// back in the mode it was in (the same `stty -g` before and after).
#[test]
fn a_drive_in_a_terminal_restores_it() {
    let tmux = Command::new("tmux").arg("-V").output();
    assert!(tmux.is_ok_and(|o| o.status.success()), "this test needs tmux (Debian package tmux)");
    let d = scratch("tmux");
    let sock = d.join("sock");
    let (tl, s, before, after) = (d.join("t.csv"), d.join("s.json"), d.join("before"), d.join("after"));
    let script = format!(
        "stty -g > {b}; {bin} drive --no-record --rate 2 --timeline {tl} --summary-json {s}; echo $? > {d}/rc; stty -g > {a}",
        b = before.display(),
        a = after.display(),
        bin = BIN,
        tl = tl.display(),
        s = s.display(),
        d = d.display()
    );
    let tm = |args: &[&str]| Command::new("tmux").arg("-S").arg(&sock).args(args).status().unwrap();
    assert!(tm(&["new-session", "-d", "-x", "200", "-y", "30", "sh", "-c", &format!("{script}; sleep 30")]).success());
    let wait_for = |what: &dyn Fn() -> bool, secs: f64| {
        let t0 = std::time::Instant::now();
        while !what() {
            assert!(t0.elapsed().as_secs_f64() < secs, "timed out");
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    };
    let pane = || String::from_utf8_lossy(&Command::new("tmux").arg("-S").arg(&sock).args(["capture-pane", "-p"]).output().unwrap().stdout).into_owned();
    // The status line is up: the run is going.
    wait_for(&|| pane().contains("measured vx"), 60.0);
    tm(&["send-keys", "w"]);
    std::thread::sleep(std::time::Duration::from_millis(300));
    tm(&["send-keys", "1"]);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    tm(&["send-keys", "Escape"]);
    wait_for(&|| d.join("rc").exists() && after.exists(), 30.0);
    let _ = tm(&["kill-server"]);
    assert_eq!(std::fs::read_to_string(d.join("rc")).unwrap().trim(), "0");
    assert_eq!(std::fs::read_to_string(&before).unwrap(), std::fs::read_to_string(&after).unwrap(), "the terminal's mode was not restored");
    let text = std::fs::read_to_string(&tl).unwrap();
    let r = rows(&text);
    assert!(r.iter().any(|row| row.1 == [0.1, 0.0, 0.0]), "{text}");
    assert!(r.iter().any(|row| row.2 == "walk"), "{text}");
    assert_eq!(r.last().unwrap().3, "end", "{text}");
    let s = json(&s);
    assert!((s["duration_s"].as_f64().unwrap() - r.last().unwrap().0).abs() < 1e-9);
}

/// A Foxglove WebSocket client on 127.0.0.1 (the `foxglove.sdk.v1` protocol): it subscribes to
/// `/base` and receives it at the recording rate (50 Hz of sim time, paced to the wall clock),
/// publishes a malformed message (reported once, ignored) and then a Twist with angular
/// z = 0.5, and sees the measured yaw rate (the `/base` messages' own, averaged over a second)
/// within 10 % of it within 5 s; a second client connects and leaves without disturbing the run;
/// setting the parameter `gait` changes the gait; SIGINT ends the drive with its files complete
/// and the command and the gait in its timeline. A port in use is one line and exit 2.
#[test]
fn a_foxglove_client_watches_and_drives_a_run() {
    use std::io::{BufRead, BufReader};
    use tungstenite::client::IntoClientRequest;
    use tungstenite::Message;
    let d = scratch("foxglove");
    let (tl, s) = (d.join("t.csv"), d.join("s.json"));
    let mut child = Command::new(BIN)
        .args(["drive", "--no-record", "--foxglove", "127.0.0.1:0", "--timeline"])
        .arg(&tl)
        .arg("--summary-json")
        .arg(&s)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut url = String::new();
    let mut line = String::new();
    while url.is_empty() {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "the drive ended before its server started");
        if let Some(rest) = line.split("Foxglove live at ").nth(1) {
            url = rest.split_whitespace().next().unwrap().to_string();
        }
    }
    // The rest of stderr, for the end.
    let rest = std::thread::spawn(move || {
        let mut all = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut all);
        all
    });
    let connect = || {
        let mut req = url.as_str().into_client_request().unwrap();
        req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, _) = tungstenite::connect(req).unwrap();
        ws
    };
    let mut ws = connect();
    if let tungstenite::stream::MaybeTlsStream::Plain(t) = ws.get_ref() {
        t.set_read_timeout(Some(std::time::Duration::from_secs(10))).unwrap();
    }
    // The advertised channels: /base's id.
    let mut base = None;
    while base.is_none() {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    if c["topic"] == "/base" {
                        assert_eq!(c["schemaName"], "quadcpg.BaseState");
                        base = c["id"].as_u64();
                    }
                }
            }
        }
    }
    ws.send(Message::text(serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": base.unwrap()}]}).to_string())).unwrap();
    // (wall s, sim s, yaw rate) of each /base message.
    let t0 = std::time::Instant::now();
    let mut got: Vec<(f64, f64, f64)> = Vec::new();
    let read_for = |ws: &mut tungstenite::WebSocket<_>, secs: f64, got: &mut Vec<(f64, f64, f64)>| {
        let start = t0.elapsed().as_secs_f64();
        while t0.elapsed().as_secs_f64() - start < secs {
            if let Message::Binary(b) = ws.read().unwrap() {
                // opcode 1, subscription id (u32 LE), log time (u64 LE ns), payload.
                if b[0] == 1 && u32::from_le_bytes(b[1..5].try_into().unwrap()) == 7 {
                    let ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    let v: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
                    got.push((t0.elapsed().as_secs_f64(), ns as f64 * 1e-9, v["yaw_rate"].as_f64().unwrap()));
                }
            }
        }
    };
    read_for(&mut ws, 3.0, &mut got);
    let (w, t) = (got.last().unwrap().0 - got[0].0, got.last().unwrap().1 - got[0].1);
    let rate = (got.len() - 1) as f64 / w;
    assert!((rate - 50.0).abs() < 10.0, "{rate} messages/s over {w} s");
    assert!((t - w).abs() < 0.3, "sim {t} s against wall {w} s: not real time");
    // A second client comes and goes.
    drop(connect());
    // Publish: a malformed message, then the Twist.
    ws.send(Message::text(serde_json::json!({"op": "advertise", "channels": [{"id": 3, "topic": "/cmd_vel", "encoding": "json", "schemaName": "geometry_msgs/Twist"}]}).to_string())).unwrap();
    let publish = |ws: &mut tungstenite::WebSocket<_>, payload: &[u8]| {
        let mut m = vec![1u8];
        m.extend_from_slice(&3u32.to_le_bytes());
        m.extend_from_slice(payload);
        ws.send(Message::binary(m)).unwrap();
    };
    publish(&mut ws, b"{\"linear\": 1");
    publish(&mut ws, b"{\"linear\": \"x\"}");
    publish(&mut ws, br#"{"linear":{"x":0,"y":0,"z":0},"angular":{"x":0,"y":0,"z":0.5}}"#);
    let sent = t0.elapsed().as_secs_f64();
    got.clear();
    read_for(&mut ws, 5.0, &mut got);
    // The yaw rate's mean over the last second of the five.
    let last: Vec<f64> = got.iter().filter(|g| g.0 > sent + 4.0).map(|g| g.2).collect();
    let mean = last.iter().sum::<f64>() / last.len() as f64;
    eprintln!("foxglove: /base at {rate:.1} messages/s; yaw rate {mean:.3} rad/s 4-5 s after the Twist (0.5)");
    assert!((mean - 0.5).abs() <= 0.05, "yaw rate {mean} rad/s over {} messages, 4-5 s after the command", last.len());
    // The gait parameter: the walk.
    ws.send(Message::text(serde_json::json!({"op": "setParameters", "parameters": [{"name": "gait", "value": "walk"}], "id": "g"}).to_string())).unwrap();
    got.clear();
    read_for(&mut ws, 1.0, &mut got);
    drop(ws);
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    assert!(child.wait().unwrap().success());
    let stderr = rest.join().unwrap();
    assert_eq!(stderr.matches("malformed /cmd_vel").count(), 1, "{stderr}");
    let text = std::fs::read_to_string(&tl).unwrap();
    let r = rows(&text);
    assert!(r.iter().any(|row| row.1 == [0.0, 0.0, 0.5]), "{text}");
    assert!(r.iter().any(|row| row.2 == "walk" && row.1 == [0.0, 0.0, 0.5]), "the gait parameter: {text}");
    assert_eq!(r.last().unwrap().3, "end");
    assert!(json(&s)["duration_s"].as_f64().unwrap() > 8.0);

    // A port in use: one line, exit 2.
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    let out = Command::new(BIN).args(["drive", "--no-record", "--foxglove", &format!("127.0.0.1:{port}")]).stdin(Stdio::null()).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains(&format!("--foxglove: cannot listen on 127.0.0.1:{port}")), "{e}");
}

/// Pacing is for runs and drives: the batch commands refuse `--realtime` (one line, exit 2).
#[test]
fn batch_commands_refuse_realtime() {
    for cmd in [vec!["sweep", "--gait", "trot", "--omega1", "10:12:1"], vec!["robustness"]] {
        let out = Command::new(BIN).args(&cmd).arg("--realtime").output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{cmd:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("--realtime"), "{err}");
    }
}

/// `run --foxglove`: a plain run served live (view only): a client receives `/tf` while it
/// runs in real time, and the run ends normally.
#[test]
fn a_run_can_be_watched_from_foxglove() {
    use std::io::{BufRead, BufReader};
    use tungstenite::client::IntoClientRequest;
    use tungstenite::Message;
    let mut child = Command::new(BIN)
        .args(["run", "--no-record", "--realtime", "--duration", "4", "--foxglove", ":0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let url = loop {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "the run ended before its server started");
        if let Some(rest) = line.split("Foxglove live at ").nth(1) {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    let mut req = url.as_str().into_client_request().unwrap();
    req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).unwrap();
    let mut tf = None;
    while tf.is_none() {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                tf = v["channels"].as_array().unwrap().iter().find(|c| c["topic"] == "/tf").and_then(|c| c["id"].as_u64());
            }
        }
    }
    ws.send(Message::text(serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": tf.unwrap()}]}).to_string())).unwrap();
    let mut n = 0;
    while n < 50 {
        match ws.read() {
            Ok(Message::Binary(b)) if b[0] == 1 => n += 1,
            Ok(_) => {}
            Err(e) => panic!("after {n} messages: {e}"),
        }
    }
    drop(ws);
    assert!(child.wait().unwrap().success());
}
