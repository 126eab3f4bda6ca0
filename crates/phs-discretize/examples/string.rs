//! The wave equation (a uniform string, clamped at `a`, forced at `b`) discretized on the
//! staggered grid: the sizes, the exact skew-symmetry of `J`, and the energy balance
//! `dH/dt = −(Qx)ᵀR(Qx) + uᵀy` at a random state.
//!
//! ```text
//! cargo run -p phs-discretize --example string -- 50
//! ```

use phs_discretize::{discretize, BcPhsSpec, BoundaryCondition, End, VariableKind, VariableSpec};

fn var(name: &str, kind: VariableKind, boundary: BoundaryCondition) -> VariableSpec {
    VariableSpec {
        name: name.into(),
        kind,
        coefficient: 1.0.into(),
        reciprocal: false,
        boundary,
        input_name: None,
        damping: None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n_d: usize = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => 20,
    };
    let spec = BcPhsSpec {
        domain: [0.0, 1.0],
        n_d,
        variables: vec![
            var("strain", VariableKind::Strain, BoundaryCondition::Input),
            var(
                "momentum",
                VariableKind::Momentum,
                BoundaryCondition::Homogeneous,
            ),
        ],
        p1: vec![vec![0.0, 1.0], vec![1.0, 0.0]],
        p0: None,
        velocity_end: End::Left,
    };
    let model = discretize(&spec)?;
    println!(
        "n_d = {n_d}: {} states, {} input(s) {:?}, h = {:.6}",
        model.n(),
        model.m(),
        model.input_names(),
        model.h()
    );
    let j = model.j_dense();
    println!("‖J + Jᵀ‖_max = {:e}", (&j + j.transpose()).norm_max());
    let x: Vec<f64> = (0..model.n()).map(|i| (0.37 * i as f64).sin()).collect();
    let u = [0.7];
    let xdot = model.rhs(&x, &u);
    let y = model.output(&x);
    let dh: f64 = (0..model.n())
        .map(|i| model.q_diag()[i] * x[i] * xdot[i])
        .sum();
    println!("dH/dt = {dh:.15e}, uᵀy = {:.15e}", u[0] * y[0]);
    let linear = model.to_linear_phs()?;
    let margin = phs_core::analysis::hurwitz_margin("A", linear.a().as_ref())?;
    println!("lossless: max Re λ(A) = {:.3e}", -margin);
    Ok(())
}
