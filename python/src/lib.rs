//! The Python package's core (`quadcpg._core`): the library's runs, sweeps, tunes and designs.
//! Keyword arguments fill the library's specifications directly (`RunSpec`, `SweepSpec`,
//! `TuneSpec`, `DesignRequest`), named as the specification's fields and the command line's
//! flags (`omega1=18`, `no_floor=True`, `terrain="slope:10"`, `cmd=(0.5, 0, 0.2)`); values given as
//! text are parsed as the flags are. `config={…}` gives config-file fields in place (a path
//! names a TOML file). Results come back as the JSON the CLI writes (`--summary-json`, `--json`),
//! as Python objects. An unknown keyword is a `TypeError` naming it; bad input is a `ValueError`
//! with the library's one-line message (the CLI's exit code 2), a failed run a `RuntimeError`.
//! The simulation releases the GIL.

use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use numpy::PyArrayMethods;
use pyo3::types::{PyBool, PyDict, PyList, PyString, PyTuple};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::AtomicBool;

use quadcpg::cpg::request::parse_triple;
use quadcpg::cpg::{DesignRequest, Method};
use quadcpg::sim::env::{EnvConfig, ACTION_DIM, OBS_DIM, OBS_NAMES};
use quadcpg::experiment::{SweepSpec, TuneSpec};
use quadcpg::spec::{Grid, OmegaPair, RunSpec, TransitionAt};
use quadcpg::Gait;

fn err(e: quadcpg::Error) -> PyErr {
    if e.exit_code() == 2 {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// A report (its JSON value: non-finite numbers are `None`, as in the CLI's JSON) as Python
/// objects: dicts, lists, floats, ints, strings, bools and `None`, built directly.
fn to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<PyObject> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any().unbind(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any().unbind(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any().unbind(),
        },
        Value::String(t) => t.into_pyobject(py)?.into_any().unbind(),
        Value::Array(a) => PyList::new(py, a.iter().map(|x| to_py(py, x)).collect::<PyResult<Vec<_>>>()?)?.into_any().unbind(),
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// One keyword argument's value.
struct Kw<'a, 'py> {
    key: &'a str,
    v: &'a Bound<'py, PyAny>,
}

impl Kw<'_, '_> {
    fn bad(&self, what: &str) -> PyErr {
        PyValueError::new_err(format!("{}: expected {what}, got {}", self.key, self.v.repr().map_or_else(|_| "?".into(), |r| r.to_string())))
    }

    /// A number (a bool is not one).
    fn f64(&self) -> PyResult<f64> {
        if self.v.is_instance_of::<PyBool>() {
            return Err(self.bad("a number"));
        }
        self.v.extract::<f64>().map_err(|_| self.bad("a number"))
    }

    fn int<T: for<'a> FromPyObject<'a>>(&self) -> PyResult<T> {
        if self.v.is_instance_of::<PyBool>() {
            return Err(self.bad("an integer"));
        }
        self.v.extract::<T>().map_err(|_| self.bad("a non-negative integer"))
    }

    fn bool(&self) -> PyResult<bool> {
        self.v.downcast::<PyBool>().map(|b| b.is_true()).map_err(|_| self.bad("True or False"))
    }

    /// Text as the command line takes it: a string as it is, a list or tuple joined by commas.
    fn text(&self) -> PyResult<String> {
        if let Ok(s) = self.v.downcast::<PyString>() {
            return Ok(s.to_string());
        }
        let items: Option<Vec<Bound<'_, PyAny>>> = if let Ok(l) = self.v.downcast::<PyList>() {
            Some(l.iter().collect())
        } else if let Ok(t) = self.v.downcast::<PyTuple>() {
            Some(t.iter().collect())
        } else {
            None
        };
        match items {
            Some(items) => Ok(items.iter().map(|x| x.str().map(|s| s.to_string())).collect::<PyResult<Vec<_>>>()?.join(",")),
            None => Ok(self.v.str()?.to_string()),
        }
    }

    /// A value parsed from its text as the flag's parser does; errors name the keyword.
    fn parse<T: FromStr<Err = quadcpg::Error>>(&self) -> PyResult<T> {
        let t = self.text()?;
        t.parse::<T>().map_err(|e| PyValueError::new_err(format!("{}: {e}", self.key)))
    }

    /// A path: a string or an `os.PathLike`.
    fn path(&self) -> PyResult<PathBuf> {
        let p = self.v.py().import("os")?.call_method1("fspath", (self.v,)).map_err(|_| self.bad("a path"))?;
        Ok(PathBuf::from(p.extract::<String>()?))
    }

    /// Three numbers: a sequence, or text with multiples of π (`"pi,pi/2,pi"`).
    fn triple(&self, unit: &str) -> PyResult<[f64; 3]> {
        parse_triple(self.key, &self.text()?, unit).map_err(err)
    }
}

/// Where a keyword's documentation comes from: the CLI flag of the same name (`omega1_ramp` is
/// `--omega1-ramp`, its help text read from the CLI's own clap definitions, so the two cannot
/// drift), or a text of its own where the keyword means something Python-specific.
#[derive(Clone, Copy)]
enum Doc {
    Cli,
    Own(&'static str),
}

/// One keyword argument of a function: its name, its type and default as the stubs write them
/// (`python/quadcpg/_core.pyi`; a test compares the two; an empty default: required), and its
/// documentation.
#[derive(Clone, Copy)]
struct Keyword {
    name: &'static str,
    ty: &'static str,
    default: &'static str,
    doc: Doc,
}

const fn cli(name: &'static str, ty: &'static str, default: &'static str) -> Keyword {
    Keyword { name, ty, default, doc: Doc::Cli }
}

const fn own(name: &'static str, ty: &'static str, default: &'static str, doc: &'static str) -> Keyword {
    Keyword { name, ty, default, doc: Doc::Own(doc) }
}

const CONFIG_DOC: &str = "Config-file fields as a dict (`{\"gait\": {\"kp\": 150}}`), or the path of a TOML file (docs/cli.md lists the fields).";

/// The model's keywords, as every function that runs takes them.
const MODEL_KW: [Keyword; 4] = [
    cli("model", "_Path | None", "None"),
    cli("robot", "_Path | None", "None"),
    cli("no_floor", "bool", "False"),
    own("config", "dict[str, Any] | _Path | None", "None", CONFIG_DOC),
];

/// The world's keywords (`run`, `sweep`, the environments).
const WORLD_KW: [Keyword; 7] = [
    own("cmd", "_Text3 | None", "None", "A constant body-velocity command VX,VY,YAW_RATE (m/s, m/s, rad/s): three numbers, or their text `\"0.5,0,0.2\"`."),
    cli("cmd_schedule", "_Path | None", "None"),
    cli("cmd_ramp", "bool", "False"),
    cli("terrain", "str | None", "None"),
    cli("push", "str | None", "None"),
    cli("payload", "_Num | None", "None"),
    cli("friction", "_Num | None", "None"),
];

/// The run's own keywords (`run` and the environments).
const RUN_OWN_KW: [Keyword; 14] = [
    cli("gait", "str", "'trot'"),
    cli("omega1", "_Num | None", "None"),
    cli("duration", "_Num | None", "None"),
    cli("seed", "int | None", "None"),
    cli("timestep", "_Num | None", "None"),
    cli("substeps", "int | None", "None"),
    own("omega1_ramp", "_Pair | None", "None", "Ramp ω₁ linearly from A to B rad/s over the run: `\"A:B\"` or a pair of numbers (A, B)."),
    own("transition", "str | Sequence[str] | None", "None", "Gait change(s) during an ω₁ ramp: `\"GAIT@W\"` (when ω₁ passes W rad/s) or a list of them."),
    cli("transition_tau", "_Num | None", "None"),
    cli("speed", "_Num | None", "None"),
    own("speed_ramp", "_Pair | None", "None", "Ramp the speed target from A to B m/s over the run: `\"A:B\"` or a pair of numbers (A, B)."),
    cli("auto_gait", "bool", "False"),
    cli("map", "_Path | None", "None"),
    cli("gait_hysteresis", "_Num | None", "None"),
];

/// The outputs of `run`.
const RUN_OUT_KW: [Keyword; 3] = [
    own("summary_json", "_Path | None", "None", "Also write the summary (the returned dict) as JSON to this file."),
    own("mcap", "_Path | None", "None", "Record the run as MCAP (Foxglove schemas; open it in Foxglove, or `quadcpg replay FILE --rrd OUT.rrd` for Rerun). The recording is finished even when the run is interrupted (KeyboardInterrupt)."),
    own("force", "bool", "False", "Overwrite existing output files."),
];

/// The environments' own keywords.
const ENV_OWN_KW: [Keyword; 7] = [
    own("control_dt", "_Num", "0.02", "How long an action holds, s (rounded to whole control ticks of the run, 2 ms by default)."),
    own("target_speed", "_Num", "0.5", "The reward's wanted forward speed, m/s."),
    own("speed_tolerance", "_Num", "0.25", "The reward's speed scale, m/s: exp(-((v - target_speed) / speed_tolerance)**2)."),
    own("energy_weight", "_Num", "0.1", "The weight of the step's cost of transport subtracted from the reward."),
    own("amplitude_range", "_Num", "0.5", "The action's reach on each oscillator's amplitude: 1 + amplitude_range * a times the designed value."),
    own("frequency_range", "_Num", "0.3", "The action's reach on each oscillator's natural frequency, times the gait's locked rhythm."),
    own("record_dir", "_Path | None", "None", "Record every episode as an MCAP file in this folder (`episode-NNNNN-seed-S.mcap`, 50 Hz); a vector env gives copy i the folder `copy-II`."),
];

/// Keywords of the CLI's Rerun sink, which this package is built without: their `TypeError`
/// says what to use instead.
const RERUN_ONLY: [&str; 4] = ["rrd", "spawn", "connect", "recording_id"];

/// Every keyword `func` takes, in the order of its signature.
fn keywords(func: &str) -> Option<Vec<Keyword>> {
    let mut v = Vec::new();
    match func {
        "run" => {
            v.extend(RUN_OWN_KW);
            v.extend(MODEL_KW);
            v.extend(WORLD_KW);
            v.extend(RUN_OUT_KW);
        }
        "CpgEnv" => {
            v.extend(RUN_OWN_KW);
            v.extend(MODEL_KW);
            v.extend(WORLD_KW);
            v.extend(ENV_OWN_KW);
        }
        "sweep" => {
            v.push(own("omega1", "str | tuple[float, float, float]", "", "The grid of ω₁ (rad/s): `\"START:STOP:STEP\"` (STOP included) or three numbers; required."));
            v.push(own("gait", "str | Sequence[str]", "'trot'", "Gait preset(s): one name, several comma-separated, or a list."));
            v.push(cli("duration", "_Num | None", "None"));
            v.push(cli("jobs", "int | None", "None"));
            v.push(cli("yes", "bool", "False"));
            v.extend(MODEL_KW);
            v.extend(WORLD_KW);
            v.push(own("csv", "_Path | None", "None", "Also write the rows as CSV (the columns of `quadcpg sweep --csv`, docs/cli.md). Written with the rows finished so far when the sweep is interrupted."));
            v.push(cli("plot", "_Path | None", "None"));
            v.push(own("force", "bool", "False", "Overwrite existing output files."));
        }
        "tune" => {
            v.push(own("speed", "_Num", "", "The wanted forward speed V, m/s; required."));
            v.push(cli("gait", "str", "'trot'"));
            v.push(cli("duration", "_Num | None", "None"));
            v.push(own("omega1_range", "_Pair | None", "None", "The ω₁ interval to search, rad/s: `\"A:B\"` or a pair of numbers [default: the gait's band]."));
            v.push(cli("points", "int | None", "None"));
            v.push(cli("tolerance", "_Num | None", "None"));
            v.push(cli("jobs", "int | None", "None"));
            v.extend(MODEL_KW);
        }
        "design" => {
            v.push(cli("gait", "str | None", "None"));
            v.push(own("target", "_Text3 | None", "None", "Target phase differences (ψ₂, ψ₃, ψ₄), rad: three numbers or text with multiples of π (`\"pi,pi/2,pi\"`)."));
            v.push(own("k", "_Text3 | None", "None", "Coupling gains (k₂, k₃, k₄), 1/s: three numbers or their text."));
            for n in ["omega1", "frequency", "kmax", "mu", "b"] {
                v.push(cli(n, "_Num | None", "None"));
            }
            v.push(cli("method", "str", "'exact'"));
            v.push(cli("starts", "int | None", "None"));
        }
        _ => return None,
    }
    Some(v)
}

/// The clap definition of the CLI command whose flags document `func`'s keywords.
fn cli_command(func: &str) -> clap::Command {
    use clap::Args;
    use quadcpg_cli::commands;
    let c = clap::Command::new("quadcpg");
    match func {
        "sweep" => commands::sweep::SweepArgs::augment_args(c),
        "tune" => commands::tune::TuneArgs::augment_args(c),
        "design" => commands::design::DesignArgs::augment_args(c),
        _ => commands::run::RunArgs::augment_args(c),
    }
}

/// `keywords(func) -> list[(name, type, default, doc)]`: the keyword arguments of `run`, `sweep`,
/// `tune`, `design` or `CpgEnv`, with the types and defaults of the stubs and the documentation
/// (the CLI flag's help text where the keyword is a flag). `quadcpg` builds each function's
/// signature and docstring from it.
#[pyfunction]
#[pyo3(name = "keywords")]
fn keywords_py(func: &str) -> PyResult<Vec<(String, String, String, String)>> {
    let kws = keywords(func).ok_or_else(|| PyValueError::new_err(format!("keywords: no function {func:?} (run, sweep, tune, design, CpgEnv)")))?;
    let cmd = cli_command(func);
    kws.iter()
        .map(|k| {
            let doc = match k.doc {
                Doc::Own(t) => t.to_string(),
                Doc::Cli => {
                    let flag = k.name.replace('_', "-");
                    let arg = cmd.get_arguments().find(|a| a.get_long() == Some(flag.as_str()));
                    let help = arg.and_then(|a| a.get_help()).map(|h| h.to_string());
                    help.ok_or_else(|| PyRuntimeError::new_err(format!("internal: `{func}`'s keyword {} has no CLI flag --{flag}", k.name)))?
                }
            };
            Ok((k.name.to_string(), k.ty.to_string(), k.default.to_string(), doc))
        })
        .collect()
}

/// The keyword arguments of `kwargs` (`None` values are left at their defaults), each handed to
/// `f`. A keyword not in `func`'s table is a `TypeError` naming it, as Python's own; one in the
/// table that `f` does not take is an internal error (the table and the code disagree).
fn each_kw<'py>(func: &str, kwargs: Option<&Bound<'py, PyDict>>, mut f: impl FnMut(&Kw<'_, 'py>) -> PyResult<bool>) -> PyResult<()> {
    let Some(kw) = kwargs else { return Ok(()) };
    let table = keywords(func).unwrap_or_default();
    for (k, v) in kw.iter() {
        let key: String = k.extract()?;
        if !table.iter().any(|t| t.name == key) {
            let hint = if RERUN_ONLY.contains(&key.as_str()) {
                " (this package is built without the Rerun sink: record with mcap=PATH and convert with `quadcpg replay FILE --rrd OUT.rrd`)"
            } else {
                ""
            };
            return Err(PyTypeError::new_err(format!("{func}() got an unexpected keyword argument '{key}'{hint}")));
        }
        if v.is_none() {
            continue;
        }
        if !f(&Kw { key: &key, v: &v })? {
            return Err(PyRuntimeError::new_err(format!("internal: {func}() lists the keyword '{key}' but does not take it")));
        }
    }
    Ok(())
}

/// `config=`: config-file fields as a dict, or the path of a TOML file.
fn set_config(spec: &mut RunSpec, k: &Kw<'_, '_>) -> PyResult<()> {
    if k.v.is_instance_of::<PyDict>() {
        let json = k.v.py().import("json")?.call_method1("dumps", (k.v,))?.extract::<String>()?;
        spec.overrides = serde_json::from_str(&json).map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
    } else {
        spec.config = Some(k.path()?);
    }
    Ok(())
}

/// The model keywords (`model`, `robot`, `no_floor`) and `config`, as every command takes them.
fn model_kw(spec: &mut RunSpec, k: &Kw<'_, '_>) -> PyResult<bool> {
    match k.key {
        "model" => spec.model = Some(k.path()?),
        "robot" => spec.robot = Some(k.path()?),
        "no_floor" => spec.no_floor = k.bool()?,
        "config" => set_config(spec, k)?,
        _ => return Ok(false),
    }
    Ok(true)
}

/// The world keywords of `run` and `sweep`: commands, terrain, disturbances.
fn world_kw(spec: &mut RunSpec, k: &Kw<'_, '_>) -> PyResult<bool> {
    match k.key {
        "cmd" => spec.cmd = Some(k.parse()?),
        "cmd_schedule" => spec.cmd_schedule = Some(k.path()?),
        "cmd_ramp" => spec.cmd_ramp = k.bool()?,
        "terrain" => spec.terrain = k.parse()?,
        "push" => spec.push = Some(k.parse()?),
        "payload" => spec.payload = Some(k.f64()?),
        "friction" => spec.friction = Some(k.f64()?),
        _ => return Ok(false),
    }
    Ok(true)
}

/// The keywords of `run` (and of the environments, which take a run's).
fn run_kw(spec: &mut RunSpec, k: &Kw<'_, '_>) -> PyResult<bool> {
    if model_kw(spec, k)? || world_kw(spec, k)? {
        return Ok(true);
    }
    match k.key {
        "gait" => spec.gait = k.parse()?,
        "omega1" => spec.omega1 = Some(k.f64()?),
        "duration" => spec.duration = Some(k.f64()?),
        "seed" => spec.seed = Some(k.int()?),
        "timestep" => spec.timestep = Some(k.f64()?),
        "substeps" => spec.substeps = Some(k.int()?),
        "omega1_ramp" => spec.omega1_ramp = Some(pair(k)?),
        "transition" => {
            spec.transitions = match k.v.downcast::<PyString>() {
                Ok(s) => vec![parse_as::<TransitionAt>(k.key, &s.to_string())?],
                Err(_) => k.v.try_iter().map_err(|_| k.bad("GAIT@W or a list of them"))?.map(|x| parse_as::<TransitionAt>(k.key, &x?.str()?.to_string())).collect::<PyResult<_>>()?,
            }
        }
        "transition_tau" => spec.transition_tau = Some(k.f64()?),
        "speed" => spec.speed = Some(k.f64()?),
        "speed_ramp" => spec.speed_ramp = Some(pair(k)?),
        "auto_gait" => spec.auto_gait = k.bool()?,
        "map" => spec.gait_map = Some(k.path()?),
        "gait_hysteresis" => spec.gait_hysteresis = k.f64()?,
        _ => return Ok(false),
    }
    Ok(true)
}

fn parse_as<T: FromStr<Err = quadcpg::Error>>(key: &str, text: &str) -> PyResult<T> {
    text.trim().parse::<T>().map_err(|e| PyValueError::new_err(format!("{key}: {e}")))
}

/// `A:B` as text or a pair of numbers.
fn pair(k: &Kw<'_, '_>) -> PyResult<OmegaPair> {
    if let Ok((a, b)) = k.v.extract::<(f64, f64)>() {
        return Ok(OmegaPair { start: a, end: b });
    }
    parse_as(k.key, &k.v.str()?.to_string())
}

/// `START:STOP:STEP` as text or three numbers.
fn grid(k: &Kw<'_, '_>) -> PyResult<Grid> {
    if let Ok((start, stop, step)) = k.v.extract::<(f64, f64, f64)>() {
        return Ok(Grid { start, stop, step });
    }
    parse_as(k.key, &k.v.str()?.to_string())
}

/// Where `run` writes, besides returning the summary.
#[derive(Default)]
struct RunOutputs {
    summary_json: Option<PathBuf>,
    mcap: Option<PathBuf>,
    force: bool,
}

impl RunOutputs {
    fn take(&mut self, k: &Kw<'_, '_>) -> PyResult<bool> {
        match k.key {
            "summary_json" => self.summary_json = Some(k.path()?),
            "mcap" => self.mcap = Some(k.path()?),
            "force" => self.force = k.bool()?,
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// Check the paths before anything runs, as the CLI does (the keyword named in errors).
    fn check(&self) -> quadcpg::Result<()> {
        use quadcpg::record::output;
        let named: Vec<(&str, &std::path::Path)> =
            [("summary_json", &self.summary_json), ("mcap", &self.mcap)].into_iter().filter_map(|(k, p)| p.as_deref().map(|p| (k, p))).collect();
        for (k, p) in &named {
            output::not_stdout(k, p)?;
        }
        if let Some(p) = &self.summary_json {
            output::check_writable("summary_json", p, self.force)?;
        }
        quadcpg::record::mcap::McapSink { mcap: self.mcap.clone() }.validate_as("mcap", self.force)?;
        output::check_distinct(&named)
    }
}

/// Errors about outputs name Python's `force=True`, not the flag.
fn py_hint(e: quadcpg::Error) -> quadcpg::Error {
    match e {
        quadcpg::Error::Input(m) => quadcpg::Error::Input(m.replace("--force", "force=True")),
        e => e,
    }
}

/// `run(gait="trot", duration=20, **keywords) -> dict`: the run summary (the fields of
/// `quadcpg run --summary-json`); `summary_json=PATH` also writes it, `mcap=PATH` records the run.
/// The keywords: `keywords("run")` (`help(quadcpg.run)` lists them).
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn run(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    let (mut spec, mut outs) = (RunSpec::default(), RunOutputs::default());
    each_kw("run", kwargs, |k| Ok(outs.take(k)? || run_kw(&mut spec, k)?))?;
    let summary = interruptible(py, |stop| {
        outs.check().map_err(py_hint)?;
        let p = quadcpg::prepare(&spec)?;
        let mut recorders = quadcpg::record::Recorders::new();
        let sink = quadcpg::record::mcap::McapSink { mcap: outs.mcap.clone() };
        if let Some(r) = sink.recorder(outs.force)? {
            recorders.push("mcap", r);
        }
        // A signal stops the run at the next control tick; the recording is finished either way.
        let (s, _) = p.simulate(&mut recorders, stop)?;
        if let Some(e) = recorders.errors.first() {
            return Err(quadcpg::Error::runtime(format!("mcap: {e}")));
        }
        if let Some(path) = &outs.summary_json {
            quadcpg_cli::commands::run::write_summary(path, &s)?;
        }
        serde_json::to_value(&s).map_err(|e| quadcpg::Error::runtime(e.to_string()))
    })?;
    to_py(py, &summary)
}

/// Refuse NaN and infinite actions (a policy's NaN once became the zero action silently); finite
/// values outside [-1, 1] are clipped, as the action space documents.
fn finite_actions(a: Vec<f64>, what: &str) -> PyResult<Vec<f64>> {
    if let Some(i) = a.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{what}: element {i} is {} (actions must be finite; values outside [-1, 1] are clipped)", a[i])));
    }
    Ok(a)
}

/// Run `work` on a worker thread, the GIL released, while this thread polls for signals every
/// 20 ms: Ctrl-C (SIGINT) sets the work's stop flag, waits for it to stop (a run stops at the
/// next control tick, a sweep or tune after its running trials) and raises `KeyboardInterrupt`.
/// Python runs signal handlers only on the main thread, between bytecodes: without the polling
/// a 135-trial sweep went on for 22.6 s after SIGINT.
fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> quadcpg::Result<T> + Send) -> PyResult<T> {
    use std::sync::atomic::Ordering;
    let (stop, done) = (AtomicBool::new(false), AtomicBool::new(false));
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let out = work(&stop);
            done.store(true, Ordering::Release);
            out
        });
        let mut interrupted = None;
        while !done.load(Ordering::Acquire) {
            py.allow_threads(|| {
                let t0 = std::time::Instant::now();
                while !done.load(Ordering::Acquire) && t0.elapsed() < std::time::Duration::from_millis(20) {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
            });
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        let out = worker.join().map_err(|_| PyRuntimeError::new_err("quadcpg: the worker thread panicked"))?;
        match interrupted {
            Some(e) => Err(e),
            None => out.map_err(err),
        }
    })
}

/// `sweep(gait="trot", omega1="14:22:1", duration=…, jobs=…, **keywords) -> list[dict]`: one
/// row per trial, the fields of `quadcpg sweep --csv`, sorted by (gait, ω₁); `csv=` and `plot=`
/// also write them. The keywords: `keywords("sweep")` (`help(quadcpg.sweep)` lists them).
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn sweep(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    use quadcpg::record::output;
    let (mut gaits, mut omega1, mut jobs, mut yes) = (vec![Gait::Trot], None, None, false);
    let (mut csv, mut plot, mut force) = (None::<PathBuf>, None::<PathBuf>, false);
    let mut run = RunSpec::default();
    each_kw("sweep", kwargs, |k| {
        match k.key {
            "gait" => gaits = quadcpg::spec::parse_gaits(&k.text()?).map_err(|e| PyValueError::new_err(format!("gait: {e}")))?,
            "omega1" => omega1 = Some(grid(k)?),
            "duration" => run.duration = Some(k.f64()?),
            "jobs" => jobs = Some(k.int()?),
            "yes" => yes = k.bool()?,
            "csv" => csv = Some(k.path()?),
            "plot" => plot = Some(k.path()?),
            "force" => force = k.bool()?,
            _ => return Ok(model_kw(&mut run, k)? || world_kw(&mut run, k)?),
        }
        Ok(true)
    })?;
    let omega1 = omega1.ok_or_else(|| PyValueError::new_err("omega1: START:STOP:STEP (rad/s) is required"))?;
    let spec = SweepSpec { gaits, omega1, run, jobs, allow_many: yes };
    let report = interruptible(py, |stop| {
        let plan = quadcpg::experiment::sweep::plan(&spec)?;
        let named: Vec<(&str, &std::path::Path)> = [("csv", &csv), ("plot", &plot)].into_iter().filter_map(|(k, p)| p.as_deref().map(|p| (k, p))).collect();
        for (k, p) in &named {
            output::not_stdout(k, p).and_then(|()| output::check_writable(k, p, force)).map_err(py_hint)?;
        }
        if let Some(p) = &plot {
            quadcpg::experiment::plot::plot_is_svg(p)?;
        }
        output::check_distinct(&named)?;
        let r = quadcpg::experiment::sweep::run(&plan, stop, &())?;
        // Written with the rows finished so far, interrupted or not.
        if let Some(p) = &csv {
            output::write_atomic("CSV", p, quadcpg::experiment::sweep::to_csv(&r.rows).as_bytes())?;
        }
        if let (Some(p), false) = (&plot, r.rows.is_empty()) {
            quadcpg::experiment::plot::sweep_plot(p, &r.rows)?;
        }
        serde_json::to_value(&r.rows).map_err(|e| quadcpg::Error::runtime(e.to_string()))
    })?;
    to_py(py, &report)
}

/// `tune(gait="trot", speed=1.0, duration=…, omega1_range=…, points=…, tolerance=…, jobs=…,
/// **model keywords) -> dict`: the fields of `quadcpg tune --json`.
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn tune(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    use quadcpg::experiment::tune::{DEFAULT_POINTS, DEFAULT_TOLERANCE};
    let mut spec = TuneSpec { speed: f64::NAN, run: RunSpec::default(), omega1_range: None, points: DEFAULT_POINTS, tolerance: DEFAULT_TOLERANCE, jobs: None };
    let mut speed = None;
    each_kw("tune", kwargs, |k| {
        match k.key {
            "gait" => spec.run.gait = k.parse()?,
            "speed" => speed = Some(k.f64()?),
            "duration" => spec.run.duration = Some(k.f64()?),
            "omega1_range" => spec.omega1_range = Some(pair(k)?),
            "points" => spec.points = k.int()?,
            "tolerance" => spec.tolerance = k.f64()?,
            "jobs" => spec.jobs = Some(k.int()?),
            _ => return model_kw(&mut spec.run, k),
        }
        Ok(true)
    })?;
    spec.speed = speed.ok_or_else(|| PyValueError::new_err("speed: the wanted speed V (m/s) is required"))?;
    let report = interruptible(py, |stop| {
        let r = quadcpg::tune(&spec, stop, &())?;
        serde_json::to_value(&r).map_err(|e| quadcpg::Error::runtime(e.to_string()))
    })?;
    to_py(py, &report)
}

/// `design(gait="trot" | target="pi,pi/2,pi", k=…, omega1=…, frequency=…, kmax=…, mu=…, b=…,
/// method="exact", starts=…) -> dict`: the fields of `quadcpg design --json`.
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn design(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    let mut r = DesignRequest::default();
    each_kw("design", kwargs, |k| {
        match k.key {
            "gait" => r.gait = Some(k.parse()?),
            "target" => r.target = Some(k.triple("rad")?),
            "k" => r.k = Some(k.triple("1/s")?),
            "omega1" => r.omega1 = Some(k.f64()?),
            "frequency" => r.frequency = Some(k.f64()?),
            "kmax" => r.kmax = Some(k.f64()?),
            "mu" => r.mu = Some(k.f64()?),
            "b" => r.b = Some(k.f64()?),
            "method" => r.method = k.parse::<Method>()?,
            "starts" => r.starts = k.int()?,
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    let v = py.allow_threads(|| r.report().and_then(|d| serde_json::to_value(&d).map_err(|e| quadcpg::Error::runtime(e.to_string()))));
    to_py(py, &v.map_err(err)?)
}

/// The run specification and environment settings of `Env(**kwargs)` / `VecEnv(**kwargs)`.
fn env_spec(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<(RunSpec, EnvConfig)> {
    let (mut spec, mut cfg) = (RunSpec::default(), EnvConfig::default());
    each_kw("CpgEnv", kwargs, |k| {
        match k.key {
            "control_dt" => cfg.control_dt = k.f64()?,
            "target_speed" => cfg.target_speed_mps = k.f64()?,
            "speed_tolerance" => cfg.speed_tolerance_mps = k.f64()?,
            "energy_weight" => cfg.energy_weight = k.f64()?,
            "amplitude_range" => cfg.amplitude_range = k.f64()?,
            "frequency_range" => cfg.frequency_range = k.f64()?,
            "record_dir" => cfg.record_dir = Some(k.path()?),
            _ => return run_kw(&mut spec, k),
        }
        Ok(true)
    })?;
    Ok((spec, cfg))
}

/// Observations as a float32 NumPy array: flat, or `rows` × the rest.
fn f32_array<'py>(py: Python<'py>, x: &[f64], rows: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
    let v: Vec<f32> = x.iter().map(|&v| v as f32).collect();
    let a = numpy::PyArray1::from_vec(py, v);
    match rows {
        Some(r) if r > 0 => Ok(a.reshape([r, x.len() / r])?.into_any()),
        _ => Ok(a.into_any()),
    }
}

/// Actions from any array-like of numbers (float64, C order), as a flat vector.
fn f64_vec(a: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let np = a.py().import("numpy")?;
    let arr = np.call_method1("ascontiguousarray", (a, "float64")).map_err(|e| PyValueError::new_err(format!("{what}: not an array of numbers ({e})")))?;
    let arr = arr.downcast::<numpy::PyArrayDyn<f64>>().map_err(|_| PyValueError::new_err(format!("{what}: not an array of numbers")))?;
    let ro = arr.readonly();
    Ok(ro.as_slice().map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?.to_vec())
}

/// The core of `quadcpg.CpgEnv`: `Env(gait="trot", duration=20, control_dt=0.02, target_speed=0.5,
/// speed_tolerance=0.25, energy_weight=0.1, amplitude_range=0.5, frequency_range=0.3, **run_flags,
/// config=None)`. Observations come back as float32 NumPy arrays; actions go in as any array of
/// numbers.
#[pyclass(module = "quadcpg._core")]
struct Env {
    inner: quadcpg::sim::env::Env,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let (spec, cfg) = env_spec(kwargs)?;
        let inner = py.allow_threads(|| quadcpg::sim::env::Env::new(&spec, cfg)).map_err(err)?;
        Ok(Env { inner })
    }

    /// Start an episode; returns the first observation (float32 array).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyAny>> {
        let inner = &mut self.inner;
        let obs = py.allow_threads(|| inner.reset(seed)).map_err(err)?;
        f32_array(py, &obs, None)
    }

    /// One control period: (obs, reward, terminated, truncated, info).
    fn step<'py>(&mut self, py: Python<'py>, action: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool, Bound<'py, PyDict>)> {
        let a = finite_actions(f64_vec(action, "action")?, "action")?;
        let a: [f64; ACTION_DIM] = a.try_into().map_err(|a: Vec<f64>| PyValueError::new_err(format!("action: expected {ACTION_DIM} numbers, got {}", a.len())))?;
        let inner = &mut self.inner;
        let (obs, st) = py.allow_threads(|| inner.step(&a)).map_err(err)?;
        let info = PyDict::new(py);
        info.set_item("t", st.info.t)?;
        info.set_item("forward_speed_mps", st.info.forward_speed_mps)?;
        info.set_item("power_w", st.info.power_w)?;
        info.set_item("cost_of_transport", st.info.cost_of_transport)?;
        info.set_item("fell", st.info.fell)?;
        if let Some(e) = &st.info.physics_error {
            info.set_item("physics_error", e)?;
        }
        Ok((f32_array(py, &obs, None)?, st.reward, st.terminated, st.truncated, info))
    }

    /// The control period, s.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.control_period().1
    }

    /// Steps per episode.
    #[getter]
    fn max_steps(&self) -> u64 {
        self.inner.max_steps()
    }

    /// The MCAP file of the episode in progress (with `record_dir`), else None.
    #[getter]
    fn recording(&self) -> Option<String> {
        self.inner.recording().map(|p| p.display().to_string())
    }

    /// The MCAP files of the episodes finished so far, in order.
    #[getter]
    fn recordings(&self) -> Vec<String> {
        self.inner.recordings().iter().map(|p| p.display().to_string()).collect()
    }

    /// Finish the episode's recording now (it is also finished when the episode ends, at the
    /// next reset, and when the environment is garbage-collected).
    fn close(&mut self) {
        self.inner.close();
    }

    /// The robot's mass, kg, and the gait's locked rhythm, rad/s.
    #[getter]
    fn mass_kg(&self) -> f64 {
        self.inner.prepared().robot.mass
    }

    #[getter]
    fn rhythm_radps(&self) -> f64 {
        self.inner.prepared().plan.preset.rhythm
    }

    /// (low, high) of each observation entry: see `quadcpg.env` (±inf where nothing bounds it).
    fn observation_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.inner.observation_bounds();
        (lo.to_vec(), hi.to_vec())
    }

    /// The compiled model as MuJoCo's binary format (MJB), meshes and terrain included: what
    /// `render()` loads into the `mujoco` bindings' renderer (`MjModel.from_binary_path`).
    fn model_mjb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        mjb(py, &self.inner.prepared().model)
    }

    /// The simulation's `qpos` now (None before the first reset), for rendering.
    #[getter]
    fn qpos(&self) -> Option<Vec<f64>> {
        self.inner.sim().map(|s| s.data.qpos().to_vec())
    }

    /// The id of the robot's base body in the model (the camera tracks it).
    #[getter]
    fn base_body(&self) -> usize {
        self.inner.prepared().robot.base_body
    }
}

fn mjb<'py>(py: Python<'py>, model: &mujoco_rs::prelude::MjModel) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let mut buf = vec![0u8; model.size()];
    model.save_to_buffer(&mut buf).map_err(|e| PyRuntimeError::new_err(format!("model_mjb: {e}")))?;
    Ok(pyo3::types::PyBytes::new(py, &buf))
}

/// The core of `quadcpg.CpgVecEnv`: `VecEnv(num_envs, **Env's keyword arguments)`, every copy
/// stepped in parallel (Rust threads, the GIL released), next-step autoreset.
#[pyclass(module = "quadcpg._core")]
struct VecEnv {
    inner: quadcpg::sim::env::VecEnv,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, **kwargs))]
    fn new(py: Python<'_>, num_envs: usize, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let (spec, cfg) = env_spec(kwargs)?;
        let inner = py.allow_threads(|| quadcpg::sim::env::VecEnv::new(&spec, cfg, num_envs)).map_err(err)?;
        Ok(VecEnv { inner })
    }

    /// Reset every copy (copy i with `seed + i`); returns a `num_envs × obs_dim` float32 array.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyAny>> {
        let inner = &mut self.inner;
        let obs = py.allow_threads(|| inner.reset(seed)).map_err(err)?;
        f32_array(py, &obs, Some(inner.len()))
    }

    /// Step every copy with its row of `actions` (`num_envs × action_dim` numbers): (obs
    /// float32 `num_envs × obs_dim`, rewards float64, terminated bool, truncated bool, infos: a
    /// dict of `CpgEnv`'s info keys, each an array over the copies (`physics_error` a list of
    /// str or None)).
    #[allow(clippy::type_complexity)]
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let a = finite_actions(f64_vec(actions, "actions")?, "actions")?;
        let inner = &mut self.inner;
        let n = inner.len();
        let out = py.allow_threads(|| inner.step(&a)).map_err(err)?;
        let f64s = |x: &[f64]| numpy::PyArray1::from_slice(py, x).into_any();
        let bools = |x: &[bool]| numpy::PyArray1::from_slice(py, x).into_any();
        let infos = PyDict::new(py);
        let col = |f: fn(&quadcpg::sim::env::StepInfo) -> f64| out.info.iter().map(f).collect::<Vec<f64>>();
        infos.set_item("t", f64s(&col(|i| i.t)))?;
        infos.set_item("forward_speed_mps", f64s(&out.forward_speed_mps))?;
        infos.set_item("power_w", f64s(&col(|i| i.power_w)))?;
        infos.set_item("cost_of_transport", f64s(&col(|i| i.cost_of_transport)))?;
        infos.set_item("fell", bools(&out.info.iter().map(|i| i.fell).collect::<Vec<bool>>()))?;
        infos.set_item("physics_error", out.info.iter().map(|i| i.physics_error.clone()).collect::<Vec<Option<String>>>())?;
        Ok((f32_array(py, &out.obs, Some(n))?, f64s(&out.reward), bools(&out.terminated), bools(&out.truncated), infos.into_any()))
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.envs()[0].control_period().1
    }

    #[getter]
    fn max_steps(&self) -> u64 {
        self.inner.envs()[0].max_steps()
    }

    /// Reset now the copies whose episodes ended: (their indices, their first observations as a
    /// `k × obs_dim` float32 array). Same-step autoreset, for `quadcpg.sb3`.
    fn reset_done<'py>(&mut self, py: Python<'py>) -> PyResult<(Vec<usize>, Bound<'py, PyAny>)> {
        let inner = &mut self.inner;
        let (idx, obs) = py.allow_threads(|| inner.reset_done()).map_err(err)?;
        let k = idx.len();
        Ok((idx, f32_array(py, &obs, Some(k))?))
    }

    /// (low, high) of each observation entry (the copies share them).
    fn observation_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.inner.envs()[0].observation_bounds();
        (lo.to_vec(), hi.to_vec())
    }

    /// The compiled model (MJB), shared by every copy; see `Env.model_mjb`.
    fn model_mjb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
        mjb(py, &self.inner.envs()[0].prepared().model)
    }

    /// Copy `i`'s `qpos` now (None before the first reset).
    fn qpos(&self, i: usize) -> PyResult<Option<Vec<f64>>> {
        let e = self.inner.envs().get(i).ok_or_else(|| PyValueError::new_err(format!("qpos: copy {i} of {}", self.inner.len())))?;
        Ok(e.sim().map(|s| s.data.qpos().to_vec()))
    }

    #[getter]
    fn base_body(&self) -> usize {
        self.inner.envs()[0].prepared().robot.base_body
    }

    /// The MCAP files of the episodes finished so far, per copy (with `record_dir`).
    #[getter]
    fn recordings(&self) -> Vec<Vec<String>> {
        self.inner.envs().iter().map(|e| e.recordings().iter().map(|p| p.display().to_string()).collect()).collect()
    }

    /// Finish every copy's recording now.
    fn close(&mut self) {
        self.inner.close();
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    quadcpg::sim::forward_mujoco_log();
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_function(wrap_pyfunction!(keywords_py, m)?)?;
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("ACTION_DIM", ACTION_DIM)?;
    m.add("OBS_NAMES", OBS_NAMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
