//! Config-level runs: `design(config)`, the scenarios of `simulate(config, design=…)` and
//! `sweep(…)`, on phs-pipeline's `setup`, `design`, `point` and `sweep` (the functions behind
//! `cargo xtask design`, `simulate` and `sweep`, with the same default options, so that the
//! numbers are the same). A config is a path or a `phs_obsf.Config`. The GIL is released while
//! they run.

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
use phs_pipeline::simulation::SimOutcome;
use phs_pipeline::sweep::{SweepPlan, SweepRecord};
use phs_pipeline::PipelineError;
use phs_sim::Metrics;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pythonize::pythonize;

use crate::convert::vec_to_numpy;
use crate::design::PyController;
use crate::errors::{config_err, new_err, param_err, type_err};
use crate::source::{setup_of, type_name};

/// Designs the ``[designs.NAME]`` of a config exactly as ``cargo xtask design`` does.
///
/// Parameters
/// ----------
/// config : str, os.PathLike or Config
///     The config file (TOML) or a loaded ``Config``.
/// names : list of str, optional
///     Only these designs (with the observers they need). Default all.
///
/// Returns
/// -------
/// dict of str to Controller
///     ``{NAME: Controller}``; each ``Controller.record`` is the record ``cargo xtask
///     design`` writes.
///
/// Raises
/// ------
/// ConfigError
///     The config is invalid.
/// DesignError
///     A design failed: ``failed`` maps each failed name to its message, ``designs`` holds
///     the ones that passed.
#[pyfunction]
#[pyo3(signature = (config, names=None))]
pub fn design<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    names: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let setup = setup_of(py, config)?;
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
            setup.loaded.file.display(),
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
                type_err(
                    py,
                    format!(
                        "design[{name:?}]: expected a Controller returned by phs_obsf.design(), \
                         got {}",
                        type_name(&v)
                    ),
                )
            })?;
            let outcome: DesignOutcome = ctl.get().outcome().cloned().ok_or_else(|| {
                type_err(
                    py,
                    format!(
                        "design[{name:?}]: a Controller of feedback_lmi/feedback_constructive \
                         has no config design record; pass the dict returned by \
                         phs_obsf.design(), or simulate(config, controller, x0=..., t=...)"
                    ),
                )
            })?;
            designs.insert(name, outcome);
        }
        return Ok(DesignSet::of_designs(designs));
    }
    let path: PathBuf = design.extract().map_err(|_| {
        type_err(
            py,
            format!(
                "design: expected None, a path to a `cargo xtask design` JSON file, or the dict \
                 returned by phs_obsf.design(), got {}",
                type_name(design)
            ),
        )
    })?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| config_err(py, PipelineError::io("read", &path, e)))?;
    designs_from_json(&text, &path.display().to_string()).map_err(|m| config_err(py, m))
}

/// The scenarios of a config's ``[simulation]`` (all, or `scenarios`) as ``cargo xtask
/// simulate`` runs them, with the designs they need (computed, or taken from `design`: a
/// ``cargo xtask design`` JSON file or the dict of ``design()``), as `{SCENARIO: run}`.
pub fn scenarios<'py>(
    py: Python<'py>,
    setup: &Setup,
    design: Option<&Bound<'py, PyAny>>,
    scenarios: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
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
        out.set_item(name, outcome_dict(py, &s)?)?;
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

/// Sweeps one numeric config parameter as ``cargo xtask sweep`` does.
///
/// The scenario is re-designed and re-simulated at each value, on ``jobs`` threads (the same
/// numbers for any ``jobs``).
///
/// Parameters
/// ----------
/// config : str, os.PathLike or Config
///     The config file (TOML) or a loaded ``Config``.
/// param : str, optional
///     The dotted path of the parameter, e.g. ``"feedback.lmi.Delta1.identity"``.
/// values : list of float, optional
///     The values of ``param``.
/// name : str, optional
///     A ``[sweep.NAME]`` of the config providing ``param``, ``values`` and ``scenario``.
/// scenario : str, optional
///     The scenario run at each point (default the sweep's).
/// jobs : int, optional
///     Worker threads, at least 1. Default 1.
/// out : str or os.PathLike, optional
///     A directory: the points are appended to ``out/sweep_PARAM.jsonl`` and a rerun
///     resumes from it. Default a private temporary file, removed afterwards.
///
/// Returns
/// -------
/// list of dict
///     One dict per point: ``index``, ``param``, ``value``, ``result`` (metrics, design
///     margins, the settling signal) or ``error``, ``seconds``.
///
/// Raises
/// ------
/// ConfigError
///     The config or the sweep request is invalid.
/// ParameterError
///     ``jobs`` is 0.
#[pyfunction]
#[pyo3(signature = (config, param=None, values=None, *, name=None, scenario=None, jobs=1, out=None))]
#[allow(clippy::too_many_arguments)]
pub fn sweep<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    param: Option<String>,
    values: Option<Vec<f64>>,
    name: Option<String>,
    scenario: Option<String>,
    jobs: usize,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyList>> {
    if jobs == 0 {
        return Err(param_err(py, "jobs must be at least 1".into()));
    }
    let setup = setup_of(py, config)?;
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

/// The settling metrics as a dict: the fields of `phs_sim::Metrics`, with `overshoot` the
/// fraction of the initial deviation (as in the summary) and `overshoot_abs` the overshoot in
/// the signal's unit.
fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = pythonize(py, m)?.downcast_into::<PyDict>()?;
    d.del_item("overshoot_fraction")?;
    d.set_item("overshoot", m.overshoot_fraction)?;
    d.set_item("overshoot_abs", m.overshoot)?;
    Ok(d)
}

/// A simulated run as a dict: `t`, `signals`, `metrics`, `summary`, `horizon`, `dt`,
/// `seconds` (the entries of a scenario's result).
pub fn outcome_dict<'py>(py: Python<'py>, s: &SimOutcome) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", vec_to_numpy(py, &s.trajectory.t))?;
    let sig = PyDict::new(py);
    for (k, v) in &s.trajectory.signals {
        sig.set_item(k, vec_to_numpy(py, v))?;
    }
    d.set_item("signals", sig)?;
    d.set_item("metrics", metrics_dict(py, &s.metrics)?)?;
    d.set_item("summary", pythonize(py, &sim_metrics(s))?)?;
    d.set_item("horizon", s.horizon)?;
    d.set_item("dt", s.dt)?;
    d.set_item("seconds", s.seconds)?;
    Ok(d)
}
