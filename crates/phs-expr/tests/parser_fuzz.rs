//! Property tests of the expression parser, each case on a thread with a 2 MiB stack: random
//! bytes, token soup, deep nesting and long chains never panic nor overflow the stack, and
//! either build a model or give an error located inside the input; random valid expressions
//! evaluate as a direct evaluation of the same tree does, and their symbolic gradient and
//! Hessian agree with central finite differences (the oracle) wherever those are finite.

// The model errors are returned whole, as the library does (see its `lib.rs`).
#![allow(clippy::result_large_err)]

use phs_core::nonlinear::NonlinearPhs;
use phs_expr::{ExprError, ExprPhs, Limit, Limits, ModelSpec, Value};
use proptest::prelude::*;

const STACK: usize = 2 << 20;

fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(STACK)
        .spawn(f)
        .expect("thread")
        .join()
        .expect("no panic, no stack overflow")
}

/// A two-state model (`a`, `b`, parameter `k = 2`) with Hamiltonian `h`.
fn model(h: String) -> Result<ExprPhs, ExprError> {
    let n = |v: f64| Value::Number(v);
    ExprPhs::new(&ModelSpec {
        states: vec!["a".into(), "b".into()],
        parameters: vec![("k".into(), n(2.0))],
        hamiltonian: h,
        j: vec![vec![n(0.0), n(1.0)], vec![n(-1.0), n(0.0)]],
        r: vec![vec![n(0.0), n(0.0)], vec![n(0.0), n(0.5)]],
        g: vec![vec![n(0.0)], vec![n(1.0)]],
        ..Default::default()
    })
}

/// Builds on a small stack; checks that an error is located inside the text (1-based
/// position ≤ length + 1) and is one short paragraph.
fn build_checked(h: String) -> Result<ExprPhs, ExprError> {
    let len = h.chars().count();
    let r = on_small_stack(move || model(h));
    if let Err(e) = &r {
        let pos = match e {
            ExprError::Syntax { pos, .. }
            | ExprError::UnknownSymbol { pos, .. }
            | ExprError::Domain { pos, .. }
            | ExprError::TooLarge { pos, .. } => Some(*pos),
            ExprError::Invalid { .. } => None,
        };
        if let Some(pos) = pos {
            assert!(
                pos >= 1 && pos <= len + 1,
                "position {pos} outside 1..={}: {e}",
                len + 1
            );
        }
        assert_eq!(e.key(), "hamiltonian", "{e}");
        let msg = e.to_string();
        assert!(!msg.contains('\n') || msg.len() < 600, "{msg}");
        assert!(msg.len() < 1200, "message of {} bytes", msg.len());
    }
    r
}

const TOKENS: &[&str] = &[
    "a", "b", "k", "pi", "1", "2.5", "1e3", "1e999", ".5", "2.0.0", "(", ")", "+", "-", "*", "/",
    "^", "**", "sin", "cos", "exp", "log", "sqrt", "abs", "tanh", " ", "×", "−", "÷", "q", "@",
    "1e", "2x", "_", ",",
];

/// Random valid expressions over `a`, `b` and `k`, kept away from singularities.
#[derive(Debug, Clone)]
enum E {
    A,
    B,
    K,
    C(f64),
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    /// `u / (1 + v^2)`.
    Div(Box<E>, Box<E>),
    Neg(Box<E>),
    Sq(Box<E>),
    Cube(Box<E>),
    Sin(Box<E>),
    Cos(Box<E>),
    Tanh(Box<E>),
    Atan(Box<E>),
    /// `exp(tanh(u))`.
    ExpT(Box<E>),
    /// `log(1 + u^2)`.
    LogSq(Box<E>),
    /// `sqrt(1 + u^2)`.
    SqrtSq(Box<E>),
    /// `(1 + u^2)^1.5`.
    PowF(Box<E>),
}

impl E {
    fn text(&self) -> String {
        use E::*;
        match self {
            A => "a".into(),
            B => "b".into(),
            K => "k".into(),
            C(c) => format!("{c}"),
            Add(x, y) => format!("({} + {})", x.text(), y.text()),
            Sub(x, y) => format!("({} - {})", x.text(), y.text()),
            Mul(x, y) => format!("{} * {}", x.paren(), y.paren()),
            Div(x, y) => format!("{} / (1 + {}^2)", x.paren(), y.paren()),
            Neg(x) => format!("-{}", x.paren()),
            Sq(x) => format!("{}^2", x.paren()),
            Cube(x) => format!("{}**3", x.paren()),
            Sin(x) => format!("sin({})", x.text()),
            Cos(x) => format!("cos({})", x.text()),
            Tanh(x) => format!("tanh({})", x.text()),
            Atan(x) => format!("atan({})", x.text()),
            ExpT(x) => format!("exp(tanh({}))", x.text()),
            LogSq(x) => format!("log(1 + {}^2)", x.paren()),
            SqrtSq(x) => format!("sqrt(1 + {}^2)", x.paren()),
            PowF(x) => format!("(1 + {}^2)^1.5", x.paren()),
        }
    }

    fn paren(&self) -> String {
        format!("({})", self.text())
    }

    fn eval(&self, a: f64, b: f64) -> f64 {
        use E::*;
        let e = |x: &E| x.eval(a, b);
        match self {
            A => a,
            B => b,
            K => 2.0,
            C(c) => *c,
            Add(x, y) => e(x) + e(y),
            Sub(x, y) => e(x) - e(y),
            Mul(x, y) => e(x) * e(y),
            Div(x, y) => e(x) / (1.0 + e(y).powi(2)),
            Neg(x) => -e(x),
            Sq(x) => e(x).powi(2),
            Cube(x) => e(x).powi(3),
            Sin(x) => e(x).sin(),
            Cos(x) => e(x).cos(),
            Tanh(x) => e(x).tanh(),
            Atan(x) => e(x).atan(),
            ExpT(x) => e(x).tanh().exp(),
            LogSq(x) => (1.0 + e(x).powi(2)).ln(),
            SqrtSq(x) => (1.0 + e(x).powi(2)).sqrt(),
            PowF(x) => (1.0 + e(x).powi(2)).powf(1.5),
        }
    }
}

fn expr() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        Just(E::A),
        Just(E::B),
        Just(E::K),
        (-3.0..3.0f64).prop_map(|c| E::C((c * 100.0).round() / 100.0)),
    ];
    leaf.prop_recursive(5, 40, 2, |inner| {
        let b = |f: fn(Box<E>) -> E| inner.clone().prop_map(move |x| f(Box::new(x)));
        let bin = |f: fn(Box<E>, Box<E>) -> E| {
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| f(Box::new(x), Box::new(y)))
        };
        prop_oneof![
            bin(E::Add),
            bin(E::Sub),
            bin(E::Mul),
            bin(E::Div),
            b(E::Neg),
            b(E::Sq),
            b(E::Cube),
            b(E::Sin),
            b(E::Cos),
            b(E::Tanh),
            b(E::Atan),
            b(E::ExpT),
            b(E::LogSq),
            b(E::SqrtSq),
            b(E::PowF),
        ]
    })
}

/// Central difference of `f` at `x` along coordinate `i`, step `h·(1 + |x_i|)`.
fn central(f: impl Fn(&[f64]) -> f64, x: [f64; 2], i: usize) -> (f64, f64) {
    let h = 1e-5 * (1.0 + x[i].abs());
    let (mut p, mut m) = (x, x);
    p[i] += h;
    m[i] -= h;
    let (fp, fm) = (f(&p), f(&m));
    ((fp - fm) / (2.0 * h), fp.abs().max(fm.abs()) / h)
}

fn close(exact: f64, fd: f64, roundoff: f64) -> bool {
    (exact - fd).abs() <= 1e-5 * (1.0 + exact.abs()) + 1e-12 * roundoff
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    /// Long flat chains of binary operators: built (iteratively) or refused by a limit.
    #[test]
    fn long_chains_are_bounded(n in 1usize..40_000, op in 0..4usize) {
        let sep = ["+", "-", "*", "/"][op];
        let text = vec!["a"; n].join(sep);
        match build_checked(text) {
            Ok(m) => prop_assert!(m.hamiltonian(&[1.0, 1.0]).is_finite()),
            Err(e) => prop_assert!(
                matches!(e, ExprError::TooLarge { limit: Limit::Nodes(_), .. }),
                "{e}"
            ),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let _ = build_checked(String::from_utf8_lossy(&bytes).into_owned());
    }

    #[test]
    fn token_soup_is_parsed_or_located(toks in proptest::collection::vec(0..TOKENS.len(), 0..80)) {
        let text: String = toks.iter().map(|&i| TOKENS[i]).collect();
        let _ = build_checked(text);
    }

    /// `depth` wrappers (parentheses, calls, signs, exponents) around `a*b`: accepted up to the
    /// depth limit, a `TooLarge` error beyond it, whatever the mix.
    #[test]
    fn deep_nesting_is_bounded(kinds in proptest::collection::vec(0..4u8, 0..700)) {
        let (mut pre, mut post) = (String::new(), String::new());
        for k in &kinds {
            match k {
                0 => { pre.push('('); post.insert(0, ')'); }
                1 => { pre.push_str("cos("); post.insert(0, ')'); }
                2 => pre.push('-'),
                _ => pre.push_str("b^"),
            }
        }
        let text = format!("{pre}a*b{post}");
        let r = build_checked(text);
        if kinds.len() <= Limits::DEFAULT.depth {
            prop_assert!(r.is_ok(), "{:?}", r.err());
        } else {
            let e = r.unwrap_err();
            prop_assert!(
                matches!(e, ExprError::TooLarge { limit: Limit::Depth(_), .. }),
                "{e}"
            );
        }
    }


    #[test]
    fn valid_expressions_match_evaluation_and_finite_differences(
        e in expr(),
        a in -1.5..1.5f64,
        b in -1.5..1.5f64,
    ) {
        let text = e.text();
        let m = build_checked(text.clone()).map_err(|err| TestCaseError::fail(format!("{text}: {err}")))?;
        let x = [a, b];
        let want = e.eval(a, b);
        prop_assume!(want.is_finite() && want.abs() < 1e8);
        let got = m.hamiltonian(&x);
        prop_assert!((got - want).abs() <= 1e-12 * (1.0 + want.abs()), "{text}: {got} vs {want}");
        let mut g = [0.0; 2];
        m.grad_hamiltonian(&x, &mut g);
        let h = m.hessian(&x).unwrap();
        for i in 0..2 {
            let (fd, round) = central(|y| e.eval(y[0], y[1]), x, i);
            if fd.is_finite() {
                prop_assert!(close(g[i], fd, round), "{text}: ∂H/∂x{i} = {} vs fd {fd}", g[i]);
            }
            for k in 0..2 {
                let (fd, round) = central(|y| { let mut gy = [0.0; 2]; m.grad_hamiltonian(y, &mut gy); gy[k] }, x, i);
                if fd.is_finite() {
                    prop_assert!(close(h[(i, k)], fd, round), "{text}: H_{i}{k} = {} vs fd {fd}", h[(i, k)]);
                }
            }
        }
    }
}
