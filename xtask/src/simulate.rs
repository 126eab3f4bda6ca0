//! `simulate`: the scenarios of a config (CSV series and metrics JSON per scenario).

use std::path::Path;
use std::process::ExitCode;

use phs_pipeline::design::DesignSet;
use phs_pipeline::io::{write_atomic, write_json};
use phs_pipeline::metrics::sim_metrics;
use phs_pipeline::metrics::MetricSet;
use phs_pipeline::setup::Setup;
use phs_pipeline::simulation::SimOutcome;
use phs_sim::metrics::Metrics;
use serde::Serialize;

use crate::common::{design_options, load};
use crate::error::CliError;
use crate::report;
use phs_pipeline::PipelineError;

/// Rebuilds a design set from a `design --out` file, checked against the config's model.
pub(crate) fn set_from_file(setup: &Setup, path: &Path) -> Result<DesignSet, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io("read", path, e))?;
    Ok(phs_pipeline::design_file::read_designs(
        setup,
        &text,
        &path.display().to_string(),
    )?)
}

pub(crate) fn write_scenario(dir: &Path, name: &str, sim: &SimOutcome) -> Result<(), CliError> {
    write_atomic(
        &dir.join(format!("{name}.csv")),
        sim.trajectory.to_csv().as_bytes(),
    )?;
    let file = ScenarioMetrics {
        scenario: name,
        metrics: &sim.metrics,
        summary: sim_metrics(sim),
        horizon: sim.horizon,
        dt: sim.dt,
        sim_seconds: sim.seconds,
    };
    Ok(write_json(
        &dir.join(format!("{name}.metrics.json")),
        &file,
    )?)
}

/// The `NAME.metrics.json` file of a simulated scenario.
#[derive(Serialize)]
struct ScenarioMetrics<'a> {
    scenario: &'a str,
    metrics: &'a Metrics,
    summary: MetricSet,
    horizon: f64,
    dt: f64,
    sim_seconds: f64,
}

pub(crate) fn cmd_simulate(
    config: &Path,
    design: Option<&Path>,
    out: &Path,
    only: &[String],
) -> Result<ExitCode, CliError> {
    let setup = load(config)?;
    let sim = setup.simulation()?;
    let names: Vec<String> = if only.is_empty() {
        sim.scenarios.keys().cloned().collect()
    } else {
        only.to_vec()
    };
    let set = match design {
        Some(p) => set_from_file(&setup, p)?,
        None => setup.design_for(&names, &design_options(None))?,
    };
    let names = match design {
        Some(p) if only.is_empty() => servable(&setup, &set, names, p)?,
        _ => names,
    };
    let plant = setup.plant(None)?;
    let mut code = ExitCode::SUCCESS;
    for name in &names {
        match setup.run_scenario(&plant, &set, name, None) {
            Ok(s) => {
                write_scenario(out, name, &s)?;
                println!("{name}: {} ({:.2} s)", report::settling_text(&s), s.seconds);
            }
            Err(e) => {
                eprintln!("{name}: FAILED: {e}");
                code = ExitCode::from(2);
            }
        }
    }
    Ok(code)
}

/// The scenarios of `names` that the design file `file` can serve (an `obsf` scenario needs its
/// design in the file, a `feedthrough` one its observer); each other one is noted on stderr.
/// An error when none can be served.
fn servable(
    setup: &Setup,
    set: &DesignSet,
    names: Vec<String>,
    file: &Path,
) -> Result<Vec<String>, CliError> {
    let sim = setup.simulation()?;
    let held: Vec<String> = set.designs.keys().map(|k| format!("`{k}`")).collect();
    let mut keep = Vec::new();
    for name in names {
        let Some(sc) = sim.scenarios.get(&name) else {
            keep.push(name);
            continue;
        };
        let missing = match (&sc.design, &sc.observer) {
            (Some(d), _) if !set.designs.contains_key(d) => Some(format!("design `{d}`")),
            (None, Some(o)) if !set.observers.contains_key(o) => Some(format!("observer `{o}`")),
            _ => None,
        };
        match missing {
            Some(what) => eprintln!(
                "{name}: skipped: its {what} is not in {} (the file holds the designs {}); pass \
                 `--scenario NAME` to choose scenarios",
                file.display(),
                held.join(", ")
            ),
            None => keep.push(name),
        }
    }
    if keep.is_empty() {
        return Err(PipelineError::file(
            file,
            format!(
                "serves none of the config's scenarios (the file holds the designs {}); run \
                 `design` with this config, or pass `--scenario NAME`",
                held.join(", ")
            ),
        )
        .into());
    }
    Ok(keep)
}
