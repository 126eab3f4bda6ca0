//! The expression models against independent references: finite differences of the model's own
//! `H` as the oracle for `∇H`, `∇²H` and the vector field's Jacobian; the hand-written MEMS of
//! phs-examples (eq. 15) for H, ∇H, ∇²H, the equilibrium and the linearization; and the errors
//! of bad input, each naming the key, the entry and the position in the string.

use phs_core::nonlinear::{
    equilibrium_for_partial_state, fd_hessian, fd_rhs_jacobians, linearize, NonlinearPhs,
};
use phs_examples::mems::{Mems, MemsParams};
use phs_expr::{DomainKind, ExprError, ExprPhs, ModelSpec, Value};

fn num(v: f64) -> Value {
    Value::Number(v)
}

fn ex(s: &str) -> Value {
    Value::Expr(s.into())
}

/// The MEMS of eq. (15) as expressions, parameters of Table III.
fn mems_spec() -> ModelSpec {
    let p = MemsParams::paper();
    ModelSpec {
        states: vec!["q".into(), "p".into(), "Q".into()],
        parameters: vec![
            ("k1".into(), num(p.k1)),
            ("k2".into(), num(p.k2)),
            ("m".into(), num(p.m)),
            ("epsilon".into(), num(p.epsilon)),
            ("A_s".into(), num(p.a_s)),
            ("q_max".into(), num(p.q_max)),
            ("b".into(), num(p.b)),
            ("r".into(), num(p.r)),
            ("eps_A".into(), ex("epsilon * A_s")),
        ],
        hamiltonian: "p^2 / (2*m) + k1*q^2/2 + k2*q^4/4 + Q^2 * (q_max - q) / (2*eps_A)".into(),
        j: vec![
            vec![num(0.0), num(1.0), num(0.0)],
            vec![num(-1.0), num(0.0), num(0.0)],
            vec![num(0.0), num(0.0), num(0.0)],
        ],
        r: vec![
            vec![num(0.0), num(0.0), num(0.0)],
            vec![num(0.0), ex("b"), num(0.0)],
            vec![num(0.0), num(0.0), ex("1/r")],
        ],
        g: vec![vec![num(0.0)], vec![num(0.0)], vec![ex("1/r")]],
        positive: vec!["q_max - q".into()],
        scale: Some(vec![5e-7, 5.2536e-11, 4.0363e-11]),
        ..Default::default()
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn mems_as_expressions_equals_the_built_in_model() {
    let expr = ExprPhs::new(&mems_spec()).unwrap();
    let mems = Mems::new(MemsParams::paper()).unwrap();
    assert!(expr.constant_structure());
    for x in [
        [0.5e-6, 0.0, 4.0363e-11],
        [1.3e-6, 2e-9, 3.1e-11],
        [-2e-7, -5e-10, 6e-11],
    ] {
        assert!(rel(expr.hamiltonian(&x), mems.hamiltonian(&x)) < 1e-14);
        let (mut ge, mut gm) = ([0.0; 3], [0.0; 3]);
        expr.grad_hamiltonian(&x, &mut ge);
        mems.grad_hamiltonian(&x, &mut gm);
        for i in 0..3 {
            let s = gm.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(
                (ge[i] - gm[i]).abs() <= 1e-13 * s,
                "∂H/∂x{i}: {} vs {}",
                ge[i],
                gm[i]
            );
        }
        let (he, hm) = (expr.hessian(&x).unwrap(), mems.hessian_at(&x));
        for i in 0..3 {
            for k in 0..3 {
                let tol = 1e-14 * (hm[(i, i)].abs() * hm[(k, k)].abs()).sqrt();
                assert!((he[(i, k)] - hm[(i, k)]).abs() <= tol, "H_{i}{k}");
            }
        }
    }
    // Equilibrium at q* = 0.5 µm by Newton (exact Jacobians) against the closed form.
    let eq_m = mems.equilibrium(0.5e-6).unwrap();
    let eq_e = equilibrium_for_partial_state(&expr, &[(0, 0.5e-6)], &[0.5e-6, 0.0, 4e-11], &[0.1])
        .unwrap();
    assert!(
        rel(eq_e.x[2], eq_m.x[2]) < 1e-12,
        "Q*: {:e} vs {:e}",
        eq_e.x[2],
        eq_m.x[2]
    );
    assert!(
        rel(eq_e.u[0], eq_m.u) < 1e-12,
        "u*: {:e} vs {:e}",
        eq_e.u[0],
        eq_m.u
    );
    assert!(eq_e.x[1].abs() < 1e-12 * 5.25e-11, "p* = {:e}", eq_e.x[1]);
    // Linearizations (A, B, C) to 1e−9 relative, entry by entry.
    let (le, lm) = (
        linearize(&expr, &eq_e.x).unwrap(),
        mems.linearize(&eq_m).unwrap(),
    );
    for (a, b, what) in [
        (le.a(), lm.a(), "A"),
        (le.c(), lm.c(), "C"),
        (le.b().to_owned(), lm.b().to_owned(), "B"),
    ] {
        for i in 0..a.nrows() {
            for k in 0..a.ncols() {
                if b[(i, k)] == 0.0 {
                    assert_eq!(a[(i, k)], 0.0, "{what}_{i}{k}");
                } else {
                    assert!(rel(a[(i, k)], b[(i, k)]) < 1e-9, "{what}_{i}{k}");
                }
            }
        }
    }
}

/// A model with state-dependent J, R, g and transcendental H: ∇²H against central differences
/// of the exact ∇H, and the exact Jacobian of f against central differences of f.
#[test]
fn derivatives_match_finite_differences() {
    let spec = ModelSpec {
        states: vec!["a".into(), "b".into()],
        parameters: vec![("k".into(), num(2.0)), ("c".into(), ex("k^2 + 1"))],
        hamiltonian: "c*log(1 + a^2) + exp(0.3*b)*cosh(a) + sqrt(2 + sin(a*b)) + abs(b)^3 \
                      + atan(a)*tanh(b) + (1 + b^2)^1.5"
            .into(),
        j: vec![
            vec![num(0.0), ex("1 + a^2")],
            vec![ex("-(1 + a^2)"), num(0.0)],
        ],
        r: vec![
            vec![ex("0.1 + b^2"), num(0.0)],
            vec![num(0.0), ex("exp(a)")],
        ],
        g: vec![vec![ex("cos(b)")], vec![num(1.0)]],
        ..Default::default()
    };
    let model = ExprPhs::new(&spec).unwrap();
    assert!(!model.constant_structure());
    for x in [[0.3, -0.7], [1.1, 0.4], [-0.5, 1.3]] {
        let h = model.hessian(&x).unwrap();
        let fd = fd_hessian(&model, &x, &[1.0, 1.0]).unwrap();
        for i in 0..2 {
            for k in 0..2 {
                assert!(
                    (h[(i, k)] - fd[(i, k)]).abs() < 1e-7 * (1.0 + h[(i, k)].abs()),
                    "H_{i}{k} at {x:?}: {} vs fd {}",
                    h[(i, k)],
                    fd[(i, k)]
                );
            }
        }
        let u = [0.8];
        let (jx, ju) = model.rhs_jacobian(&x, &u).unwrap();
        let (fx, fu) = fd_rhs_jacobians(&model, &x, &u).unwrap();
        for i in 0..2 {
            for k in 0..2 {
                assert!((jx[(i, k)] - fx[(i, k)]).abs() < 1e-7 * (1.0 + jx[(i, k)].abs()));
            }
            assert!((ju[(i, 0)] - fu[(i, 0)]).abs() < 1e-8);
        }
    }
}

fn expect_err(mut spec: ModelSpec, edit: impl FnOnce(&mut ModelSpec)) -> ExprError {
    edit(&mut spec);
    ExprPhs::new(&spec).unwrap_err()
}

#[test]
fn bad_expressions_name_the_key_and_the_position() {
    let e = expect_err(mems_spec(), |s| {
        s.hamiltonian = "p^2 / (2*m) + k1*q^2/".into()
    });
    assert!(
        matches!(&e, ExprError::Syntax { key, pos: 22, .. } if key == "hamiltonian"),
        "{e}"
    );
    assert!(e.to_string().contains("position 22"), "{e}");

    let e = expect_err(mems_spec(), |s| s.hamiltonian = "p^2/(2*m) + k3*q^2".into());
    match &e {
        ExprError::UnknownSymbol {
            key,
            name,
            pos,
            known,
            ..
        } => {
            assert_eq!(
                (key.as_str(), name.as_str(), *pos),
                ("hamiltonian", "k3", 13)
            );
            assert!(known.contains("k1") && known.contains("Q"), "{known}");
        }
        _ => panic!("{e}"),
    }

    let e = expect_err(mems_spec(), |s| s.hamiltonian = "(q + p".into());
    assert!(
        e.to_string().contains("not closed") && e.to_string().contains("position 1"),
        "{e}"
    );

    let e = expect_err(mems_spec(), |s| s.r[1][1] = ex("b / (q_max - 1e-5)"));
    match &e {
        ExprError::Domain {
            item, kind, pos, ..
        } => {
            assert_eq!(item, "R[1][1]");
            assert_eq!(*kind, DomainKind::DivisionByZero);
            assert_eq!(*pos, 3);
        }
        _ => panic!("{e}"),
    }

    let e = expect_err(mems_spec(), |s| {
        s.parameters.push(("bad".into(), ex("sqrt(-k1)")))
    });
    assert!(
        matches!(
            &e,
            ExprError::Domain {
                kind: DomainKind::SqrtOfNegative(_),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("parameters.bad"), "{e}");

    let e = expect_err(mems_spec(), |s| {
        s.parameters.push(("loop1".into(), ex("loop2 + 1")))
    });
    assert!(e.to_string().contains("`loop2`"), "{e}");
    let e = expect_err(mems_spec(), |s| {
        s.parameters.push(("loop1".into(), ex("loop2 + 1")));
        s.parameters.push(("loop2".into(), ex("2*loop1")));
    });
    assert!(e.to_string().contains("cycle"), "{e}");

    let e = expect_err(mems_spec(), |s| s.parameters.push(("w".into(), ex("2*q"))));
    assert!(e.to_string().contains("`q` is a state"), "{e}");
}

#[test]
fn structure_errors_name_the_entry_and_the_state() {
    let e = expect_err(mems_spec(), |s| s.j[1][0] = num(1.0));
    assert!(e.to_string().contains("J(x) must be skew: J[0][1]"), "{e}");
    assert_eq!(e.key(), "J");

    let e = expect_err(mems_spec(), |s| s.r[1][1] = num(-1e-7));
    assert!(e.to_string().contains("R[1][1] = -1e-7 < 0"), "{e}");

    let e = expect_err(mems_spec(), |s| {
        s.r[0][1] = num(1.0);
        s.r[1][0] = num(1.0);
    });
    assert!(
        e.to_string()
            .contains("positive semidefinite: it has eigenvalue"),
        "{e}"
    );

    // A state-dependent J that is skew only where q = 0: checked at the state handed in.
    let mut spec = mems_spec();
    spec.j[1][0] = ex("-1 + q*1e6");
    let model = ExprPhs::new(&spec).unwrap();
    assert!(model.check_at(&[0.0, 0.0, 1e-11]).is_ok());
    let e = model
        .check_at(&[0.5e-6, 0.0, 1e-11])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("J[0][1]") && e.contains("at x = (q = 5e-7, p = 0e0, Q = 1e-11)"),
        "{e}"
    );

    // Domain: log of a negative gap at a state, with the position of `log`.
    let mut spec = mems_spec();
    spec.hamiltonian.push_str(" + 1e-12*log(q)");
    let model = ExprPhs::new(&spec).unwrap();
    let e = model.check_at(&[-1e-7, 0.0, 1e-11]).unwrap_err();
    match &e {
        ExprError::Domain {
            kind: DomainKind::LogOfNonPositive(v),
            pos,
            part,
            ..
        } => {
            assert_eq!(*v, -1e-7);
            assert_eq!(*pos, 75);
            assert_eq!(part, "log(q)");
        }
        _ => panic!("{e}"),
    }
    // The positivity condition of the gap.
    let e = model.check_at(&[2e-5, 0.0, 1e-11]).unwrap_err().to_string();
    assert!(e.contains("`q_max - q` = -1e-5 must be > 0"), "{e}");
}

#[test]
fn grammar_precedence_and_constants() {
    let spec = ModelSpec {
        states: vec!["x".into()],
        parameters: vec![
            ("two".into(), ex("2^-1 * 4")),
            ("t".into(), ex("-2^2 + 3*pi/pi")),
        ],
        hamiltonian: "x^2 * two / 4 + t*0".into(),
        j: vec![vec![num(0.0)]],
        r: vec![vec![num(1.0)]],
        g: vec![vec![num(1.0)]],
        ..Default::default()
    };
    let m = ExprPhs::new(&spec).unwrap();
    // two = 2, t = −1: H = x²/2.
    assert_eq!(m.hamiltonian(&[3.0]), 4.5);
    assert_eq!(m.hessian(&[3.0]).unwrap()[(0, 0)], 1.0);
}
