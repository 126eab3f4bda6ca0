//! The paper's two benchmark systems: the MEMS optical switch at its operating point (Table III,
//! eq. (16)) and the Timoshenko beam discretized at the design and plant resolutions of
//! Section III-A.
//!
//! ```text
//! cargo run -p phs-examples --example benchmark_systems
//! ```

use phs_examples::mems::Mems;
use phs_examples::TimoshenkoParams;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mems = Mems::paper();
    let eq = mems.equilibrium(0.5e-6)?;
    println!(
        "MEMS at q* = {:.3e} m: Q* = {:.5e} C, u* = {:.5e} V, y* = {:.5e} A",
        eq.x[0], eq.x[2], eq.u, eq.y
    );
    let lin = mems.linearize(&eq)?;
    let a = lin.a();
    println!("eq. (16), A = (J − R)∇²H(x*):");
    for i in 0..3 {
        println!(
            "  [{:+.4e} {:+.4e} {:+.4e}]",
            a[(i, 0)],
            a[(i, 1)],
            a[(i, 2)]
        );
    }
    for n_d in [10, 100] {
        let beam = TimoshenkoParams::paper(n_d).discretize()?;
        println!(
            "Timoshenko beam, n_d = {n_d}: {} states, outputs {:?}",
            beam.n(),
            beam.outputs().keys().collect::<Vec<_>>()
        );
    }
    Ok(())
}
