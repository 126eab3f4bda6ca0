//! The sample-rate study of a scenario: for each sample time `h` and discretization, the
//! sampled-data loop of the config's linear plant and the design's discrete controller
//! ([`phs_sim::SampledLoop`]): the spectral radius of its one-period map (stability), its
//! settling time against the continuous loop's, and the largest `h` that keeps the loop stable
//! and within [`SETTLING_SLACK`] of the continuous settling time.

use std::collections::BTreeMap;

use phs_core::discrete::{discretize_certified, Method};
use phs_sim::sampled::one_period_spectral_radius;
use phs_sim::{Band, Metrics, SampledLoop, SettlingSpec};
use serde::{Deserialize, Serialize};

use crate::design::DesignSet;
use crate::error::PipelineError;
use crate::setup::Setup;
use crate::simulation::PlantModel;

/// Relative slack of the settling time against the continuous loop's (5 %).
pub const SETTLING_SLACK: f64 = 0.05;

/// One `(h, method)` of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SamplePoint {
    /// Sample time \[s\].
    pub h: f64,
    /// The discretization.
    pub method: Method,
    /// `ρ` of the one-period map (`None` when the controller could not be certified at `h`).
    pub spectral_radius: Option<f64>,
    /// Settling time of the sampled-data loop \[s\] (`None`: not settled, unstable or failed).
    pub settling_time: Option<f64>,
    /// Overshoot of the sampled-data loop (fraction of the initial deviation).
    pub overshoot: Option<f64>,
    /// Stable and settled within [`SETTLING_SLACK`] of the continuous loop.
    pub within_slack: bool,
    /// Why the point has no result (certificate failure, simulation error).
    pub error: Option<String>,
}

/// The study of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleStudy {
    /// The scenario.
    pub scenario: String,
    /// Its design.
    pub design: String,
    /// Settling time of the continuous loop \[s\].
    pub continuous_settling_time: Option<f64>,
    /// With a one-sample computation delay.
    pub delay: bool,
    /// Every point, by method then `h`.
    pub points: Vec<SamplePoint>,
    /// Per method, the largest `h` of the grid that is stable and within the slack (every
    /// smaller `h` of the grid too).
    pub largest_h: BTreeMap<String, Option<f64>>,
    /// Per method, the largest `h` of the grid with a stable loop (every smaller `h` too).
    pub largest_stable_h: BTreeMap<String, Option<f64>>,
    /// The plant is nonlinear: stability is that of its linearization (the design model) and
    /// no sampled-data simulation is run.
    pub linearized: bool,
}

/// The study of a nonlinear plant: the spectral radius of the one-period map of its
/// linearization `lin` only.
fn linearized_study(
    lin: &phs_sim::SparseLinearPlant,
    ctrl: &phs_core::PhController,
    scenario: &str,
    design: &str,
    hs: &[f64],
    methods: &[Method],
    delay: bool,
) -> SampleStudy {
    let (a, b, c) = (lin.a_dense(), lin.b_dense(), lin.c_dense());
    let mut points = Vec::new();
    for &method in methods {
        for &h in &sorted(hs) {
            let rho = discretize_certified(ctrl, h, method)
                .map_err(PipelineError::from)
                .and_then(|(dc, _)| {
                    Ok(one_period_spectral_radius(
                        a.as_ref(),
                        b.as_ref(),
                        c.as_ref(),
                        &dc,
                        delay,
                    )?)
                });
            points.push(SamplePoint {
                h,
                method,
                spectral_radius: rho.as_ref().ok().copied(),
                settling_time: None,
                overshoot: None,
                within_slack: false,
                error: rho.err().map(|e| e.to_string()),
            });
        }
    }
    let largest_stable_h = largest(&points, methods, |p| {
        p.spectral_radius.is_some_and(|r| r < 1.0)
    });
    SampleStudy {
        scenario: scenario.to_string(),
        design: design.to_string(),
        continuous_settling_time: None,
        delay,
        largest_h: methods
            .iter()
            .map(|m| (m.name().to_string(), None))
            .collect(),
        largest_stable_h,
        linearized: true,
        points,
    }
}

fn sorted(hs: &[f64]) -> Vec<f64> {
    let mut v = hs.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// Per method, the largest `h` such that `ok` holds at it and at every smaller `h`.
fn largest(
    points: &[SamplePoint],
    methods: &[Method],
    ok: impl Fn(&SamplePoint) -> bool,
) -> BTreeMap<String, Option<f64>> {
    methods
        .iter()
        .map(|m| {
            let mut best = None;
            for p in points.iter().filter(|p| p.method == *m) {
                if !ok(p) {
                    break;
                }
                best = Some(p.h);
            }
            (m.name().to_string(), best)
        })
        .collect()
}

/// What a sampled run needs of the scenario.
struct Case<'a> {
    plant: &'a phs_sim::SparseLinearPlant,
    row: Vec<f64>,
    x0: &'a [f64],
    spec: SettlingSpec,
    horizon: f64,
    dt: f64,
    signal: String,
}

fn run_point(
    case: &Case<'_>,
    ctrl: &phs_core::PhController,
    h: f64,
    method: Method,
    delay: bool,
) -> Result<(f64, Option<f64>, Option<f64>), PipelineError> {
    let (dc, _) = discretize_certified(ctrl, h, method)?;
    let p = case.plant;
    let (a, b, c) = (p.a_dense(), p.b_dense(), p.c_dense());
    let rho = one_period_spectral_radius(a.as_ref(), b.as_ref(), c.as_ref(), &dc, delay)?;
    if rho.is_nan() || rho >= 1.0 {
        return Ok((rho, None, None));
    }
    let dt = case.dt.min(h);
    let lp = SampledLoop::new(p, dc, dt, delay)?;
    let n_samples = (case.horizon / h).round() as usize;
    let traj = lp.simulate(
        case.x0,
        &vec![0.0; ctrl.n()],
        ctrl.qc(),
        n_samples,
        &[(case.signal.clone(), case.row.clone())],
    )?;
    let s = traj.signal(&case.signal).unwrap_or(&[]);
    let m = Metrics::compute(&case.signal, &traj.t, s, case.spec)?;
    Ok((rho, m.settling.time(), m.overshoot_fraction))
}

/// The study of `scenario` (an `obsf` scenario of a linear plant) over `hs` and `methods`.
pub fn sample_rate_study(
    setup: &Setup,
    set: &DesignSet,
    scenario: &str,
    hs: &[f64],
    methods: &[Method],
    delay: bool,
) -> Result<SampleStudy, PipelineError> {
    let sim = setup.simulation()?;
    let sc = sim.scenarios.get(scenario).ok_or_else(|| {
        PipelineError::invalid(format!(
            "no scenario `{scenario}` in [simulation.scenarios]"
        ))
    })?;
    let design = sc.design.clone().ok_or_else(|| {
        PipelineError::invalid(format!(
            "scenario `{scenario}` has no design (the study needs an obsf scenario)"
        ))
    })?;
    let outcome = match set.designs.get(&design) {
        Some(Ok(d)) => d,
        Some(Err(e)) => return Err(PipelineError::invalid(format!("design `{design}`: {e}"))),
        None => return Err(PipelineError::invalid(format!("no design `{design}`"))),
    };
    let plant = setup.plant(None)?;
    let PlantModel::Linear {
        plant: lp,
        outputs,
        x0,
        ..
    } = &plant
    else {
        // A nonlinear plant: the one-period map of its linearization (the design model) only.
        let lin = phs_sim::SparseLinearPlant::from_dense(&setup.design.phs);
        return Ok(linearized_study(
            &lin,
            &outcome.controller,
            scenario,
            &design,
            hs,
            methods,
            delay,
        ));
    };
    let rows = outputs.get(&sim.settle_signal).ok_or_else(|| {
        PipelineError::invalid(format!("no output `{}` of the plant", sim.settle_signal))
    })?;
    let continuous = setup.run_scenario(&plant, set, scenario, None)?;
    let cont_ts = continuous.metrics.settling.time();
    let case = Case {
        plant: lp,
        row: rows[0].clone(),
        x0,
        spec: SettlingSpec {
            target: 0.0,
            band: Band::RelativeToInitial(sim.settle_band),
        },
        horizon: sc.horizon.unwrap_or(sim.horizon),
        dt: sc.dt.unwrap_or(sim.dt),
        signal: sim.settle_signal.clone(),
    };
    let mut points = Vec::new();
    for &method in methods {
        for h in sorted(hs) {
            points.push(match run_point(&case, &outcome.controller, h, method, delay) {
                Ok((rho, ts, os)) => SamplePoint {
                    h,
                    method,
                    spectral_radius: Some(rho),
                    settling_time: ts,
                    overshoot: os,
                    within_slack: rho < 1.0
                        && matches!((ts, cont_ts), (Some(t), Some(c)) if t <= c * (1.0 + SETTLING_SLACK)),
                    error: None,
                },
                Err(e) => SamplePoint {
                    h,
                    method,
                    spectral_radius: None,
                    settling_time: None,
                    overshoot: None,
                    within_slack: false,
                    error: Some(e.to_string()),
                },
            });
        }
    }
    let largest_h = largest(&points, methods, |p| p.within_slack);
    let largest_stable_h = largest(&points, methods, |p| {
        p.spectral_radius.is_some_and(|r| r < 1.0)
    });
    Ok(SampleStudy {
        scenario: scenario.to_string(),
        design,
        continuous_settling_time: cont_ts,
        delay,
        points,
        largest_h,
        largest_stable_h,
        linearized: false,
    })
}
