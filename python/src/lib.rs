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
use pyo3::types::{PyBool, PyDict, PyList, PyTuple};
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
    let mut out = vec![format!("quadcpg-{cmd}")];
    let Some(kw) = kwargs else { return Ok(out) };
    for (k, v) in kw.iter() {
        let key: String = k.extract()?;
        if key == "config" {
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    quadcpg::sim::forward_mujoco_log();
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
