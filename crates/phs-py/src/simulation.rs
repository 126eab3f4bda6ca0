//! `simulate`: a closed loop from Python objects — a `LinearPhs` (or a `Config`, linear or
//! nonlinear) with a `Controller`, an initial state and a time grid — or the scenarios of a
//! config.
//!
//! The loop is the one `cargo xtask simulate` runs: `phs_sim`'s implicit midpoint closed loop
//! (linear plants) or `phs_pipeline`'s nonlinear plant (discrete gradient, in deviation
//! coordinates around the operating point), the observer and law of the PH controller
//! (Proposition 2), the recording probes of the pipeline (`add_io_probes`), the settling metrics
//! tracked on every integration step (`phs_sim::MetricsTracker`) and the flat summary of
//! `phs_pipeline::metrics::sim_metrics`.

use std::collections::BTreeMap;
use std::time::Instant;

use faer::Mat;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use phs_core::{LinearPhs, PhController};
use phs_pipeline::config::ObserverInit;
use phs_pipeline::limits::{Limit, Limits};
use phs_pipeline::nonlinear_plant::NonlinearPlant;
use phs_pipeline::setup::Setup;
use phs_pipeline::signals::add_io_probes;
use phs_pipeline::simulation::SimOutcome;
use phs_pipeline::PipelineError;
use phs_sim::{
    Band, ControlLaw, LinearClosedLoop, Observer, Probe, ProbeKind, Recording, Reference,
    SettlingSpec, SparseLinearPlant, Trajectory,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{optional_real, vec_to_numpy, vector};
use crate::design::PyController;
use crate::errors::{new_err, param_err, shape_err, type_err};
use crate::model::PyLinearPhs;
use crate::pipeline::{outcome_dict, scenarios};
use crate::source::{setup_of, type_name};

/// Simulates a closed loop: a plant with a controller, or the scenarios of a config.
///
/// ``simulate(plant, controller, x0=..., t=...)`` runs the plant (a ``LinearPhs``, or a
/// config: its nonlinear plant around the operating point, or its linear design model) in
/// closed loop with the controller (Proposition 2: ``u = -K x_hat - D_c y`` and the
/// observer of eq. (3); around ``(x*, u*, y*)`` for a nonlinear plant) from ``x(0) = x0`` and
/// records it at the times ``t``. ``simulate(config)`` runs the scenarios of the config's
/// ``[simulation]`` as ``cargo xtask simulate`` does.
///
/// Parameters
/// ----------
/// model : LinearPhs, Config, str or os.PathLike
///     The plant, or a config (a path or a ``Config``).
/// controller : Controller, optional
///     The controller; with a config path or without it, the config's scenarios are run.
/// x0 : array_like, shape (n,)
///     The initial plant state (absolute coordinates; for a nonlinear plant inside its
///     domain). Needed with a controller.
/// t : array_like, shape (k,)
///     The recording times: evenly spaced from 0, ``k >= 2``. Needed with a controller.
/// xhat0 : array_like, shape (n,), optional
///     The initial estimate ``x_hat(0)`` (absolute coordinates). Default: the config's
///     ``[simulation].observer_initial`` if it has one, else ``x_hat(0) = 0``.
/// dt : float, optional
///     The integration step; the spacing of ``t`` must be a whole multiple of it. Default the
///     spacing of ``t``.
/// settle_signal : str, optional
///     The signal whose settling time and overshoot are measured (a name of
///     ``result["signals"]`` recorded by the simulator: a state, its estimate, a named
///     output, ``u``, ``y``, ``H``). Default the config's ``settle_signal``, else ``"H"``
///     (the plant energy).
/// settle_band : float, optional
///     The settling band, relative to the initial deviation. Default the config's, else 0.02.
/// settle_target : float, optional
///     The value the signal settles to. Default the config's, else the signal's value at
///     the operating point (0 for a linear plant).
/// design : str, os.PathLike or dict, optional
///     Scenarios only: the designs, a ``cargo xtask design`` JSON file or the dict returned
///     by ``design()``. Default: designed from the config.
/// scenarios : list of str, optional
///     Scenarios only: the scenarios to run. Default all.
///
/// Returns
/// -------
/// dict
///     With a controller: ``"t"`` (k,), ``"x"``, ``"xhat"`` (k, n), ``"u"``, ``"y"``
///     (k, m), ``"H"`` (k,) arrays; ``"signals"`` (name -> array); ``"metrics"`` (settling
///     of the settle signal: ``settling``, ``overshoot`` as a fraction of the initial
///     deviation, ``overshoot_abs`` in the signal's unit, ``peak_value``, ...);
///     ``"summary"`` (``settled``, ``settling_time`` in s, ``overshoot`` as a fraction,
///     ``final_deviation_rel``); ``"energy"`` (``initial``, ``final``, ``max`` of ``H``);
///     ``"horizon"``, ``"dt"``, ``"seconds"``. Without: ``{SCENARIO: dict}`` with the
///     same ``"t"``, ``"signals"``, ``"metrics"``, ``"summary"``, ``"horizon"``, ``"dt"``,
///     ``"seconds"``.
///
/// Raises
/// ------
/// ShapeError, NonFiniteError, InputTypeError
///     ``x0``, ``xhat0`` or ``t`` malformed, a controller of other dimensions, an argument
///     of the wrong type.
/// ParameterError
///     A time grid that is not evenly spaced from 0, a ``dt`` that does not divide it, an
///     unknown ``settle_signal``, a state outside the model's domain, a run over the limits,
///     arguments of the other mode.
/// ConfigError
///     The config is invalid.
/// SimulationError
///     The loop could not be simulated (a Newton step failed, a scenario failed).
#[pyfunction]
#[pyo3(signature = (
    model, controller=None, *, x0=None, t=None, xhat0=None, dt=None, settle_signal=None,
    settle_band=None, settle_target=None, design=None, scenarios=None
))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    controller: Option<&Bound<'py, PyAny>>,
    x0: Option<&Bound<'py, PyAny>>,
    t: Option<&Bound<'py, PyAny>>,
    xhat0: Option<&Bound<'py, PyAny>>,
    dt: Option<&Bound<'py, PyAny>>,
    settle_signal: Option<String>,
    settle_band: Option<&Bound<'py, PyAny>>,
    settle_target: Option<&Bound<'py, PyAny>>,
    design: Option<&Bound<'py, PyAny>>,
    scenarios: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let controller = controller.filter(|c| !c.is_none());
    let given = |v: Option<&Bound<'py, PyAny>>| v.is_some_and(|v| !v.is_none());
    let loop_args = [
        ("x0", given(x0)),
        ("t", given(t)),
        ("xhat0", given(xhat0)),
        ("dt", given(dt)),
        ("settle_signal", settle_signal.is_some()),
        ("settle_band", given(settle_band)),
        ("settle_target", given(settle_target)),
    ];
    let Some(controller) = controller else {
        if let Some((name, _)) = loop_args.iter().find(|(_, g)| *g) {
            return Err(param_err(
                py,
                format!(
                    "{name} is for simulate(plant, controller, x0=..., t=...): without a \
                     controller the config's scenarios are run"
                ),
            ));
        }
        if model.downcast::<PyLinearPhs>().is_ok() {
            return Err(type_err(
                py,
                "controller: simulate(plant, controller, x0=..., t=...) needs a Controller".into(),
            ));
        }
        return scenarios_of(py, model, design, scenarios);
    };
    if given(design) || scenarios.is_some() {
        return Err(param_err(
            py,
            "design and scenarios are for the scenarios of a config (simulate(config, \
             design=..., scenarios=...)), not for simulate(plant, controller, ...)"
                .into(),
        ));
    }
    let ctl = controller.downcast::<PyController>().map_err(|_| {
        type_err(
            py,
            format!(
                "controller: expected a phs_obsf.Controller, got {}",
                type_name(controller)
            ),
        )
    })?;
    let (Some(x0), Some(t)) = (x0, t) else {
        return Err(param_err(
            py,
            "simulate(plant, controller, ...) needs x0=... (the initial state) and t=... (the \
             recording times)"
                .into(),
        ));
    };
    let settle = SettleArgs {
        signal: settle_signal,
        band: optional_real("settle_band", settle_band)?,
        target: optional_real("settle_target", settle_target)?,
    };
    let grid = Grid::of(py, &vector("t", t, None)?, optional_real("dt", dt)?)?;
    let target = Target::of(py, model)?;
    let run = target.run(py, ctl.get().ph(), x0, xhat0, &grid, settle)?;
    loop_dict(py, &run)
}

/// `simulate(config, design=…, scenarios=…)`: a config path or a `Config`, its scenarios.
fn scenarios_of<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    design: Option<&Bound<'py, PyAny>>,
    names: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let setup = setup_of(py, model)?;
    scenarios(py, &setup, design, names)
}

/// The settling options of a direct simulation.
struct SettleArgs {
    signal: Option<String>,
    band: Option<f64>,
    target: Option<f64>,
}

/// A checked time grid: `n_steps` steps of `dt`, recorded every `record_every` steps.
struct Grid {
    dt: f64,
    record_every: usize,
    n_steps: usize,
}

impl Grid {
    /// The grid of the recording times `t` (evenly spaced from 0) and the step `dt` (default
    /// their spacing), within the step and recording limits of the pipeline.
    fn of(py: Python<'_>, t: &[f64], dt: Option<f64>) -> PyResult<Self> {
        let k = t.len();
        if k < 2 {
            return Err(shape_err(py, "t", &[k], "(k,) with k >= 2 recording times"));
        }
        let horizon = t[k - 1];
        let h = horizon / (k - 1) as f64;
        if h <= 0.0 {
            return Err(param_err(
                py,
                format!(
                    "t must increase from 0, got t[0] = {:e}, t[-1] = {horizon:e}",
                    t[0]
                ),
            ));
        }
        let tol = 1e-9 * horizon;
        if let Some((i, v)) = t
            .iter()
            .enumerate()
            .find(|(i, v)| (**v - *i as f64 * h).abs() > tol)
        {
            return Err(param_err(
                py,
                format!(
                    "t must be evenly spaced from 0 (spacing t[-1]/(len(t) - 1) = {h:e}): t[{i}] \
                     = {v:e} differs from {i}·{h:e} = {:e}",
                    i as f64 * h
                ),
            ));
        }
        let dt = dt.unwrap_or(h);
        let every_f = h / dt;
        let every = every_f.round();
        if dt <= 0.0 || every < 1.0 || (every_f - every).abs() > 1e-6 * every_f {
            return Err(param_err(
                py,
                format!("dt = {dt:e}: the spacing {h:e} of t must be a whole multiple of dt"),
            ));
        }
        let grid = Self {
            dt,
            record_every: every as usize,
            n_steps: (k - 1) * every as usize,
        };
        let limits = Limits::from_env().map_err(|e| param_err(py, e.to_string()))?;
        limits
            .check(
                Limit::Steps,
                grid.n_steps as f64,
                format!("(len(t) - 1)·spacing/dt = {} steps", grid.n_steps),
            )
            .map_err(|e| param_err(py, e.to_string()))?;
        Ok(grid)
    }
}

/// What is simulated: a linear plant with its named output rows, or a nonlinear plant at its
/// operating point with its design model; and the config's `[simulation]` defaults, if any.
struct Target {
    plant: Plant,
    /// The design model (the observer's `B`, the controller's dimensions).
    design: LinearPhs,
    defaults: Option<phs_pipeline::config::SimulationConfig>,
}

enum Plant {
    Linear(BTreeMap<String, Mat<f64>>),
    Nonlinear(Box<NonlinearPlant>),
}

/// A direct simulation: its outcome and the names of the state, estimate, input and output
/// signals (the columns of `x`, `xhat`, `u`, `y`).
struct LoopRun {
    outcome: SimOutcome,
    states: Vec<String>,
    estimates: Vec<String>,
    inputs: Vec<String>,
    outputs: Vec<String>,
}

impl Target {
    fn of(py: Python<'_>, model: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(p) = model.downcast::<PyLinearPhs>() {
            let p = p.get();
            return Ok(Self {
                plant: Plant::Linear(p.outputs.clone()),
                design: p.inner.clone(),
                defaults: None,
            });
        }
        let setup: Setup = setup_of(py, model)?;
        let plant = match setup.nonlinear {
            Some(np) => Plant::Nonlinear(Box::new(np)),
            None => Plant::Linear(setup.design.outputs.clone()),
        };
        Ok(Self {
            plant,
            design: setup.design.phs,
            defaults: setup.loaded.config.simulation,
        })
    }

    /// The state names (`x0`, `x1`, … for a linear plant).
    fn state_names(&self) -> Vec<String> {
        match &self.plant {
            Plant::Linear(_) => (0..self.design.n()).map(|i| format!("x{i}")).collect(),
            Plant::Nonlinear(np) => np.states.clone(),
        }
    }

    /// The recording: each state and its estimate `NAME_hat`, the named outputs of a linear
    /// plant and their estimates, then `u`, `y`, `H`.
    fn recording(&self, every: usize) -> Recording {
        let m = self.design.m();
        match &self.plant {
            Plant::Nonlinear(np) => np.recording(every, add_io_probes),
            Plant::Linear(outputs) => {
                let mut rec = Recording::new(every);
                for (i, name) in self.state_names().into_iter().enumerate() {
                    rec = rec
                        .with(Probe::new(name.clone(), ProbeKind::PlantState(i)))
                        .with(Probe::new(
                            format!("{name}_hat"),
                            ProbeKind::ObserverState(i),
                        ));
                }
                for (name, rows) in outputs {
                    for i in 0..rows.nrows() {
                        let nm = if rows.nrows() == 1 {
                            name.clone()
                        } else {
                            format!("{name}_{i}")
                        };
                        let row: Vec<f64> = (0..rows.ncols()).map(|j| rows[(i, j)]).collect();
                        rec = rec
                            .with(Probe::plant(nm.clone(), row.clone()))
                            .with(Probe::observer(format!("{nm}_hat"), row, 0.0));
                    }
                }
                add_io_probes(rec, m)
            }
        }
    }

    /// `rec` with the settle signal tracked (its name, band and target from `args`, the
    /// config's `[simulation]`, or the defaults).
    fn track(&self, py: Python<'_>, rec: Recording, args: SettleArgs) -> PyResult<Recording> {
        let sim = self.defaults.as_ref();
        let signal = args
            .signal
            .or_else(|| sim.map(|s| s.settle_signal.clone()))
            .unwrap_or_else(|| "H".to_string());
        if !rec.probes.iter().any(|p| p.name == signal) {
            let names: Vec<_> = rec.probes.iter().map(|p| format!("`{}`", p.name)).collect();
            return Err(param_err(
                py,
                format!(
                    "settle_signal = {signal:?} is not recorded; the recorded signals are {}",
                    names.join(", ")
                ),
            ));
        }
        let band = args
            .band
            .or_else(|| sim.map(|s| s.settle_band))
            .unwrap_or(0.02);
        if band <= 0.0 {
            return Err(param_err(
                py,
                format!("settle_band = {band:e} must be positive"),
            ));
        }
        let explicit = args.target.or_else(|| sim.and_then(|s| s.settle_target));
        let target = match &self.plant {
            Plant::Linear(_) => explicit.unwrap_or(0.0),
            Plant::Nonlinear(np) => np
                .settle_target(&signal, explicit)
                .map_err(|e| param_err(py, format!("settle_signal = {signal:?}: {e}")))?,
        };
        let spec = SettlingSpec {
            target,
            band: Band::RelativeToInitial(band),
        };
        Ok(rec.track(signal, spec))
    }

    /// `x̂(0)` in the controller's coordinates: absolute for a linear plant, the deviation
    /// `x̂(0) − x*` for a nonlinear one.
    fn observer_start(&self, xhat0: Option<Vec<f64>>) -> Vec<f64> {
        match (&self.plant, xhat0) {
            (Plant::Linear(_), Some(xh)) => xh,
            (Plant::Linear(_), None) => vec![0.0; self.design.n()],
            (Plant::Nonlinear(np), Some(xh)) => xh.iter().zip(&np.x).map(|(a, b)| a - b).collect(),
            (Plant::Nonlinear(np), None) => {
                let init = self
                    .defaults
                    .as_ref()
                    .map_or(ObserverInit::default(), |s| s.observer_initial);
                np.observer_initial(init)
            }
        }
    }

    /// The closed loop with `ctl` from `x0`, `xhat0` on `grid`.
    fn run(
        &self,
        py: Python<'_>,
        ctl: &PhController,
        x0: &Bound<'_, PyAny>,
        xhat0: Option<&Bound<'_, PyAny>>,
        grid: &Grid,
        settle: SettleArgs,
    ) -> PyResult<LoopRun> {
        let (n, m) = (self.design.n(), self.design.m());
        if (ctl.m(), ctl.n()) != (m, n) {
            return Err(shape_err(
                py,
                "controller.K",
                &[ctl.m(), ctl.n()],
                &format!("({m}, {n}) (the plant's (m, n))"),
            ));
        }
        let x0 = vector("x0", x0, Some(n))?;
        let xhat0 = match xhat0 {
            Some(x) if !x.is_none() => Some(vector("xhat0", x, Some(n))?),
            _ => None,
        };
        if let Plant::Nonlinear(np) = &self.plant {
            np.model
                .check_state(&x0)
                .map_err(|e| param_err(py, format!("x0: {e}")))?;
        }
        let rec = self.track(py, self.recording(grid.record_every), settle)?;
        let samples = grid.n_steps / grid.record_every + 1;
        Limits::from_env()
            .map_err(|e| param_err(py, e.to_string()))?
            .check(
                Limit::Recorded,
                (samples * (rec.probes.len() + 1)) as f64,
                format!("{samples} samples × {} signals", rec.probes.len() + 1),
            )
            .map_err(|e| param_err(py, e.to_string()))?;
        let xh0 = self.observer_start(xhat0);
        let t0 = Instant::now();
        let traj = py
            .allow_threads(|| self.integrate(ctl, &x0, &xh0, grid, &rec))
            .map_err(|e| new_err(py, "SimulationError", e.to_string(), None))?;
        let seconds = t0.elapsed().as_secs_f64();
        let metrics = traj.metrics.first().cloned().ok_or_else(|| {
            new_err(
                py,
                "SimulationError",
                "the simulator returned no metrics of the settle signal".into(),
                None,
            )
        })?;
        let states = self.state_names();
        let estimates = states.iter().map(|s| format!("{s}_hat")).collect();
        let port = |p: &str| -> Vec<String> {
            match m {
                1 => vec![p.to_string()],
                _ => (0..m).map(|j| format!("{p}{j}")).collect(),
            }
        };
        Ok(LoopRun {
            outcome: SimOutcome {
                trajectory: traj,
                metrics,
                inputs: Vec::new(),
                horizon: grid.n_steps as f64 * grid.dt,
                dt: grid.dt,
                seconds,
            },
            states,
            estimates,
            inputs: port("u"),
            outputs: port("y"),
        })
    }

    /// The integration itself (no Python): the observer and law of the controller on the
    /// design model's `B`, the plant's loop.
    fn integrate(
        &self,
        ctl: &PhController,
        x0: &[f64],
        xh0: &[f64],
        grid: &Grid,
        rec: &Recording,
    ) -> Result<Trajectory, PipelineError> {
        let observer = Observer::from_controller(ctl, self.design.b())?;
        let law = ControlLaw::obsf(ctl);
        match &self.plant {
            Plant::Linear(_) => {
                let plant = SparseLinearPlant::from_dense(&self.design);
                let lp = LinearClosedLoop::new(&plant, observer, &law, grid.dt)?;
                Ok(lp.simulate(x0, xh0, grid.n_steps, &Reference::Zero, rec)?)
            }
            Plant::Nonlinear(np) => {
                np.simulate(observer, &law, grid.dt, x0, xh0, grid.n_steps, rec)
            }
        }
    }
}

/// The signals `names` of `traj` as the columns of a (samples × len(names)) array.
fn columns<'py>(
    py: Python<'py>,
    traj: &Trajectory,
    names: &[String],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cols: Vec<&[f64]> = names
        .iter()
        .map(|n| {
            traj.signal(n).ok_or_else(|| {
                new_err(
                    py,
                    "SimulationError",
                    format!("the simulator recorded no signal `{n}`"),
                    None,
                )
            })
        })
        .collect::<PyResult<_>>()?;
    let k = traj.t.len();
    Ok(Array2::from_shape_fn((k, cols.len()), |(i, j)| cols[j][i]).into_pyarray(py))
}

/// The result of a direct simulation: the scenario entries, the state, estimate, input and
/// output arrays, `H` and its summary.
fn loop_dict<'py>(py: Python<'py>, run: &LoopRun) -> PyResult<Bound<'py, PyDict>> {
    let traj = &run.outcome.trajectory;
    let d = outcome_dict(py, &run.outcome)?;
    d.set_item("x", columns(py, traj, &run.states)?)?;
    d.set_item("xhat", columns(py, traj, &run.estimates)?)?;
    d.set_item("u", columns(py, traj, &run.inputs)?)?;
    d.set_item("y", columns(py, traj, &run.outputs)?)?;
    let h = traj.signal("H").unwrap_or_default();
    d.set_item("H", vec_to_numpy(py, h))?;
    let energy = PyDict::new(py);
    energy.set_item("initial", h.first().copied())?;
    energy.set_item("final", h.last().copied())?;
    energy.set_item("max", h.iter().copied().reduce(f64::max))?;
    d.set_item("energy", energy)?;
    Ok(d)
}
