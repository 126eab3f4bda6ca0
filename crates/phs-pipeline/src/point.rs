//! One point of a study (a sweep point, a tune evaluation): the config with the point's
//! parameters set, what the scenario needs designed (certified), the scenario simulated, and its
//! result as the study's records store it. [`StudyBase`] is what all points of a study share.

use std::collections::BTreeMap;

use phs_lmi::design::DesignOptions;
use serde::{Deserialize, Serialize};

use crate::design::{DesignSet, ObserverOutcome, RelaxInfo};
use crate::error::PipelineError;
use crate::load::with_param;
use crate::loaded::LoadedConfig;
use crate::measure::{Measured, VariantResult};
use crate::metrics::{design_metrics, sim_metrics, MetricSet};
use crate::setup::Setup;
use crate::simulation::SimOutcome;

/// Observers by name, each certified or its error (as [`DesignSet::observers`]).
pub type Observers = BTreeMap<String, Result<ObserverOutcome, PipelineError>>;

/// The result of one sweep or tune point (`result` of its JSON-lines record).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PointResult {
    /// The scenario's flat metrics ([`crate::metrics::sim_metrics`]).
    pub metrics: MetricSet,
    /// Settling time \[s\], if the loop settled within the horizon.
    pub settling_time: Option<f64>,
    /// The certificate margins of the scenario's design (empty for a feedthrough scenario).
    #[serde(deserialize_with = "crate::json::named_numbers_or_nan")]
    pub design: BTreeMap<String, f64>,
    /// The design's relax details, if its feedback has `relax = true`.
    pub relax: Option<RelaxInfo>,
    /// The settling signal's name.
    pub signal: String,
    /// Recorded times \[s\].
    #[serde(deserialize_with = "crate::json::numbers_or_nan")]
    pub t: Vec<f64>,
    /// The settling signal at `t`.
    #[serde(deserialize_with = "crate::json::numbers_or_nan")]
    pub s: Vec<f64>,
    /// Wall time of the simulation \[s\].
    pub sim_seconds: f64,
    /// What a tune measured (tune points only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tune: Option<Measured>,
    /// What a robust tune measured on the point's neighbours and plant variants.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<VariantResult>,
}

/// What every point of a study shares: the config made ready, the observers designed on it
/// (re-used at a point whose observer inputs are those of the base), the scenario run at every
/// point and the design options.
#[derive(Debug, Clone)]
pub struct StudyBase<'a> {
    /// The config made ready.
    pub setup: &'a Setup,
    /// Observers designed on the base config.
    pub observers: Observers,
    /// The scenario designed and simulated at every point.
    pub scenario: String,
    /// The design options of every point.
    pub options: DesignOptions,
}

impl<'a> StudyBase<'a> {
    /// The base of a study of `scenario` on `setup`, with the scenario's observer designed once
    /// (if that design fails, its error is kept and every point designs its own observer).
    pub fn new(
        setup: &'a Setup,
        scenario: &str,
        options: DesignOptions,
    ) -> Result<Self, PipelineError> {
        let (obs, _) = setup.scenario_needs(scenario)?;
        let observers = [(obs.clone(), setup.design_observer(&obs, &options))]
            .into_iter()
            .collect();
        Ok(Self::with_observers(setup, observers, scenario, options))
    }

    /// The base of a study whose observers are designed already (all of a config's, say).
    pub fn with_observers(
        setup: &'a Setup,
        observers: Observers,
        scenario: &str,
        options: DesignOptions,
    ) -> Self {
        StudyBase {
            setup,
            observers,
            scenario: scenario.to_string(),
            options,
        }
    }

    /// The point `(path, value), …` (each set on the base config in turn): its metrics, design
    /// margins and settling signal. Errors start with the point (`at PATH = VALUE, …:`).
    pub fn point(&self, point: &[(String, f64)]) -> Result<PointResult, PipelineError> {
        let at = |e: PipelineError| PipelineError::AtPoint {
            point: point.to_vec(),
            source: Box::new(e),
        };
        let mut loaded = self.setup.loaded.clone();
        for (param, value) in point {
            loaded = with_param(&loaded, param, *value).map_err(|e| at(e.into()))?;
        }
        self.run(loaded).map(|r| r.result()).map_err(at)
    }

    /// Designs what the scenario needs on `loaded` (re-using the base's observer when its
    /// inputs did not change) and simulates it on the configured plant.
    pub fn run(&self, loaded: LoadedConfig) -> Result<PointRun, PipelineError> {
        let setup = Setup::new(loaded)?;
        let (obs_name, design_name) = setup.scenario_needs(&self.scenario)?;
        let obs = match self.reusable_observer(&setup, &obs_name) {
            Some(o) => o,
            None => setup.design_observer(&obs_name, &self.options)?,
        };
        let mut observers = BTreeMap::new();
        observers.insert(obs_name, Ok(obs));
        let designs = match &design_name {
            Some(d) => setup.design_some(&observers, std::slice::from_ref(d), &self.options),
            None => BTreeMap::new(),
        };
        let set = DesignSet { observers, designs };
        let plant = setup.plant(None)?;
        let sim = setup.run_scenario_tracking(&plant, &set, &self.scenario, None, true)?;
        Ok(PointRun {
            set,
            design: design_name,
            sim,
            setup,
        })
    }

    /// The base's certified observer `name`, if `setup` gives it the same inputs (model, `D_c`,
    /// the observer's table).
    fn reusable_observer(&self, setup: &Setup, name: &str) -> Option<ObserverOutcome> {
        let (a, b) = (&self.setup.loaded.config, &setup.loaded.config);
        let same = a.observer.contains_key(name)
            && a.model == b.model
            && a.dc == b.dc
            && a.observer.get(name) == b.observer.get(name);
        if !same {
            return None;
        }
        self.observers.get(name)?.as_ref().ok().cloned()
    }
}

/// One design + simulation of a scenario on a modified config (a sweep or tune point).
#[derive(Debug, Clone)]
pub struct PointRun {
    /// The designs the scenario needed (certified, or the design's error).
    pub set: DesignSet,
    /// The scenario's OBSF design, if it has one.
    pub design: Option<String>,
    /// The simulation (with the inputs tracked: [`SimOutcome::inputs`]).
    pub sim: SimOutcome,
    /// The modified config made ready (a tune's plant variants start from it).
    pub setup: Setup,
}

impl PointRun {
    /// The certificate margins of the scenario's design (empty for a feedthrough scenario).
    pub fn margins(&self) -> BTreeMap<String, f64> {
        match self.design.as_ref().and_then(|d| self.set.designs.get(d)) {
            Some(Ok(d)) => design_metrics(d),
            _ => BTreeMap::new(),
        }
    }

    /// Metrics, design margins, relax details and the settling signal, as a sweep stores them
    /// (no tune measurements).
    pub fn result(&self) -> PointResult {
        let sim = &self.sim;
        let relax = match self.design.as_ref().and_then(|d| self.set.designs.get(d)) {
            Some(Ok(d)) => d.params.relax,
            _ => None,
        };
        let signal = &sim.metrics.signal;
        PointResult {
            metrics: sim_metrics(sim),
            settling_time: sim.metrics.settling.time(),
            design: self.margins(),
            relax,
            signal: signal.clone(),
            t: sim.trajectory.t.clone(),
            s: sim.trajectory.signal(signal).unwrap_or(&[]).to_vec(),
            sim_seconds: sim.seconds,
            tune: None,
            variants: Vec::new(),
        }
    }
}
