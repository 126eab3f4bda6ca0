//! `method = "place"` from a config: the design file carries the placed poles and their
//! certificate; impossible or ill-formed requests are errors naming file, line and key.

use std::path::Path;

use phs_integration_tests::{
    assert_certified_margin, closed_loop_check, error_dynamics, obsf_loop, root, small,
};
use phs_lmi::design::DesignOptions;
use phs_pipeline::load::parse_config;
use phs_pipeline::records::DesignsFile;
use phs_pipeline::setup::Setup;
use phs_pipeline::PipelineError;

const PLACE: &str = r#"
[observer.place]
method = "place"
poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]

[designs.place_lmi]
observer = "place"
feedback = "lmi"
"#;

fn setup_with(extra: &str) -> Result<Setup, PipelineError> {
    let text = format!("{}{extra}", small().source);
    let mut l = parse_config(&text, Path::new("tests/data/small.toml"))?;
    l.base_dir = root().join("tests/data");
    Setup::new(l)
}

/// The last line containing `needle` (the keys under test are in the appended tables).
fn line_of(text: &str, needle: &str) -> usize {
    let lines: Vec<&str> = text.lines().collect();
    lines
        .iter()
        .rposition(|l| l.contains(needle))
        .expect("needle")
        + 1
}

#[test]
fn place_observer_from_a_config_records_its_poles() {
    let s = setup_with(PLACE).unwrap();
    let set = s.design_all(&DesignOptions::default());
    let d = set.designs["place_lmi"].as_ref().unwrap();
    let js = serde_json::to_value(DesignsFile::of(&set)).unwrap();
    let rec = &js["designs"]["place_lmi"];
    assert_eq!(rec["observer_structure"]["kind"], "pole placement");
    let ach: Vec<[f64; 2]> =
        serde_json::from_value(rec["observer_structure"]["achieved"].clone()).unwrap();
    let req = [[-1.0, 1.0], [-1.0, -1.0], [-2.0, 0.0], [-3.0, 0.0]];
    for (a, r) in ach.iter().zip(&req) {
        assert!((a[0] - r[0]).hypot(a[1] - r[1]) < 1e-9, "{a:?} vs {r:?}");
    }
    let pc = rec["certificate"]["observer"]["placement"].clone();
    assert!(pc["max_relative_distance"].as_f64().unwrap() < 1e-9);
    assert!(pc["eigenvector_condition"].as_f64().unwrap() >= 1.0);
    // The LMI design of the same file records the Corollary 1 structure.
    let lmi = &js["designs"]["lmi_lmi"]["observer_structure"];
    assert_eq!(lmi["kind"], "Corollary 1 (dual)");
    for k in [
        "X_d", "Q_d", "J_d", "R_d", "S_d", "B_perp", "Lambda1", "Xi2",
    ] {
        assert!(lmi[k].is_array(), "{k}");
    }
    assert_eq!(
        js["designs"]["lqe_cons"]["observer_structure"]["kind"],
        "LQE"
    );
    // The error dynamics A_D − LC have the placed poles: the certified margin is the slowest
    // pole's distance to the axis, 1, and the margin recomputed here from the record.
    let r = &d.record;
    let ed = error_dynamics(&r.a, &r.b, &r.c, &r.dc, &r.l);
    let margin = assert_certified_margin(&r.certificate.observer.error_dynamics, &ed);
    assert!(
        (margin - 1.0).abs() < 1e-9,
        "error-dynamics margin {margin}"
    );
    assert_certified_margin(closed_loop_check(r), &obsf_loop(&r.a, &r.b, &r.c, r));
}

#[test]
fn place_errors_name_the_key_and_line() {
    let cases = [
        (
            "poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]",
            "poles = [-1.0, -2.0, -3.0]",
            "poles",
            "3 poles requested for a system of order n = 4",
        ),
        (
            "poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]",
            "poles = [[-1.0, 1.0], -1.5, -2.0, -3.0]",
            "poles",
            "conjugate",
        ),
        (
            "poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]",
            "poles = [-1.0, -1.0, -2.0, -3.0]",
            "poles",
            "at most m = 1",
        ),
        (
            "poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]",
            "poles = [[-1.0, 1.0], [-1.0, -1.0], 2.0, -3.0]",
            "poles",
            "not stable",
        ),
        (
            "poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]",
            "poles = [-1.0, -2.0, -3.0, -4.0]\ngamma = 1",
            "gamma",
            "not used by method = \"place\"",
        ),
        (
            "poles = [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0]",
            "",
            "[observer.place]",
            "`poles` is required",
        ),
    ];
    for (from, to, key_line, want) in cases {
        let extra = PLACE.replace(from, to);
        let text = format!("{}{extra}", small().source);
        let e = match setup_with(&extra) {
            Ok(s) => s
                .design_observer("place", &DesignOptions::default())
                .unwrap_err(),
            Err(e) => e,
        }
        .to_string();
        assert!(e.contains(want), "{to}: {e}");
        let line = line_of(&text, key_line);
        assert!(
            e.starts_with(&format!("tests/data/small.toml:{line}:")),
            "{to}: expected line {line}: {e}"
        );
    }
}
