//! Hostile or careless input beyond the corpus: sweep points cite the user's file, design files
//! are checked against the config's model, warnings for suspicious but valid configs.

use std::collections::BTreeMap;
use std::path::Path;

use phs_integration_tests::{default_config, line_of, small};
use phs_lmi::design::DesignOptions;
use phs_pipeline::config::{parse_config, with_param};
use phs_pipeline::design_file::read_designs;
use phs_pipeline::pipeline::{DesignsFile, Setup};
use phs_pipeline::runner::sweep_point;
use phs_pipeline::validate::warnings;

#[test]
fn sweep_point_errors_cite_the_users_file_line_and_the_swept_key() {
    let base = small();
    let setup = Setup::new(base.clone()).unwrap();
    let opts = DesignOptions::default();
    let observers = BTreeMap::from([("lmi".to_string(), setup.design_observer("lmi", &opts))]);
    let e = sweep_point(
        &setup,
        &observers,
        "obsf_lmi",
        "feedback.lmi.Delta1",
        -1.0,
        &opts,
    )
    .unwrap_err()
    .to_string();
    let file = base.file.display().to_string();
    let line = line_of(&base.source, "Delta1 = 0.01");
    assert!(
        e.starts_with("at feedback.lmi.Delta1 = -1e0: ")
            && e.contains(&format!("{file}:{line}:"))
            && e.contains("feedback.lmi.Delta1"),
        "{e}"
    );
    // A value that makes the config invalid at read time is located the same way.
    let e = with_param(&base, "simulation.horizon", -1.0)
        .unwrap_err()
        .to_string();
    let line = line_of(&base.source, "horizon = 40.0");
    assert!(
        e.starts_with(&format!("{file}:{line}:")) && e.contains("simulation.horizon"),
        "{e}"
    );
    // The value is set on the parsed config; the user's text, which errors cite, is kept.
    let edited = with_param(&base, "feedback.lmi.Delta1", 0.5).unwrap();
    assert_eq!(edited.source, base.source);
    assert_eq!(
        edited.config.feedback["lmi"].delta1,
        phs_pipeline::matexpr::MatExpr::Scalar(0.5)
    );
    // A path that names no number is located at the nearest key the file writes.
    let e = with_param(&base, "feedback.lmi.Delta1.identity", 0.5)
        .unwrap_err()
        .to_string();
    let line = line_of(&base.source, "Delta1 = 0.01");
    assert!(
        e.starts_with(&format!("{file}:{line}:")) && e.contains("c·I"),
        "{e}"
    );
}

/// The constructive design of `small.toml` as a `design --out` JSON value.
fn small_design_json() -> (Setup, serde_json::Value) {
    let setup = Setup::new(small()).unwrap();
    let opts = DesignOptions::default();
    let observers = BTreeMap::from([("lqe".to_string(), setup.design_observer("lqe", &opts))]);
    let designs = setup.design_some(&observers, &["lqe_cons".to_string()], &opts);
    let set = phs_pipeline::pipeline::DesignSet { observers, designs };
    let v = serde_json::to_value(DesignsFile::of(&set)).unwrap();
    assert!(v["designs"]["lqe_cons"].is_object(), "{v}");
    (setup, v)
}

#[test]
fn design_files_are_checked_against_the_configs_model() {
    let (setup, v) = small_design_json();
    let text = v.to_string();
    assert!(read_designs(&setup, &text, "d.json").is_ok());
    // Another model: Q₁₁ = 3 instead of 2 changes A and C.
    let other = small()
        .source
        .replace("Q = [[2, 0, 0, 0]", "Q = [[3, 0, 0, 0]");
    let other = Setup::new(parse_config(&other, Path::new("other.toml")).unwrap()).unwrap();
    let e = read_designs(&other, &text, "d.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("d.json: designs.lqe_cons.A: differs from the config's model"),
        "{e}"
    );
    // Another D_c.
    let other = small().source.replace("Dc = 2.0", "Dc = 3.0");
    let other = Setup::new(parse_config(&other, Path::new("other.toml")).unwrap()).unwrap();
    let e = read_designs(&other, &text, "d.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("designs.lqe_cons.Dc: differs"), "{e}");
    // A K of the wrong shape.
    let mut bad = v.clone();
    bad["designs"]["lqe_cons"]["K"] = serde_json::json!([[1.0, 2.0, 3.0]]);
    let e = read_designs(&setup, &bad.to_string(), "d.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("designs.lqe_cons.K: has shape 1×3, the config's model needs 1×4"),
        "{e}"
    );
    // Another model size altogether.
    let mems = Setup::new(default_config("mems")).unwrap();
    let e = read_designs(&mems, &text, "d.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("designs.lqe_cons.A: has shape 4×4"), "{e}");
}

#[test]
fn a_plant_coarser_than_the_design_model_is_a_warning() {
    let base = default_config("timoshenko");
    assert!(warnings(&base).is_empty());
    let text = base.source.replace("plant_n_d = 100", "plant_n_d = 5");
    let l = parse_config(&text, Path::new("configs/timoshenko.toml")).unwrap();
    let w = warnings(&l);
    assert_eq!(w.len(), 1, "{w:?}");
    let line = line_of(&text, "plant_n_d = 5");
    assert!(
        w[0].starts_with(&format!("configs/timoshenko.toml:{line}:"))
            && w[0].contains("coarser than the design model"),
        "{w:?}"
    );
}

#[test]
fn limits_are_raised_by_environment_variables() {
    // Only this test touches the variable (tests in this file run in one process).
    let base = default_config("timoshenko");
    let text = base.source.replace("design_n_d = 10", "design_n_d = 2000");
    let e = parse_config(&text, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("4 variables × 2000 elements = 8000 design-model states")
            && e.contains("PHS_OBSF_MAX_DESIGN_STATES"),
        "{e}"
    );
    std::env::set_var("PHS_OBSF_MAX_DESIGN_STATES", "10000");
    let r = parse_config(&text, Path::new("t.toml"));
    std::env::remove_var("PHS_OBSF_MAX_DESIGN_STATES");
    assert!(r.is_ok(), "{:?}", r.err());
}
