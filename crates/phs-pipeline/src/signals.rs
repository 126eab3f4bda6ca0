//! The signals a closed-loop simulation records: for a linear plant each named output row and
//! its estimate `NAME_hat`, for a nonlinear one each state and its estimate; then the inputs
//! `u`, outputs `y` (`u0`, `y0`, … for m > 1) and the plant energy `H`. The settle signal of a
//! config must be one of them, which is checked when the config is made ready.

use std::collections::BTreeMap;

use phs_sim::{Probe, ProbeKind, Recording};

use crate::error::PipelineError;
use crate::loaded::{err, LoadedConfig};
use crate::model::DesignModel;
use crate::nonlinear_plant::NonlinearPlant;

/// The recording of a linear plant with output rows `outputs` (k rows of n each, by name):
/// every row and, where the design model has the same output, its estimate; then the inputs,
/// outputs and the plant energy.
pub fn linear_recording(
    design: &DesignModel,
    outputs: &BTreeMap<String, Vec<Vec<f64>>>,
    record_every: usize,
) -> Recording {
    let nd = design.phs.n();
    let mut rec = Recording::new(record_every);
    for (name, rows) in outputs {
        let drows = design.outputs.get(name);
        for (i, row) in rows.iter().enumerate() {
            let nm = if rows.len() == 1 {
                name.clone()
            } else {
                format!("{name}_{i}")
            };
            rec = rec.with(Probe::plant(nm.clone(), row.clone()));
            if let Some(dr) = drows {
                let drow: Vec<f64> = (0..nd).map(|j| dr[(i, j)]).collect();
                rec = rec.with(Probe::observer(format!("{nm}_hat"), drow, 0.0));
            }
        }
    }
    add_io_probes(rec, design.phs.m())
}

/// The name of input `j` of `m` in the recording (`u`, or `u0`, `u1`, …).
pub fn input_name(j: usize, m: usize) -> String {
    if m == 1 {
        "u".into()
    } else {
        format!("u{j}")
    }
}

/// `rec` with the inputs `u`, outputs `y` (`u0`, `y0`, … for `m > 1`) and the plant energy `H`.
pub fn add_io_probes(mut rec: Recording, m: usize) -> Recording {
    for j in 0..m {
        let sfx = if m == 1 { String::new() } else { j.to_string() };
        rec = rec.with(Probe::new(input_name(j, m), ProbeKind::Input(j)));
        rec = rec.with(Probe::new(format!("y{sfx}"), ProbeKind::Output(j)));
    }
    rec.with(Probe::new("H", ProbeKind::PlantEnergy))
}

/// The names of the signals a simulation of a config with this design model (and nonlinear
/// plant) records and can track.
pub fn trackable_signals(design: &DesignModel, nonlinear: Option<&NonlinearPlant>) -> Vec<String> {
    let names = match nonlinear {
        Some(plant) => plant.recording(1, add_io_probes).probes,
        None => {
            let outputs = design
                .outputs
                .iter()
                .map(|(k, m)| {
                    let rows = (0..m.nrows())
                        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
                        .collect();
                    (k.clone(), rows)
                })
                .collect();
            linear_recording(design, &outputs, 1).probes
        }
    };
    names.into_iter().map(|p| p.name).collect()
}

/// `[simulation].settle_signal` is one of [`trackable_signals`], so a misspelling is a config
/// error before any design or simulation (with the closest name proposed).
pub fn check_settle_signal(
    loaded: &LoadedConfig,
    design: &DesignModel,
    nonlinear: Option<&NonlinearPlant>,
) -> Result<(), PipelineError> {
    let Some(sim) = &loaded.config.simulation else {
        return Ok(());
    };
    let names = trackable_signals(design, nonlinear);
    if names.contains(&sim.settle_signal) {
        return Ok(());
    }
    let closest = names
        .iter()
        .min_by_key(|n| strsim::levenshtein(n, &sim.settle_signal))
        .map(|n| format!("did you mean `{n}`? "))
        .unwrap_or_default();
    let listed: Vec<_> = names.iter().map(|n| format!("`{n}`")).collect();
    Err(err(
        loaded,
        "simulation.settle_signal",
        format!(
            "no signal `{}` is recorded; {closest}the recorded signals are {}",
            sim.settle_signal,
            listed.join(", ")
        ),
    ))
}
