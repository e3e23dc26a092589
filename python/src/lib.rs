//! The Python package's core (`quadcpg._core`): the library's runs, sweeps, tunes and designs,
//! specified exactly as on the command line. Keyword arguments become the subcommand's flags
//! (`omega1=18` is `--omega1 18`, `no_floor=True` is `--no-floor`) and go through the CLI's own
//! argument parser, so one place defines them; `config={…}` gives config-file fields in place.
//! Results come back as the JSON the CLI writes (`--summary-json`, `--json`), as Python objects.
//! Errors are Python exceptions with the CLI's one-line message: `ValueError` for bad input
//! (the CLI's exit code 2), `RuntimeError` for a failed run. The simulation releases the GIL.

use clap::Parser;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyList, PyTuple};

use quadcpg::env::{EnvConfig, ACTION_DIM, OBS_DIM, OBS_NAMES};
use std::sync::atomic::AtomicBool;

use quadcpg::cli::design::DesignArgs;
use quadcpg::cli::run::RunArgs;
use quadcpg::cli::sweep::SweepArgs;
use quadcpg::cli::tune::TuneArgs;

fn err(e: quadcpg::Error) -> PyErr {
    if e.exit_code() == 2 {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// clap's message, on one line (as the CLI prints it).
fn clap_err(e: clap::Error) -> PyErr {
    let text = e.to_string();
    let first: Vec<&str> = text.lines().skip_while(|l| l.trim().is_empty()).take_while(|l| !l.trim().is_empty()).map(str::trim).collect();
    PyValueError::new_err(first.join(" ").trim_start_matches("error: ").to_string())
}

/// Keyword arguments as command-line flags (`config` is left out: the caller applies it).
fn argv(cmd: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    argv_except(cmd, kwargs, &[])
}

/// [`argv`] leaving out the keys in `skip` too.
fn argv_except(cmd: &str, kwargs: Option<&Bound<'_, PyDict>>, skip: &[&str]) -> PyResult<Vec<String>> {
    let mut out = vec![format!("quadcpg-{cmd}")];
    let Some(kw) = kwargs else { return Ok(out) };
    for (k, v) in kw.iter() {
        let key: String = k.extract()?;
        if key == "config" || skip.contains(&key.as_str()) {
            continue;
        }
        let flag = format!("--{}", key.replace('_', "-"));
        if v.is_none() {
            continue;
        }
        if let Ok(b) = v.downcast::<PyBool>() {
            if b.is_true() {
                out.push(flag);
            }
            continue;
        }
        let text = if let Ok(list) = v.downcast::<PyList>() {
            list.iter().map(|x| x.str().map(|s| s.to_string())).collect::<PyResult<Vec<_>>>()?.join(",")
        } else if let Ok(t) = v.downcast::<PyTuple>() {
            t.iter().map(|x| x.str().map(|s| s.to_string())).collect::<PyResult<Vec<_>>>()?.join(",")
        } else {
            v.str()?.to_string()
        };
        out.push(format!("{flag}={text}"));
    }
    Ok(out)
}

/// `config={…}` as config-file fields.
fn overrides(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Option<quadcpg::config::ConfigFile>> {
    let Some(c) = kwargs.and_then(|k| k.get_item("config").ok().flatten()) else { return Ok(None) };
    if c.is_none() {
        return Ok(None);
    }
    let json = c.py().import("json")?.call_method1("dumps", (c,))?.extract::<String>()?;
    serde_json::from_str(&json).map(Some).map_err(|e| PyValueError::new_err(format!("config: {e}")))
}

fn to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<PyObject> {
    let text = serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

#[derive(Parser)]
struct RunCli {
    #[command(flatten)]
    args: RunArgs,
}

#[derive(Parser)]
struct SweepCli {
    #[command(flatten)]
    args: SweepArgs,
}

#[derive(Parser)]
struct TuneCli {
    #[command(flatten)]
    args: TuneArgs,
}

#[derive(Parser)]
struct DesignCli {
    #[command(flatten)]
    args: DesignArgs,
}

/// `run(gait="trot", duration=20, **flags, config=None) -> dict`: the run summary (the fields of
/// `quadcpg run --summary-json`). Nothing is recorded.
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn run(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    let cli = RunCli::try_parse_from(argv("run", kwargs)?).map_err(clap_err)?;
    let mut spec = cli.args.spec();
    if let Some(o) = overrides(kwargs)? {
        spec.overrides = o;
    }
    let summary = py.allow_threads(|| {
        let p = quadcpg::prepare(&spec)?;
        let (s, _) = p.simulate(&mut (), &AtomicBool::new(false))?;
        serde_json::to_value(&s).map_err(|e| quadcpg::Error::runtime(e.to_string()))
    });
    to_py(py, &summary.map_err(err)?)
}

/// `sweep(gait="trot", omega1="14:22:1", duration=…, jobs=…, **flags, config=None) -> list[dict]`:
/// one row per trial, the fields of `quadcpg sweep --csv`, sorted by (gait, ω₁).
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn sweep(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    let cli = SweepCli::try_parse_from(argv("sweep", kwargs)?).map_err(clap_err)?;
    let mut spec = cli.args.spec().map_err(err)?;
    if let Some(o) = overrides(kwargs)? {
        spec.run.overrides = o;
    }
    let report = py.allow_threads(|| {
        let r = quadcpg::sweep(&spec, &AtomicBool::new(false), &())?;
        serde_json::to_value(&r.rows).map_err(|e| quadcpg::Error::runtime(e.to_string()))
    });
    to_py(py, &report.map_err(err)?)
}

/// `tune(gait="trot", speed=1.0, **flags, config=None) -> dict`: the fields of
/// `quadcpg tune --json`.
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn tune(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    let cli = TuneCli::try_parse_from(argv("tune", kwargs)?).map_err(clap_err)?;
    let mut spec = cli.args.spec().map_err(err)?;
    if let Some(o) = overrides(kwargs)? {
        spec.run.overrides = o;
    }
    let report = py.allow_threads(|| {
        let r = quadcpg::tune(&spec, &AtomicBool::new(false), &())?;
        serde_json::to_value(&r).map_err(|e| quadcpg::Error::runtime(e.to_string()))
    });
    to_py(py, &report.map_err(err)?)
}

/// `design(gait="trot" | target="pi,pi/2,pi", **flags) -> dict`: the fields of
/// `quadcpg design --json`.
#[pyfunction]
#[pyo3(signature = (**kwargs))]
fn design(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<PyObject> {
    let cli = DesignCli::try_parse_from(argv("design", kwargs)?).map_err(clap_err)?;
    let v = py.allow_threads(|| quadcpg::cli::design::design_json(&cli.args));
    to_py(py, &v.map_err(err)?)
}

/// The environment's own keyword arguments (the rest are `run`'s flags).
const ENV_KEYS: [&str; 8] = ["control_dt", "target_speed", "speed_tolerance", "energy_weight", "amplitude_range", "frequency_range", "num_envs", "record_dir"];

/// The run specification and environment settings of `Env(**kwargs)` / `VecEnv(**kwargs)`.
fn env_spec(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<(quadcpg::RunSpec, EnvConfig)> {
    let cli = RunCli::try_parse_from(argv_except("env", kwargs, &ENV_KEYS)?).map_err(clap_err)?;
    let mut spec = cli.args.spec();
    if let Some(o) = overrides(kwargs)? {
        spec.overrides = o;
    }
    let mut cfg = EnvConfig::default();
    if let Some(kw) = kwargs {
        let get = |key: &str, into: &mut f64| -> PyResult<()> {
            if let Some(v) = kw.get_item(key)?.filter(|v| !v.is_none()) {
                *into = v.extract::<f64>().map_err(|_| PyValueError::new_err(format!("{key} must be a number, got {v}")))?;
            }
            Ok(())
        };
        get("control_dt", &mut cfg.control_dt)?;
        get("target_speed", &mut cfg.target_speed_mps)?;
        get("speed_tolerance", &mut cfg.speed_tolerance_mps)?;
        get("energy_weight", &mut cfg.energy_weight)?;
        get("amplitude_range", &mut cfg.amplitude_range)?;
        get("frequency_range", &mut cfg.frequency_range)?;
        if let Some(v) = kw.get_item("record_dir")?.filter(|v| !v.is_none()) {
            cfg.record_dir = Some(std::path::PathBuf::from(v.str()?.to_string()));
        }
    }
    Ok((spec, cfg))
}

fn f32_bytes<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, PyBytes> {
    let mut b = Vec::with_capacity(4 * x.len());
    for v in x {
        b.extend_from_slice(&(*v as f32).to_ne_bytes());
    }
    PyBytes::new(py, &b)
}

fn f64s(bytes: &[u8], what: &str) -> PyResult<Vec<f64>> {
    if bytes.len() % 8 != 0 {
        return Err(PyValueError::new_err(format!("{what}: expected float64 bytes, got {} bytes", bytes.len())));
    }
    Ok(bytes.chunks_exact(8).map(|c| f64::from_ne_bytes(c.try_into().unwrap())).collect())
}

/// The core of `quadcpg.CpgEnv`: `Env(gait="trot", duration=20, control_dt=0.02, target_speed=0.5,
/// speed_tolerance=0.25, energy_weight=0.1, amplitude_range=0.5, frequency_range=0.3, **run_flags,
/// config=None)`. Observations come back as float32 bytes, actions go in as float64 bytes (the
/// Python class wraps both in NumPy).
#[pyclass(module = "quadcpg._core")]
struct Env {
    inner: quadcpg::env::Env,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let (spec, cfg) = env_spec(kwargs)?;
        let inner = py.allow_threads(|| quadcpg::env::Env::new(&spec, cfg)).map_err(err)?;
        Ok(Env { inner })
    }

    /// Start an episode; returns the first observation (float32 bytes).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyBytes>> {
        let inner = &mut self.inner;
        let obs = py.allow_threads(|| inner.reset(seed)).map_err(err)?;
        Ok(f32_bytes(py, &obs))
    }

    /// One control period: (obs bytes, reward, terminated, truncated, info).
    fn step<'py>(&mut self, py: Python<'py>, action: &[u8]) -> PyResult<(Bound<'py, PyBytes>, f64, bool, bool, Bound<'py, PyDict>)> {
        let a = f64s(action, "action")?;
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
        Ok((f32_bytes(py, &obs), st.reward, st.terminated, st.truncated, info))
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
}

/// The core of `quadcpg.CpgVecEnv`: `VecEnv(num_envs, **Env's keyword arguments)`, every copy
/// stepped in parallel (Rust threads, the GIL released), next-step autoreset.
#[pyclass(module = "quadcpg._core")]
struct VecEnv {
    inner: quadcpg::env::VecEnv,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, **kwargs))]
    fn new(py: Python<'_>, num_envs: usize, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let (spec, cfg) = env_spec(kwargs)?;
        let inner = py.allow_threads(|| quadcpg::env::VecEnv::new(&spec, cfg, num_envs)).map_err(err)?;
        Ok(VecEnv { inner })
    }

    /// Reset every copy (copy i with `seed + i`); returns `num_envs × obs_dim` float32 bytes.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyBytes>> {
        let inner = &mut self.inner;
        let obs = py.allow_threads(|| inner.reset(seed)).map_err(err)?;
        Ok(f32_bytes(py, &obs))
    }

    /// Step every copy with its row of `actions` (float64 bytes, `num_envs × action_dim`):
    /// (obs f32 bytes, rewards f64 bytes, terminated bytes, truncated bytes, forward speeds f64
    /// bytes).
    #[allow(clippy::type_complexity)]
    fn step<'py>(&mut self, py: Python<'py>, actions: &[u8]) -> PyResult<(Bound<'py, PyBytes>, Bound<'py, PyBytes>, Bound<'py, PyBytes>, Bound<'py, PyBytes>, Bound<'py, PyBytes>)> {
        let a = f64s(actions, "actions")?;
        let inner = &mut self.inner;
        let out = py.allow_threads(|| inner.step(&a)).map_err(err)?;
        let f64_bytes = |x: &[f64]| PyBytes::new(py, &x.iter().flat_map(|v| v.to_ne_bytes()).collect::<Vec<u8>>());
        let bools = |x: &[bool]| PyBytes::new(py, &x.iter().map(|&b| b as u8).collect::<Vec<u8>>());
        Ok((f32_bytes(py, &out.obs), f64_bytes(&out.reward), bools(&out.terminated), bools(&out.truncated), f64_bytes(&out.forward_speed_mps)))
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
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    quadcpg::sim::forward_mujoco_log();
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("ACTION_DIM", ACTION_DIM)?;
    m.add("OBS_NAMES", OBS_NAMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
