//! The sampled-data loop against its one-period map (exact plant discretization).

use faer::{mat, Mat};
use phs_core::discrete::{discretize, Method};
use phs_core::{LinearPhs, PhController};
use phs_sim::sampled::{one_period_map, one_period_spectral_radius, substeps};
use phs_sim::{SampledLoop, SparseLinearPlant};

fn plant() -> LinearPhs {
    // Mass–spring–damper, force input, velocity output.
    LinearPhs::new(
        mat![[0.0, 1.0], [-1.0, 0.0]],
        mat![[0.0, 0.0], [0.0, 0.05]],
        mat![[4.0, 0.0], [0.0, 1.0]],
        mat![[0.0], [1.0]],
    )
    .unwrap()
}

fn controller() -> PhController {
    controller_with(0.2)
}

fn controller_with(d: f64) -> PhController {
    PhController::new(
        mat![[0.0, 2.0], [-2.0, 0.0]],
        mat![[0.3, 0.0], [0.0, 0.2]],
        mat![[1.0, 0.0], [0.0, 2.0]],
        mat![[0.5], [1.0]],
        mat![[d]],
    )
    .unwrap()
}

fn apply(map: &Mat<f64>, z: &[f64]) -> Vec<f64> {
    (0..map.nrows())
        .map(|i| (0..z.len()).map(|j| map[(i, j)] * z[j]).sum())
        .collect()
}

#[test]
fn simulation_follows_the_one_period_map() {
    let p = plant();
    let sp = SparseLinearPlant::from_dense(&p);
    let c = p.c();
    for (method, delay) in [
        (Method::Midpoint, false),
        (Method::Zoh, false),
        (Method::Midpoint, true),
    ] {
        let h = 0.1;
        let dc = discretize(&controller(), h, method).unwrap();
        let map = one_period_map(p.a().as_ref(), p.b(), c.as_ref(), &dc, delay).unwrap();
        let lp = SampledLoop::new(&sp, dc.clone(), h / 2000.0, delay).unwrap();
        let (x0, xc0) = ([0.3, -0.1], [0.05, 0.0]);
        let n_samples = 40;
        let traj = lp
            .simulate(
                &x0,
                &xc0,
                controller().qc(),
                n_samples,
                &[
                    ("pos".into(), vec![1.0, 0.0]),
                    ("mom".into(), vec![0.0, 1.0]),
                ],
            )
            .unwrap();
        let mut z: Vec<f64> = x0.iter().chain(&xc0).copied().collect();
        if delay {
            z.push(0.0);
        }
        for _ in 0..n_samples {
            z = apply(&map, &z);
        }
        let pos = traj.signal("pos").unwrap()[n_samples];
        let mom = traj.signal("mom").unwrap()[n_samples];
        // The plant's midpoint rule with dt = h/2000 is second order: ~1e−8 relative here.
        assert!(
            (pos - z[0]).abs() < 1e-7 && (mom - z[1]).abs() < 1e-7,
            "{method:?} {delay}: {pos} {mom} vs {z:?}"
        );
    }
}

#[test]
fn slow_sampling_destabilizes_the_loop_and_fast_sampling_does_not() {
    let p = plant();
    let c = p.c();
    let rho = |h: f64, delay: bool| {
        // A high-gain velocity feedthrough (D_c = 5): sampled, it overshoots once h·D_c ≳ 2.
        let dc = discretize(&controller_with(5.0), h, Method::Zoh).unwrap();
        one_period_spectral_radius(p.a().as_ref(), p.b(), c.as_ref(), &dc, delay).unwrap()
    };
    assert!(rho(0.01, false) < 1.0 && rho(0.01, true) < 1.0);
    // As h → 0, ρ ≈ e^{h·max Re λ(A_cl)}: just below 1.
    assert!(rho(1e-4, false) > 0.999);
    // Sampled slowly (and more so with a computation delay) the same loop is unstable.
    assert!(rho(1.0, false) > 1.0, "{}", rho(1.0, false));
    assert!(rho(0.5, true) > 1.0, "{}", rho(0.5, true));
}

#[test]
fn sample_times_must_be_whole_multiples_of_the_step() {
    assert_eq!(substeps(1e-3, 1e-4).unwrap(), 10);
    assert!(substeps(1.5e-4, 1e-4).is_err());
    assert!(substeps(0.0, 1e-4).is_err());
}
