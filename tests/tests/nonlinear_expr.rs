//! Nonlinear PHS from configs (`[model.nonlinear]`): the MEMS written as expressions equals the
//! built-in MEMS (designs to 1e−9, settling times to 0.1 %); the pendulum held by a constant
//! torque is designed and settles; the magnetic levitation is refused before any SDP with the
//! direction and the eigenvalue (checked against the closed-form Hessian); bad input is located
//! at file, line, key and position in the expression.

use std::path::Path;

use phs_integration_tests::default_config;
use phs_lmi::design::DesignOptions;
use phs_pipeline::design::DesignSet;
use phs_pipeline::load::parse_config;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::nonlinear_plant::refusal_of;
use phs_pipeline::setup::Setup;
use phs_pipeline::simulation::TimeSettings;

fn rel_max(a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) -> f64 {
    let scale = b.norm_max().max(f64::MIN_POSITIVE);
    (a.to_owned() - b.to_owned()).norm_max() / scale
}

/// `K`, `L`, `Q_c` and the relax scaling of two design sets agree to `rtol` (relative to the
/// largest entry), `R_c` to `10·rtol` (its entries span decades, so its small ones carry the
/// rounding of the large ones), and both sets fail on the same designs.
fn assert_same_designs(a: &DesignSet, b: &DesignSet, rtol: f64, skip: &[&str]) {
    for (name, db) in &b.designs {
        if skip.contains(&name.as_str()) {
            continue;
        }
        match (&a.designs[name], db) {
            (Ok(da), Ok(db)) => {
                let (ra, rb) = (&da.record, &db.record);
                for (what, x, y) in [
                    ("K", ra.k.as_ref(), rb.k.as_ref()),
                    ("L", ra.l.as_ref(), rb.l.as_ref()),
                    ("Qc", ra.qc.as_ref(), rb.qc.as_ref()),
                    ("Rc", ra.rc.as_ref(), rb.rc.as_ref()),
                ] {
                    let r = rel_max(x, y);
                    let tol = if what == "Rc" { 10.0 * rtol } else { rtol };
                    assert!(r < tol, "{name}: {what} differs by {r:e} (relative)");
                }
                if let (Some(x), Some(y)) = (da.params.relax, db.params.relax) {
                    assert!((x.t_used / y.t_used - 1.0).abs() < rtol, "{name}: relax t");
                }
            }
            (Err(_), Err(_)) => {}
            _ => panic!("{name}: one design failed, the other did not"),
        }
    }
}

/// `configs/mems_expr.toml` (the MEMS as `[model.nonlinear]`) against `configs/mems.toml`.
///
/// * Newton's equilibrium equals the closed form to 1e−12 (one ulp of `Q*`), and the
///   linearizations agree to 1e−10.
/// * At the same operating point the expression model's designs equal the built-in model's to
///   1e−9 (every design of the config, through the same design code).
/// * Each with its own equilibrium, every design (the relaxed ones too: relax is a bisection on
///   the certificate) gives the same `t`, `L`, `K` and `Q_c` to 1e−6 (`R_c` 1e−5); every
///   settling time agrees to 0.1 %.
#[test]
fn mems_expression_config_equals_the_built_in_mems() {
    let (built, expr) = (
        Setup::new(default_config("mems")).unwrap(),
        Setup::new(default_config("mems_expr")).unwrap(),
    );
    let (pb, pe) = (
        built.nonlinear.as_ref().unwrap(),
        expr.nonlinear.as_ref().unwrap(),
    );
    for i in 0..3 {
        let tol = 1e-12 * pb.x[i].abs().max(1e-12 * pb.newton_scales[i]);
        assert!(
            (pe.x[i] - pb.x[i]).abs() <= tol,
            "x*[{i}]: {:e} vs {:e}",
            pe.x[i],
            pb.x[i]
        );
    }
    assert!((pe.u[0] / pb.u[0] - 1.0).abs() < 1e-12);
    assert!((pe.y[0] / pb.y[0] - 1.0).abs() < 1e-12);
    let (lb, le) = (&built.design.phs, &expr.design.phs);
    assert!(rel_max(le.a().as_ref(), lb.a().as_ref()) < 1e-10);
    assert!(rel_max(le.c().as_ref(), lb.c().as_ref()) < 1e-10);
    assert!(rel_max(le.b(), lb.b()) < 1e-15);

    let opts = DesignOptions::default();
    let se = expr.design_all(&opts);
    let mut at_same = built.clone();
    at_same.design.phs = phs_core::nonlinear::linearize(pb.model.as_ref(), &pe.x).unwrap();
    assert_same_designs(&se, &at_same.design_all(&opts), 1e-9, &[]);
    let sb = built.design_all(&opts);
    // Each model at its own equilibrium (one ulp of Q* apart): relax is a bisection on the
    // certificate, so both give the same t, L and K to 1e−6 (measured: 2.4e−9 for K).
    assert_same_designs(&se, &sb, 1e-6, &[]);

    let (plb, ple) = (built.plant(None).unwrap(), expr.plant(None).unwrap());
    let t = TimeSettings {
        horizon: 0.01,
        dt: 1e-6,
        record_every: 10,
    };
    for sc in ["feedthrough_lqe", "obsf_lqe_relaxed", "obsf_lmi_relaxed"] {
        let mb = built.run_scenario(&plb, &sb, sc, Some(t)).unwrap().metrics;
        let me = expr.run_scenario(&ple, &se, sc, Some(t)).unwrap().metrics;
        let (tb, te) = (mb.settling.time().unwrap(), me.settling.time().unwrap());
        assert!((te / tb - 1.0).abs() < 1e-3, "{sc}: settling {te} vs {tb}");
        let (ob, oe) = (mb.overshoot.unwrap_or(0.0), me.overshoot.unwrap_or(0.0));
        assert!(
            (oe - ob).abs() < 1e-2 * ob.abs().max(1e-3),
            "{sc}: overshoot {oe} vs {ob}"
        );
    }
}

/// The maglev's Hessian in closed form (derived in docs/reproduction.md):
/// `H_φφ = 1/L`, `H_φq = −φL′/L²`, `H_qq = −φ²(L″L − 2L′²)/(2L³)`, `H_pp = 1/m`, at the
/// levitation equilibrium `φ*² = 2mgL²/(−L′)`.
fn maglev_closed_form_min_eigen(q: f64) -> (f64, [f64; 2]) {
    let (m, g0, l0, l1, a) = (0.05, 9.81, 0.01, 0.02, 0.005);
    let s = 1.0 + q / a;
    let l = l0 + l1 / s;
    let dl = -l1 / (a * s * s);
    let ddl = 2.0 * l1 / (a * a * s * s * s);
    let phi = (2.0 * m * g0 * l * l / -dl).sqrt();
    let (hpp, hpq) = (1.0 / l, -phi * dl / (l * l));
    let hqq = -phi * phi * (ddl * l - 2.0 * dl * dl) / (2.0 * l * l * l);
    let mean = 0.5 * (hpp + hqq);
    let rad = (0.25 * (hpp - hqq).powi(2) + hpq * hpq).sqrt();
    let lmin = mean - rad;
    // Eigenvector of [[hpp, hpq], [hpq, hqq]] for lmin: (hpq, lmin − hpp), normalized.
    let (v0, v1) = (hpq, lmin - hpp);
    let nv = (v0 * v0 + v1 * v1).sqrt();
    (lmin, [v0 / nv, v1 / nv])
}

#[test]
fn maglev_is_refused_with_the_direction_and_no_design_is_made() {
    let loaded = default_config("maglev");
    let r = refusal_of(&loaded)
        .unwrap()
        .expect("the maglev must be refused");
    let (lmin, v) = maglev_closed_form_min_eigen(0.01);
    assert!(lmin < 0.0);
    assert!(
        (r.eigenvalue / lmin - 1.0).abs() < 1e-9,
        "{} vs {lmin}",
        r.eigenvalue
    );
    let sign = if v[1].abs() > v[0].abs() {
        v[1].signum()
    } else {
        v[0].signum()
    };
    let dir: Vec<f64> = r.direction.iter().map(|(_, c)| *c).collect();
    assert!((dir[0] - sign * v[0]).abs() < 1e-9 && (dir[1] - sign * v[1]).abs() < 1e-9);
    assert!(dir[2].abs() < 1e-12, "the momentum decouples: {dir:?}");
    let e = Setup::new(loaded).unwrap_err().to_string();
    for needle in [
        "configs/maglev.toml:",
        "model.nonlinear",
        "refused",
        "not positive definite at the operating point",
        "along the state direction",
        " phi ",
        " q ",
        "the paper's method needs a positive definite energy",
        "no controller is designed",
    ] {
        assert!(e.contains(needle), "missing `{needle}` in: {e}");
    }
}

#[test]
fn pendulum_is_designed_and_settles_from_displaced_states() {
    let setup = Setup::new(default_config("pendulum")).unwrap();
    let p = setup.nonlinear.as_ref().unwrap();
    // u* = m g l sin θ* (the torque that holds the pendulum), p* = 0.
    let u_ref = 1.0 * 9.81 * 0.5 * 0.6f64.sin();
    assert!((p.u[0] / u_ref - 1.0).abs() < 1e-12, "u* = {}", p.u[0]);
    assert!(p.x[1].abs() < 1e-12);
    // Q = ∇²H(x*) = diag(m g l cos θ*, 1/(m l²)).
    let q = setup.design.phs.q();
    assert!((q[(0, 0)] / (9.81 * 0.5 * 0.6f64.cos()) - 1.0).abs() < 1e-14);
    assert!((q[(1, 1)] - 4.0).abs() < 1e-14);
    let set: DesignSet = setup.design_all(&DesignOptions::default());
    let d = set.designs["obsf"].as_ref().unwrap();
    let h = &d.record.certificate.feedback.hurwitz;
    assert!(h.iter().all(|m| m.margin > 0.0), "{h:?}");
    let plant = setup.plant(None).unwrap();
    let sim = setup.run_scenario(&plant, &set, "obsf", None).unwrap();
    let ts = sim.metrics.settling.time().expect("settles");
    assert!(ts > 0.0 && ts < 10.0, "{ts}");
    let theta = sim.trajectory.signal("theta").unwrap();
    assert!((theta[0] - 1.1).abs() < 1e-15);
    assert!((theta[theta.len() - 1] - 0.6).abs() < 0.02 * 0.5);
}

fn located_error(text: &str) -> String {
    let l: LoadedConfig = match parse_config(text, Path::new("bad.toml")) {
        Ok(l) => l,
        Err(e) => return e.to_string(),
    };
    Setup::new(l).unwrap_err().to_string()
}

fn pendulum_with(edit: &[(&str, &str)]) -> String {
    let mut text =
        std::fs::read_to_string(phs_integration_tests::root().join("configs/pendulum.toml"))
            .unwrap();
    for (from, to) in edit {
        assert!(text.contains(from), "the edit `{from}` must apply");
        text = text.replacen(from, to, 1);
    }
    text
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

/// Edits of `configs/pendulum.toml`, the line the error must point at, and what it must say.
type Case<'a> = (&'a [(&'a str, &'a str)], &'a str, &'a [&'a str]);

#[test]
fn bad_expressions_are_located_at_file_line_key_and_position() {
    let h = "hamiltonian = \"p^2 / (2*I) + m*g0*l*(1 - cos(theta))\"";
    let cases: [Case; 10] = [
        (
            &[(
                h,
                "hamiltonian = \"p^2 / (2*I) + 2.0.0*m*g0*l*(1 - cos(theta))\"",
            )],
            "hamiltonian =",
            &[
                "model.nonlinear.hamiltonian",
                "malformed number `2.0.0`",
                "position 15",
            ],
        ),
        (
            &[(
                h,
                "hamiltonian = \"p^2 / (2*I) + m*g0*l*(1 - cos(theta)) + 1e999\"",
            )],
            "hamiltonian =",
            &[
                "model.nonlinear.hamiltonian",
                "the number `1e999` is not finite",
                "position 41",
            ],
        ),
        (
            &[("m = 1.0", "m = \"m + 1\"")],
            "parameters =",
            &[
                "model.nonlinear.parameters.m",
                "parameters.m: `m` is defined in terms of itself at position 1 of \"m + 1\"",
            ],
        ),
        (
            &[("g = [[0], [1]]", "g = [[0], [0]]")],
            "equilibrium =",
            &[
                "model.nonlinear.equilibrium",
                "equilibrium Newton did not converge",
                "the input u0 has no effect on ẋ (its column of g is zero: model.nonlinear.g)",
                "f(x0, u0) = (ẋ_theta = 0e0, ẋ_p = -2.7",
                "parameters: I = 2.5e-1, b = 5e-2, g0 = 9.81e0, l = 5e-1, m = 1e0",
            ],
        ),
        (
            &[(h, "hamiltonian = \"p^2 / (2*I) + m*g0*l*(1 - cos(theta)\"")],
            "hamiltonian =",
            &["model.nonlinear.hamiltonian", "not closed", "position 22"],
        ),
        (
            &[(h, "hamiltonian = \"p^2 / (2*I) + m*g1*l*(1 - cos(theta))\"")],
            "hamiltonian =",
            &[
                "model.nonlinear.hamiltonian",
                "unknown symbol `g1`",
                "position 17",
            ],
        ),
        (
            &[("I = \"m * l^2\"", "I = \"m / (l - 0.5)\"")],
            "parameters =",
            &[
                "model.nonlinear.parameters",
                "division by zero",
                "position 3",
            ],
        ),
        (
            &[
                (
                    h,
                    "hamiltonian = \"p^2 / (2*I) + m*g0*l*(1 - cos(theta)) + log(cos(theta))\"",
                ),
                ("value = 0.6", "value = 2.0"),
                ("guess = [0.6, 0]", "guess = [2.0, 0]"),
            ],
            "hamiltonian =",
            &[
                "model.nonlinear.hamiltonian",
                "log of a non-positive number",
                "position 41",
                "theta = 2e0",
            ],
        ),
        (
            &[("J = [[0, 1], [-1, 0]]", "J = [[0, 1], [1, 0]]")],
            "J = ",
            &["model.nonlinear.J", "J(x) must be skew", "J[0][1]"],
        ),
        (
            &[
                ("value = 0.6", "value = 2.0"),
                ("guess = [0.6, 0]", "guess = [2.0, 0]"),
            ],
            "[model.nonlinear]",
            &[
                "model.nonlinear",
                "refused",
                "eigenvalue -2.0412e0",
                "+1.0000 theta",
            ],
        ),
    ];
    for (edit, line_needle, needles) in cases {
        let text = pendulum_with(edit);
        let e = located_error(&text);
        let line = line_of(&text, line_needle);
        assert!(
            e.starts_with(&format!("bad.toml:{line}:")),
            "line {line}: {e}"
        );
        for n in needles {
            assert!(e.contains(n), "missing `{n}` in: {e}");
        }
    }
}

/// A square root of a negative number reached in mid-simulation (the pendulum spun past
/// θ = 1.4): the error names the expression, the operation, its position and the state.
#[test]
fn a_domain_error_in_mid_simulation_names_the_expression_and_the_state() {
    let h = "hamiltonian = \"p^2 / (2*I) + m*g0*l*(1 - cos(theta))\"";
    let text = pendulum_with(&[
        (
            h,
            "hamiltonian = \"p^2 / (2*I) + m*g0*l*(1 - cos(theta)) + 0.01*sqrt(1.4 - theta)\"",
        ),
        (
            "initial_state = { values = [1.1, 0.0] }",
            "initial_state = { values = [1.1, 4.0] }",
        ),
    ]);
    let setup = Setup::new(parse_config(&text, Path::new("bad.toml")).unwrap()).unwrap();
    let set = setup.design_all(&DesignOptions::default());
    let plant = setup.plant(None).unwrap();
    let e = setup
        .run_scenario(&plant, &set, "feedthrough", None)
        .unwrap_err()
        .to_string();
    for needle in [
        "bad.toml:",
        "hamiltonian: sqrt of a negative number",
        "of \"p^2 / (2*I) + m*g0*l*(1 - cos(theta)) + 0.01*sqrt(1.4 - theta)\"",
        "(in `sqrt(1.4 - theta)`)",
        " at x = (theta = 1.4",
    ] {
        assert!(e.contains(needle), "missing `{needle}` in: {e}");
    }
}
