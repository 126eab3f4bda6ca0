//! A mass–spring pair damped by `u = −D_c y` through the implicit midpoint rule: the energy
//! decays, the discrete power balance holds to rounding, and the trajectory is written as CSV.
//!
//! ```text
//! cargo run -p phs-sim --example damped_oscillator -- out.csv
//! ```

use faer::mat;
use phs_sim::SparseLinearPlant;
use phs_sim::{ControlLaw, LinearClosedLoop, Observer, Probe, ProbeKind, Recording, Reference};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (j, r) = (mat![[0.0, 1.0], [-1.0, 0.0]], mat![[0.0, 0.0], [0.0, 0.0]]);
    let (q, b) = (mat![[2.0, 0.0], [0.0, 1.0]], mat![[0.0], [1.0]]);
    let plant = SparseLinearPlant::from_dense(&phs_core::LinearPhs::new(j, r, q, b)?);
    let law = ControlLaw::FeedthroughOnly { dc: mat![[0.5]] };
    let dt = 1e-3;
    let sim = LinearClosedLoop::new(&plant, Observer::none(1), &law, dt)?;
    let rec = Recording::new(500)
        .with(Probe::plant("q", vec![1.0, 0.0]))
        .with(Probe::new("y", ProbeKind::Output(0)))
        .with(Probe::new("H", ProbeKind::PlantEnergy))
        .with(Probe::new("balance", ProbeKind::PowerBalanceResidual));
    let traj = sim.simulate(&[1.0, 0.0], &[], 20_000, &Reference::Zero, &rec)?;
    let h = traj.signal("H").ok_or("no H")?;
    let worst = traj
        .signal("balance")
        .ok_or("no balance")?
        .iter()
        .fold(0.0f64, |a, e| a.max(e.abs()));
    println!(
        "H(0) = {:.6}, H(20 s) = {:.6e}; largest |power-balance residual| = {worst:.2e}",
        h[0],
        h[h.len() - 1]
    );
    match std::env::args().nth(1) {
        Some(path) => {
            traj.write_csv(&path)?;
            println!("trajectory written to {path}");
        }
        None => print!("{}", traj.to_csv()),
    }
    Ok(())
}
