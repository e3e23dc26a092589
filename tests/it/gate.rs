//! The one gate (src/spec/gate.rs): every spec, whatever built it, is checked by the same rules
//! before any work, and a refusal names the field as its route names it: the spec's field for
//! the library, `eval` and Python, the flag for `run`. The cases are those once seen to crash,
//! hang or run nonsense with exit 0 (an unbounded allocation, an index out of bounds, a stair of
//! tread 0 that spun, a 90° slope that "ran" 3e15 m).

use std::process::{Command, Output};

use quadcpg::error::Error;
use quadcpg::gait::Gait;
use quadcpg::spec::RunSpec;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadcpg"))
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadcpg-gate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One line on stderr, exit 2, no panic; returns the line.
fn refused(out: &Output, case: &str) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{case}: {stderr}");
    assert!(!stderr.contains("panicked"), "{case}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{case}: {stderr}");
    lines[0].to_string()
}

/// The field the library's gate names for `spec`, or a panic if it ran.
fn field_of(spec: &RunSpec) -> String {
    match quadcpg::plan::prepare(spec) {
        Err(Error::Field { field, .. }) => field,
        Err(e) => panic!("refused without naming a field: {e}"),
        Ok(_) => panic!("accepted: {spec:?}"),
    }
}

fn spec_json(json: &str) -> RunSpec {
    serde_json::from_str(json).unwrap_or_else(|e| panic!("{json}: {e}"))
}

/// Specs that once ran (or crashed) refused through the library, naming the field; each also
/// through `eval`, whose error line names the same field (the JSON's).
#[test]
fn out_of_range_specs_are_refused_naming_the_field() {
    let cases: &[(&str, &str)] = &[
        (r#"{"push":{"period_s":0,"dv_mps":1,"duration_s":0.1}}"#, "push"),
        (r#"{"push":{"period_s":1,"dv_mps":1000,"duration_s":0}}"#, "push"),
        (r#"{"push":{"period_s":1,"dv_mps":1,"duration_s":2}}"#, "push"),
        (r#"{"push":{"period_s":1e-12,"dv_mps":1,"duration_s":1e-13}}"#, "push"),
        (r#"{"cmd_timeline":{"source":"x","ramped":false,"rows":[]}}"#, "cmd_timeline"),
        (r#"{"cmd_timeline":{"source":"x","ramped":false,"rows":[[-5,{"vx_mps":1e300,"vy_mps":0,"yaw_rate_radps":0}]]}}"#, "cmd_timeline"),
        (
            r#"{"cmd_timeline":{"source":"x","ramped":false,"rows":[[2,{"vx_mps":0.3,"vy_mps":0,"yaw_rate_radps":0}],[1,{"vx_mps":0.3,"vy_mps":0,"yaw_rate_radps":0}]]}}"#,
            "cmd_timeline",
        ),
        (r#"{"cmd":{"vx_mps":100,"vy_mps":0,"yaw_rate_radps":0}}"#, "cmd"),
        (r#"{"terrain":{"kind":"slope","deg":90}}"#, "terrain"),
        (r#"{"terrain":{"kind":"slope","deg":-89}}"#, "terrain"),
        (r#"{"terrain":{"kind":"stairs","rise_m":10,"tread_m":0.3}}"#, "terrain"),
        (r#"{"terrain":{"kind":"stairs","rise_m":0.1,"tread_m":0}}"#, "terrain"),
        (r#"{"terrain":{"kind":"rough","amplitude_m":-1,"seed":1}}"#, "terrain"),
        (r#"{"duration":-1}"#, "duration"),
        (r#"{"duration":1e300}"#, "duration"),
        (r#"{"omega1":1e6}"#, "omega1"),
        (r#"{"speed":0.5,"speed_ramp":{"start":0.2,"end":1}}"#, "speed"),
        (r#"{"speed":-1}"#, "speed"),
        (r#"{"gait_map":"no-such-map.json"}"#, "gait_map"),
        (r#"{"transitions":[{"gait":"trot","omega1":13}]}"#, "transitions"),
        (r#"{"omega1_ramp":{"start":11,"end":15},"transitions":[{"gait":"trot","omega1":20}]}"#, "transitions[0]"),
        (r#"{"payload":0}"#, "payload"),
        (r#"{"friction":-1}"#, "friction"),
        (r#"{"timestep":0.5}"#, "timestep"),
        (r#"{"robot":"map.toml"}"#, "robot"),
    ];
    let dir = scratch("eval");
    for (i, (json, field)) in cases.iter().enumerate() {
        let mut spec = spec_json(json);
        spec.duration = spec.duration.or(Some(1.0));
        assert_eq!(field_of(&spec), *field, "{json}");
        let path = dir.join(format!("spec{i}.json"));
        std::fs::write(&path, serde_json::to_string(&spec).unwrap()).unwrap();
        let out = bin().args(["eval", "--spec"]).arg(&path).output().unwrap();
        let line = refused(&out, json);
        let head = field.split('[').next().unwrap();
        assert!(line.starts_with(&format!("quadcpg: {head}")), "{json}: {line}");
        // The one JSON line on stdout carries the same error and exit code.
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["exit_code"], 2, "{json}");
        assert!(v["error"].as_str().unwrap().starts_with(head), "{json}: {v}");
    }
}

/// The same rules through the flags, named by the flags: the crash of `--push 1e-12:1:1e-13`
/// (an unbounded allocation), ω₁ beyond what the control period can carry, a config's body
/// height beyond the leg's reach, a map without the auto gait, two rhythm drives.
#[test]
fn flags_are_refused_naming_the_flag() {
    let dir = scratch("flags");
    let cfg = dir.join("tall.toml");
    std::fs::write(&cfg, "[gait]\nbody_height = 5.0\n").unwrap();
    let cfg = cfg.to_str().unwrap();
    // A config's range error names the file and line, as its parse errors do.
    let tall = format!("{cfg}:2: gait.body_height must be below the leg's reach");
    let cases: &[(&[&str], &str)] = &[
        (&["--push", "1e-12:1:1e-13"], "--push"),
        (&["--omega1", "1e6"], "--omega1"),
        (&["--config", cfg], tall.as_str()),
        (&["--map", "tests/data/map-builtin.json"], "--map"),
        (&["--speed", "0.5", "--speed-ramp", "0.2:1"], "--speed cannot be combined with `--speed-ramp`"),
        (&["--speed", "0.5", "--cmd", "0.3"], "--speed cannot be combined with `--cmd`"),
        (&["--transition", "trot@13"], "--transition"),
        (&["--timestep", "0.05"], "--gait"),
    ];
    for (flags, want) in cases {
        let out = bin().current_dir(env!("CARGO_MANIFEST_DIR")).args(["run", "--no-record", "--duration", "1"]).args(*flags).output().unwrap();
        let line = refused(&out, &format!("{flags:?}"));
        assert!(line.starts_with(&format!("quadcpg: {want}")), "{flags:?}: {line}");
    }
}

/// The gate's bounds are physical, not fitted: the largest rhythm follows the control period
/// (10 ticks a stride), so a rhythm refused at a coarse timestep runs at a fine one.
#[test]
fn the_rhythm_bound_follows_the_control_period() {
    let w = 100.0; // rad/s: a stride of 63 ms
    let mut spec = RunSpec::for_gait(Gait::Trot, 0.2).with_omega1(w);
    spec.timestep = Some(0.01); // 6.3 ticks a stride: refused
    assert_eq!(field_of(&spec), "omega1");
    assert!(quadcpg::plan::max_rhythm(0.01) < w && quadcpg::plan::max_rhythm(0.002) > w);
    spec.timestep = Some(0.002); // 31 ticks a stride
    assert!(quadcpg::plan::prepare(&spec).is_ok());
}

/// What is in range passes: the gate refuses nothing that the presets, a command, a ramp with
/// a transition or the auto gait ask for.
#[test]
fn in_range_specs_pass() {
    for json in [
        r#"{"gait":"walk"}"#,
        r#"{"gait":"pronk","terrain":{"kind":"slope","deg":-30}}"#,
        r#"{"cmd":{"vx_mps":3,"vy_mps":-2,"yaw_rate_radps":3}}"#,
        r#"{"gait":"walk","omega1_ramp":{"start":11,"end":15.7},"transitions":[{"gait":"trot","omega1":13.5}]}"#,
        r#"{"push":{"period_s":3,"dv_mps":10,"duration_s":0.002}}"#,
        r#"{"terrain":{"kind":"stairs","rise_m":-0.5,"tread_m":0.05}}"#,
        r#"{"speed_ramp":{"start":0.2,"end":1.0},"auto_gait":true,"gait_map":"tests/data/map-builtin.json"}"#,
    ] {
        let mut spec = spec_json(json);
        spec.duration = Some(0.5);
        if let Some(m) = &spec.gait_map {
            spec.gait_map = Some(crate::support::root().join(m));
        }
        if let Err(e) = quadcpg::plan::prepare(&spec) {
            panic!("{json}: {e}");
        }
    }
}

/// Outputs: two on one path are refused before any work (the recording was once lost under the
/// summary); `-` is standard output for text; a refused run leaves nothing; files get the
/// umask's mode like the recordings.
#[test]
fn outputs_on_one_path_are_refused_and_dash_is_stdout() {
    let dir = scratch("outputs");
    let run = |args: &[&str]| bin().current_dir(&dir).args(["run", "--duration", "0.5", "-q"]).args(args).output().unwrap();
    for (a, b) in [("--summary-json", "--mcap"), ("--summary-json", "--rrd"), ("--mcap", "--rrd")] {
        let out = run(&[a, "x.out", b, "./x.out"]);
        let line = refused(&out, &format!("{a} {b}"));
        assert!(line.contains("name the same file"), "{line}");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "a refused run left a file");
    let out = run(&["--no-record", "--summary-json", "-"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is the summary JSON alone");
    assert_eq!(v["gait"], "trot");
    assert!(!dir.join("-").exists());
    refused(&run(&["--mcap", "-"]), "--mcap -");
    // The summary file's mode is the one a new file gets here (0666 less the umask).
    let out = bin().current_dir(&dir).args(["run", "--duration", "0.5", "-q", "--no-record", "--summary-json", "s.json"]).output().unwrap();
    assert!(out.status.success());
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::write(dir.join("probe"), b"").unwrap();
        let want = std::fs::metadata(dir.join("probe")).unwrap().permissions().mode() & 0o777;
        assert_eq!(std::fs::metadata(dir.join("s.json")).unwrap().permissions().mode() & 0o777, want);
    }
}

/// Robustness: a condition joining two parts of one kind (the last silently won), a condition
/// or a seed given twice (one trial counted twice) are refused, naming what repeats.
#[test]
fn repeated_conditions_and_seeds_are_refused() {
    let rob = |args: &[&str]| bin().args(["robustness", "--gait", "trot", "--duration", "1"]).args(args).output().unwrap();
    for (args, want) in [
        (&["--condition", "slope:10+slope:-10"][..], "two terrain parts"),
        (&["--condition", "push:2:0.5+push:3:0.5"][..], "two push parts"),
        (&["--condition", "payload:1+payload:10%"][..], "two payload parts"),
        (&["--condition", "flat", "--condition", "flat"][..], "given twice"),
        (&["--seeds", "1,1"][..], "seed 1 twice"),
        (&["--seeds", "1-100000"][..], "at most 10000"),
        (&["--seeds", "-1"][..], "--seeds"),
    ] {
        let line = refused(&rob(args), &format!("{args:?}"));
        assert!(line.contains(want), "{args:?}: {line}");
    }
}

/// A run that cannot do what was asked says so in the summary (`request_warnings`), not only a
/// speed that is silently lower: a speed no gait of the built-in robot reaches, and an auto-gait
/// ramp beyond the energy map's fastest gait.
#[test]
fn a_speed_out_of_reach_is_a_request_warning() {
    let mut spec = RunSpec::for_gait(Gait::Trot, 6.0);
    spec.speed = Some(100.0);
    let p = quadcpg::plan::prepare(&spec).unwrap();
    let (s, _) = p.simulate(&mut (), &std::sync::atomic::AtomicBool::new(false)).unwrap();
    assert!(s.metrics.mean_forward_speed_mps < 10.0);
    assert!(s.request_warnings.iter().any(|w| w.contains("speed 100 m/s was not reached")), "{:?}", s.request_warnings);
    let mut ramp = RunSpec::for_gait(Gait::Trot, 6.0);
    ramp.speed_ramp = Some(quadcpg::spec::OmegaPair { start: 0.2, end: 100.0 });
    let (s, _) = quadcpg::plan::prepare(&ramp).unwrap().simulate(&mut (), &std::sync::atomic::AtomicBool::new(false)).unwrap();
    assert!(s.request_warnings.iter().any(|w| w.contains("speed_ramp asked up to 100 m/s")), "{:?}", s.request_warnings);
    let mut auto = RunSpec::for_gait(Gait::Trot, 5.0);
    auto.auto_gait = true;
    auto.speed_ramp = Some(quadcpg::spec::OmegaPair { start: 0.2, end: 9.0 });
    auto.gait_map = Some(crate::support::root().join("tests/data/map-builtin.json"));
    let p = quadcpg::plan::prepare(&auto).unwrap();
    assert!(p.plan.warnings.iter().any(|w| w.contains("beyond the map's fastest gait")), "{:?}", p.plan.warnings);
}

/// The gate against an independent statement of its bounds (written here from docs/cli.md,
/// "The gate", not read from the code): random specs with each field in or out of range. Never
/// a panic; a spec with a field out of range is refused naming one of those fields; a spec with
/// every field in range prepares and runs (a diverging run is an error, not a panic).
mod random_specs {
    use super::*;
    use proptest::prelude::*;
    use quadcpg::world::command::{Command, CommandTimeline};
    use quadcpg::world::disturb::PushSpec;
    use quadcpg::world::terrain::Terrain;

    /// The built-in model's control period, s.
    const DT: f64 = 0.002;

    fn terrain() -> impl Strategy<Value = (Terrain, bool)> {
        prop_oneof![
            Just((Terrain::Flat, true)),
            prop_oneof![-30.0..30.0f64, -95.0..95.0f64].prop_map(|deg| (Terrain::Slope { deg }, deg.abs() <= 30.0)),
            (prop_oneof![0.001..0.5f64, -0.2..0.7f64], 0u64..5).prop_map(|(a, seed)| (Terrain::Rough { amplitude_m: a, seed }, a > 0.0 && a <= 0.5)),
            (prop_oneof![-0.5..0.5f64, Just(0.0), -1.0..1.0f64], prop_oneof![0.05..5.0f64, Just(0.0), -0.1..6.0f64])
                .prop_map(|(rise, tread)| (Terrain::Stairs { rise_m: rise, tread_m: tread }, rise != 0.0 && rise.abs() <= 0.5 && (0.05..=5.0).contains(&tread))),
        ]
    }

    /// A push and whether its own values are in range (the count of pushes, which depends on
    /// the run's duration, is checked by the test).
    fn push() -> impl Strategy<Value = Option<(PushSpec, bool)>> {
        let one = (prop_oneof![3 => 0.05..5.0f64, 1 => 1e-9..1e-3f64, 1 => Just(-1.0)], prop_oneof![3 => 0.0..10.0f64, 1 => -2.0..1000.0f64], prop_oneof![3 => 0.002..0.05f64, 1 => 0.0..0.01f64, 1 => 0.0..6.0f64])
            .prop_map(|(period_s, dv_mps, duration_s)| {
                let ok = period_s > 0.0 && (0.0..=10.0).contains(&dv_mps) && duration_s > 0.0 && duration_s < period_s && duration_s >= DT;
                (PushSpec { period_s, dv_mps, duration_s }, ok)
            });
        prop::option::of(one)
    }

    fn command() -> impl Strategy<Value = Option<(CommandTimeline, bool)>> {
        let c = (prop_oneof![3 => -3.0..3.0f64, 1 => -4.0..4.0f64], prop_oneof![3 => -2.0..2.0f64, 1 => -3.0..3.0f64], prop_oneof![3 => -3.0..3.0f64, 1 => -4.0..4.0f64])
            .prop_map(|(vx, vy, w)| (Command { vx_mps: vx, vy_mps: vy, yaw_rate_radps: w }, vx.abs() <= 3.0 && vy.abs() <= 2.0 && w.abs() <= 3.0));
        let rows = prop::collection::vec((prop_oneof![6 => 0.0..5.0f64, 1 => -1.0..0.0f64, 1 => Just(f64::NAN)], c), 0..4).prop_map(|mut rows| {
            // Mostly in time order (a timeline as written), sometimes as drawn.
            if rows.len() % 2 == 1 {
                rows.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let mut ok = !rows.is_empty();
            let mut prev = f64::NEG_INFINITY;
            for (t, (_, c_ok)) in &rows {
                ok &= t.is_finite() && *t >= 0.0 && *t > prev && *c_ok;
                prev = *t;
            }
            (CommandTimeline { source: "random".into(), ramped: false, rows: rows.into_iter().map(|(t, (c, _))| (t, c)).collect(), drive: None }, ok)
        });
        prop::option::of(rows)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
        #[test]
        fn the_gate_refuses_exactly_what_is_out_of_range(
            duration in prop_oneof![6 => 0.01..0.12f64, 1 => Just(-1.0), 1 => Just(0.0), 1 => Just(0.001), 1 => Just(2e6), 1 => Just(f64::NAN)],
            (terrain, terrain_ok) in terrain(),
            push in push(),
            payload in prop::option::of(prop_oneof![3 => 0.1..1000.0f64, 1 => -1.0..1200.0f64, 1 => Just(0.0)]),
            friction in prop::option::of(prop_oneof![3 => 0.05..5.0f64, 1 => -1.0..6.0f64]),
            cmd in command(),
            omega1 in prop::option::of(prop_oneof![4 => 5.0..60.0f64, 1 => -1.0..400.0f64, 1 => Just(0.0), 1 => Just(1e6)]),
        ) {
            let mut spec = RunSpec::for_gait(Gait::Trot, duration);
            spec.terrain = terrain;
            spec.push = push.map(|p| p.0);
            spec.payload = payload;
            spec.friction = friction;
            spec.cmd_timeline = cmd.as_ref().map(|c| c.0.clone());
            spec.omega1 = omega1;
            let push_ok = push.is_none_or(|p| p.1 && (duration / p.0.period_s).floor() <= 100_000.0);
            let mut bad: Vec<&str> = Vec::new();
            if !(duration > 0.0 && duration <= 1e6 && duration >= DT) { bad.push("duration"); }
            if !terrain_ok { bad.push("terrain"); }
            if !push_ok { bad.push("push"); }
            if payload.is_some_and(|kg| !(kg > 0.0 && kg <= 1000.0)) { bad.push("payload"); }
            if friction.is_some_and(|mu| !(mu > 0.0 && mu <= 5.0)) { bad.push("friction"); }
            if cmd.as_ref().is_some_and(|c| !c.1) { bad.push("cmd_timeline"); }
            // The trot's locked rhythm is ω₁ (the design keeps Ω = ω₁): at most 2π/(10·DT).
            if omega1.is_some_and(|w| !(w > 0.0 && w <= std::f64::consts::TAU / (10.0 * DT))) { bad.push("omega1"); }
            let result = std::panic::catch_unwind(|| quadcpg::plan::prepare(&spec));
            let result = result.map_err(|_| TestCaseError::fail(format!("prepare panicked on {spec:?}")))?;
            match result {
                Err(Error::Field { field, msg }) => prop_assert!(bad.contains(&field.as_str()), "refused {field} ({msg}) though only {bad:?} are out of range: {spec:?}"),
                Err(e) => prop_assert!(false, "refused without naming a field: {e}: {spec:?}"),
                Ok(p) => {
                    prop_assert!(bad.is_empty(), "accepted with {bad:?} out of range: {spec:?}");
                    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| p.simulate(&mut (), &std::sync::atomic::AtomicBool::new(false))));
                    match run {
                        Err(_) => prop_assert!(false, "the run panicked: {spec:?}"),
                        Ok(Ok(_)) | Ok(Err(Error::Physics { .. })) => {}
                        Ok(Err(e)) => prop_assert!(false, "the run failed: {e}: {spec:?}"),
                    }
                }
            }
        }
    }
}
