//! `regress` compares measured metrics with a baseline and fails readably on drift.

use phs_integration_tests::{root, small};
use phs_lmi::design::DesignOptions;
use phs_pipeline::regress;
use phs_pipeline::regress::{format_drifts, Baselines};
use phs_pipeline::setup::Setup;

fn baseline_text(measured: &phs_pipeline::regress::Metrics) -> String {
    let b = Baselines {
        tolerances: [
            (
                "default".to_string(),
                phs_pipeline::regress::Tolerance {
                    rel: 1e-6,
                    abs: 1e-12,
                },
            ),
            (
                "settling_time".to_string(),
                phs_pipeline::regress::Tolerance {
                    rel: 0.01,
                    abs: 0.0,
                },
            ),
        ]
        .into_iter()
        .collect(),
        metrics: measured.clone(),
    };
    b.to_toml().unwrap()
}

#[test]
fn regress_passes_on_its_own_baseline_and_fails_on_a_wrong_one() {
    let setup = Setup::new(small()).unwrap();
    let opts = DesignOptions::default();
    let measured = regress::measure(&setup, &opts, &|_, _| {}).unwrap();
    let ts = measured["small"]["scenario.obsf_lmi"]["settling_time"]
        .as_f64()
        .unwrap();
    assert!(ts > 0.0);
    // Same definition each run: a second measurement agrees exactly.
    let again = regress::measure(&setup, &opts, &|_, _| {}).unwrap();
    let good: Baselines = toml::from_str(&baseline_text(&measured)).unwrap();
    assert!(good.compare(&again).is_empty());

    // A deliberately wrong baseline: settling time 5 % off (tolerance 1 %).
    let wrong_text = baseline_text(&measured).replace(
        &format!("settling_time = {ts}"),
        &format!("settling_time = {}", ts * 1.05),
    );
    let wrong: Baselines = toml::from_str(&wrong_text).unwrap();
    let drifts = wrong.compare(&measured);
    assert_eq!(drifts.len(), 1, "{drifts:?}");
    let diff = format_drifts(&drifts);
    assert!(
        diff.contains("small.scenario.obsf_lmi.settling_time"),
        "{diff}"
    );
}

#[test]
fn committed_baseline_parses_and_covers_the_default_configs() {
    let b = Baselines::load(&root().join("configs/baselines.toml")).unwrap();
    assert!(
        b.metrics.contains_key("timoshenko"),
        "baselines.toml lacks the beam"
    );
    assert!(b.tolerances.contains_key("settling_time"));
}
