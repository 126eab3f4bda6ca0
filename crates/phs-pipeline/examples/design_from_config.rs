//! Designs, certifies and simulates every design and scenario of a config, as `cargo xtask
//! design` and `cargo xtask simulate` do, and prints the certified margins and settling times.
//!
//! ```text
//! cargo run -p phs-pipeline --example design_from_config -- configs/mems.toml
//! ```
//!
//! Without an argument it runs `tests/data/small.toml` (a damped 4-state mass-spring chain).

use std::path::PathBuf;
use std::process::ExitCode;

use phs_lmi::design::DesignOptions;
use phs_pipeline::load::load_config;
use phs_pipeline::metrics::design_metrics;
use phs_pipeline::setup::Setup;
use phs_pipeline::PipelineError;

fn main() -> ExitCode {
    let path = std::env::args_os().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/small.toml"),
        PathBuf::from,
    );
    match run(&path) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(path: &std::path::Path) -> Result<(), PipelineError> {
    let setup = Setup::new(load_config(path)?)?;
    let phs = &setup.design.phs;
    println!(
        "{}: n = {} states, m = {} inputs",
        path.display(),
        phs.n(),
        phs.m()
    );
    let set = setup.design_all(&DesignOptions::default());
    for (name, d) in &set.designs {
        match d {
            Ok(d) => {
                let m = design_metrics(d);
                println!(
                    "design {name}: certified, error-dynamics margin {:.4e} 1/s, |K| = {:.4e}",
                    m["margin.error_dynamics"], m["norm_K"]
                );
            }
            Err(e) => println!("design {name}: {e}"),
        }
    }
    let Some(sim) = &setup.loaded.config.simulation else {
        return Ok(());
    };
    let plant = setup.plant(None)?;
    for scenario in sim.scenarios.keys() {
        match setup.run_scenario(&plant, &set, scenario, None) {
            Ok(run) => match run.metrics.settling.time() {
                Some(t) => println!(
                    "scenario {scenario}: {} settles at {t:.4} s",
                    run.metrics.signal
                ),
                None => println!(
                    "scenario {scenario}: {} does not settle",
                    run.metrics.signal
                ),
            },
            Err(e) => println!("scenario {scenario}: {e}"),
        }
    }
    Ok(())
}
