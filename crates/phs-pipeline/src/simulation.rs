//! Stage 3 — simulation: the plant (the fine BC-PHS, the linear model, or the nonlinear MEMS)
//! in closed loop with a designed observer and law, recorded, and the settling metrics of the
//! configured signal.

use std::collections::BTreeMap;
use std::time::Instant;

use phs_sim::{
    Band, ControlLaw, Metrics, Observer, Recording, Reference, SettlingSpec, SparseLinearPlant,
    Trajectory,
};

use crate::config::{InitialState, Law, SimulationConfig};
use crate::design::DesignSet;
use crate::error::{invalid, PipelineError};
use crate::limits::{Limit, Limits};
use crate::loaded::{err, located, named, LoadedConfig};
use crate::model::{discretize_model, resolutions};
use crate::nonlinear_plant::NonlinearPlant;
use crate::setup::Setup;
use crate::signals::{add_io_probes, input_name, linear_recording};

/// The simulation plant.
pub enum PlantModel {
    /// A (sparse) linear PHS with named output rows and its initial state.
    Linear {
        /// The plant.
        plant: Box<SparseLinearPlant>,
        /// Output rows (k×n flattened row by row: one Vec per row).
        outputs: BTreeMap<String, Vec<Vec<f64>>>,
        /// `x(0)`.
        x0: Vec<f64>,
        /// State dimension.
        n: usize,
    },
    /// A nonlinear plant around its equilibrium.
    Nonlinear {
        /// The model at its operating point.
        plant: NonlinearPlant,
        /// `x(0)` (absolute).
        x0: Vec<f64>,
    },
}

impl PlantModel {
    /// State dimension.
    pub fn n(&self) -> usize {
        match self {
            PlantModel::Linear { n, .. } => *n,
            PlantModel::Nonlinear { plant, .. } => plant.states.len(),
        }
    }
}

/// One simulated scenario.
#[derive(Debug, Clone)]
pub struct SimOutcome {
    /// The recorded signals.
    pub trajectory: Trajectory,
    /// Metrics of the settling signal.
    pub metrics: Metrics,
    /// Metrics of each input `u_j` towards its equilibrium value `u*_j` (0 for a linear plant),
    /// measured on every integration step: their `max_abs_deviation` is the peak control effort
    /// `max_t |u_j − u*_j|`. Empty unless asked for ([`Setup::run_scenario_tracking`]).
    pub inputs: Vec<Metrics>,
    /// Horizon used \[s\].
    pub horizon: f64,
    /// Step used \[s\].
    pub dt: f64,
    /// Wall time \[s\].
    pub seconds: f64,
}

/// Time settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeSettings {
    /// Horizon \[s\].
    pub horizon: f64,
    /// Step \[s\].
    pub dt: f64,
    /// Decimation of the recording.
    pub record_every: usize,
}

/// `time` with step `dt` and the same recording interval `time.dt · time.record_every`.
fn with_step(time: TimeSettings, dt: f64) -> Result<TimeSettings, PipelineError> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(invalid(format!("{dt} is not a positive finite step")));
    }
    let interval = time.dt * time.record_every as f64;
    let every_f = interval / dt;
    let every = every_f.round();
    if every < 1.0 || (every_f - every).abs() > 1e-6 * every_f {
        return Err(invalid(format!(
            "the recording interval dt·record_every = {interval:e} s of [simulation] is not a \
             whole multiple of {dt:e} s"
        )));
    }
    Ok(TimeSettings {
        dt,
        record_every: every as usize,
        ..time
    })
}

impl Setup {
    /// The simulation plant (`plant_n_d` overrides the config's resolution for BC-PHS models).
    pub fn plant(&self, plant_n_d: Option<usize>) -> Result<PlantModel, PipelineError> {
        build_plant(self, plant_n_d)
    }

    /// Time settings of the config's `[simulation]`, with an optional horizon override.
    pub fn time_settings(&self, horizon: Option<f64>) -> Result<TimeSettings, PipelineError> {
        let sim = self.simulation()?;
        Ok(TimeSettings {
            horizon: horizon.unwrap_or(sim.horizon),
            dt: sim.dt,
            record_every: sim.record_every,
        })
    }

    /// Runs scenario `name` of `[simulation.scenarios]` with the given designs.
    pub fn run_scenario(
        &self,
        plant: &PlantModel,
        set: &DesignSet,
        name: &str,
        time: Option<TimeSettings>,
    ) -> Result<SimOutcome, PipelineError> {
        self.run_scenario_tracking(plant, set, name, time, false)
    }

    /// [`Self::run_scenario`], with the inputs tracked on every integration step as well when
    /// `inputs` is set ([`SimOutcome::inputs`]: the peak control effort of a tune).
    pub fn run_scenario_tracking(
        &self,
        plant: &PlantModel,
        set: &DesignSet,
        name: &str,
        time: Option<TimeSettings>,
        inputs: bool,
    ) -> Result<SimOutcome, PipelineError> {
        let sim = self.simulation()?;
        let sc = named(
            &self.loaded,
            &sim.scenarios,
            name,
            "simulation.scenarios",
            "scenario",
        )?;
        let path = format!("simulation.scenarios.{name}");
        let time = match time {
            Some(t) => t,
            None => self.time_settings(sc.horizon)?,
        };
        let time = match sc.dt {
            None => time,
            Some(dt) => with_step(time, dt)
                .map_err(|m| err(&self.loaded, &format!("{path}.dt"), m.to_string()))?,
        };
        let started;
        let plant = match &sc.initial_state {
            None => plant,
            Some(init) => {
                started = started_at(&self.loaded, plant, init, &path)?;
                &started
            }
        };
        match sc.law {
            Law::Feedthrough => {
                let o = sc.observer.as_ref().ok_or_else(|| {
                    err(
                        &self.loaded,
                        &path,
                        "law = \"feedthrough\" needs `observer = \"NAME\"`",
                    )
                })?;
                let obs = named(
                    &self.loaded,
                    &set.observers,
                    o,
                    &format!("{path}.observer"),
                    "observer",
                )?;
                let obs = obs
                    .as_ref()
                    .map_err(|e| err(&self.loaded, &path, format!("observer `{o}` failed: {e}")))?;
                let observer =
                    Observer::luenberger(&self.design.phs, obs.gain.l.as_ref(), self.dc.as_ref())
                        .map_err(|e| located(&self.loaded, &path, e))?;
                let law = ControlLaw::FeedthroughOnly {
                    dc: self.dc.clone(),
                };
                self.simulate_tracking(plant, observer, &law, time, inputs)
                    .map_err(|e| located(&self.loaded, &path, e))
            }
            Law::Obsf => {
                let dn = sc.design.as_ref().ok_or_else(|| {
                    err(
                        &self.loaded,
                        &path,
                        "law = \"obsf\" needs `design = \"NAME\"`",
                    )
                })?;
                let d = named(
                    &self.loaded,
                    &set.designs,
                    dn,
                    &format!("{path}.design"),
                    "design",
                )?;
                let d = d
                    .as_ref()
                    .map_err(|e| err(&self.loaded, &path, format!("design `{dn}` failed: {e}")))?;
                let observer = Observer::from_controller(&d.controller, self.design.phs.b())
                    .map_err(|e| located(&self.loaded, &path, e))?;
                let law = ControlLaw::obsf(&d.controller);
                self.simulate_tracking(plant, observer, &law, time, inputs)
                    .map_err(|e| located(&self.loaded, &path, e))
            }
        }
    }

    /// Simulates the plant with an observer and a law; records every named output and its
    /// estimate, the inputs, outputs and the plant energy; computes the settling metrics.
    pub fn simulate(
        &self,
        plant: &PlantModel,
        observer: Observer,
        law: &ControlLaw,
        time: TimeSettings,
    ) -> Result<SimOutcome, PipelineError> {
        self.simulate_tracking(plant, observer, law, time, false)
    }

    /// [`Self::simulate`], tracking every input towards its equilibrium value as well when
    /// `inputs` is set.
    pub fn simulate_tracking(
        &self,
        plant: &PlantModel,
        observer: Observer,
        law: &ControlLaw,
        time: TimeSettings,
        inputs: bool,
    ) -> Result<SimOutcome, PipelineError> {
        let sim = self.simulation()?;
        let steps = self.step_plan(time)?;
        let t0 = Instant::now();
        let spec = |target: f64| SettlingSpec {
            target,
            band: Band::RelativeToInitial(sim.settle_band),
        };
        let traj = match plant {
            PlantModel::Linear {
                plant, outputs, x0, ..
            } => {
                let rec = linear_recording(&self.design, outputs, steps.record_every);
                let rec = self.track_settling(rec, sim, spec(sim.settle_target.unwrap_or(0.0)))?;
                let rec = track_inputs(rec, inputs, self.design.phs.m(), |_| Ok(0.0))?;
                self.simulate_linear(plant, x0, observer, law, &steps, &rec)?
            }
            PlantModel::Nonlinear { plant, x0 } => {
                let target = plant
                    .settle_target(&sim.settle_signal, sim.settle_target)
                    .map_err(|e| located(&self.loaded, "simulation.settle_signal", e))?;
                let rec = plant.recording(steps.record_every, add_io_probes);
                let rec = self.track_settling(rec, sim, spec(target))?;
                let rec = track_inputs(rec, inputs, plant.u.len(), |name| {
                    plant
                        .settle_target(name, None)
                        .map_err(|e| located(&self.loaded, "simulation", e))
                })?;
                let dxh0 = plant.observer_initial(sim.observer_initial);
                check_recording(&self.loaded, &steps, &rec)?;
                plant.simulate(observer, law, steps.dt, x0, &dxh0, steps.n_steps, &rec)?
            }
        };
        let seconds = t0.elapsed().as_secs_f64();
        // The settle signal is the only tracked probe: its metrics, on every step.
        let metrics = traj
            .metrics
            .first()
            .cloned()
            .ok_or_else(|| invalid("the simulator returned no metrics of the settle signal"))?;
        let inputs = traj.metrics[1..].to_vec();
        Ok(SimOutcome {
            trajectory: traj,
            metrics,
            inputs,
            horizon: time.horizon,
            dt: time.dt,
            seconds,
        })
    }

    /// The number of steps of `time`, checked (a whole number of positive steps, within the
    /// step limit, a recording interval of at least one step).
    fn step_plan(&self, time: TimeSettings) -> Result<StepPlan, PipelineError> {
        let TimeSettings {
            horizon,
            dt,
            record_every,
        } = time;
        if !(dt > 0.0 && dt.is_finite() && horizon > 0.0 && horizon.is_finite()) {
            return Err(err(
                &self.loaded,
                "simulation",
                format!("needs horizon > 0 and dt > 0, got {horizon:e}, {dt:e}"),
            ));
        }
        let steps_f = horizon / dt;
        let n_steps = steps_f.round() as usize;
        if n_steps == 0 || (steps_f - n_steps as f64).abs() > 1e-6 * steps_f {
            return Err(err(
                &self.loaded,
                "simulation.dt",
                format!("horizon {horizon:e} s is not a whole number of steps of {dt:e} s"),
            ));
        }
        let limits = Limits::from_env()?;
        limits
            .check(
                Limit::Steps,
                n_steps as f64,
                format!("horizon / dt = {horizon:e} s / {dt:e} s"),
            )
            .map_err(|e| err(&self.loaded, "simulation.horizon", e.to_string()))?;
        if record_every == 0 {
            return Err(err(&self.loaded, "simulation.record_every", "must be ≥ 1"));
        }
        Ok(StepPlan {
            dt,
            n_steps,
            record_every,
            limits,
        })
    }

    /// The linear plant in closed loop, recorded by `rec`.
    fn simulate_linear(
        &self,
        plant: &SparseLinearPlant,
        x0: &[f64],
        observer: Observer,
        law: &ControlLaw,
        steps: &StepPlan,
        rec: &Recording,
    ) -> Result<Trajectory, PipelineError> {
        let xh0 = vec![0.0; self.design.phs.n()];
        let lp = phs_sim::LinearClosedLoop::new(plant, observer, law, steps.dt)?;
        check_recording(&self.loaded, steps, rec)?;
        Ok(lp.simulate(x0, &xh0, steps.n_steps, &Reference::Zero, rec)?)
    }

    /// `rec` with the configured settle signal tracked towards `spec` on every integration
    /// step (settling time and overshoot do not depend on `record_every`); an unknown signal
    /// is an error naming the recorded ones.
    fn track_settling(
        &self,
        rec: Recording,
        sim: &SimulationConfig,
        spec: SettlingSpec,
    ) -> Result<Recording, PipelineError> {
        if !rec.probes.iter().any(|p| p.name == sim.settle_signal) {
            let names: Vec<_> = rec.probes.iter().map(|p| format!("`{}`", p.name)).collect();
            return Err(err(
                &self.loaded,
                "simulation.settle_signal",
                format!(
                    "no recorded signal `{}`; recorded: {}",
                    sim.settle_signal,
                    names.join(", ")
                ),
            ));
        }
        Ok(rec.track(sim.settle_signal.clone(), spec))
    }
}

/// The checked steps of a run and the limits in force.
pub(crate) struct StepPlan {
    /// Step [s].
    pub(crate) dt: f64,
    /// Number of steps.
    pub(crate) n_steps: usize,
    /// Decimation of the recording.
    pub(crate) record_every: usize,
    /// The resource limits (the recording is checked against them before the run).
    pub(crate) limits: Limits,
}

/// The recorded values (samples × (signals + time)) against the limit, before the run.
pub(crate) fn check_recording(
    loaded: &LoadedConfig,
    steps: &StepPlan,
    rec: &Recording,
) -> Result<(), PipelineError> {
    let samples = steps.n_steps / steps.record_every + 1;
    let signals = rec.probes.len() + 1;
    steps
        .limits
        .check(
            Limit::Recorded,
            samples as f64 * signals as f64,
            format!("{samples} samples × {signals} signals"),
        )
        .map_err(|e| err(loaded, "simulation.record_every", e.to_string()))
}

/// `rec` with each of the `m` inputs tracked towards its equilibrium value (`target(name)`) when
/// `on`, with an unbounded band (only the peak deviation and the integrals are read).
fn track_inputs(
    mut rec: Recording,
    on: bool,
    m: usize,
    target: impl Fn(&str) -> Result<f64, PipelineError>,
) -> Result<Recording, PipelineError> {
    if on {
        for j in 0..m {
            let name = input_name(j, m);
            let spec = SettlingSpec::unbounded(target(&name)?);
            rec = rec.track(name, spec);
        }
    }
    Ok(rec)
}

fn build_plant(s: &Setup, plant_n_d: Option<usize>) -> Result<PlantModel, PipelineError> {
    let loaded = &s.loaded;
    let sim = s.simulation()?;
    if let Some((_, pnd)) = resolutions(loaded) {
        return bcphs_plant(loaded, sim, plant_n_d.unwrap_or(pnd));
    }
    if let Some(plant) = &s.nonlinear {
        let x0 = plant.initial_state(loaded, sim)?;
        return Ok(PlantModel::Nonlinear {
            plant: plant.clone(),
            x0,
        });
    }
    linear_plant(s, sim)
}

/// The BC-PHS plant discretized with `n_d` elements, its output rows and its initial state
/// sampled from the configured profiles.
fn bcphs_plant(
    loaded: &LoadedConfig,
    sim: &SimulationConfig,
    n_d: usize,
) -> Result<PlantModel, PipelineError> {
    let ipath = "simulation.initial_state";
    let d = discretize_model(loaded, n_d)?.ok_or_else(|| invalid("not a BC-PHS model"))?;
    let plant = SparseLinearPlant::new(d.j(), d.r(), &d.q(), d.b())
        .map_err(|e| err(loaded, "model", e.to_string()))?;
    let x0 = match &sim.initial_state {
        InitialState::Profile(p) => {
            let vars = d.variables();
            if p.len() != vars.len() {
                return Err(err(
                    loaded,
                    ipath,
                    format!(
                        "profile has {} entries, the model has {} variables ({})",
                        p.len(),
                        vars.len(),
                        vars.iter()
                            .map(|v| v.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            let map = vars
                .iter()
                .zip(p)
                .map(|(v, c)| (v.name.clone(), c.clone()))
                .collect();
            d.sample_profiles(&map)
                .map_err(|e| err(loaded, ipath, e.to_string()))?
        }
        InitialState::Values(v) if v.len() == d.n() => v.clone(),
        _ => {
            return Err(err(
                loaded,
                ipath,
                format!(
                    "a BC-PHS model needs `profile = [...]` (or `values` with {} entries)",
                    d.n()
                ),
            ))
        }
    };
    let outputs = d
        .outputs()
        .iter()
        .map(|(k, r)| (k.clone(), vec![r.clone()]))
        .collect();
    Ok(PlantModel::Linear {
        plant: Box::new(plant),
        outputs,
        x0,
        n: d.n(),
    })
}

/// The linear model itself as the plant (dense, stored sparse), with the design model's output
/// rows.
fn linear_plant(s: &Setup, sim: &SimulationConfig) -> Result<PlantModel, PipelineError> {
    let loaded = &s.loaded;
    let ipath = "simulation.initial_state";
    let phs = &s.design.phs;
    let n = phs.n();
    let x0 = match &sim.initial_state {
        InitialState::Values(v) if v.len() == n => v.clone(),
        _ => {
            return Err(err(
                loaded,
                ipath,
                format!("a linear model needs `values = [...]` with {n} entries"),
            ))
        }
    };
    let outputs = s
        .design
        .outputs
        .iter()
        .map(|(k, m)| {
            (
                k.clone(),
                (0..m.nrows())
                    .map(|i| (0..n).map(|j| m[(i, j)]).collect())
                    .collect(),
            )
        })
        .collect();
    Ok(PlantModel::Linear {
        plant: Box::new(SparseLinearPlant::from_dense(phs)),
        outputs,
        x0,
        n,
    })
}

/// `plant` started from a scenario's own initial state (`{path}.initial_state`; nonlinear
/// plants only).
fn started_at(
    loaded: &LoadedConfig,
    plant: &PlantModel,
    init: &InitialState,
    path: &str,
) -> Result<PlantModel, PipelineError> {
    let key = format!("{path}.initial_state");
    match plant {
        PlantModel::Nonlinear { plant, .. } => Ok(PlantModel::Nonlinear {
            x0: plant.initial_state_at(loaded, init, &key)?,
            plant: plant.clone(),
        }),
        PlantModel::Linear { .. } => Err(err(
            loaded,
            &key,
            "a scenario's own initial state is only for nonlinear models ([model.mems], \
             [model.nonlinear]); linear models take [simulation].initial_state",
        )),
    }
}
