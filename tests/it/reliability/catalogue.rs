//! The catalogue of bad inputs: every case calls the real binary in its own folder and checks the
//! exit code (2 for bad input, 1 for a failure while working), exactly one stderr line that names
//! what is wrong, no panic text, nothing on stdout, and that the folder holds exactly the files
//! the case put there (no output under its final name, no `.partial`, no `MUJOCO_LOG.TXT`, no
//! `runs/`), with pre-existing files untouched.

use super::{assert_no_panic, quadcpg, scratch, tree};
use std::path::Path;

/// A minimal quadruped-free model that MuJoCo loads.
const BALL_XML: &str = r#"<mujoco><worldbody><body><freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#;
const UNCLOSED_XML: &str = "<mujoco><worldbody><body><geom type=\"sphere\" size=\"0.1\"/></body></worldbody>\n";
const EXISTING: &str = "an earlier result that must survive\n";

/// A robot mapping for the built-in model's names with `knee` and `foot` of two legs wrong.
fn robot_toml(lf_knee: &str, rh_foot: &str) -> String {
    let leg = |l: &str, knee: &str, foot: &str| format!("[{l}]\njoints = [\"{l}_abd\", \"{l}_hip\", \"{knee}\"]\nfoot = \"{foot}\"\n");
    format!(
        "base = \"trunk\"\nhome_key = \"home\"\n{}{}{}{}",
        leg("LF", lf_knee, "LF_foot"),
        leg("RF", "RF_knee", "RF_foot"),
        leg("LH", "LH_knee", "LH_foot"),
        leg("RH", "RH_knee", rh_foot)
    )
}

struct Case {
    args: Vec<String>,
    /// Files to create first: (relative path, content); a path ending in `/` is a folder.
    files: Vec<(String, String)>,
    code: i32,
    /// Every one of these must be in the stderr line.
    needles: Vec<String>,
}

fn case(args: &str, code: i32, needles: &[&str]) -> Case {
    Case {
        args: args.split_whitespace().map(String::from).collect(),
        files: Vec::new(),
        code,
        needles: needles.iter().map(|s| s.to_string()).collect(),
    }
}

impl Case {
    fn file(mut self, path: &str, content: &str) -> Self {
        self.files.push((path.into(), content.into()));
        self
    }
    fn folder(mut self, path: &str) -> Self {
        self.files.push((format!("{path}/"), String::new()));
        self
    }
    fn arg(mut self, a: &str) -> Self {
        self.args.push(a.into());
        self
    }
}

fn cases(dev_null: &str) -> Vec<Case> {
    let cfg = |text: &str| case("run --no-record --duration 1 --config c.toml", 2, &[]).file("c.toml", text);
    let mut v = vec![
        // --- The TOML config: syntax, unknown fields (line and column), types, values.
        Case { needles: vec!["c.toml:4:1:".into(), "step_lenght".into()], ..cfg("[sim]\ntimestep = 0.002\n[gait]\nstep_lenght = 0.1\n") },
        Case { needles: vec!["c.toml:1:".into(), "unknown field `simulation`".into()], ..cfg("[simulation]\nduration = 2\n") },
        Case { needles: vec!["c.toml:1:5:".into()], ..cfg("[sim\ntimestep = 0.002\n") },
        Case { needles: vec!["c.toml:2:".into()], ..cfg("[gait]\nkp = = 3\n") },
        Case { needles: vec!["c.toml:2:6:".into(), "gait.kp".into(), "invalid type".into()], ..cfg("[gait]\nkp = \"stiff\"\n") },
        Case { needles: vec!["c.toml:2:12:".into(), "sim.substeps".into(), "invalid type".into()], ..cfg("[sim]\nsubsteps = 1.5\n") },
        Case { needles: vec!["gait.footfall_gain".into()], ..cfg("[gait]\nfootfall_gain = 1.5\n") },
        Case { needles: vec!["c.toml:2:".into()], ..cfg("[sim]\nseed = -3\n") },
        Case { needles: vec!["gait.kp".into(), "NaN".into()], ..cfg("[gait]\nkp = nan\n") },
        Case { needles: vec!["gait.kd".into(), "inf".into()], ..cfg("[gait]\nkd = inf\n") },
        Case { needles: vec!["gait.duty_factor".into()], ..cfg("[gait]\nduty_factor = -0.5\n") },
        Case { needles: vec!["gait.step_height".into()], ..cfg("[gait]\nstep_height = -0.01\n") },
        Case { needles: vec!["gait.body_height".into()], ..cfg("[gait]\nbody_height = 0\n") },
        Case { needles: vec!["sim.timestep".into()], ..cfg("[sim]\ntimestep = -0.002\n") },
        Case { needles: vec!["record.rate_hz".into()], ..cfg("[record]\nrate_hz = -5\n") },
        Case { needles: vec!["cpg.initial_amplitude".into()], ..cfg("[cpg]\ninitial_amplitude = 2\n") },
        Case { needles: vec!["cpg.mu".into()], ..cfg("[cpg]\nmu = nan\n") },
        Case { needles: vec!["'magic'".into()], ..cfg("[cpg]\nmethod = \"magic\"\n") },
        case("run --no-record --duration 1 --config missing.toml", 2, &["cannot read config", "missing.toml"]),
        // --- Every numeric flag of `run`: NaN, infinities, negative values, wrong types.
        case("run --no-record --omega1 abc", 2, &["'--omega1 <W>'"]),
        case("run --no-record --substeps 1.5", 2, &["'--substeps <N>'"]),
        case("run --no-record --substeps -1", 2, &["'--substeps <N>'"]),
        case("run --no-record --substeps 0", 2, &["--substeps"]),
        case("run --no-record --seed -1", 2, &["'--seed <S>'"]),
        case("run --no-record --duration 0.0001", 2, &["--duration", "control period"]),
        case("run --no-record --duration 2e6", 2, &["--duration", "1e6"]),
        case("run --no-record --timestep 1e-9", 2, &["--timestep"]),
        case("run --no-record --timestep 0.1", 2, &["--timestep"]),
        case("run --no-record --timestep 0.02 --substeps 100", 2, &["--substeps", "control period"]),
        case("run --no-record --omega1-ramp 10", 2, &["--omega1-ramp", "A:B"]),
        case("run --no-record --omega1-ramp 10:-5", 2, &["--omega1-ramp"]),
        case("run --no-record --omega1-ramp 0:10", 2, &["--omega1-ramp"]),
        case("run --no-record --transition trot", 2, &["--transition", "GAIT@W"]),
        case("run --no-record --transition nosuch@12", 2, &["unknown gait 'nosuch'"]),
        // --- A gait change that can never fire: no ramp, or W outside the ramp.
        case("run --no-record --gait walk --transition trot@13.5", 2, &["--transition", "trot@13.5", "never fire", "`--omega1-ramp`"]),
        case("run --no-record --gait walk --omega1-ramp 11:13 --transition trot@13.5", 2, &["--transition", "never fire", "outside the ramp 11:13"]),
        case("run --no-record --gait walk --omega1-ramp 11:15 --transition trot@11", 2, &["--transition", "never fire"]),
        case("run --no-record --speed 0.5 --omega1-ramp 10:20", 2, &["--speed", "--omega1-ramp"]),
        // --- Gait names.
        case("run --no-record --gait gallop", 2, &["unknown gait 'gallop'"]),
        case("bench --gait hop --duration 1", 2, &["unknown gait 'hop'"]),
        case("design --gait canter", 2, &["unknown gait 'canter'"]),
        // --- Models and robot mappings.
        case("run --no-record --model q.xml --robot r.toml", 2, &["'nope_knee'", "'ghost'", "q.xml"])
            .file("q.xml", quadcpg::robot::model::BUILTIN_MODEL)
            .file("r.toml", &robot_toml("nope_knee", "ghost")),
        case("run --no-record --model q.xml --robot r.toml", 2, &["r.toml:1:1:", "unknown field `bse`"])
            .file("q.xml", quadcpg::robot::model::BUILTIN_MODEL)
            .file("r.toml", &robot_toml("LF_knee", "RH_foot").replacen("base", "bse", 1)),
        case("run --no-record --model q.xml --robot missing.toml", 2, &["cannot read robot mapping", "missing.toml"])
            .file("q.xml", quadcpg::robot::model::BUILTIN_MODEL),
        case("run --no-record --robot r.toml", 2, &["--robot needs `--model`"]).file("r.toml", &robot_toml("LF_knee", "RH_foot")),
        case("run --no-record --model broken.xml", 2, &["MJCF does not load", "broken.xml"]).file("broken.xml", UNCLOSED_XML),
        case("run --no-record --model junk.xml", 2, &["MJCF does not load", "junk.xml"]).file("junk.xml", "this is not XML {"),
        // Without --robot the parts are looked for in the kinematic tree; a ball has none of them.
        case("run --no-record --model ball.xml", 2, &["cannot find the robot's parts", "--robot", "ball.xml"]).file("ball.xml", BALL_XML),
        case("run --no-record --model nball.xml", 2, &["cannot find four legs", "below base 'ball'", "--robot", "nball.xml"])
            .file("nball.xml", &BALL_XML.replace("<body>", "<body name=\"ball\">")),
        case("run --no-record --model ball.xml --robot map.toml", 2, &["missing base body 'trunk'", "ball.xml"])
            .file("ball.xml", BALL_XML)
            .file("map.toml", &robot_toml("LF_knee", "RH_foot")),
        case("run --no-record --model missing.xml", 2, &["model file not found", "missing.xml"]),
        case("sweep --omega1 10:12:1 --model broken.xml", 2, &["MJCF does not load", "broken.xml"]).file("broken.xml", UNCLOSED_XML),
        // --- Output paths that cannot be written.
        case("run --duration 1 --no-record --summary-json nofolder/s.json", 2, &["--summary-json", "folder does not exist"]),
        case("run --duration 1 --rrd nofolder/x.rrd", 2, &["--rrd", "folder does not exist"]),
        case("run --duration 1 --mcap nofolder/x.mcap", 2, &["--mcap", "folder does not exist"]),
        case("run --duration 1 --mcap out", 2, &["--mcap", "is a directory"]).folder("out"),
        case("run --duration 1 --rrd plain.txt/x.rrd", 2, &["--rrd", "plain.txt"]).file("plain.txt", EXISTING),
        case("run --duration 1 --no-record --summary-json", 2, &["--summary-json", "not a regular file"]).arg(dev_null),
        case("run --duration 1 --mcap old.mcap", 2, &["--mcap", "file exists", "--force"]).file("old.mcap", EXISTING),
        case("run --duration 1 --rrd old.rrd", 2, &["--rrd", "file exists", "--force"]).file("old.rrd", EXISTING),
        case("run --duration 1 --mcap run.mcap", 2, &["--mcap", "unfinished recording", "recover"]).file(".run.mcap.partial", EXISTING),
        case("cpg --csv nofolder/x.csv", 2, &["--csv", "folder does not exist", "nofolder/x.csv"]),
        case("cpg --plot nofolder/x.png", 2, &["--plot", "folder does not exist", "nofolder/x.png"]),
        case("cpg --plot x.gif", 2, &["--plot", ".png or .svg"]),
        // --- One overwrite rule for every output flag: an existing file needs --force.
        case("run --no-record --duration 1 --summary-json old.json", 2, &["--summary-json", "file exists", "--force"]).file("old.json", EXISTING),
        case("cpg --gait trot --duration 1 --csv old.csv", 2, &["--csv", "file exists", "--force"]).file("old.csv", EXISTING),
        case("cpg --gait trot --duration 1 --plot old.png", 2, &["--plot", "file exists", "--force"]).file("old.png", EXISTING),
        case("sweep --omega1 10:12:1 --csv nofolder/x.csv", 2, &["--csv", "folder does not exist"]),
        case("sweep --omega1 10:12:1 --plot out", 2, &["--plot"]).folder("out"),
        case("sweep --omega1 10:12:1 --csv old.csv", 2, &["--csv", "--force"]).file("old.csv", EXISTING),
        // --- Sweep ranges.
        case("sweep --omega1 20:10:1", 2, &["--omega1", "STOP"]),
        case("sweep --omega1 10:20:0", 2, &["--omega1", "STEP"]),
        case("sweep --omega1 10:20:-1", 2, &["--omega1", "STEP"]),
        case("sweep --omega1 10:nan:1", 2, &["--omega1", "STOP"]),
        case("sweep --omega1 10:20", 2, &["--omega1", "START:STOP:STEP"]),
        case("sweep --omega1 10:12:1 --jobs 0", 2, &["--jobs"]),
        // --- A speed out of reach, a target that cannot be stabilized, other commands' numbers.
        case("tune --speed 50 --duration 2 --points 5", 2, &["--speed", "out of reach"]),
        case("tune --speed 1 --tolerance 0", 2, &["--tolerance"]),
        case("tune --speed 1 --points 2", 2, &["--points"]),
        case("design --gait walk --method paper", 2, &["d23*", "--method exact"]),
        case("design --method magic", 2, &["'magic'"]),
        case("design --target 1,2", 2, &["--target"]),
        case("design --target nan,0,1", 2, &["--target"]),
        case("design --k inf,1,1", 2, &["--k"]),
        case("design --omega1 5 --frequency 6", 2, &["--frequency", "--omega1"]),
        case("cpg --every 0", 2, &["--every"]),
        case("cpg --dt 1e-12", 2, &["--dt"]),
        case("bench --repeat 0", 2, &["--repeat"]),
        case("replay x.mcap --rrd r.rrd --speed -2", 2, &["--speed"]).file("x.mcap", EXISTING),
        // --- MCAP tools on files that are not MCAP.
        case("inspect missing.mcap", 2, &["missing.mcap"]),
        case("inspect junk.mcap", 2, &["not an MCAP file", "junk.mcap"]).file("junk.mcap", EXISTING),
        case("recover junk.mcap -o fixed.mcap", 2, &["not an MCAP file", "junk.mcap"]).file("junk.mcap", EXISTING),
        // --- The auto gait needs one source of speed.
        case("run --no-record --auto-gait", 2, &["--speed-ramp", "--cmd"]),
        case("run --no-record --auto-gait --speed-ramp 0.2:0.5 --cmd 0.3", 2, &["not both"]),
        // --- Unknown flags and subcommands.
        case("run --no-record --stride 3", 2, &["'--stride'"]),
        case("walk", 2, &["'walk'"]),
    ];
    // NaN, inf and negative values for every numeric flag, per command.
    let numeric: [(&str, &str, &[&str]); 11] = [
        ("run --no-record --duration 1", "--omega1", &["nan", "inf", "-1"]),
        ("run --no-record", "--duration", &["nan", "inf", "-1", "0"]),
        ("run --no-record --duration 1", "--timestep", &["nan", "inf", "-0.002"]),
        ("run --no-record --duration 1", "--transition-tau", &["nan", "inf", "-1"]),
        ("run --no-record --duration 1", "--speed", &["nan", "inf", "-1"]),
        ("run --no-record --duration 1", "--omega1-ramp", &["nan:10", "10:inf", "-1:10"]),
        ("design", "--omega1", &["nan", "inf"]),
        ("design", "--mu", &["nan", "inf", "-1"]),
        ("cpg", "--duration", &["nan", "inf", "-1"]),
        ("sweep --omega1 10:12:1", "--duration", &["nan", "inf", "-1"]),
        ("tune --speed 1", "--omega1-range", &["nan:10", "10:inf", "-1:10"]),
    ];
    for (base, flag, values) in numeric {
        for val in values {
            // `design` names the field (`omega1`, `mu`) that its library shares with the config.
            let needle = if base == "design" { flag.trim_start_matches('-') } else { flag };
            v.push(Case { needles: vec![needle.to_string()], ..case(base, 2, &[]).arg(flag).arg(val) });
        }
    }
    for (base, flag) in [
        ("design", "--kmax"),
        ("design", "--frequency"),
        ("design", "--b"),
        ("cpg", "--dt"),
        ("cpg", "--radius"),
        ("bench", "--duration"),
        ("tune", "--speed"),
        ("tune --speed 1", "--tolerance"),
    ] {
        v.push(Case { needles: vec![flag.trim_start_matches('-').to_string()], ..case(base, 2, &[]).arg(flag).arg("nan") });
    }
    v
}

fn check(c: &Case, n: usize) -> Result<(), String> {
    let dir = scratch(&format!("cat{n}"));
    for (p, content) in &c.files {
        let path = dir.join(p);
        if p.ends_with('/') {
            std::fs::create_dir_all(&path).unwrap();
        } else {
            std::fs::write(&path, content).unwrap();
        }
    }
    let before = tree(&dir);
    let args: Vec<&str> = c.args.iter().map(String::as_str).collect();
    let out = quadcpg(&dir, &args);
    let what = c.args.join(" ");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let res = (|| {
        assert_no_panic(&stderr, &what);
        if out.status.code() != Some(c.code) {
            return Err(format!("exit {:?}, want {}; stderr: {stderr}", out.status.code(), c.code));
        }
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        if lines.len() != 1 || !lines[0].starts_with("quadcpg: ") {
            return Err(format!("want one line `quadcpg: …` on stderr, got:\n{stderr}"));
        }
        for needle in &c.needles {
            if !lines[0].contains(needle.as_str()) {
                return Err(format!("stderr does not name {needle:?}: {}", lines[0]));
            }
        }
        if !stdout.trim().is_empty() {
            return Err(format!("printed on stdout: {stdout}"));
        }
        let after = tree(&dir);
        if after != before {
            return Err(format!("the folder changed: before {before:?}, after {after:?}"));
        }
        for (p, content) in &c.files {
            if !p.ends_with('/') && std::fs::read_to_string(dir.join(p)).ok().as_deref() != Some(content.as_str()) {
                return Err(format!("{p} was changed"));
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&dir);
    res.map_err(|e| format!("`quadcpg {what}`: {e}"))
}

/// At least 25 (in fact over a hundred) bad inputs, each one line, exit 2, nothing written.
#[test]
fn bad_inputs_are_one_line_errors_that_leave_nothing_behind() {
    assert!(Path::new("/dev/null").exists());
    let all = cases("/dev/null");
    assert!(all.len() >= 25);
    let failures: Vec<String> = all.iter().enumerate().filter_map(|(i, c)| check(c, i).err()).collect();
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), all.len(), failures.join("\n"));
    // /dev/null is still the device (a rename onto it would have replaced it with a file).
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
}
