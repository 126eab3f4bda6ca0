//! The bounds on expressions ([`Limits`]) against the four shapes that used to overflow the
//! stack (5 000 nested parentheses, 200 000 unary minus signs, an `x^x^…` tower, a flat sum
//! whose derivative recursed once per term), each at and beyond its limit, on a thread with a
//! 2 MiB stack (the stack of a `cargo test` thread, a quarter of the main thread's).

// The model errors are returned whole, as the library does (see its `lib.rs`).
#![allow(clippy::result_large_err)]

use phs_core::nonlinear::NonlinearPhs;
use phs_expr::{ExprError, ExprPhs, Limit, Limits, ModelSpec, Value};

const STACK: usize = 2 << 20;

/// `f` on a fresh thread with a 2 MiB stack.
fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(STACK)
        .spawn(f)
        .expect("thread")
        .join()
        .expect("no panic, no overflow")
}

/// A one-state model `H(x) = h`, `ẋ = −∇H + u`.
fn model(h: String, limits: Limits) -> Result<ExprPhs, ExprError> {
    let n = |v: f64| Value::Number(v);
    ExprPhs::new(&ModelSpec {
        states: vec!["x".into()],
        hamiltonian: h,
        j: vec![vec![n(0.0)]],
        r: vec![vec![n(1.0)]],
        g: vec![vec![n(1.0)]],
        limits,
        ..Default::default()
    })
}

fn build(h: String) -> Result<ExprPhs, ExprError> {
    on_small_stack(move || model(h, Limits::DEFAULT))
}

/// The error is a [`ExprError::TooLarge`] of the Hamiltonian for `limit` at `pos`.
fn assert_too_large(r: Result<ExprPhs, ExprError>, limit: Limit, pos: Option<usize>) {
    let e = r.expect_err("beyond the limit");
    match &e {
        ExprError::TooLarge {
            key,
            limit: l,
            pos: p,
            text,
            ..
        } => {
            assert_eq!(key, "hamiltonian", "{e}");
            assert_eq!(*l, limit, "{e}");
            if let Some(pos) = pos {
                assert_eq!(*p, pos, "{e}");
            }
            assert!(
                text.chars().count() <= 102,
                "excerpt, not the whole text: {e}"
            );
        }
        _ => panic!("not TooLarge: {e}"),
    }
    let msg = e.to_string();
    assert!(msg.len() < 400, "a short message: {msg}");
    assert!(
        msg.starts_with("hamiltonian: ") && msg.contains("at position"),
        "{msg}"
    );
}

const D: usize = Limits::DEFAULT.depth;

#[test]
fn nested_parentheses_at_and_beyond_the_depth_limit() {
    let nest = |k: usize| format!("{}x*x{}", "(".repeat(k), ")".repeat(k));
    let m = build(nest(D)).expect("256 levels are allowed");
    assert_eq!(m.hamiltonian(&[3.0]), 9.0);
    assert_eq!(m.hessian(&[3.0]).unwrap()[(0, 0)], 2.0);
    // The (D+1)-th `(` is where the limit is exceeded.
    assert_too_large(build(nest(D + 1)), Limit::Depth(D), Some(D + 1));
    assert_too_large(build(nest(5_000)), Limit::Depth(D), Some(D + 1));
    // Function calls count as levels too.
    let calls = |k: usize| format!("{}x{}", "sin(".repeat(k), ")".repeat(k));
    assert!(build(calls(D)).is_ok());
    assert_too_large(build(calls(D + 1)), Limit::Depth(D), None);
}

#[test]
fn unary_minus_chains_at_and_beyond_the_depth_limit() {
    let chain = |k: usize| format!("{}x*x", "-".repeat(k));
    let m = build(chain(D)).expect("256 signs are allowed");
    assert_eq!(m.hamiltonian(&[2.0]), 4.0, "an even number of signs");
    assert_too_large(build(chain(D + 1)), Limit::Depth(D), Some(D + 1));
    assert_too_large(build(chain(200_000)), Limit::Depth(D), Some(D + 1));
    let plus = format!("{}x*x", "+".repeat(200_000));
    assert_too_large(build(plus), Limit::Depth(D), Some(D + 1));
}

#[test]
fn power_towers_at_and_beyond_the_depth_limit() {
    let tower = |k: usize| format!("{}x", "x^".repeat(k));
    let m = build(tower(D)).expect("a tower of 256 exponents is allowed");
    // x^x^…^x = 1 at x = 1, and its derivative there is 1 (only the base moves).
    assert_eq!(m.hamiltonian(&[1.0]), 1.0);
    let mut g = [0.0];
    m.grad_hamiltonian(&[1.0], &mut g);
    assert!((g[0] - 1.0).abs() < 1e-12, "{}", g[0]);
    // The (D+1)-th `^` is at character 2(D+1) (1-based).
    assert_too_large(build(tower(D + 1)), Limit::Depth(D), Some(2 * D + 2));
    assert_too_large(build(tower(20_000)), Limit::Depth(D), Some(2 * D + 2));
}

/// `x + x + … + x` (`k` terms): `k` nodes, its derivative `k` more (the constants 1 … k).
#[test]
fn flat_sums_at_and_beyond_the_node_limit() {
    let sum = |k: usize| vec!["x"; k].join("+");
    // The sum that used to overflow in the derivative.
    let m = build(sum(30_000)).expect("30 000 terms are fine");
    assert_eq!(m.hamiltonian(&[2.0]), 60_000.0);
    let mut g = [0.0];
    m.grad_hamiltonian(&[2.0], &mut g);
    assert_eq!(g[0], 30_000.0);
    // Close to the limit: 2k + 2 nodes.
    let nodes = Limits::DEFAULT.nodes;
    let k = nodes / 2 - 10;
    let m = build(sum(k)).expect("just below the node limit");
    m.grad_hamiltonian(&[1.0], &mut g);
    assert_eq!(g[0], k as f64);
    // Beyond: the limit is met while parsing (k ≥ nodes) or while differentiating.
    assert_too_large(build(sum(nodes / 2 + 10)), Limit::Nodes(nodes), None);
    assert_too_large(build(sum(nodes - 10)), Limit::Nodes(nodes), None);
}

/// The derivatives are bounded as they grow: a Hamiltonian that parses within the node limit
/// but whose Hessian does not (small limits, so the test is quick).
#[test]
fn derivatives_are_bounded_while_they_grow() {
    let h = "exp(sin(x)*cos(x)) * tanh(x^3 + x) / (1 + x^2)".to_string();
    let small = |nodes, diff_steps| Limits {
        nodes,
        diff_steps,
        ..Limits::DEFAULT
    };
    // Parsing alone needs a dozen nodes; the gradient and Hessian many more.
    assert!(on_small_stack({
        let h = h.clone();
        move || model(h, small(1_000, 100_000)).is_ok()
    }));
    let e = on_small_stack({
        let h = h.clone();
        move || model(h, small(40, 100_000))
    });
    assert_too_large(e, Limit::Nodes(40), None);
    let e = on_small_stack(move || model(h, small(1_000, 20)));
    assert_too_large(e, Limit::DiffSteps(20), None);
}

#[test]
fn overlong_expressions_are_refused_before_parsing() {
    let limits = Limits {
        chars: 50,
        ..Limits::DEFAULT
    };
    let ok = "x^2 + ".repeat(8) + "x";
    assert!(ok.chars().count() <= 50);
    assert!(model(ok, limits).is_ok());
    let long = "x^2 + ".repeat(20) + "x";
    assert_too_large(model(long, limits), Limit::Chars(50), Some(51));
}
