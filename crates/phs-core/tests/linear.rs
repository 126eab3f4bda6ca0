//! Property tests of the linear PHS (eq. (1)) and of the PH controller (eq. (11)).

use faer::Mat;
use phs_core::analysis::hurwitz_margin;
use phs_core::dense::{matmul, sym_eig_range};
use phs_core::{LinearPhs, PhController, PhsError};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn randn(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// Random valid data: J = M − Mᵀ, R = NNᵀ (rank k ≤ n), Q = PPᵀ + cI, B full column rank.
fn random_phs(seed: u64, n: usize, m: usize) -> (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mm = randn(&mut rng, n, n);
    let j = &mm - mm.transpose();
    let k = rng.gen_range(0..=n);
    let nn = randn(&mut rng, n, k);
    let r = matmul(nn.as_ref(), nn.transpose());
    let p = randn(&mut rng, n, n);
    let c = rng.gen_range(0.05..2.0);
    let q = &matmul(p.as_ref(), p.transpose()) + &(Mat::<f64>::identity(n, n) * c);
    // Top m×m block strictly diagonally dominant ⇒ rank m.
    let b = Mat::from_fn(n, m, |i, jj| {
        if i == jj {
            1.0
        } else if i < m {
            rng.gen_range(-0.9..0.9) / m as f64
        } else {
            rng.gen_range(-1.0..1.0)
        }
    });
    (j, r, q, b)
}

fn dims() -> impl Strategy<Value = (u64, usize, usize)> {
    (any::<u64>(), 1usize..8).prop_flat_map(|(s, n)| (Just(s), Just(n), 1..=n))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn valid_phs_pass((seed, n, m) in dims()) {
        let (j, r, q, b) = random_phs(seed, n, m);
        let sys = LinearPhs::new(j, r, q, b);
        prop_assert!(sys.is_ok(), "{:?}", sys.err());
    }

    #[test]
    fn perturbed_phs_give_the_right_error((seed, n, m) in dims()) {
        let (j, r, q, b) = random_phs(seed, n, m);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        // J + εI is not skew.
        let jj = &j + &(Mat::<f64>::identity(n, n) * 1e-3);
        let e = LinearPhs::new(jj, r.clone(), q.clone(), b.clone()).unwrap_err();
        prop_assert!(matches!(&e, PhsError::NotSkew { name, .. } if name == "J"), "{e}");
        // R − μwwᵀ with wᵀ(R − μwwᵀ)w = −0.1(1 + ‖R‖_max) has a negative eigenvalue.
        let w = randn(&mut rng, n, 1);
        let w = &w * (1.0 / w.norm_l2());
        let rw = matmul(matmul(w.transpose(), r.as_ref()).as_ref(), w.as_ref())[(0, 0)];
        let mu = rw + 0.1 * (1.0 + phs_core::dense::max_abs(r.as_ref()));
        let rr = &r - &(matmul(w.as_ref(), w.transpose()) * mu);
        let e = LinearPhs::new(j.clone(), rr, q.clone(), b.clone()).unwrap_err();
        prop_assert!(matches!(&e, PhsError::NotPsd { name, eig, .. } if name == "R" && *eig < 0.0), "{e}");
        // Q = PPᵀ with P n×(n−1) is singular.
        let p = randn(&mut rng, n, n - 1);
        let qs = matmul(p.as_ref(), p.transpose());
        let e = LinearPhs::new(j.clone(), r.clone(), qs, b.clone()).unwrap_err();
        prop_assert!(matches!(&e, PhsError::NotPd { name, .. } if name == "Q"), "{e}");
        // B with dependent columns (m ≥ 2), or a zero column (m = 1).
        let mut bd = b.clone();
        for i in 0..n {
            bd[(i, m - 1)] = if m >= 2 { 2.0 * b[(i, 0)] } else { 0.0 };
        }
        let e = LinearPhs::new(j.clone(), r.clone(), q.clone(), bd).unwrap_err();
        prop_assert!(matches!(&e, PhsError::RankDeficient { name, expected, .. } if name == "B" && *expected == m), "{e}");
        // Wrong shapes.
        let e = LinearPhs::new(j.clone(), Mat::zeros(n + 1, n + 1), q.clone(), b.clone()).unwrap_err();
        prop_assert!(matches!(&e, PhsError::Shape { name, .. } if name == "R"), "{e}");
        let e = LinearPhs::new(j.clone(), r.clone(), q.clone(), Mat::zeros(n + 1, m)).unwrap_err();
        prop_assert!(matches!(&e, PhsError::Shape { name, .. } if name == "B"), "{e}");
        // NaN.
        let mut qn = q.clone();
        let (i0, j0) = (rng.gen_range(0..n), rng.gen_range(0..n));
        qn[(i0, j0)] = f64::NAN;
        let e = LinearPhs::new(j.clone(), r.clone(), qn, b.clone()).unwrap_err();
        prop_assert!(matches!(&e, PhsError::NonFinite { name, row, col, .. } if name == "Q" && *row == i0 && *col == j0), "{e}");
    }

    #[test]
    fn energy_identity_and_power_balance((seed, n, m) in dims()) {
        let (j, r, q, b) = random_phs(seed, n, m);
        let sys = LinearPhs::new(j, r, q, b).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(1));
        let x = randn(&mut rng, n, 1);
        let u = randn(&mut rng, m, 1);
        let qx = matmul(sys.q(), x.as_ref());
        let a = sys.a();
        let ax = matmul(a.as_ref(), x.as_ref());
        // xᵀQAx = −(Qx)ᵀR(Qx): the skew part of J drops out.
        let lhs = matmul(qx.transpose(), ax.as_ref())[(0, 0)];
        let rhs = -matmul(matmul(qx.transpose(), sys.r()).as_ref(), qx.as_ref())[(0, 0)];
        let scale = x.norm_l2().powi(2) * sys.q().norm_l2() * a.norm_l2();
        prop_assert!((lhs - rhs).abs() <= 1e-13 * scale, "{lhs} vs {rhs}");
        // power_balance vs dH/dt along ẋ = Ax + Bu, computed directly and by a central
        // difference of H (exact up to rounding for a quadratic H).
        let xv: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
        let uv: Vec<f64> = (0..m).map(|i| u[(i, 0)]).collect();
        let xdot = &ax + &matmul(sys.b(), u.as_ref());
        let hdot = matmul(qx.transpose(), xdot.as_ref())[(0, 0)];
        let (diss, sup) = sys.power_balance(&xv, &uv);
        prop_assert!(diss >= -1e-14 * scale);
        let tol = 1e-12 * (scale + sup.abs() + 1.0);
        prop_assert!((hdot - (sup - diss)).abs() <= tol, "{hdot} vs {}", sup - diss);
        let dt = 1e-3;
        let xp: Vec<f64> = (0..n).map(|i| xv[i] + dt * xdot[(i, 0)]).collect();
        let xm: Vec<f64> = (0..n).map(|i| xv[i] - dt * xdot[(i, 0)]).collect();
        let hfd = (sys.hamiltonian(&xp) - sys.hamiltonian(&xm)) / (2.0 * dt);
        let hs = sys.hamiltonian(&xp).abs() + sys.hamiltonian(&xm).abs();
        prop_assert!((hfd - hdot).abs() <= 1e-12 * (1.0 + hs / dt), "{hfd} vs {hdot}");
    }
}

/// Dissipation-inequality slack per unit ‖y_c‖² (OSP) or ‖u_c‖² (ISP), computed from the
/// controller's equations: dH_c/dt by a central difference of H_c along x̂̇, supply u_cᵀy_c.
fn supply_minus_hdot(c: &PhController, x: &[f64], u: &[f64]) -> (f64, f64, f64) {
    let n = c.n();
    let m = c.m();
    let xm = Mat::from_fn(n, 1, |i, _| x[i]);
    let um = Mat::from_fn(m, 1, |i, _| u[i]);
    let xdot = &matmul(c.a().as_ref(), xm.as_ref()) + &matmul(c.bc(), um.as_ref());
    let y = &matmul(c.k().as_ref(), xm.as_ref()) + &matmul(c.dc(), um.as_ref());
    let h = |v: &Mat<f64>| 0.5 * matmul(matmul(v.transpose(), c.qc()).as_ref(), v.as_ref())[(0, 0)];
    let dt = 1e-4;
    let hdot = (h(&(&xm + &(&xdot * dt))) - h(&(&xm - &(&xdot * dt)))) / (2.0 * dt);
    let sup: f64 = (0..m).map(|i| u[i] * y[(i, 0)]).sum();
    let ny2: f64 = (0..m).map(|i| y[(i, 0)].powi(2)).sum();
    let nu2: f64 = u.iter().map(|v| v * v).sum();
    (sup - hdot, ny2, nu2)
}

fn known_controller() -> PhController {
    // n = 2, m = 2; R_c ≻ 0, D_c ≻ 0.
    let jc = Mat::from_fn(2, 2, |i, j| match (i, j) {
        (0, 1) => 1.5,
        (1, 0) => -1.5,
        _ => 0.0,
    });
    let rc = Mat::from_fn(2, 2, |i, j| [[0.8, 0.2], [0.2, 0.5]][i][j]);
    let qc = Mat::from_fn(2, 2, |i, j| [[2.0, 0.3], [0.3, 1.0]][i][j]);
    let bc = Mat::from_fn(2, 2, |i, j| [[1.0, -0.4], [0.6, 0.9]][i][j]);
    let dc = Mat::from_fn(2, 2, |i, j| [[0.7, 0.1], [0.1, 0.4]][i][j]);
    PhController::new(jc, rc, qc, bc, dc).unwrap()
}

/// Brute force: the smallest ratio `slack / weight` over random samples, refined by a
/// shrinking-step pattern search (no eigen-solver involved).
fn brute_min(c: &PhController, isp: bool) -> f64 {
    let ratio = |z: &[f64]| {
        let (s, ny2, nu2) = supply_minus_hdot(c, &z[..2], &z[2..]);
        let w = if isp { nu2 } else { ny2 };
        if w > 1e-300 {
            s / w
        } else {
            f64::INFINITY
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut best = vec![0.0; 4];
    let mut fbest = f64::INFINITY;
    for _ in 0..20000 {
        let z: Vec<f64> = (0..4).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let f = ratio(&z);
        if f < fbest {
            fbest = f;
            best = z;
        }
    }
    let mut step = 0.1;
    while step > 1e-9 {
        let mut improved = false;
        for k in 0..4 {
            for sgn in [-1.0, 1.0] {
                let mut z = best.clone();
                z[k] += sgn * step;
                let f = ratio(&z);
                if f < fbest {
                    fbest = f;
                    best = z;
                    improved = true;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    fbest
}

#[test]
fn passivity_report_is_tight_against_brute_force() {
    let c = known_controller();
    let rep = c.passivity().unwrap();
    assert!(rep.isp && rep.osp && rep.zsd, "{rep:?}");
    // Every sample satisfies the dissipation inequality with the reported δ and ε …
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..2000 {
        let x: Vec<f64> = (0..2).map(|_| rng.gen_range(-3.0..3.0)).collect();
        let u: Vec<f64> = (0..2).map(|_| rng.gen_range(-3.0..3.0)).collect();
        let (s, ny2, nu2) = supply_minus_hdot(&c, &x, &u);
        let tol = 1e-9 * (1.0 + ny2 + nu2);
        assert!(s - rep.osp_epsilon * ny2 >= -tol);
        assert!(s - rep.isp_delta * nu2 >= -tol);
    }
    // … and they are the tightest constants.
    let eps_bf = brute_min(&c, false);
    let delta_bf = brute_min(&c, true);
    assert!(
        (eps_bf - rep.osp_epsilon).abs() < 1e-6 * rep.osp_epsilon,
        "{eps_bf} vs {}",
        rep.osp_epsilon
    );
    assert!(
        (delta_bf - rep.isp_delta).abs() < 1e-6 * rep.isp_delta,
        "{delta_bf} vs {}",
        rep.isp_delta
    );
    // δ = λ_min(D_c) in closed form, and the unforced controller is Hurwitz.
    let (dmin, _) = sym_eig_range("Dc", c.dc()).unwrap();
    let closed = 0.55 - (0.15f64.powi(2) + 0.01).sqrt();
    assert!((dmin - closed).abs() < 1e-14);
    assert!((rep.zsd_hurwitz_margin - hurwitz_margin("Ac", c.a().as_ref()).unwrap()).abs() < 1e-14);
    assert!(rep.zsd_hurwitz_margin > 0.0);
}

#[test]
fn controller_without_feedthrough_is_not_isp_or_osp() {
    let c = known_controller();
    let c0 = PhController::new(
        c.jc().to_owned(),
        c.rc().to_owned(),
        c.qc().to_owned(),
        c.bc().to_owned(),
        Mat::zeros(2, 2),
    )
    .unwrap();
    let rep = c0.passivity().unwrap();
    assert!(!rep.isp && !rep.osp && rep.zsd, "{rep:?}");
}

#[test]
fn serde_round_trips_and_validates() {
    let (j, r, q, b) = random_phs(42, 4, 2);
    let sys = LinearPhs::new(j, r, q, b).unwrap();
    let s = serde_json::to_string(&sys).unwrap();
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    // Row-major nested arrays.
    assert_eq!(v["J"].as_array().unwrap().len(), 4);
    assert_eq!(v["B"][3].as_array().unwrap().len(), 2);
    assert_eq!(v["J"][0][1].as_f64().unwrap(), sys.j()[(0, 1)]);
    assert_eq!(v["B"][2][1].as_f64().unwrap(), sys.b()[(2, 1)]);
    let back: LinearPhs = serde_json::from_str(&s).unwrap();
    assert_eq!(back, sys);

    let c = known_controller();
    let s = serde_json::to_string(&c).unwrap();
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    assert_eq!(v["Bc"][0][1].as_f64().unwrap(), c.bc()[(0, 1)]);
    let back: PhController = serde_json::from_str(&s).unwrap();
    assert_eq!(back, c);

    // An invalid model is rejected with the validation message.
    let bad = r#"{"J": [[0, 1], [-1, 0]], "R": [[1, 0], [0, -0.5]], "Q": [[1, 0], [0, 1]], "B": [[1], [0]]}"#;
    let err = serde_json::from_str::<LinearPhs>(bad)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("R is not positive semidefinite") && err.contains("-5.0000e-1"),
        "{err}"
    );
    let bad =
        r#"{"J": [[0, 1], [1, 0]], "R": [[0, 0], [0, 0]], "Q": [[1, 0], [0, 1]], "B": [[1], [0]]}"#;
    let err = serde_json::from_str::<LinearPhs>(bad)
        .unwrap_err()
        .to_string();
    assert!(err.contains("J is not skew-symmetric"), "{err}");
    let ragged =
        r#"{"J": [[0, 1], [-1]], "R": [[0, 0], [0, 0]], "Q": [[1, 0], [0, 1]], "B": [[1], [0]]}"#;
    let err = serde_json::from_str::<LinearPhs>(ragged)
        .unwrap_err()
        .to_string();
    assert!(err.contains("row 1 has 1 entries"), "{err}");
    let bad_c = r#"{"Jc": [[0]], "Rc": [[1]], "Qc": [[-1]], "Bc": [[1]], "Dc": [[1]]}"#;
    let err = serde_json::from_str::<PhController>(bad_c)
        .unwrap_err()
        .to_string();
    assert!(err.contains("Qc is not positive definite"), "{err}");
}
