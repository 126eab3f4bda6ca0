//! Hostile or careless input beyond the corpus: sweep points cite the user's file, design files
//! are checked against the config's model, warnings for suspicious but valid configs.

use std::collections::BTreeMap;
use std::path::Path;

use phs_integration_tests::{default_config, line_of, small};
use phs_lmi::design::DesignOptions;
use phs_pipeline::design_file::read_designs;
use phs_pipeline::load::{parse_config, with_param};
use phs_pipeline::point::StudyBase;
use phs_pipeline::records::DesignsFile;
use phs_pipeline::setup::Setup;
use phs_pipeline::validate::warnings;

#[test]
fn sweep_point_errors_cite_the_users_file_line_and_the_swept_key() {
    let base = small();
    let setup = Setup::new(base.clone()).unwrap();
    let base_run = StudyBase::new(&setup, "obsf_lmi", DesignOptions::default()).unwrap();
    let e = base_run
        .point(&[("feedback.lmi.Delta1".to_string(), -1.0)])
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
    let set = phs_pipeline::design::DesignSet { observers, designs };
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

/// `small.toml` with a pole-placement observer and a design on it (`place_cons`) added.
fn small_with_place() -> Setup {
    let text = format!(
        "{}\n[observer.place]\nmethod = \"place\"\npoles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, \
         -3.0]\n\n[designs.place_cons]\nobserver = \"place\"\nfeedback = \"cons\"\n",
        small().source
    );
    Setup::new(parse_config(&text, Path::new("tests/data/small.toml")).unwrap()).unwrap()
}

/// Every design of `setup` as a `design --out` JSON value.
fn all_designs_json(setup: &Setup) -> serde_json::Value {
    let set = setup.design_all(&DesignOptions::default());
    assert!(set.designs.values().all(|d| d.is_ok()), "{:?}", set.designs);
    serde_json::to_value(DesignsFile::of(&set)).unwrap()
}

/// `f` applied to the matrix at `path` (a JSON pointer) of a copy of `v`.
fn edited(v: &serde_json::Value, path: &str, f: impl Fn(&mut Vec<Vec<f64>>)) -> String {
    let mut v = v.clone();
    let slot = v
        .pointer_mut(path)
        .unwrap_or_else(|| panic!("{path} in the file"));
    let mut m: Vec<Vec<f64>> = serde_json::from_value(slot.clone()).unwrap();
    f(&mut m);
    *slot = serde_json::to_value(m).unwrap();
    v.to_string()
}

/// A design file cannot lie: reading one recomputes its certificate from its own matrices, so
/// replacing any matrix of a saved file (controller, gain, structure, parameters) is refused
/// with the failing condition named, and so is a stale stored certificate.
#[test]
fn a_tampered_design_file_is_refused_naming_the_failing_condition() {
    let setup = small_with_place();
    let v = all_designs_json(&setup);
    let text = v.to_string();
    let set = read_designs(&setup, &text, "d.json").unwrap();
    assert_eq!(set.designs.len(), 3);
    let scale = |s: f64| move |m: &mut Vec<Vec<f64>>| m[0][0] *= s;
    // + 1 % of the largest entry, at (0, 0) (which may be 0).
    let bump = |m: &mut Vec<Vec<f64>>| {
        let big = m.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
        m[0][0] += 0.01 * big;
    };
    let skew = |m: &mut Vec<Vec<f64>>| {
        m[0][1] += 0.05;
        m[1][0] -= 0.05;
    };
    type Edit = Box<dyn Fn(&mut Vec<Vec<f64>>)>;
    let common: Vec<(&str, Edit, &str)> = vec![
        ("K", Box::new(bump), "K − B_cᵀQ_c"),
        ("Jc", Box::new(skew), "matching residual (eq. 12)"),
        (
            "Rc",
            Box::new(|m: &mut Vec<Vec<f64>>| m[1][1] *= 1.5),
            "matching residual (eq. 12)",
        ),
        ("Qc", Box::new(bump), "K − B_cᵀQ_c"),
        ("L", Box::new(bump), "Bc = L"),
        ("Bc", Box::new(bump), "Bc = L"),
        ("feedback_structure/X", Box::new(bump), "Q_c X − I"),
        (
            "feedback_structure/A_c",
            Box::new(bump),
            "A_c = (Jc - Rc) Qc",
        ),
        (
            "feedback_structure/Delta1",
            Box::new(scale(1e3)),
            "Qc - Delta1",
        ),
        (
            "feedback_structure/Gamma1",
            Box::new(scale(1e5)),
            "Rc - Gamma1",
        ),
    ];
    let by_observer: Vec<(&str, &str, Edit, &str)> = vec![
        (
            "lmi_lmi",
            "observer_structure/X_d",
            Box::new(bump),
            "Q_d X − I",
        ),
        (
            "lmi_lmi",
            "observer_structure/Lambda1",
            Box::new(scale(1e3)),
            "Qd - Lambda1",
        ),
        (
            "lqe_cons",
            "observer_structure/P",
            Box::new(bump),
            "Riccati relative residual",
        ),
        (
            "lqe_cons",
            "observer_structure/Qbar",
            Box::new(scale(2.0)),
            "Riccati relative residual",
        ),
        ("place_cons", "L", Box::new(bump), "achieved poles differ"),
    ];
    let cases = ["lmi_lmi", "lqe_cons", "place_cons"]
        .into_iter()
        .flat_map(|d| common.iter().map(move |(f, e, want)| (d, *f, e, *want)))
        .chain(by_observer.iter().map(|(d, f, e, want)| (*d, *f, e, *want)));
    for (design, field, edit, want) in cases {
        let bad = edited(&v, &format!("/designs/{design}/{field}"), edit);
        let e = match read_designs(&setup, &bad, "d.json") {
            Ok(_) => panic!("{design}.{field} edited: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            e.starts_with(&format!(
                "d.json: designs.{design}: the certificate recomputed"
            )) && e.contains(want),
            "{design}.{field}: {e}"
        );
        // Without the config's model, too (Python's `run(design=…)`).
        let e = phs_pipeline::records::designs_from_json(&bad, "d.json").unwrap_err();
        assert!(e.to_string().contains(want), "{design}.{field}: {e}");
    }
    // A stored certificate that does not describe the file's matrices is stale.
    let mut stale = v.clone();
    let margin =
        &mut stale["designs"]["lmi_lmi"]["certificate"]["feedback"]["hurwitz"][2]["margin"];
    *margin = serde_json::json!(margin.as_f64().unwrap() * 2.0);
    let e = read_designs(&setup, &stale.to_string(), "d.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("designs.lmi_lmi: the stored certificate is stale")
            && e.contains("closed loop")
            && e.contains(".margin is"),
        "{e}"
    );
    let mut stale = v.clone();
    stale["designs"]["lqe_cons"]["certificate"]["pass"] = serde_json::json!(false);
    let e = read_designs(&setup, &stale.to_string(), "d.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("stale: `certificate.pass` is false"), "{e}");
    // A file without what the recomputation needs is refused, not trusted.
    let mut old = v.clone();
    old["designs"]["lqe_cons"]
        .as_object_mut()
        .unwrap()
        .remove("feedback_structure");
    let e = read_designs(&setup, &old.to_string(), "d.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("designs.lqe_cons: no `feedback_structure`") && e.contains("run `design` again"),
        "{e}"
    );
}
