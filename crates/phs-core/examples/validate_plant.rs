//! A PHS from its matrices: the checks of the constructor, the Hurwitz margin, controllability
//! and observability, and what an invalid model is told.
//!
//! ```text
//! cargo run -p phs-core --example validate_plant
//! ```

use faer::mat;
use phs_core::LinearPhs;

fn main() -> Result<(), phs_core::PhsError> {
    // A mass–spring–damper: x = (elongation, momentum), k = 2, m = 1, d = 0.1, force input.
    let (j, r) = (mat![[0.0, 1.0], [-1.0, 0.0]], mat![[0.0, 0.0], [0.0, 0.1]]);
    let (q, b) = (mat![[2.0, 0.0], [0.0, 1.0]], mat![[0.0], [1.0]]);
    let plant = LinearPhs::new(j, r.clone(), q.clone(), b.clone())?;
    println!("A = (J − R)Q = {:?}", plant.a());
    println!("C = BᵀQ      = {:?}", plant.c());
    let margin = phs_core::analysis::hurwitz_margin("A", plant.a().as_ref())?;
    println!("Hurwitz margin −max Re λ(A) = {margin:.6} (closed form d/(2m) = 0.05)");
    plant.check_controllable_observable()?;
    println!("controllable and observable");

    let not_skew = LinearPhs::new(
        mat![[0.0, 1.0], [1.0, 0.0]],
        r.clone(),
        q.clone(),
        b.clone(),
    );
    println!("J not skew:    {}", not_skew.unwrap_err());
    let not_pd = LinearPhs::new(
        mat![[0.0, 1.0], [-1.0, 0.0]],
        r,
        mat![[2.0, 0.0], [0.0, -1.0]],
        b,
    );
    println!("Q not definite: {}", not_pd.unwrap_err());
    Ok(())
}
