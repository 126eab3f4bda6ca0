//! Config error messages name the file, line, column, field and what is allowed.

use std::path::Path;

use phs_integration_tests::{default_config, line_of, small};
use phs_pipeline::load::parse_config;
use phs_pipeline::setup::Setup;

#[test]
fn unknown_key_names_file_line_and_allowed_keys() {
    let base = small();
    let text = base.source.replace("gamma = 1", "gama = 1");
    let e = parse_config(&text, Path::new("tests/data/small.toml"))
        .unwrap_err()
        .to_string();
    let line = line_of(&text, "gama = 1");
    assert!(
        e.starts_with(&format!("tests/data/small.toml:{line}:")),
        "{e}"
    );
    assert!(
        e.contains("unknown field `gama`") && e.contains("`gamma`") && e.contains("`Lambda1`"),
        "{e}"
    );
}

#[test]
fn wrong_type_and_unknown_variant_are_located() {
    let base = small();
    let text = base.source.replace("horizon = 40.0", "horizon = \"long\"");
    let e = parse_config(&text, Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("s.toml:{}:", line_of(&text, "horizon = \"long\""))),
        "{e}"
    );
    let text = base
        .source
        .replace("law = \"feedthrough\"", "law = \"pid\"");
    let e = parse_config(&text, Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown variant `pid`") && e.contains("`obsf`"),
        "{e}"
    );
}

#[test]
fn semantic_errors_name_the_field_path_and_line() {
    let base = default_config("mems");
    let text = base.source.replace(
        "Lambda1 = { scale = 1e-2, diag = [1, 200, 1] }",
        "Lambda1 = { identity = -1e-3 }",
    );
    let mut l = parse_config(&text, Path::new("configs/mems.toml")).unwrap();
    l.base_dir = base.base_dir.clone();
    let setup = Setup::new(l).unwrap();
    let e = setup
        .design_observer("lmi", &phs_lmi::design::DesignOptions::default())
        .unwrap_err()
        .to_string();
    let line = line_of(&text, "Lambda1 = { identity = -1e-3 }");
    assert!(e.starts_with(&format!("configs/mems.toml:{line}:")), "{e}");
    assert!(
        e.contains("observer.lmi.Lambda1: not positive definite (eigenvalue -1.0000e-3)"),
        "{e}"
    );
}

#[test]
fn unknown_output_names_the_known_ones() {
    let base = default_config("timoshenko");
    let text = base.source.replace("C_phi = 1000", "C_psi = 1000");
    let mut l = parse_config(&text, Path::new("configs/timoshenko.toml")).unwrap();
    l.base_dir = base.base_dir.clone();
    // A 12-state model is enough to evaluate the parameter.
    let text2 = l.source.replace("design_n_d = 10", "design_n_d = 3");
    let mut l = parse_config(&text2, Path::new("configs/timoshenko.toml")).unwrap();
    l.base_dir = base.base_dir.clone();
    let setup = Setup::new(l).unwrap();
    let e = setup
        .design_observer("lqe", &phs_lmi::design::DesignOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("observer.lqe.Qbar") && e.contains("unknown output `C_psi`"),
        "{e}"
    );
    assert!(e.contains("`C_phi`") && e.contains("`C_w`"), "{e}");
}

#[test]
fn mems_equilibrium_check_catches_the_table_typo() {
    // The table's printed y* = 2.1654e−8 is 10× off: checking against it is an error that says so.
    let base = default_config("mems");
    let text = base.source.replace("y_eq = 2.1654e-7", "y_eq = 2.1654e-8");
    let l = parse_config(&text, Path::new("configs/mems.toml")).unwrap();
    let e = Setup::new(l).unwrap_err().to_string();
    assert!(
        e.contains("model.mems.expect.y_eq") && e.contains("2.165"),
        "{e}"
    );
}

#[test]
fn missing_matrix_file_is_reported_with_its_path() {
    let base = small();
    let text = base.source.replace(
        "Q = [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
        "Q = { file = \"nope.npy\" }",
    );
    let l = parse_config(&text, Path::new("tests/data/small.toml")).unwrap();
    let e = Setup::new(l).unwrap_err().to_string();
    assert!(
        e.contains("model.linear.Q") && e.contains("nope.npy"),
        "{e}"
    );
}

/// A scenario step that does not divide the recording interval is an error naming the field.
#[test]
fn scenario_dt_must_divide_the_recording_interval() {
    let base = default_config("mems");
    let text = base.source.replacen("dt = 1e-7\n", "dt = 3e-7\n", 1);
    assert_ne!(text, base.source);
    let mut l = parse_config(&text, Path::new("configs/mems.toml")).unwrap();
    l.base_dir = base.base_dir.clone();
    let setup = Setup::new(l).unwrap();
    let plant = setup.plant(None).unwrap();
    let set = phs_pipeline::design::DesignSet::default();
    let e = setup
        .run_scenario(&plant, &set, "feedthrough_lmi", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("simulation.scenarios.feedthrough_lmi.dt") && e.contains("whole multiple"),
        "{e}"
    );
}

/// A centering outside (0, 1) is an error naming the field; an unknown kind lists the allowed ones.
#[test]
fn feedback_centering_is_validated_and_used() {
    let base = default_config("timoshenko");
    let bad = base.source.replacen(
        "[feedback.lmi]\n",
        "[feedback.lmi]\ncentering = { max_margin = 2.0 }\n",
        1,
    );
    assert_ne!(bad, base.source);
    let mut l = parse_config(&bad, Path::new("configs/timoshenko.toml")).unwrap();
    l.base_dir = base.base_dir.clone();
    let setup = Setup::new(l).unwrap();
    let e = setup
        .design_for(
            &["obsf_lmi".into()],
            &phs_lmi::design::DesignOptions::default(),
        )
        .map(|set| {
            set.designs["obsf_lmi"]
                .clone()
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        })
        .unwrap_or_else(|e| e.to_string());
    assert!(
        e.contains("feedback.lmi.centering") && e.contains("max_margin = 2"),
        "{e}"
    );
    let unknown = base.source.replacen(
        "[feedback.lmi]\n",
        "[feedback.lmi]\ncentering = { central = 1e-3 }\n",
        1,
    );
    let e = parse_config(&unknown, Path::new("configs/timoshenko.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_margin") && e.contains("feasibility"), "{e}");
}

/// Matrix parameters accept arithmetic strings, as model parameters do (`Delta1 = "1/0.6"`,
/// also for `scale`, `identity`, `CtC`); a malformed one is a located error naming the reason.
#[test]
fn matrix_parameters_accept_arithmetic_strings() {
    let base = small();
    let text = base
        .source
        .replace("Delta1 = 0.01", "Delta1 = \"1/100\"")
        .replace("Qbar = { identity = 1,", "Qbar = { identity = \"2/2\",");
    let l = parse_config(&text, Path::new("tests/data/small.toml")).unwrap();
    assert_eq!(l.config, base.config);
    let text = base.source.replace("Delta1 = 0.01", "Delta1 = \"1/\"");
    let e = parse_config(&text, Path::new("tests/data/small.toml"))
        .unwrap_err()
        .to_string();
    let line = line_of(&text, "Delta1 = \"1/\"");
    assert!(
        e.starts_with(&format!("tests/data/small.toml:{line}:")) && e.contains("Delta1"),
        "{e}"
    );
    let text = base.source.replace("Delta1 = 0.01", "Delta1 = \"k/2\"");
    let e = parse_config(&text, Path::new("tests/data/small.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`k`"), "{e}");
}

/// A misspelled `settle_signal` is a config error when the config is made ready (before any
/// design or simulation), naming the closest recorded signal and the recorded ones.
#[test]
fn a_misspelled_settle_signal_is_a_config_error() {
    let base = small();
    let text = base
        .source
        .replace("settle_signal = \"C_q1\"", "settle_signal = \"C_ql\"");
    let l = parse_config(&text, Path::new("tests/data/small.toml")).unwrap();
    let e = Setup::new(l).unwrap_err();
    let line = line_of(&text, "settle_signal");
    let msg = e.to_string();
    assert!(
        matches!(e, phs_pipeline::PipelineError::Config(_))
            && msg.starts_with(&format!("tests/data/small.toml:{line}:"))
            && msg.contains("did you mean `C_q1`?")
            && msg.contains("`C_p2_hat`")
            && !msg.contains("settle_target"),
        "{msg}"
    );
    // A nonlinear model: the states, their estimates, u, y, H.
    let base = default_config("pendulum");
    let sig = base
        .config
        .simulation
        .as_ref()
        .unwrap()
        .settle_signal
        .clone();
    let text = base.source.replace(
        &format!("settle_signal = \"{sig}\""),
        &format!("settle_signal = \"{sig}x\""),
    );
    let mut l = parse_config(&text, Path::new("configs/pendulum.toml")).unwrap();
    l.base_dir = base.base_dir.clone();
    let msg = Setup::new(l).unwrap_err().to_string();
    assert!(
        msg.contains(&format!("did you mean `{sig}`?")) && msg.contains("`H`"),
        "{msg}"
    );
}
