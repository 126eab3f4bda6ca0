//! The nonlinear plant of the pipeline — today the MEMS of eq. (15): its design model
//! (equilibrium and linearization), its plant and initial state, and its closed-loop
//! simulation around the equilibrium (Newton-solved discrete-gradient steps). The rest of the
//! pipeline reaches it through [`crate::model`] and [`crate::simulation`].

use std::collections::BTreeMap;

use faer::Mat;
use phs_core::nonlinear::NonlinearPhs;
use phs_examples::mems::{Mems, MemsEquilibrium, MemsParams};
use phs_sim::{
    ControlLaw, NewtonOptions, NonlinearClosedLoop, Observer, OperatingPoint, Probe, ProbeKind,
    Recording, Reference, Trajectory,
};

use crate::config::{InitialState, LoadedConfig, MemsConfig, ObserverInit, SimulationConfig};
use crate::error::PipelineError;
use crate::model::DesignModel;
use crate::pipeline::err;
use crate::simulation::{add_io_probes, check_recording, PlantModel, StepPlan};

/// The design model of `[model.mems]`: the MEMS of eq. (15), its equilibrium at `q_eq`
/// (checked against the printed values of `expect`), linearized (eq. (16)), with the state
/// rows `C_q`, `C_p`, `C_Q` as named outputs.
pub(crate) fn mems_design_model(
    loaded: &LoadedConfig,
    c: &MemsConfig,
) -> Result<(DesignModel, Option<(Mems, MemsEquilibrium)>), PipelineError> {
    let params = MemsParams {
        k1: c.k1,
        k2: c.k2,
        m: c.m,
        epsilon: c.epsilon,
        a_s: c.a_s,
        q_max: c.q_max,
        b: c.b,
        r: c.r,
    };
    let mems = Mems::new(params).map_err(|e| err(loaded, "model.mems", e.to_string()))?;
    let eq = mems
        .equilibrium(c.q_eq)
        .map_err(|e| err(loaded, "model.mems.q_eq", e.to_string()))?;
    if let Some(x) = &c.expect {
        for (field, printed, got) in [
            ("Q_eq", x.q_charge, eq.x[2]),
            ("u_eq", x.u_eq, eq.u),
            ("y_eq", x.y_eq, eq.y),
        ] {
            if let Some(p) = printed {
                if (got - p).abs() > x.rtol * p.abs() {
                    return Err(err(
                        loaded,
                        &format!("model.mems.expect.{field}"),
                        format!("the computed value {got:.6e} differs from {p:.6e} by more than rtol = {:e}", x.rtol),
                    ));
                }
            }
        }
    }
    let phs = mems
        .linearize(&eq)
        .map_err(|e| err(loaded, "model.mems", e.to_string()))?;
    let mut outputs = BTreeMap::new();
    for (i, nm) in ["C_q", "C_p", "C_Q"].iter().enumerate() {
        outputs.insert(
            nm.to_string(),
            Mat::from_fn(1, 3, |_, j| if i == j { 1.0 } else { 0.0 }),
        );
    }
    Ok((
        DesignModel {
            phs,
            outputs,
            discretized: None,
        },
        Some((mems, eq)),
    ))
}

/// The MEMS plant of a `[model.mems]` config: the model and its equilibrium, started from
/// `equilibrium_scale` (per component, times `x*`) or `values`.
pub(crate) fn mems_plant(
    loaded: &LoadedConfig,
    sim: &SimulationConfig,
    mems: &Mems,
    eq: &MemsEquilibrium,
) -> Result<PlantModel, PipelineError> {
    let ipath = "simulation.initial_state";
    let x0 = match &sim.initial_state {
        InitialState::EquilibriumScale(sc) if sc.len() == 3 => {
            (0..3).map(|i| sc[i] * eq.x[i]).collect()
        }
        InitialState::Values(v) if v.len() == 3 => v.clone(),
        _ => {
            return Err(err(
                loaded,
                ipath,
                "the MEMS needs `equilibrium_scale = [s_q, s_p, s_Q]` or `values = [q, p, Q]`",
            ))
        }
    };
    let x0: Vec<f64> = x0;
    mems.check_state(&x0)
        .map_err(|e| err(loaded, ipath, e.to_string()))?;
    Ok(PlantModel::Mems {
        mems: *mems,
        eq: *eq,
        x0,
    })
}

/// The nonlinear MEMS in closed loop around its equilibrium (the observer and the law act on
/// deviations): `q`, `p`, `Q` and their estimates, the input, output and plant energy are
/// recorded. Returns the trajectory and the settling target of the configured signal.
pub(crate) fn simulate_mems(
    loaded: &LoadedConfig,
    sim: &SimulationConfig,
    (mems, eq, x0): (&Mems, &MemsEquilibrium, &[f64]),
    observer: Observer,
    law: &ControlLaw,
    steps: &StepPlan,
) -> Result<(Trajectory, f64), PipelineError> {
    let mut rec = Recording::new(steps.record_every);
    for (i, nm) in ["q", "p", "Q"].iter().enumerate() {
        rec = rec.with(Probe::new(*nm, ProbeKind::PlantState(i)));
        let row: Vec<f64> = (0..3).map(|j| if i == j { 1.0 } else { 0.0 }).collect();
        rec = rec.with(Probe::observer(format!("{nm}_hat"), row, eq.x[i]));
    }
    rec = add_io_probes(rec, 1);
    let op = OperatingPoint::from_model(mems, eq.x.to_vec(), vec![eq.u])?;
    let p = &mems.params;
    let scales = vec![eq.x[0], (p.m * p.k1).sqrt() * eq.x[0], eq.x[2]];
    let opts = NewtonOptions {
        scales: Some(scales.clone()),
        observer_scales: Some(scales),
        ..Default::default()
    };
    let dxh0: Vec<f64> = match sim.observer_initial {
        ObserverInit::Equilibrium => vec![0.0; 3],
        ObserverInit::Zero => eq.x.iter().map(|v| -v).collect(),
    };
    let lp = NonlinearClosedLoop::new(mems, observer, law, op, steps.dt, opts)?;
    check_recording(loaded, steps, &rec)?;
    let tr = lp.simulate(x0, &dxh0, steps.n_steps, &Reference::Zero, &rec)?;
    let target = match sim.settle_signal.as_str() {
        "q" => eq.x[0],
        "p" => eq.x[1],
        "Q" => eq.x[2],
        "y" | "y0" => eq.y,
        "u" | "u0" => eq.u,
        _ => 0.0,
    };
    Ok((tr, target))
}
