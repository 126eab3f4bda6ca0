//! The discrete controller against closed forms and independent formulas.

use faer::linalg::solvers::Solve;
use faer::{mat, Mat};
use phs_core::discrete::{certify, discretize, discretize_certified, Method};
use phs_core::expm::{expm, zoh_pair};
use phs_core::PhController;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_controller(n: usize, m: usize, dc: f64, seed: u64) -> PhController {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut r = |_: usize, _: usize| rng.gen_range(-1.0..1.0);
    let g = Mat::from_fn(n, n, &mut r);
    let jc = &g - g.transpose();
    let x = Mat::from_fn(n, n, &mut r);
    let rc = &x * x.transpose() * 0.3 + Mat::<f64>::identity(n, n) * 0.05;
    let y = Mat::from_fn(n, n, &mut r);
    let qc = &y * y.transpose() + Mat::<f64>::identity(n, n);
    let bc = Mat::from_fn(n, m, &mut r);
    let dcm = Mat::<f64>::identity(m, m) * dc;
    PhController::new(jc, rc, qc, bc, dcm).unwrap()
}

fn max_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    assert_eq!((a.nrows(), a.ncols()), (b.nrows(), b.ncols()));
    let mut d = 0.0f64;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            d = d.max((a[(i, j)] - b[(i, j)]).abs());
        }
    }
    d
}

fn close(a: f64, b: f64, rtol: f64) {
    assert!(
        (a - b).abs() <= rtol * b.abs().max(1e-300),
        "{a:e} vs {b:e} (rel {:e})",
        (a - b).abs() / b.abs()
    );
}

#[test]
fn scalar_controller_matches_closed_forms() {
    // ẋ = −rq x + b u, y = bq x + d u.
    let (r, q, b, d, h) = (0.7, 2.0, 1.5, 0.1, 0.05);
    let ctrl = PhController::new(mat![[0.0]], mat![[r]], mat![[q]], mat![[b]], mat![[d]]).unwrap();
    let mid = discretize(&ctrl, h, Method::Midpoint).unwrap();
    let den = 1.0 + 0.5 * h * r * q;
    close(mid.a[(0, 0)], (1.0 - 0.5 * h * r * q) / den, 1e-15);
    close(mid.b[(0, 0)], h * b / den, 1e-15);
    close(mid.c[(0, 0)], b * q / den, 1e-15);
    close(mid.d[(0, 0)], d + 0.5 * h * b * b * q / den, 1e-15);
    let zoh = discretize(&ctrl, h, Method::Zoh).unwrap();
    let e = (-r * q * h).exp();
    close(zoh.a[(0, 0)], e, 1e-14);
    close(zoh.b[(0, 0)], b * (1.0 - e) / (r * q), 1e-13);
    close(zoh.c[(0, 0)], b * q, 1e-15);
    close(zoh.d[(0, 0)], d, 1e-15);
    let cert = certify(&ctrl, &mid).unwrap();
    close(cert.spectral_radius, mid.a[(0, 0)].abs(), 1e-14);
    close(cert.unit_disc_margin, 1.0 - mid.a[(0, 0)].abs(), 1e-12);
    // D_h + D_hᵀ = 2 D_h for a scalar.
    close(cert.feedthrough_sym_min_eig, 2.0 * mid.d[(0, 0)], 1e-14);
    assert!(cert.pass, "{:?}", cert.failures);
}

#[test]
fn midpoint_map_is_the_cayley_transform_and_equals_tustin() {
    for (n, m, seed) in [(5, 2, 1), (8, 3, 2), (1, 1, 3)] {
        let ctrl = random_controller(n, m, 0.1, seed);
        let h = 0.02;
        let mid = discretize(&ctrl, h, Method::Midpoint).unwrap();
        // Cayley: (I − hA/2)⁻¹(I + hA/2), through a solve (not the inverse used by discretize).
        let a = ctrl.a();
        let id = Mat::<f64>::identity(n, n);
        let lhs = &id - &a * 0.5 * h;
        let rhs = &id + &a * 0.5 * h;
        let cay = lhs.partial_piv_lu().solve(&rhs);
        assert!(max_diff(&mid.a, &cay) < 1e-13, "Cayley n = {n}");
        let tus = discretize(&ctrl, h, Method::Tustin).unwrap();
        for (x, y, what) in [
            (&mid.a, &tus.a, "A"),
            (&mid.b, &tus.b, "B"),
            (&mid.c, &tus.c, "C"),
            (&mid.d, &tus.d, "D"),
        ] {
            assert!(
                max_diff(x, y) < 1e-13,
                "{what}: midpoint vs tustin, n = {n}"
            );
        }
    }
}

#[test]
fn expm_matches_closed_forms_on_every_scaling() {
    // Damped rotation: exp(t[[−a, w], [−w, −a]]) = e^{−at}[[cos wt, sin wt], [−sin wt, cos wt]].
    for (a, w, t) in [(0.3, 2.0, 0.1), (0.3, 2.0, 10.0), (5.0, 40.0, 3.0)] {
        let m = mat![[-a * t, w * t], [-w * t, -a * t]];
        let e = expm("rot", m.as_ref()).unwrap();
        let s = (-a * t).exp();
        let want = mat![
            [s * (w * t).cos(), s * (w * t).sin()],
            [-s * (w * t).sin(), s * (w * t).cos()]
        ];
        assert!(
            max_diff(&e, &want) < 1e-13 * s.max(1e-300) * 10.0 + 1e-300,
            "t = {t}"
        );
    }
    // Nilpotent: exp(N) = I + N + N²/2 exactly.
    let nmat = mat![[0.0, 1.0, 2.0], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0]];
    let e = expm("N", nmat.as_ref()).unwrap();
    let want = mat![[1.0, 1.0, 3.5], [0.0, 1.0, 3.0], [0.0, 0.0, 1.0]];
    assert!(max_diff(&e, &want) < 1e-14);
    // A diagonalizable matrix of large norm, V diag(λ) V⁻¹ with V a rotation.
    let (c, s) = (0.6, 0.8);
    let v = mat![[c, -s], [s, c]];
    let lam = [-30.0, 1.5];
    let dmat = mat![[lam[0], 0.0], [0.0, lam[1]]];
    let am = &v * &dmat * v.transpose();
    let e = expm("VΛVᵀ", am.as_ref()).unwrap();
    let ed = mat![[lam[0].exp(), 0.0], [0.0, lam[1].exp()]];
    let want = &v * &ed * v.transpose();
    assert!(max_diff(&e, &want) < 1e-14 * lam[1].exp() * 10.0);
}

#[test]
fn zoh_pair_matches_the_integral_in_closed_form() {
    // A = [[−a, w], [−w, −a]], B = e₁: Γ = ∫₀ʰ e^{As} ds e₁ = A⁻¹(e^{Ah} − I) e₁.
    let (a, w, h) = (0.4, 3.0, 0.25);
    let am = mat![[-a, w], [-w, -a]];
    let b = mat![[1.0], [0.0]];
    let (phi, gamma) = zoh_pair(am.as_ref(), b.as_ref(), h).unwrap();
    let s = (-a * h).exp();
    let (cs, sn) = ((w * h).cos(), (w * h).sin());
    // ∫₀ʰ e^{−as}cos(ws) ds and ∫₀ʰ e^{−as}(−sin ws) ds, by the antiderivatives.
    let den = a * a + w * w;
    let ic = (w * s * sn - a * s * cs + a) / den;
    let is = -(w - s * (a * sn + w * cs)) / den;
    assert!((phi[(0, 0)] - s * cs).abs() < 1e-15 && (phi[(1, 0)] + s * sn).abs() < 1e-15);
    assert!(
        (gamma[(0, 0)] - ic).abs() < 1e-15,
        "{} vs {ic}",
        gamma[(0, 0)]
    );
    assert!(
        (gamma[(1, 0)] - is).abs() < 1e-15,
        "{} vs {is}",
        gamma[(1, 0)]
    );
}

#[test]
fn midpoint_certificate_passes_and_balances_to_rounding() {
    for (seed, h) in [(11, 1e-4), (12, 1e-2), (13, 0.5)] {
        let ctrl = random_controller(7, 2, 0.1, seed);
        for method in [Method::Midpoint, Method::Tustin] {
            let (_, cert) = discretize_certified(&ctrl, h, method).unwrap();
            assert!(cert.energy_balance_residual < 1e-12, "{cert:?}");
            assert!(cert.dissipation_max_eig <= 1e-12, "{cert:?}");
            assert!(
                cert.dissipation_closed_form_residual.unwrap() < 1e-12,
                "{cert:?}"
            );
            assert!(cert.feedthrough_sym_min_eig > 0.0 && cert.unit_disc_margin > 0.0);
        }
    }
}

#[test]
fn a_wrong_realisation_fails_the_certificate() {
    let ctrl = random_controller(6, 2, 0.1, 21);
    let mut dc = discretize(&ctrl, 0.01, Method::Midpoint).unwrap();
    dc.d[(0, 0)] -= 0.3;
    let cert = certify(&ctrl, &dc).unwrap();
    assert!(
        !cert.pass && cert.energy_balance_residual > 1e-6,
        "{cert:?}"
    );
}

#[test]
fn zoh_without_feedthrough_is_not_passive_but_stable() {
    // D_c = 0: D_h = 0 while B_hᵀQ_cB_h ≻ 0, so the dissipation inequality fails.
    let ctrl = random_controller(6, 2, 0.0, 31);
    let (_, cert) = discretize_certified(&ctrl, 0.05, Method::Zoh).unwrap();
    assert!(
        cert.stable && !cert.passive && cert.dissipation_max_eig > 0.0,
        "{cert:?}"
    );
    assert!(cert.dissipation_closed_form_residual.is_none());
    // The midpoint map of the same controller is passive (D_h ≻ 0 even with D_c = 0).
    let (_, mid) = discretize_certified(&ctrl, 0.05, Method::Midpoint).unwrap();
    assert!(mid.passive && mid.feedthrough_sym_min_eig > 0.0, "{mid:?}");
}

#[test]
fn bad_sample_times_are_refused() {
    let ctrl = random_controller(3, 1, 0.1, 41);
    for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = discretize(&ctrl, h, Method::Midpoint).unwrap_err();
        assert!(e.to_string().contains("sample time"), "{e}");
    }
    assert!("euler".parse::<Method>().is_err());
}
