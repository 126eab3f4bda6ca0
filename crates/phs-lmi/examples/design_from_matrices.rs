//! An OBSF design from the matrices of a PHS: observer gain `L` by Corollary 1, the PH
//! controller by Corollary 2, and the solver-independent certificate of both stages.
//!
//! ```text
//! cargo run -p phs-lmi --example design_from_matrices
//! ```

use faer::{mat, Mat};
use phs_lmi::design::{DesignOptions, DesignRecord};
use phs_lmi::feedback::{feedback_lmi, Corollary2Params};
use phs_lmi::observer::{observer_lmi, Corollary1Params};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Two masses and two springs (state: elongations e₁, e₂, momenta p₁, p₂), viscous damping
    // on mass 1, the force on mass 2 as input and its velocity as the collocated output.
    let j = mat![
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, -1.0, 1.0],
        [-1.0, 1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 0.0]
    ];
    let r = Mat::from_fn(4, 4, |i, k| if (i, k) == (2, 2) { 0.1 } else { 0.0 });
    let q = Mat::from_fn(
        4,
        4,
        |i, k| if i == k { [2.0, 1.0, 1.0, 1.0][i] } else { 0.0 },
    );
    let b = mat![[0.0], [0.0], [0.0], [1.0]];
    let plant = phs_core::LinearPhs::new(j, r, q, b)?;
    let open_loop = phs_core::analysis::hurwitz_margin("A", plant.a().as_ref())?;

    let dc = mat![[0.5]];
    let opts = DesignOptions::default();
    let p1 = Corollary1Params::scaled_identity(4, 1, 0.01, 1e3, 0.01, 1e3, 1.0);
    let obs = observer_lmi(&plant, dc.as_ref(), &p1, &opts)?;
    let p2 = Corollary2Params::scaled_identity(4, 1e-3, 1e3, 1e-3, 1e3);
    let fb = feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &p2, &opts)?;

    println!("open-loop Hurwitz margin          {open_loop:.4e}");
    println!(
        "observer error dynamics A_D − LC  margin {:.4e}",
        obs.certificate.error_dynamics.margin
    );
    let cert = &fb.certificate;
    for h in &cert.hurwitz {
        println!("{:<48} margin {:.4e}", h.name, h.margin);
    }
    println!(
        "controller: ISP δ = {:.4e}, OSP ε = {:.4e}, ZSD margin {:.4e}",
        cert.passivity.isp_delta, cert.passivity.osp_epsilon, cert.passivity.zsd_hurwitz_margin
    );
    println!(
        "matching residual (eq. 12)        {:.2e}",
        cert.matching_residual
    );
    println!("K = {:?}", fb.k);
    let record = DesignRecord::new(&plant, dc.as_ref(), &obs, &fb);
    println!(
        "design record: {} SDP stage(s), {} interior-point iterations, certificate pass = {}",
        record.solver.stages.len(),
        record.solver.iterations,
        record.certificate.pass
    );
    Ok(())
}
