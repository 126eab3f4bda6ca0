//! The analytic centre makes the closed loop independent of the SDP backend: the same config
//! solved on Clarabel and on the structured backend gives the same designs and the same
//! settling times (to 0.1 %).

use phs_integration_tests::{default_config, set_solver, small};
use phs_lmi::design::DesignOptions;
use phs_pipeline::config::SolverChoice;
use phs_pipeline::load::with_param;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::setup::Setup;

/// The settling time of each scenario.
fn settle(loaded: LoadedConfig, scenarios: &[&str]) -> Vec<f64> {
    let setup = Setup::new(loaded).unwrap();
    let names: Vec<String> = scenarios.iter().map(|s| s.to_string()).collect();
    let set = setup.design_for(&names, &DesignOptions::default()).unwrap();
    let plant = setup.plant(None).unwrap();
    scenarios
        .iter()
        .map(|sc| {
            let sim = setup.run_scenario(&plant, &set, sc, None).unwrap();
            sim.metrics
                .settling
                .time()
                .unwrap_or_else(|| panic!("{sc}: {:?}", sim.metrics.settling))
        })
        .collect()
}

fn assert_same(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let e = (x - y).abs() / y;
        eprintln!(
            "{what} scenario {i}: settling {x:.6} s (clarabel) vs {y:.6} s (structured), rel {e:.2e}"
        );
        assert!(e <= 1e-3, "{what} scenario {i}: {x} vs {y}");
    }
}

#[test]
fn beam_settling_times_agree_across_backends() {
    // The paper's tables; the 400-state plant replaced by 120 states and dt = 1 ms (15 000
    // steps) to keep the test short; the designs (n = 40) are the paper's.
    let mut structured = default_config("timoshenko");
    for (path, value) in [
        ("model.timoshenko.plant_n_d", 30.0),
        ("simulation.dt", 1e-3),
        ("simulation.record_every", 10.0),
    ] {
        structured = with_param(&structured, path, value).unwrap();
    }
    let mut clarabel = structured.clone();
    assert_eq!(
        set_solver(&mut structured, Some(SolverChoice::Structured)),
        3
    );
    assert_eq!(set_solver(&mut clarabel, Some(SolverChoice::Clarabel)), 3);
    let scen = ["obsf_lmi", "obsf_lqe"];
    let s = settle(structured, &scen);
    let c = settle(clarabel, &scen);
    assert_same(&c, &s, "beam");
}

#[test]
fn small_system_settling_times_agree_across_backends() {
    let mut clarabel = small();
    let mut structured = clarabel.clone();
    assert_eq!(set_solver(&mut clarabel, Some(SolverChoice::Clarabel)), 2);
    assert_eq!(
        set_solver(&mut structured, Some(SolverChoice::Structured)),
        2
    );
    let s = settle(structured, &["obsf_lmi"]);
    let c = settle(clarabel, &["obsf_lmi"]);
    assert_same(&c, &s, "small");
}
