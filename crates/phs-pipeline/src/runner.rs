//! Higher-level runs shared by `cargo xtask` and the integration tests: one sweep point, the
//! regression measurement, and flat metrics of scenarios.

use std::collections::BTreeMap;

use phs_lmi::design::DesignOptions;
use serde::{Deserialize, Serialize};

use crate::config::{with_param, Law, LoadedConfig};
use crate::error::PipelineError;
use crate::pipeline::{
    design_metrics, named, DesignSet, ObserverOutcome, RelaxInfo, Setup, SimOutcome, TimeSettings,
};
use crate::regress::{MetricSet, MetricValue, Metrics as BaselineMetrics};
use crate::tune::{Measured, VariantResult};

/// The result of one sweep or tune point (`result` of its JSON-lines record).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PointResult {
    /// The scenario's flat metrics ([`sim_metrics`]).
    pub metrics: MetricSet,
    /// Settling time \[s\], if the loop settled within the horizon.
    pub settling_time: Option<f64>,
    /// The certificate margins of the scenario's design (empty for a feedthrough scenario).
    #[serde(deserialize_with = "crate::io::named_numbers_or_nan")]
    pub design: BTreeMap<String, f64>,
    /// The design's relax details, if its feedback has `relax = true`.
    pub relax: Option<RelaxInfo>,
    /// The settling signal's name.
    pub signal: String,
    /// Recorded times \[s\].
    #[serde(deserialize_with = "crate::io::numbers_or_nan")]
    pub t: Vec<f64>,
    /// The settling signal at `t`.
    #[serde(deserialize_with = "crate::io::numbers_or_nan")]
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

/// Flat metrics of a simulated scenario.
pub fn sim_metrics(s: &SimOutcome) -> MetricSet {
    let m = &s.metrics;
    let mut out = BTreeMap::new();
    let settled = m.settling.time();
    out.insert("settled".into(), MetricValue::Flag(settled.is_some()));
    if let Some(t) = settled {
        out.insert("settling_time".into(), MetricValue::Number(t));
    }
    if let Some(o) = m.overshoot_fraction {
        out.insert("overshoot".into(), MetricValue::Number(o));
    }
    let dev0 = (m.initial - m.spec.target).abs();
    if dev0 > 0.0 {
        out.insert(
            "final_deviation_rel".into(),
            MetricValue::Number((m.final_value - m.spec.target).abs() / dev0),
        );
    }
    out
}

/// The observer and design a scenario needs (`(observer, Some(design))` for OBSF).
pub fn scenario_needs(
    setup: &Setup,
    scenario: &str,
) -> Result<(String, Option<String>), PipelineError> {
    let loaded = &setup.loaded;
    let sim = setup.simulation()?;
    let sc = named(
        loaded,
        &sim.scenarios,
        scenario,
        "simulation.scenarios",
        "scenario",
    )?;
    let path = format!("simulation.scenarios.{scenario}");
    match sc.law {
        Law::Feedthrough => {
            let o = sc.observer.clone().ok_or_else(|| {
                PipelineError::from(loaded.error(&path, "law = \"feedthrough\" needs `observer`"))
            })?;
            Ok((o, None))
        }
        Law::Obsf => {
            let d = sc.design.clone().ok_or_else(|| {
                PipelineError::from(loaded.error(&path, "law = \"obsf\" needs `design`"))
            })?;
            let dc = named(
                loaded,
                &loaded.config.designs,
                &d,
                &format!("{path}.design"),
                "design",
            )?;
            Ok((dc.observer.clone(), Some(d)))
        }
    }
}

/// Designs only what the given scenarios need.
pub fn design_for(
    setup: &Setup,
    scenarios: &[String],
    opts: &DesignOptions,
) -> Result<DesignSet, PipelineError> {
    let mut obs = Vec::new();
    let mut des = Vec::new();
    for s in scenarios {
        let (o, d) = scenario_needs(setup, s)?;
        if !obs.contains(&o) {
            obs.push(o);
        }
        if let Some(d) = d {
            if !des.contains(&d) {
                des.push(d);
            }
        }
    }
    use rayon::prelude::*;
    let observers: BTreeMap<String, Result<ObserverOutcome, PipelineError>> = obs
        .par_iter()
        .map(|n| (n.clone(), setup.design_observer(n, opts)))
        .collect();
    let designs = setup.design_some(&observers, &des, opts);
    Ok(DesignSet { observers, designs })
}

fn same_observer_inputs(a: &LoadedConfig, b: &LoadedConfig, observer: &str) -> bool {
    let (a, b) = (&a.config, &b.config);
    a.observer.contains_key(observer)
        && a.model == b.model
        && a.dc == b.dc
        && a.observer.get(observer) == b.observer.get(observer)
}

/// Evaluates one sweep point: sets `param = value`, re-designs what `scenario` needs (re-using `base_observers` when the observer's inputs did not change),
/// simulates, and returns metrics, design margins and the settling signal.
pub fn sweep_point(
    base: &Setup,
    base_observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    scenario: &str,
    param: &str,
    value: f64,
    opts: &DesignOptions,
) -> Result<PointResult, PipelineError> {
    let point = [(param.to_string(), value)];
    sweep_point_at(base, base_observers, scenario, &point, opts)
}

/// [`sweep_point`] at a point of several parameters (each `(path, value)` set in turn); errors
/// start with the point (`at PATH = VALUE, …:`).
pub fn sweep_point_at(
    base: &Setup,
    base_observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    scenario: &str,
    point: &[(String, f64)],
    opts: &DesignOptions,
) -> Result<PointResult, PipelineError> {
    let at = |e: PipelineError| PipelineError::AtPoint {
        point: point.to_vec(),
        source: Box::new(e),
    };
    let mut loaded = base.loaded.clone();
    for (param, value) in point {
        loaded = with_param(&loaded, param, *value).map_err(|e| at(e.into()))?;
    }
    point_run(base, base_observers, loaded, scenario, opts)
        .map(|r| r.result())
        .map_err(at)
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

/// Designs what `scenario` needs on `loaded` (re-using `base_observers` when the observer's
/// inputs did not change) and simulates it on the configured plant.
pub fn point_run(
    base: &Setup,
    base_observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    loaded: LoadedConfig,
    scenario: &str,
    opts: &DesignOptions,
) -> Result<PointRun, PipelineError> {
    let setup = Setup::new(loaded)?;
    let (obs_name, design_name) = scenario_needs(&setup, scenario)?;
    let mut observers = BTreeMap::new();
    let reuse = same_observer_inputs(&base.loaded, &setup.loaded, &obs_name)
        .then(|| {
            base_observers
                .get(&obs_name)
                .and_then(|r| r.as_ref().ok())
                .cloned()
        })
        .flatten();
    let obs = match reuse {
        Some(o) => o,
        None => setup.design_observer(&obs_name, opts)?,
    };
    observers.insert(obs_name.clone(), Ok(obs));
    let designs = match &design_name {
        Some(d) => setup.design_some(&observers, std::slice::from_ref(d), opts),
        None => BTreeMap::new(),
    };
    let set = DesignSet { observers, designs };
    let plant = setup.plant(None)?;
    let sim = setup.run_scenario_tracking(&plant, &set, scenario, None, true)?;
    Ok(PointRun {
        set,
        design: design_name,
        sim,
        setup,
    })
}

/// Recomputes the designs and closed loops of `[regress]` (fixed horizon, step and plant
/// resolution) and returns their flat metrics keyed by `scenario.NAME` / `design.NAME`.
pub fn regress_measure(
    setup: &Setup,
    opts: &DesignOptions,
) -> Result<BaselineMetrics, PipelineError> {
    let loaded = &setup.loaded;
    let rc = loaded.config.regress.as_ref().ok_or_else(|| {
        PipelineError::from(loaded.error("regress", "the config has no [regress] table"))
    })?;
    let set = design_for(setup, &rc.scenarios, opts)?;
    let plant = setup.plant(rc.plant_n_d)?;
    let time = TimeSettings {
        horizon: rc.horizon,
        dt: rc.dt,
        record_every: 1,
    };
    let mut per = BTreeMap::new();
    // A failed design or scenario is a metric too (`status = "failed"`): if it starts (or
    // stops) failing, that is a drift.
    let status = |ok: bool| MetricValue::Text(if ok { "ok" } else { "failed" }.into());
    for (name, d) in &set.designs {
        let mut m = MetricSet::new();
        if let Ok(d) = d {
            m = design_metrics(d)
                .into_iter()
                .map(|(k, v)| (k, MetricValue::Number(v)))
                .collect();
        }
        if let Err(e) = d {
            eprintln!("regress: design `{name}` failed: {e}");
        }
        m.insert("status".into(), status(d.is_ok()));
        per.insert(format!("design.{name}"), m);
    }
    use rayon::prelude::*;
    let sims: Vec<(String, Result<SimOutcome, PipelineError>)> = rc
        .scenarios
        .par_iter()
        .map(|s| (s.clone(), setup.run_scenario(&plant, &set, s, Some(time))))
        .collect();
    for (s, r) in sims {
        let mut m = r.as_ref().map(sim_metrics).unwrap_or_default();
        if let Err(e) = &r {
            eprintln!("regress: scenario `{s}` failed: {e}");
        }
        m.insert("status".into(), status(r.is_ok()));
        per.insert(format!("scenario.{s}"), m);
    }
    let mut out = BTreeMap::new();
    out.insert(loaded.config.name.clone(), per);
    Ok(out)
}
