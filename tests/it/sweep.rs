//! `sweep` and `tune`: the ω₁ grid, monotone parts, trot speed rising with ω₁, `tune` hitting a
//! requested speed, parallel = sequential bit for bit, interruption, and bad input through the
//! real binary (exit 2, one line).

use quadcpg::experiment::sweep::{self, monotone_runs, to_csv, SweepSpec};
use quadcpg::experiment::trial::run_trial;
use quadcpg::experiment::tune::{tune, TuneSpec};
use quadcpg::spec::Grid;
use quadcpg::{prepare, RunSpec};
use std::process::{Command, Output};
use std::sync::atomic::AtomicBool;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadcpg"))
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("quadcpg-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn grid_is_inclusive_of_stop_within_tolerance() {
    let grid = |text: &str| text.parse::<Grid>().and_then(|g| g.points(100));
    let g = grid("0.1:0.3:0.1").unwrap();
    assert_eq!(g.len(), 3, "{g:?}");
    assert_eq!(g[2], 0.3);
    let g = grid("1:2:0.3").unwrap();
    // START + i·STEP, not an accumulated sum.
    assert_eq!(g, (0..4).map(|i| 1.0 + i as f64 * 0.3).collect::<Vec<_>>());
    assert_eq!(grid("5:5:1").unwrap(), vec![5.0]);
    for (bad, needle) in [
        ("3:2:1", "STOP"),
        ("1:2:0", "STEP"),
        ("1:2:-1", "STEP"),
        ("nan:2:1", "START"),
        ("1:inf:1", "STOP"),
        ("1:2", "START:STOP:STEP"),
        ("a:2:1", "START"),
        ("1:1000:1", "100 points"),
    ] {
        let e = grid(bad).unwrap_err();
        assert_eq!(e.exit_code(), 2, "{bad}: {e}");
        assert!(e.to_string().contains(needle), "{bad}: {e}");
    }
}

#[test]
fn monotone_runs_break_at_unsteady_points_and_drops() {
    let pts = [(1.0, Some(0.1)), (2.0, Some(0.2)), (3.0, None), (4.0, Some(0.3)), (5.0, Some(0.5)), (6.0, Some(0.7)), (7.0, Some(0.6))];
    let runs = monotone_runs(&pts);
    assert_eq!(runs.len(), 2, "{runs:?}");
    assert_eq!((runs[0].first, runs[0].last), (0, 1));
    assert_eq!((runs[1].first, runs[1].last), (3, 5));
    assert_eq!(runs[1].omega1, [4.0, 6.0]);
    assert_eq!(runs[1].speed_mps, [0.3, 0.7]);
    assert_eq!(sweep::longest_run(&runs), Some(runs[1]));
    assert!(monotone_runs(&[(1.0, Some(1.0)), (2.0, Some(0.5))]).is_empty());
}

/// The claim of docs/gaits.md: on the built-in model the trot speeds up steadily with ω₁ over 15–27 rad/s
/// (measured with 20 s trials); checked here on a coarse grid inside it with shorter trials.
#[test]
fn trot_speed_rises_monotonically_with_omega1() {
    let mut spec = SweepSpec::new("trot", "16:26:2".parse().unwrap(), 12.0).unwrap();
    spec.jobs = Some(2);
    let report = sweep::sweep(&spec, &AtomicBool::new(false), &()).unwrap();
    assert_eq!(report.rows.len(), 6);
    assert!(!report.interrupted);
    let speeds: Vec<f64> = report.rows.iter().map(|r| r.good_speed().unwrap_or_else(|| panic!("not steady: {r:?}"))).collect();
    for w in speeds.windows(2) {
        assert!(w[1] > w[0], "not rising: {speeds:?}");
    }
    assert!(speeds[0] > 0.6 && speeds[5] > 1.3, "{speeds:?}");
    let (_, run) = &sweep::monotone_ranges(&report.rows)[0];
    assert_eq!(run.map(|m| (m.first, m.last)), Some((0, 5)));
}

/// The trot is steady over its ω₁ range with its speed rising monotonically from
/// 0.3 m/s or less to 2 m/s and more (the leg mapping follows ω₁: long, slow steps at the low
/// end, longer and better damped ones at the top); every trial passes the gait verdict.
#[test]
fn trot_is_steady_from_a_slow_to_a_fast_trot() {
    let mut spec = SweepSpec::new("trot", "9:33:3".parse().unwrap(), 20.0).unwrap();
    spec.jobs = Some(2);
    let report = sweep::sweep(&spec, &AtomicBool::new(false), &()).unwrap();
    let speeds: Vec<f64> = report.rows.iter().map(|r| r.good_speed().unwrap_or_else(|| panic!("not steady: {r:?}"))).collect();
    assert!(report.rows.iter().all(|r| r.gait_ok), "{:?}", report.rows);
    for w in speeds.windows(2) {
        assert!(w[1] > w[0], "not rising: {speeds:?}");
    }
    assert!(speeds[0] <= 0.3 && speeds[speeds.len() - 1] >= 2.0, "{speeds:?}");
}

/// The trot's leg mapping as a function of ω₁: each anchor exactly at its ω₁, the plateau
/// between equal anchors exact (the preset at the default ω₁ is bit for bit the trot preset),
/// linear in between, held beyond the ends.
#[test]
fn the_trots_speed_anchors_interpolate_linearly_and_exactly_at_anchors() {
    let anchors = quadcpg::Gait::Trot.speed_anchors();
    let s = quadcpg::control::schedule::PresetSchedule::new(anchors.clone()).unwrap();
    for (w, p) in &anchors {
        assert_eq!(s.at(*w), *p);
    }
    assert_eq!(s.at(std::f64::consts::TAU * 2.5), quadcpg::Gait::Trot.preset());
    assert_eq!(s.at(1.0), anchors[0].1);
    assert_eq!(s.at(100.0), anchors[anchors.len() - 1].1);
    let ((w0, p0), (w1, p1)) = (anchors[0], anchors[1]);
    let mid = s.at(0.5 * (w0 + w1));
    assert!((mid.duty_factor - 0.5 * (p0.duty_factor + p1.duty_factor)).abs() < 1e-12);
    assert!((mid.kp - 0.5 * (p0.kp + p1.kp)).abs() < 1e-9);
    assert!(quadcpg::Gait::Walk.speed_anchors().is_empty());
}

#[test]
fn tune_reaches_a_requested_trot_speed_within_10_percent() {
    let mut args = TuneSpec::new(quadcpg::Gait::Trot, 1.1, 12.0);
    args.points = 9;
    let r = tune(&args, &AtomicBool::new(false), &()).unwrap();
    assert!(r.relative_error.abs() < 0.10, "{r:?}");
    assert!((r.achieved_speed_mps - 1.1).abs() / 1.1 < 0.10);
    assert!(r.omega1 > r.monotone_omega1[0] && r.omega1 < r.monotone_omega1[1], "{r:?}");
    assert!(r.reachable_speed_mps[0] < 1.1 && 1.1 < r.reachable_speed_mps[1]);
    assert!(r.evaluations >= args.points + 1);
    // The JSON contract.
    let v = serde_json::to_value(&r).unwrap();
    for k in ["omega1", "achieved_speed_mps", "relative_error", "reachable_speed_mps", "evaluations"] {
        assert!(v.get(k).is_some(), "{k} missing");
    }
}

#[test]
fn tune_out_of_reach_is_a_one_line_input_error_with_the_range() {
    let out = bin().args(["tune", "--gait", "trot", "--speed", "9", "--duration", "4", "--points", "5"]).output().unwrap();
    let err = one_line_exit_2(&out, "tune --speed 9");
    assert!(err.contains("out of reach") && err.contains("m/s") && err.contains("--omega1-range"), "{err}");
}

/// Rows of a 2-job sweep equal, bit for bit, those of one-job sweep and of a plain loop.
#[test]
fn parallel_and_sequential_sweeps_are_bitwise_identical() {
    let mut args = SweepSpec::new("trot,walk", "10:16:2".parse().unwrap(), 3.0).unwrap();
    let stop = AtomicBool::new(false);
    args.jobs = Some(2);
    let par = sweep::sweep(&args, &stop, &()).unwrap();
    args.jobs = Some(1);
    let one = sweep::sweep(&args, &stop, &()).unwrap();
    let mut seq = Vec::new();
    for gait in ["trot", "walk"] {
        let p = prepare(&RunSpec::for_gait(gait.parse().unwrap(), 3.0)).unwrap();
        for w in [10.0, 12.0, 14.0, 16.0] {
            seq.push(run_trial(&p, w, &stop).unwrap());
        }
    }
    assert_eq!(par.rows.len(), 8);
    assert_eq!(to_csv(&par.rows).lines().next(), Some(sweep::CSV_HEADER));
    assert_eq!(to_csv(&par.rows), to_csv(&one.rows));
    assert_eq!(to_csv(&par.rows), to_csv(&seq));
    assert_eq!(par.rows, seq);
}

#[test]
fn sweep_binary_prints_a_table_and_writes_csv_and_plot() {
    let dir = scratch("files");
    let (csv, svg) = (dir.join("s.csv"), dir.join("s.svg"));
    let out = bin()
        .args(["sweep", "--gait", "trot", "--omega1", "15:17:1", "--duration", "2", "--jobs", "2", "--csv"])
        .arg(&csv)
        .arg("--plot")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("trot") && stdout.contains("3 of 3 trials"), "{stdout}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    for col in ["gait", "omega1", "mean_forward_speed_mps", "cost_of_transport", "fell", "stride_frequency_hz", "duty_factor_mean", "froude"] {
        assert!(header.split(',').any(|c| c == col), "{col} not in {header}");
    }
    let omegas: Vec<&str> = lines.map(|l| l.split(',').nth(1).unwrap()).collect();
    assert_eq!(omegas, ["15", "16", "17"]);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    // An existing output is refused before any trial (exit 2).
    let again = bin().args(["sweep", "--omega1", "15:17:1", "--csv"]).arg(&csv).output().unwrap();
    one_line_exit_2(&again, "existing --csv");
}

/// A trial whose physics diverges is a row (diverged, error), not a crash.
#[test]
fn a_diverging_trial_is_a_row() {
    let dir = scratch("diverge");
    let cfg = dir.join("stiff.toml");
    std::fs::write(&cfg, "[sim]\ntimestep = 0.03\n[gait]\nkp = 20000.0\nkd = 500.0\n").unwrap();
    let mut args = SweepSpec::new("trot", "15:16:1".parse().unwrap(), 2.0).unwrap();
    args.run.config = Some(cfg);
    let report = sweep::sweep(&args, &AtomicBool::new(false), &()).unwrap();
    assert_eq!(report.rows.len(), 2);
    for r in &report.rows {
        assert!(r.diverged && r.error.as_deref().unwrap_or("").contains("diverged"), "{r:?}");
        assert!(r.mean_forward_speed_mps.is_none() && !r.steady());
    }
    let text = to_csv(&report.rows);
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let header = rd.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let row = rd.records().next().unwrap().unwrap();
    assert_eq!((&row[col("diverged")], &row[col("steady")]), ("true", "false"));
    assert!(row[col("error")].starts_with("physics diverged"), "{:?}", &row[col("error")]);
    assert_eq!(&row[col("mean_forward_speed_mps")], "");
}

/// SIGINT stops a sweep: the rows finished so far are written, the exit code is 1.
#[test]
fn interrupted_sweep_writes_partial_rows_and_fails() {
    let dir = scratch("interrupt");
    let csv = dir.join("partial.csv");
    let child = bin()
        .args(["sweep", "--gait", "trot", "--omega1", "10:40:0.5", "--duration", "10", "--jobs", "1", "--csv"])
        .arg(&csv)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted") && !stderr.contains("panicked"), "{stderr}");
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert!(rows >= 1 && rows < 61, "{rows} rows");
}

fn one_line_exit_2(out: &Output, case: &str) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{case}: {stderr}");
    assert!(!stderr.contains("panicked"), "{case}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{case}: {stderr}");
    stderr
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let dir = scratch("bad");
    let missing = dir.join("no/such/folder/out.csv");
    let missing = missing.to_str().unwrap();
    let txt = dir.join("plot.txt");
    let txt = txt.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["sweep", "--omega1", "20:10:1"], "STOP"),
        (vec!["sweep", "--omega1", "10:20:0"], "STEP"),
        (vec!["sweep", "--omega1", "10:20:-1"], "STEP"),
        (vec!["sweep", "--omega1", "nan:20:1"], "START"),
        (vec!["sweep", "--omega1", "10:inf:1"], "STOP"),
        (vec!["sweep", "--omega1", "10:20"], "--omega1"),
        (vec!["sweep", "--omega1", "-5:20:1"], "START"),
        (vec!["sweep", "--gait", "trot,nosuch", "--omega1", "10:20:1"], "--gait"),
        (vec!["sweep", "--omega1", "1:10001:1"], "--yes"),
        (vec!["sweep", "--gait", "trot,walk", "--omega1", "1:5001:1"], "--yes"),
        (vec!["sweep", "--omega1", "10:20:1", "--csv", missing], "--csv"),
        (vec!["sweep", "--omega1", "10:20:1", "--plot", txt], "--plot"),
        (vec!["sweep", "--omega1", "10:20:1", "--jobs", "0"], "--jobs"),
        (vec!["sweep", "--omega1", "10:20:1", "--duration", "-1"], "--duration"),
        (vec!["sweep", "--omega1", "10:20:1", "--duration", "nan"], "--duration"),
        (vec!["tune", "--speed", "-1"], "--speed"),
        (vec!["tune", "--speed", "nan"], "--speed"),
        (vec!["tune", "--speed", "1", "--omega1-range", "20:10"], "--omega1-range"),
        (vec!["tune", "--speed", "1", "--omega1-range", "0:10"], "--omega1-range"),
        (vec!["tune", "--speed", "1", "--gait", "nosuch"], "--gait"),
        (vec!["tune", "--speed", "1", "--gait", "trot,walk"], "--gait"),
        (vec!["tune"], "--speed"),
        (vec!["sweep"], "--omega1"),
    ];
    for (args, needle) in cases {
        let out = bin().args(&args).output().unwrap();
        let err = one_line_exit_2(&out, &args.join(" "));
        assert!(err.contains(needle), "{}: {err}", args.join(" "));
        assert!(out.stdout.is_empty(), "{}: printed {}", args.join(" "), String::from_utf8_lossy(&out.stdout));
    }
    assert!(!std::path::Path::new(txt).exists());
}

/// The sweep plot: a missing cost of transport (no forward progress) is not drawn (no point at
/// the axis cap), a value above the capped axis is a labelled marker on the top edge instead of
/// a point, and a fall without a cost is not drawn at cost 0.
#[test]
fn sweep_plot_leaves_out_missing_values_and_marks_clipped_ones() {
    let row = |w: f64, v: f64, cot: Option<f64>, fell: bool| quadcpg::experiment::SweepRow {
        gait: quadcpg::Gait::Trot,
        omega1: w,
        locked_frequency_hz: 2.5,
        mean_forward_speed_mps: Some(v),
        cost_of_transport: cot,
        fell,
        fell_at_s: fell.then_some(3.0),
        stride_frequency_hz: Some(2.5),
        duty_factor_mean: Some(0.5),
        froude: Some(0.1),
        distance_m: Some(10.0),
        lateral_drift_m: Some(0.0),
        yaw_change_deg: Some(0.0),
        strides: Some(40),
        duration_s: 20.0,
        diverged: false,
        error: None,
        gait_ok: !fell,
        footfall_error_max_cycles: Some(0.01),
        touchdowns_per_cycle_min: Some(1.0),
        touchdowns_per_cycle_max: Some(1.0),
        gait_warnings: String::new(),
        cost_of_transport_positive: None,
        mean_hip_height_m: None,
    };
    let rows = vec![
        row(10.0, 0.5, Some(1.0), false),
        row(11.0, 0.6, Some(1.1), false),
        row(12.0, 0.0, None, false),
        row(13.0, 0.7, Some(99.0), false),
        row(14.0, 0.3, None, true),
        row(15.0, 0.8, Some(1.2), false),
    ];
    let dir = scratch("plot");
    let svg = dir.join("p.svg");
    quadcpg::experiment::plot::sweep_plot(&svg, &rows).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    // Speed panel: every trial but the fall is a dot (5); cost panel: only the three on-scale
    // values (not the missing one, not the clipped one, not the fall).
    assert_eq!(text.matches("<circle").count(), 8, "{text}");
    assert!(text.split("<text").skip(1).any(|t| t.contains("99.0")), "the clipped value is not labelled");
}
