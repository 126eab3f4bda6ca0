//! Config-level runs: `design(config_path)`, `simulate(config_path, design)` and `sweep(…)`,
//! on phs-pipeline's `setup`, `design`, `point` and `sweep` (the functions behind `cargo xtask
//! design`, `simulate` and `sweep`, with the same default options, so that the numbers are the
//! same).
//! The GIL is released while they run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use phs_lmi::design::DesignOptions;
use phs_pipeline::design::{DesignOutcome, DesignSet, ObserverOutcome};
use phs_pipeline::grid::{config_hash, ResolvedSweep, SweepRequest};
use phs_pipeline::metrics::sim_metrics;
use phs_pipeline::point::StudyBase;
use phs_pipeline::records::designs_from_json;
use phs_pipeline::setup::Setup;
use phs_pipeline::sweep::{SweepPlan, SweepRecord};
use phs_pipeline::PipelineError;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pythonize::pythonize;

use crate::convert::vec_to_numpy;
use crate::design::PyController;
use crate::errors::{config_err, new_err};
use crate::model::setup_of;

/// Designs every ``[designs.NAME]`` of a config (or only ``names``) exactly as
/// ``cargo xtask design`` does, and returns ``{NAME: Controller}``. If a design fails, raises
/// ``DesignError`` whose ``failed`` maps each failed name to its message and whose
/// ``designs`` holds the ones that passed.
#[pyfunction]
#[pyo3(signature = (config_path, names=None))]
pub fn design<'py>(
    py: Python<'py>,
    config_path: PathBuf,
    names: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let setup = setup_of(py, config_path.clone())?;
    let opts = DesignOptions::default();
    let set = py.allow_threads(|| match &names {
        None => setup.design_all(&opts),
        Some(names) => design_named(&setup, names, &opts),
    });
    let ok = PyDict::new(py);
    let failed = PyDict::new(py);
    for (name, d) in set.designs {
        match d {
            Ok(d) => ok.set_item(&name, Py::new(py, PyController::from_config(d))?)?,
            Err(e) => failed.set_item(&name, e.to_string())?,
        }
    }
    if failed.is_empty() {
        return Ok(ok);
    }
    let mut lines = Vec::new();
    for (k, v) in failed.iter() {
        lines.push(format!("{}: {}", k.str()?, v.str()?));
    }
    let kw = PyDict::new(py);
    kw.set_item("failed", &failed)?;
    kw.set_item("designs", &ok)?;
    Err(new_err(
        py,
        "DesignError",
        format!(
            "{}: {} design(s) failed:\n{}",
            config_path.display(),
            failed.len(),
            lines.join("\n")
        ),
        Some(&kw),
    ))
}

/// The named designs with the observers they need.
fn design_named(setup: &Setup, names: &[String], opts: &DesignOptions) -> DesignSet {
    let cfg = &setup.loaded.config;
    let mut observers: BTreeMap<String, Result<ObserverOutcome, PipelineError>> = BTreeMap::new();
    for n in names {
        if let Some(d) = cfg.designs.get(n) {
            if !observers.contains_key(&d.observer) {
                observers.insert(d.observer.clone(), setup.design_observer(&d.observer, opts));
            }
        }
    }
    let designs = setup.design_some(&observers, names, opts);
    DesignSet { observers, designs }
}

/// The design set of `simulate(…, design=…)`: a path to a `cargo xtask design` JSON file, or
/// the dict returned by `design()`.
fn design_set_of(design: &Bound<'_, PyAny>) -> PyResult<DesignSet> {
    let py = design.py();
    if let Ok(d) = design.downcast::<PyDict>() {
        let mut designs = BTreeMap::new();
        for (k, v) in d.iter() {
            let name: String = k.extract()?;
            let ctl = v.downcast::<PyController>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "design[{name:?}]: expected a Controller returned by phs_obsf.design()"
                ))
            })?;
            let outcome: DesignOutcome = ctl.get().outcome().cloned().ok_or_else(|| {
                PyTypeError::new_err(format!(
                    "design[{name:?}]: a Controller of feedback_lmi/feedback_constructive has \
                     no config design record; pass the dict returned by phs_obsf.design()"
                ))
            })?;
            designs.insert(name, outcome);
        }
        return Ok(DesignSet::of_designs(designs));
    }
    let path: PathBuf = design.extract().map_err(|_| {
        PyTypeError::new_err(
            "design: expected None, a path to a `cargo xtask design` JSON file, or the dict \
             returned by phs_obsf.design()",
        )
    })?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| config_err(py, PipelineError::io("read", &path, e)))?;
    designs_from_json(&text, &path.display().to_string()).map_err(|m| config_err(py, m))
}

/// Simulates the scenarios of a config's ``[simulation]`` (all, or ``scenarios``) as
/// ``cargo xtask simulate`` does, with the designs they need (computed, or taken from
/// ``design``: a ``cargo xtask design`` JSON file or the dict of ``design()``). Returns
/// ``{SCENARIO: {"t": array, "signals": {NAME: array}, "metrics": dict, "summary": dict,
/// "horizon": float, "dt": float, "seconds": float}}``.
#[pyfunction]
#[pyo3(signature = (config_path, design=None, scenarios=None))]
pub fn simulate<'py>(
    py: Python<'py>,
    config_path: PathBuf,
    design: Option<&Bound<'py, PyAny>>,
    scenarios: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let setup = setup_of(py, config_path)?;
    let sim = setup.simulation().map_err(|e| config_err(py, e))?;
    let names: Vec<String> = scenarios.unwrap_or_else(|| sim.scenarios.keys().cloned().collect());
    let given = match design {
        Some(d) if !d.is_none() => Some(design_set_of(d)?),
        _ => None,
    };
    let runs = py.allow_threads(|| -> Result<Vec<_>, PipelineError> {
        let set = match given {
            Some(s) => s,
            None => setup.design_for(&names, &DesignOptions::default())?,
        };
        let plant = setup.plant(None)?;
        Ok(names
            .iter()
            .map(|n| (n.clone(), setup.run_scenario(&plant, &set, n, None)))
            .collect())
    });
    let runs = runs.map_err(|m| new_err(py, "SimulationError", m.to_string(), None))?;
    let out = PyDict::new(py);
    for (name, r) in runs {
        let s = r.map_err(|m| new_err(py, "SimulationError", format!("{name}: {m}"), None))?;
        let d = PyDict::new(py);
        d.set_item("t", vec_to_numpy(py, &s.trajectory.t))?;
        let sig = PyDict::new(py);
        for (k, v) in &s.trajectory.signals {
            sig.set_item(k, vec_to_numpy(py, v))?;
        }
        d.set_item("signals", sig)?;
        d.set_item("metrics", pythonize(py, &s.metrics)?)?;
        d.set_item("summary", pythonize(py, &sim_metrics(&s))?)?;
        d.set_item("horizon", s.horizon)?;
        d.set_item("dt", s.dt)?;
        d.set_item("seconds", s.seconds)?;
        out.set_item(name, d)?;
    }
    Ok(out)
}

static SWEEP_DIRS: AtomicUsize = AtomicUsize::new(0);

/// A fresh private directory for the JSON lines of a sweep without `out`.
fn scratch_dir() -> Result<PathBuf, PipelineError> {
    let k = SWEEP_DIRS.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("phs_obsf_sweep_{}_{k}", std::process::id()));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| PipelineError::io("clear", &dir, e))?;
    }
    std::fs::create_dir_all(&dir).map_err(|e| PipelineError::io("create", &dir, e))?;
    Ok(dir)
}

/// Runs every point of `sweep` into `jsonl` (resuming what it holds).
fn run_points(
    setup: &Setup,
    sweep: &ResolvedSweep,
    jobs: usize,
    jsonl: &Path,
) -> Result<Vec<SweepRecord>, PipelineError> {
    let base = StudyBase::new(setup, &sweep.scenario, DesignOptions::default())?;
    let plan = SweepPlan::all(
        &sweep.space,
        config_hash(&setup.loaded.source, &sweep.scenario, &sweep.space),
    );
    let outcome = phs_pipeline::sweep::run(&base, &plan, jobs, jsonl, &|_, _, _| {})?;
    Ok(outcome.records)
}

/// Sweeps one numeric config parameter (a dotted path, e.g. ``"feedback.lmi.Delta1.identity"``)
/// over ``values`` on ``jobs`` threads, as ``cargo xtask sweep`` does (the same numbers for
/// any ``jobs``). ``name`` takes ``param``, ``values`` and ``scenario`` from ``[sweep.NAME]``.
/// With ``out`` (a directory) the points are appended to ``out/sweep_PARAM.jsonl`` and a rerun
/// resumes from it; without it a private temporary file is used and removed. Returns one dict
/// per point: ``index``, ``param``, ``value``, ``result`` (metrics, design margins, the
/// settling signal) or ``error``, ``seconds``.
#[pyfunction]
#[pyo3(signature = (config_path, param=None, values=None, *, name=None, scenario=None, jobs=1, out=None))]
#[allow(clippy::too_many_arguments)]
pub fn sweep<'py>(
    py: Python<'py>,
    config_path: PathBuf,
    param: Option<String>,
    values: Option<Vec<f64>>,
    name: Option<String>,
    scenario: Option<String>,
    jobs: usize,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyList>> {
    if jobs == 0 {
        return Err(PyValueError::new_err("jobs must be at least 1"));
    }
    let setup = setup_of(py, config_path)?;
    let request = SweepRequest {
        param,
        values,
        name,
        scenario,
    };
    let sweep = request.resolve(&setup).map_err(|m| config_err(py, m))?;
    let records = py.allow_threads(|| -> Result<Vec<SweepRecord>, PipelineError> {
        let file = format!("sweep_{}.jsonl", sweep.slug);
        match &out {
            Some(dir) => run_points(&setup, &sweep, jobs, &dir.join(file)),
            None => {
                let dir = scratch_dir()?;
                let r = run_points(&setup, &sweep, jobs, &dir.join(file));
                let _ = std::fs::remove_dir_all(&dir);
                r
            }
        }
    });
    let records = records.map_err(|m| config_err(py, m))?;
    let list = PyList::empty(py);
    for r in &records {
        list.append(pythonize(py, r)?)?;
    }
    Ok(list)
}
