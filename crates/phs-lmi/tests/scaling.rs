//! Conditioning: the analytic centres do not depend on the units of the state. Plant x' = Dx
//! (random diagonal D spanning 1e−3…1e3) with the parameters transformed so that the feasible
//! set is the same: Λ' = DΛD, B⊥' = B⊥D (Corollary 1), Γ' = DΓD, Δ' = D⁻¹ΔD⁻¹ (Corollary 2).
//! Expected: X_d' = D⁻¹X_dD⁻¹ and, for a given L' = DL, K' = KD⁻¹, Q_c' = D⁻¹Q_cD⁻¹. The
//! observer gain itself is not unit-covariant: eq. (13)'s `γBᵀ` term (evaluated in the model's
//! units, as printed) sets the damping `γBᵀB` seen through `B`, whose meaning depends on the
//! units, so the same γ in other units is another design (asserted below).

mod common;
use common::{random_phs, scaled_eye};
use faer::Mat;
use phs_lmi::design::DesignOptions;
use phs_lmi::feedback::{feedback_lmi, Corollary2Params};
use phs_lmi::observer::{observer_lmi, orthonormal_annihilator, BPerp, Corollary1Params};
use phs_lmi::scaling::{balance, scale, scale_cols, scale_rows};
use rand::{Rng, SeedableRng};

#[test]
fn design_is_invariant_under_diagonal_state_rescaling() {
    let (n, m) = (5, 2);
    let plant = random_phs(n, m, 21);
    let dc = scaled_eye(m, 0.5);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let dd: Vec<f64> = (0..n)
        .map(|_| 10f64.powf(rng.gen_range(-3.0..3.0)))
        .collect();
    let di: Vec<f64> = dd.iter().map(|x| 1.0 / x).collect();
    // x' = Dx: J' = DJD, R' = DRD, Q' = D⁻¹QD⁻¹, B' = DB.
    let p2 = phs_core::LinearPhs::new(
        scale(plant.j(), &dd, &dd),
        scale(plant.r(), &dd, &dd),
        scale(plant.q(), &di, &di),
        scale_rows(plant.b(), &dd),
    )
    .unwrap();
    let opts = DesignOptions::default();
    let ct = plant.c().transpose().to_owned();
    let bp = orthonormal_annihilator(ct.as_ref()).unwrap();
    let mut po = Corollary1Params::scaled_identity(n, m, 0.01, 1000.0, 0.01, 1000.0, 1.0);
    po.b_perp = BPerp::Given(bp.clone());
    let mut po2 = po.clone();
    po2.lambda1 = scale(po.lambda1.as_ref(), &dd, &dd);
    po2.lambda2 = scale(po.lambda2.as_ref(), &dd, &dd);
    po2.b_perp = BPerp::Given(scale_cols(bp.as_ref(), &dd));
    let o1 = observer_lmi(&plant, dc.as_ref(), &po, &opts).unwrap();
    let o2 = observer_lmi(&p2, dc.as_ref(), &po2, &opts).unwrap();
    let (x1, x2) = (&o1.dual.as_ref().unwrap().x, &o2.dual.as_ref().unwrap().x);
    let x_back = scale(x2.as_ref(), &dd, &dd);
    let rel = (&x_back - x1).norm_l2() / x1.norm_l2();
    assert!(rel < 1e-5, "observer: ‖DX_d'D − X_d‖/‖X_d‖ = {rel:.3e}");
    let l_back = scale_rows(o2.l.as_ref(), &di);
    let rel = (&l_back - &o1.l).norm_l2() / o1.l.norm_l2();
    assert!(
        rel > 1e-3,
        "observer: ‖D⁻¹L' − L‖/‖L‖ = {rel:.3e} (γBᵀ is not covariant)"
    );

    let pf = Corollary2Params::scaled_identity(n, 1e-3, 1e3, 1e-3, 1e3);
    let pf2 = Corollary2Params {
        gamma1: scale(pf.gamma1.as_ref(), &dd, &dd),
        gamma2: scale(pf.gamma2.as_ref(), &dd, &dd),
        delta1: scale(pf.delta1.as_ref(), &di, &di),
        delta2: scale(pf.delta2.as_ref(), &di, &di),
    };
    let f1 = feedback_lmi(&plant, dc.as_ref(), o1.l.as_ref(), &pf, &opts).unwrap();
    let l2 = scale_rows(o1.l.as_ref(), &dd);
    let f2 = feedback_lmi(&p2, dc.as_ref(), l2.as_ref(), &pf2, &opts).unwrap();
    let k_back = scale_cols(f2.k.as_ref(), &dd);
    let rel = (&k_back - &f1.k).norm_l2() / f1.k.norm_l2();
    assert!(rel < 1e-5, "feedback: ‖K'D − K‖/‖K‖ = {rel:.3e}");
    let q_back = scale(f2.controller.qc(), &dd, &dd);
    let relq = (&q_back - f1.controller.qc()).norm_l2() / f1.controller.qc().norm_l2();
    assert!(relq < 1e-5, "Q_c: {relq:.3e}");
}

#[test]
fn balancing_is_equivariant() {
    let (n, m) = (6, 2);
    let plant = random_phs(n, m, 2);
    let a = plant.a();
    let c = plant.c();
    let d0 = balance(a.as_ref(), plant.b(), c.as_ref());
    let dd: Vec<f64> = (0..n).map(|i| 10f64.powi(i as i32 - 3)).collect();
    let di: Vec<f64> = dd.iter().map(|x| 1.0 / x).collect();
    let a2 = scale(a.as_ref(), &dd, &di);
    let b2 = scale_rows(plant.b(), &dd);
    let c2 = scale_cols(c.as_ref(), &di);
    let d2 = balance(a2.as_ref(), b2.as_ref(), c2.as_ref());
    for i in 0..n {
        assert!(
            (d2[i] / (dd[i] * d0[i]) - 1.0).abs() < 1e-9,
            "{i}: {} vs {}",
            d2[i],
            dd[i] * d0[i]
        );
    }
    // The balanced matrix has equal row and column norms (state indices).
    let t = Mat::from_fn(n + m, n + m, |i, j| match (i < n, j < n) {
        (true, true) => a[(i, j)] * d0[j] / d0[i],
        (true, false) => plant.b()[(i, j - n)] / d0[i],
        (false, true) => c[(i - n, j)] * d0[j],
        _ => 0.0,
    });
    for i in 0..n {
        let r: f64 = (0..n + m)
            .filter(|&j| j != i)
            .map(|j| t[(i, j)].powi(2))
            .sum();
        let cc: f64 = (0..n + m)
            .filter(|&j| j != i)
            .map(|j| t[(j, i)].powi(2))
            .sum();
        assert!((r / cc - 1.0).abs() < 1e-9);
    }
}
