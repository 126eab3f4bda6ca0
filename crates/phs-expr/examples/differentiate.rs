//! Parses a Hamiltonian, derives its gradient and Hessian symbolically, and evaluates them at
//! a state, next to central finite differences of `H` as a check.
//!
//! ```text
//! cargo run -p phs-expr --example differentiate
//! cargo run -p phs-expr --example differentiate -- "q^2/2 + cos(p)" 0.3 1.2
//! ```
//!
//! The first argument is `H(q, p)`; the next two are the state (default `q = 0.4`, `p = -0.7`).
//! An expression that does not parse prints the located error and exits with status 1.

use phs_core::nonlinear::NonlinearPhs;
use phs_expr::{ExprPhs, ModelSpec, Value};

fn main() {
    let mut args = std::env::args().skip(1);
    let h = args
        .next()
        .unwrap_or_else(|| "p^2 / (2*m) + k*(1 - cos(q)) + q^4/4".into());
    let state: Vec<f64> = args.filter_map(|a| a.parse().ok()).collect();
    let x = match state[..] {
        [q, p] => [q, p],
        _ => [0.4, -0.7],
    };
    let n = |v: f64| Value::Number(v);
    let spec = ModelSpec {
        states: vec!["q".into(), "p".into()],
        parameters: vec![("m".into(), n(0.5)), ("k".into(), n(3.0))],
        hamiltonian: h.clone(),
        j: vec![vec![n(0.0), n(1.0)], vec![n(-1.0), n(0.0)]],
        r: vec![vec![n(0.0), n(0.0)], vec![n(0.0), n(0.1)]],
        g: vec![vec![n(0.0)], vec![n(1.0)]],
        ..Default::default()
    };
    let model = match ExprPhs::new(&spec) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    if let Err(e) = model.check_at(&x) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    println!("H(q, p) = {h}   (m = 0.5, k = 3)");
    println!("at q = {}, p = {}:", x[0], x[1]);
    println!("  H        = {:.15e}", model.hamiltonian(&x));
    let mut grad = [0.0; 2];
    model.grad_hamiltonian(&x, &mut grad);
    let hess = model.hessian(&x).expect("exact Hessian");
    let fd = |i: usize| {
        let step = 1e-6 * (1.0 + x[i].abs());
        let (mut a, mut b) = (x, x);
        a[i] += step;
        b[i] -= step;
        (model.hamiltonian(&a) - model.hamiltonian(&b)) / (2.0 * step)
    };
    for (i, name) in ["q", "p"].iter().enumerate() {
        println!(
            "  ∂H/∂{name}    = {:.15e}   (central difference {:.9e})",
            grad[i],
            fd(i)
        );
    }
    println!(
        "  ∇²H      = [[{:.9e}, {:.9e}],",
        hess[(0, 0)],
        hess[(0, 1)]
    );
    println!(
        "              [{:.9e}, {:.9e}]]",
        hess[(1, 0)],
        hess[(1, 1)]
    );
}
