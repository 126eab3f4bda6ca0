//! Settling time, overshoot, peak and final deviation are measured on every integration step,
//! so they do not depend on `record_every` (output decimation only): the beam (linear plant,
//! 400 states) and the pendulum (a `[model.nonlinear]` config) give the same metrics, bit for
//! bit, at `record_every = 1` and `= 100`, and the decimated recording has 100× fewer samples.

use phs_integration_tests::default_config;
use phs_lmi::design::DesignOptions;
use phs_pipeline::setup::Setup;
use phs_pipeline::simulation::TimeSettings;

fn same_metrics_at_every_decimation(config: &str, scenario: &str, horizon: f64, dt: f64) {
    let setup = Setup::new(default_config(config)).unwrap();
    let designs = setup.design_all(&DesignOptions::default());
    let plant = setup.plant(None).unwrap();
    let run = |record_every| {
        let t = TimeSettings {
            horizon,
            dt,
            record_every,
        };
        setup
            .run_scenario(&plant, &designs, scenario, Some(t))
            .unwrap()
    };
    let (fine, coarse) = (run(1), run(100));
    assert_eq!(fine.metrics, coarse.metrics, "{config}/{scenario}");
    let steps = (horizon / dt).round() as usize;
    assert_eq!(fine.trajectory.len(), steps + 1);
    assert_eq!(coarse.trajectory.len(), steps / 100 + 1);
    // The full-resolution metrics equal those computed from the full recording.
    let m = &fine.metrics;
    let s = fine.trajectory.signal(&m.signal).unwrap();
    let offline = phs_sim::Metrics::compute(&m.signal, &fine.trajectory.t, s, m.spec).unwrap();
    assert_eq!(&offline, m, "{config}/{scenario}: online vs offline");
    eprintln!(
        "{config}/{scenario}: settling {:?}, overshoot {:?} at record_every 1 and 100",
        m.settling.time(),
        m.overshoot_fraction
    );
}

#[test]
fn beam_metrics_do_not_depend_on_record_every() {
    same_metrics_at_every_decimation("timoshenko", "obsf_lmi", 15.0, 1e-4);
}

#[test]
fn nonlinear_metrics_do_not_depend_on_record_every() {
    same_metrics_at_every_decimation("pendulum", "obsf", 10.0, 1e-3);
}
