//! Nonlinear PHS: default output / vector field, FD Hessians, equilibria, linearization.

use faer::Mat;
use phs_core::nonlinear::{
    equilibrium, equilibrium_for_input, equilibrium_for_partial_state, fd_hessian,
    fd_rhs_jacobians, linearization_defect, linearize, EquilibriumSpec, NewtonOptions,
    NonlinearPhs,
};
use phs_core::{PhsError, Result};
use phs_examples::mems::MemsParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Duffing mass-spring-damper with force input plus an RC circuit with voltage input:
/// x = (q, p, Q_c), H = p²/2m + k₁q²/2 + k₂q⁴/4 + Q_c²/2C,
/// J = [[0,1,0],[−1,0,0],[0,0,0]], R = diag(0, b, 1/r), g = [[0,0],[1,0],[0,1/r]].
struct DuffingRc {
    m: f64,
    k1: f64,
    k2: f64,
    b: f64,
    c: f64,
    r: f64,
    analytic: bool,
}

impl DuffingRc {
    fn new(analytic: bool) -> Self {
        Self {
            m: 0.7,
            k1: 1.3,
            k2: 0.4,
            b: 0.2,
            c: 2.5,
            r: 0.8,
            analytic,
        }
    }
}

impl NonlinearPhs for DuffingRc {
    fn n(&self) -> usize {
        3
    }
    fn m(&self) -> usize {
        2
    }
    fn hamiltonian(&self, x: &[f64]) -> f64 {
        x[1] * x[1] / (2.0 * self.m)
            + 0.5 * self.k1 * x[0] * x[0]
            + 0.25 * self.k2 * x[0].powi(4)
            + x[2] * x[2] / (2.0 * self.c)
    }
    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]) {
        out[0] = self.k1 * x[0] + self.k2 * x[0].powi(3);
        out[1] = x[1] / self.m;
        out[2] = x[2] / self.c;
    }
    fn hessian(&self, x: &[f64]) -> Option<Mat<f64>> {
        if !self.analytic {
            return None;
        }
        let d = [
            self.k1 + 3.0 * self.k2 * x[0] * x[0],
            1.0 / self.m,
            1.0 / self.c,
        ];
        Some(Mat::from_fn(3, 3, |i, j| if i == j { d[i] } else { 0.0 }))
    }
    fn j(&self, _x: &[f64]) -> Mat<f64> {
        Mat::from_fn(3, 3, |i, j| match (i, j) {
            (0, 1) => 1.0,
            (1, 0) => -1.0,
            _ => 0.0,
        })
    }
    fn r(&self, _x: &[f64]) -> Mat<f64> {
        let d = [0.0, self.b, 1.0 / self.r];
        Mat::from_fn(3, 3, |i, j| if i == j { d[i] } else { 0.0 })
    }
    fn g(&self, _x: &[f64]) -> Mat<f64> {
        Mat::from_fn(3, 2, |i, j| match (i, j) {
            (1, 0) => 1.0,
            (2, 1) => 1.0 / self.r,
            _ => 0.0,
        })
    }
}

/// phs-examples' MEMS optical switch (eq. (15), Table III) without its analytic Hessian, so
/// that `linearize` and `fd_hessian` take the finite-difference route: x = (q, p, Q),
/// H = p²/2m + k₁q²/2 + k₂q⁴/4 + Q²(q_max − q)/(2εA_s), domain q < q_max.
struct Mems;
const MODEL: phs_examples::mems::Mems = phs_examples::mems::Mems::paper();
/// Table III.
const P: MemsParams = MODEL.params;

impl NonlinearPhs for Mems {
    fn n(&self) -> usize {
        MODEL.n()
    }
    fn m(&self) -> usize {
        MODEL.m()
    }
    fn check_state(&self, x: &[f64]) -> Result<()> {
        MODEL.check_state(x)
    }
    fn hamiltonian(&self, x: &[f64]) -> f64 {
        MODEL.hamiltonian(x)
    }
    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]) {
        MODEL.grad_hamiltonian(x, out)
    }
    fn j(&self, x: &[f64]) -> Mat<f64> {
        MODEL.j(x)
    }
    fn r(&self, x: &[f64]) -> Mat<f64> {
        MODEL.r(x)
    }
    fn g(&self, x: &[f64]) -> Mat<f64> {
        MODEL.g(x)
    }
    fn state_scale(&self) -> Vec<f64> {
        MODEL.state_scale()
    }
    fn input_scale(&self) -> Vec<f64> {
        MODEL.input_scale()
    }
}

#[test]
fn default_output_and_power_balance() {
    let sys = DuffingRc::new(true);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..20 {
        let x: Vec<f64> = (0..3).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let u: Vec<f64> = (0..2).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let y = sys.output(&x);
        let mut e = vec![0.0; 3];
        sys.grad_hamiltonian(&x, &mut e);
        assert!((y[0] - e[1]).abs() < 1e-15 && (y[1] - e[2] / sys.r).abs() < 1e-15);
        // dH/dt along f (from a central difference of H in time) = −∇HᵀR∇H + uᵀy.
        let f = sys.rhs(&x, &u);
        let dt = 1e-5;
        let xp: Vec<f64> = x.iter().zip(&f).map(|(a, b)| a + dt * b).collect();
        let xm: Vec<f64> = x.iter().zip(&f).map(|(a, b)| a - dt * b).collect();
        let hdot = (sys.hamiltonian(&xp) - sys.hamiltonian(&xm)) / (2.0 * dt);
        let diss = sys.b * e[1] * e[1] + e[2] * e[2] / sys.r;
        let supply = u[0] * y[0] + u[1] * y[1];
        assert!(
            (hdot - (supply - diss)).abs() < 1e-7 * (1.0 + diss.abs()),
            "{hdot} vs {}",
            supply - diss
        );
    }
}

#[test]
fn fd_hessian_matches_analytic() {
    let sys = DuffingRc::new(true);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let x: Vec<f64> = (0..3).map(|_| rng.gen_range(-3.0..3.0)).collect();
        let h = sys.hessian(&x).unwrap();
        let hf = fd_hessian(&sys, &x, &[1.0, 1.0, 1.0]).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((h[(i, j)] - hf[(i, j)]).abs() < 1e-8 * (1.0 + h[(i, j)].abs()));
            }
        }
    }
    // Badly scaled MEMS: FD Hessian vs the analytic one written out here.
    let x = [0.5e-6, 3e-11, 4e-11];
    let hf = fd_hessian(&Mems, &x, &Mems.state_scale()).unwrap();
    let ea = P.epsilon * P.a_s;
    let h = [
        [P.k1 + 3.0 * P.k2 * x[0] * x[0], 0.0, -x[2] / ea],
        [0.0, 1.0 / P.m, 0.0],
        [-x[2] / ea, 0.0, (P.q_max - x[0]) / ea],
    ];
    for i in 0..3 {
        for j in 0..3 {
            let tol = 1e-7 * h[i][j].abs().max(1e-3 * (h[i][i] * h[j][j]).sqrt());
            assert!(
                (h[i][j] - hf[(i, j)]).abs() < tol,
                "({i},{j}) {} vs {}",
                h[i][j],
                hf[(i, j)]
            );
        }
    }
    // Wrong scale length and non-positive scale are errors, not panics.
    assert!(matches!(
        fd_hessian(&Mems, &x, &[1.0]),
        Err(PhsError::Invalid { .. })
    ));
    assert!(matches!(
        fd_hessian(&Mems, &x, &[1.0, 0.0, 1.0]),
        Err(PhsError::Invalid { .. })
    ));
}

/// Real root of k₁q + k₂q³ = F (unique for k₁, k₂ > 0) by Cardano.
fn cubic_root(k1: f64, k2: f64, f: f64) -> f64 {
    let (p, q) = (k1 / k2, -f / k2);
    let d = (q * q / 4.0 + p * p * p / 27.0).sqrt();
    (-q / 2.0 + d).cbrt() + (-q / 2.0 - d).cbrt()
}

#[test]
fn equilibrium_for_input_and_partial_state_closed_form() {
    for analytic in [true, false] {
        let sys = DuffingRc::new(analytic);
        let u = [2.0, -0.6];
        let eq = equilibrium_for_input(&sys, &u, &[0.0, 0.0, 0.0]).unwrap();
        let q = cubic_root(sys.k1, sys.k2, u[0]);
        assert!((eq.x[0] - q).abs() < 1e-10, "{} vs {q}", eq.x[0]);
        assert!(eq.x[1].abs() < 1e-10);
        assert!((eq.x[2] - sys.c * u[1]).abs() < 1e-10);
        // Fix q and Q_c, solve p and both inputs: F = k₁q + k₂q³, V = Q_c/C, p = 0.
        let eq = equilibrium_for_partial_state(&sys, &[(0, 1.1), (2, 0.4)], &[0.0; 3], &[0.0; 2])
            .unwrap();
        assert!((eq.u[0] - (sys.k1 * 1.1 + sys.k2 * 1.1f64.powi(3))).abs() < 1e-10);
        assert!((eq.u[1] - 0.4 / sys.c).abs() < 1e-10);
        assert!(eq.x[1].abs() < 1e-10 && eq.x[0] == 1.1 && eq.x[2] == 0.4);
        // Linearization: Q = ∇²H(x*) (analytic or FD), and A equals the FD Jacobian of f.
        let lin = linearize(&sys, &eq.x).unwrap();
        let defect = linearization_defect(&sys, &lin, &eq.x, &eq.u).unwrap();
        assert!(defect < 1e-8, "defect {defect:e}");
        assert!((lin.q()[(0, 0)] - (sys.k1 + 3.0 * sys.k2 * 1.21)).abs() < 1e-8);
    }
}

#[test]
fn mems_equilibrium_and_linearization_match_the_paper() {
    // Table II: q* = 0.5e−6 m, p* = 0 gives Q* = 4.0363e−11 C and u* = 0.1083 V.
    let eq = equilibrium(
        &Mems,
        &EquilibriumSpec::PartialState(vec![(0, 0.5e-6)]),
        &[0.5e-6, 0.0, 1e-11],
        Some(&[0.0]),
        &NewtonOptions::default(),
    )
    .unwrap();
    assert!(
        (eq.x[2] - 4.0363e-11).abs() < 1e-4 * 4.0363e-11,
        "Q* = {:e}",
        eq.x[2]
    );
    assert!((eq.u[0] - 0.1083).abs() < 1e-4, "u* = {}", eq.u[0]);
    assert!(eq.x[1].abs() < 1e-20);
    // The same point from the input side, starting 20 % away.
    let eq2 = equilibrium_for_input(&Mems, &eq.u, &[0.4e-6, 0.0, 3.2e-11]).unwrap();
    assert!(
        (eq2.x[0] - 0.5e-6).abs() < 1e-9 * 0.5e-6,
        "q = {:e}",
        eq2.x[0]
    );
    assert!((eq2.x[2] - eq.x[2]).abs() < 1e-9 * eq.x[2]);
    // Linearization (FD Hessian: Mems has none) against eq. (22) of the paper.
    let lin = linearize(&Mems, &eq.x).unwrap();
    let a = lin.a();
    let (qs, qq, ea) = (eq.x[0], eq.x[2], P.epsilon * P.a_s);
    let paper = [
        [0.0, 1.0 / P.m, 0.0],
        [-3.0 * P.k2 * qs * qs - P.k1, -P.b / P.m, qq / ea],
        [qq / (ea * P.r), 0.0, (qs - P.q_max) / (ea * P.r)],
    ];
    for i in 0..3 {
        for j in 0..3 {
            let tol = 1e-7 * paper[i][j].abs().max(1e-12);
            assert!(
                (a[(i, j)] - paper[i][j]).abs() <= tol,
                "A[{i}][{j}] {} vs {}",
                a[(i, j)],
                paper[i][j]
            );
        }
    }
    let defect = linearization_defect(&Mems, &lin, &eq.x, &eq.u).unwrap();
    assert!(defect < 1e-7, "defect {defect:e}");
    let (jx, ju) = fd_rhs_jacobians(&Mems, &eq.x, &eq.u).unwrap();
    assert!((ju[(2, 0)] - 1.0 / P.r).abs() < 1e-9 / P.r);
    assert!((jx[(1, 2)] - qq / ea).abs() < 1e-7 * qq / ea);
}

/// ẋ = −eˣ + u: no equilibrium for u < 0.
struct NoRoot;
impl NonlinearPhs for NoRoot {
    fn n(&self) -> usize {
        1
    }
    fn m(&self) -> usize {
        1
    }
    fn hamiltonian(&self, x: &[f64]) -> f64 {
        x[0].exp()
    }
    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]) {
        out[0] = x[0].exp();
    }
    fn j(&self, _x: &[f64]) -> Mat<f64> {
        Mat::zeros(1, 1)
    }
    fn r(&self, _x: &[f64]) -> Mat<f64> {
        Mat::from_fn(1, 1, |_, _| 1.0)
    }
    fn g(&self, _x: &[f64]) -> Mat<f64> {
        Mat::from_fn(1, 1, |_, _| 1.0)
    }
}

#[test]
fn errors_are_clear() {
    match equilibrium_for_input(&NoRoot, &[-1.0], &[0.0]) {
        Err(PhsError::NoConvergence { method, detail }) => {
            assert!(method.contains("Newton"));
            assert!(detail.contains("residual"), "{detail}");
        }
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    // Double-well Duffing (k₁ < 0): q = 0 is an equilibrium but a maximum of H in q.
    let mut sys = DuffingRc::new(true);
    sys.k1 = -1.0;
    match linearize(&sys, &[0.0, 0.0, 0.0]) {
        Err(PhsError::NotPd { name, eig, .. }) => {
            assert_eq!(name, "Q = ∇²H(x*)");
            assert!((eig + 1.0).abs() < 1e-12);
        }
        other => panic!("expected NotPd, got {other:?}"),
    }
    // Bad lengths and indices.
    let s = DuffingRc::new(true);
    assert!(matches!(
        equilibrium_for_input(&s, &[1.0], &[0.0; 3]),
        Err(PhsError::Invalid { .. })
    ));
    assert!(matches!(
        equilibrium_for_partial_state(&s, &[(5, 1.0)], &[0.0; 3], &[0.0; 2]),
        Err(PhsError::Invalid { .. })
    ));
    assert!(matches!(
        linearize(&s, &[0.0; 2]),
        Err(PhsError::Invalid { .. })
    ));
    // Outside the MEMS domain.
    assert!(matches!(
        linearize(&Mems, &[2e-5, 0.0, 0.0]),
        Err(PhsError::Invalid { .. })
    ));
}

#[test]
fn mems_with_unit_scales_and_nonzero_guesses_still_converges() {
    // All scales 1 (wrong by up to 11 orders of magnitude): the scales are capped by the
    // nonzero initial guesses, so the same equilibrium is found, not a falsely "converged" guess.
    let opts = NewtonOptions {
        state_scale: Some(vec![1.0; 3]),
        input_scale: Some(vec![1.0]),
        ..Default::default()
    };
    let spec = EquilibriumSpec::PartialState(vec![(0, 0.5e-6)]);
    let eq = equilibrium(&Mems, &spec, &[0.5e-6, 0.0, 1e-11], Some(&[0.01]), &opts).unwrap();
    assert!(
        (eq.x[2] - 4.0363e-11).abs() < 1e-4 * 4.0363e-11,
        "Q* = {:e}",
        eq.x[2]
    );
    assert!((eq.u[0] - 0.1083).abs() < 1e-4, "u* = {}", eq.u[0]);
    let eq2 = equilibrium(
        &Mems,
        &EquilibriumSpec::Input(eq.u.clone()),
        &[0.4e-6, 0.0, 3.2e-11],
        None,
        &opts,
    )
    .unwrap();
    // Same input with the model's scales: the same state.
    let eq3 = equilibrium_for_input(&Mems, &eq.u, &[0.4e-6, 0.0, 3.2e-11]).unwrap();
    assert!(
        (eq2.x[0] - eq3.x[0]).abs() < 1e-8 * eq3.x[0],
        "q = {:e} vs {:e}",
        eq2.x[0],
        eq3.x[0]
    );
    assert!((eq2.x[2] - eq3.x[2]).abs() < 1e-8 * eq3.x[2]);
}
