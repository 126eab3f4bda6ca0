//! The paper's fine beam plant (Timoshenko, n_d = 100, 400 states) runs on the simulator's fast
//! kernels (twisted two-chain band solve, pair-diagonal plant product), and those kernels give
//! the closed form of the midpoint map on it.

use faer::Mat;
use phs_examples::TimoshenkoParams;
use phs_sim::{
    ControlLaw, LinearClosedLoop, Observer, Probe, ProbeKind, Recording, Reference,
    SparseLinearPlant,
};

#[test]
fn paper_beam_plant_uses_the_fast_kernels_and_equals_the_cayley_map() {
    let d = TimoshenkoParams::paper(100).discretize().unwrap();
    let plant = SparseLinearPlant::new(d.j(), d.r(), &d.q(), d.b()).unwrap();
    let (n, m, nc) = (plant.n(), plant.m(), 6);
    assert_eq!(n, 400);
    // A small stable controller with deterministic entries (the coupling is what matters).
    let val = |i: usize, j: usize, s: usize| (((i * 31 + j * 17 + s * 7) % 13) as f64 - 6.0) / 6.0;
    let f = Mat::from_fn(
        nc,
        nc,
        |i, j| {
            if i == j {
                -3.0
            } else {
                0.5 * val(i, j, 1)
            }
        },
    );
    let gu = Mat::from_fn(nc, m, |i, j| val(i, j, 2));
    let gy = Mat::from_fn(nc, m, |i, j| val(i, j, 3));
    let k = Mat::from_fn(m, nc, |i, j| 0.5 * val(i, j, 4));
    let dc = Mat::from_fn(m, m, |i, j| if i == j { 0.5 } else { 0.0 });
    let obs = Observer::from_matrices(f, gu, gy).unwrap();
    let dt = 1e-4;
    let lp = LinearClosedLoop::new(&plant, obs, &ControlLaw::Obsf { k, dc }, dt).unwrap();
    assert_eq!(lp.plant_product_storage(), "pair-diagonal");
    assert_eq!(lp.plant_solve_kernel(), "two-chain");
    // RCM bandwidth 4 (wider than the bench's chain): lanes of 4 pairs.
    assert_eq!(lp.plant_factor_bandwidths(), (4, 4));
    assert!(!lp.plant_factor_pivoted());

    // Dense reference: z_{k+1} = (I − hA_cl)⁻¹(I + hA_cl) z_k.
    let nn = n + nc;
    let (a_cl, _) = lp.a_cl_triplets();
    let mut a = Mat::<f64>::zeros(nn, nn);
    for (i, j, v) in a_cl {
        a[(i, j)] += v;
    }
    let h = 0.5 * dt;
    let minus = Mat::from_fn(nn, nn, |i, j| f64::from(u8::from(i == j)) - h * a[(i, j)]);
    let plus = Mat::from_fn(nn, nn, |i, j| f64::from(u8::from(i == j)) + h * a[(i, j)]);
    let phi = phs_core::dense::matmul(
        phs_core::dense::inverse("I − hA_cl", minus.as_ref())
            .unwrap()
            .as_ref(),
        plus.as_ref(),
    );
    let x0: Vec<f64> = (0..n).map(|i| 1e-2 * (i as f64 * 0.13).sin()).collect();
    let xh0: Vec<f64> = (0..nc).map(|i| 1e-3 * i as f64).collect();
    let steps = 400;
    let mut z: Vec<f64> = x0.iter().chain(&xh0).copied().collect();
    for _ in 0..steps {
        z = (0..nn)
            .map(|i| (0..nn).map(|j| phi[(i, j)] * z[j]).sum())
            .collect();
    }
    let (x, xh) = lp.run_final(&x0, &xh0, steps).unwrap();
    let scale = z.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    let err = x
        .iter()
        .chain(&xh)
        .zip(&z)
        .fold(0.0f64, |s, (u, v)| s.max((u - v).abs()));
    assert!(
        err <= 1e-11 * scale,
        "fast kernels vs dense Cayley map after {steps} steps: {err:e} (scale {scale:e})"
    );
}

#[test]
fn paper_beam_plant_conserves_energy_on_the_fast_kernels() {
    // The paper's beam is lossless (no damping): with u = 0 the midpoint rule conserves the
    // discrete energy to rounding, here over 1e5 steps of the two-chain / pair-diagonal step.
    let d = TimoshenkoParams::paper(100).discretize().unwrap();
    let plant = SparseLinearPlant::new(d.j(), d.r(), &d.q(), d.b()).unwrap();
    assert_eq!(plant.dissipation(&vec![1.0; plant.n()]), 0.0);
    let m = plant.m();
    let lp = LinearClosedLoop::new(&plant, Observer::none(m), &ControlLaw::OpenLoop, 1e-4).unwrap();
    assert_eq!(
        (lp.plant_solve_kernel(), lp.plant_product_storage()),
        ("two-chain", "pair-diagonal")
    );
    let x0: Vec<f64> = (0..plant.n())
        .map(|i| ((i * 7 % 11) as f64 - 5.0) / 5.0)
        .collect();
    let rec = Recording::new(10_000).with(Probe::new("H", ProbeKind::PlantEnergy));
    let tr = lp
        .simulate(&x0, &[], 100_000, &Reference::Zero, &rec)
        .unwrap();
    let h = tr.signal("H").unwrap();
    assert_eq!(h.len(), 11);
    let drift = h.iter().map(|v| (v - h[0]).abs()).fold(0.0, f64::max) / h[0];
    eprintln!("paper beam, 1e5 lossless steps: relative energy drift {drift:e}");
    assert!(drift <= 1e-12, "relative energy drift {drift:e}");
}
