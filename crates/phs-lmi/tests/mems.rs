//! The paper's MEMS optical switch (Section III-B, eq. (15)–(16), Tables III–V), end to end in
//! the design layer. The nonlinear PHS of eq. (15) is phs-examples' model, its equilibrium
//! computed here by `phs_core::nonlinear` (Newton, not the model's closed form) and its PH
//! linearization `(J, R, ∇²H(x*), g)` checked against the closed form of eq. (16).

use faer::Mat;
use phs_core::nonlinear::{equilibrium_for_partial_state, linearize};
use phs_core::LinearPhs;
use phs_examples::mems::Mems;
use phs_lmi::design::DesignOptions;
use phs_lmi::feedback::{feedback_lmi, feedback_relax, Corollary2Params};
use phs_lmi::observer::{observer_lmi, observer_lqe, BPerp, Corollary1Params, LqeParams};
use phs_lmi::LmiError;

/// Table III.
const MEMS: Mems = Mems::paper();

const Q_STAR: f64 = 0.5e-6;
const DC: f64 = 1e4;

/// Equilibrium at `q* = 0.5e−6`, `p* = 0` and the PH linearization.
fn mems_linear() -> (LinearPhs, f64, f64) {
    let eq = equilibrium_for_partial_state(
        &MEMS,
        &[(0, Q_STAR), (1, 0.0)],
        &[Q_STAR, 0.0, 4e-11],
        &[0.1],
    )
    .unwrap();
    let lin = linearize(&MEMS, &eq.x).unwrap();
    (lin, eq.x[2], eq.u[0])
}

fn eye(n: usize, s: f64) -> Mat<f64> {
    Mat::<f64>::identity(n, n) * faer::Scale(s)
}

fn table_iv_lmi(b_perp: BPerp) -> Corollary1Params {
    let mut p = Corollary1Params::scaled_identity(3, 1, 1e-2, 1e10, 0.1, 1e4, 3e5);
    p.lambda1[(1, 1)] = 1e-2 * 200.0;
    p.b_perp = b_perp;
    p
}

fn natural_annihilator(plant: &LinearPhs) -> Mat<f64> {
    let c = plant.c();
    let (c1, c3) = (c[(0, 0)], c[(0, 2)]);
    faer::mat![[0.0, 1.0, 0.0], [c3, 0.0, -c1]]
}

fn lqe_params() -> LqeParams {
    // Table IV, LQE: Q̄ = 8e5 C_qᵀC_q + 8e5 C_pᵀC_p + 1e3 C_QᵀC_Q, R̄ = 1, N̄ = 0.
    let mut q_bar = Mat::<f64>::zeros(3, 3);
    q_bar[(0, 0)] = 8e5;
    q_bar[(1, 1)] = 8e5;
    q_bar[(2, 2)] = 1e3;
    LqeParams {
        q_bar,
        r_bar: eye(1, 1.0),
        n_bar: None,
    }
}

/// Table V.
fn table_v_lmi() -> Corollary2Params {
    Corollary2Params::scaled_identity(3, 1e-6, 1e12, 1.0 / 1.2, 1e10)
}
fn table_v_lqe() -> Corollary2Params {
    Corollary2Params::scaled_identity(3, 1e-7, 1e5, 1.0 / 0.6, 1e12)
}

fn min_eig(m: Mat<f64>) -> f64 {
    phs_core::dense::sym_eig_range("m", m.as_ref()).unwrap().0
}

#[test]
fn linearization_matches_eq_16() {
    let (plant, q_eq, u_eq) = mems_linear();
    // Table III: Q* = 4.0363e−11 C, u* = 0.1083 V (4–5 printed digits).
    assert!((q_eq / 4.0363e-11 - 1.0).abs() < 1e-4, "Q* = {q_eq:e}");
    assert!((u_eq / 0.1083 - 1.0).abs() < 1e-3, "u* = {u_eq:e}");
    let mems = &MEMS.params;
    let ea = mems.epsilon * mems.a_s;
    let r = mems.r;
    // eq. (16): A; C = BᵀQ = (1/r)(−Q*/(εA_s), 0, (q_max − q*)/(εA_s)) (the printed C has the
    // sign of q* flipped in its third entry; C = BᵀQ is the PH output of eq. (1)).
    let a_ref = faer::mat![
        [0.0, 1.0 / mems.m, 0.0],
        [
            -3.0 * mems.k2 * Q_STAR * Q_STAR - mems.k1,
            -mems.b / mems.m,
            q_eq / ea
        ],
        [q_eq / (ea * r), 0.0, (Q_STAR - mems.q_max) / (ea * r)],
    ];
    let a = plant.a();
    for i in 0..3 {
        for j in 0..3 {
            let d = (a[(i, j)] - a_ref[(i, j)]).abs();
            assert!(d <= 1e-12 * a_ref[(i, j)].abs().max(1e-300), "A[{i},{j}]");
        }
    }
    let c = plant.c();
    assert!((c[(0, 0)] + q_eq / (ea * r)).abs() < 1e-12 * (q_eq / (ea * r)));
    assert!((c[(0, 2)] - (mems.q_max - Q_STAR) / (ea * r)).abs() < 1e-9);
}

#[test]
fn observer_corollary1_orthonormal_infeasible_natural_certified() {
    let (plant, _, _) = mems_linear();
    let dc = eye(1, DC);
    let opts = DesignOptions::default();
    // Orthonormal B⊥ of Cᵀ: infeasible, with the maximal relative margin as evidence.
    let e = observer_lmi(
        &plant,
        dc.as_ref(),
        &table_iv_lmi(BPerp::Orthonormal),
        &opts,
    )
    .unwrap_err();
    eprintln!("MEMS Corollary 1, orthonormal B⊥: {e}");
    match &e {
        LmiError::Infeasible {
            max_margin: Some(t),
            ..
        } => assert!(*t < 0.0, "τ* = {t}"),
        other => panic!("expected Infeasible with τ*, got {other}"),
    }
    // Natural annihilator [0 1 0; c₃ 0 −c₁]: certified.
    let bp = natural_annihilator(&plant);
    let p = table_iv_lmi(BPerp::Given(bp.clone()));
    let obs = observer_lmi(&plant, dc.as_ref(), &p, &opts).unwrap();
    assert!(obs.certificate.pass, "{:?}", obs.certificate.failures);
    eprintln!(
        "MEMS Corollary 1, natural B⊥: L = {:?}, error margin {:.4e}, {}",
        (0..3).map(|i| obs.l[(i, 0)]).collect::<Vec<_>>(),
        obs.certificate.error_dynamics.margin,
        obs.solver.as_ref().unwrap().note
    );
    // Independent check of the returned point: Λ₁ ≺ Q_d ≺ Λ₂, Ξ₁ ⪯ M ⪯ Ξ₂ in relative terms.
    let dual = obs.dual.as_ref().unwrap();
    let lam1 = &p.lambda1;
    let l1h = Mat::from_fn(3, 3, |i, j| {
        if i == j {
            1.0 / lam1[(i, i)].sqrt()
        } else {
            0.0
        }
    });
    let rel = phs_core::dense::matmul3(l1h.as_ref(), (&dual.qd - lam1).as_ref(), l1h.as_ref());
    assert!(min_eig(rel) > 0.0);
    let a_d = phs_lmi::observer::damped_matrix(&plant, dc.as_ref()).unwrap();
    let e_p = phs_core::dense::matmul(bp.as_ref(), a_d.transpose());
    let exb = phs_core::dense::matmul3(e_p.as_ref(), dual.x.as_ref(), bp.transpose());
    let m = -(&exb + exb.transpose());
    assert!(
        min_eig(&m * faer::Scale(10.0) - eye(2, 1.0)) >= -1e-7,
        "M ⪰ Ξ₁"
    );
    assert!(
        min_eig(eye(2, 1.0) - &m * faer::Scale(1e-4)) >= -1e-7,
        "M ⪯ Ξ₂"
    );
    // A_D − LC Hurwitz, recomputed here.
    let al = &a_d - phs_core::dense::matmul(obs.l.as_ref(), plant.c().as_ref());
    assert!(phs_core::analysis::hurwitz_margin("A_L", al.as_ref()).unwrap() > 0.0);
}

/// Corollary 2 with the paper's Table V parameters: infeasible (status + τ*), and `relax`
/// returns the largest certified scaling of Δ₁ with a certified design.
fn feedback_case(name: &str, l: &Mat<f64>, pf: &Corollary2Params) {
    let (plant, _, _) = mems_linear();
    let dc = eye(1, DC);
    let opts = DesignOptions::default();
    let e = feedback_lmi(&plant, dc.as_ref(), l.as_ref(), pf, &opts).unwrap_err();
    eprintln!("MEMS Corollary 2 ({name}): {e}");
    match &e {
        LmiError::Infeasible {
            max_margin: Some(t),
            ..
        } => assert!(*t < 0.0, "τ* = {t}"),
        other => panic!("expected Infeasible with τ*, got {other}"),
    }
    let r = feedback_relax(&plant, dc.as_ref(), l.as_ref(), pf, 0.9, &opts).unwrap();
    assert!(!r.original_feasible);
    assert!(r.t_used > 0.0 && r.t_used < 1.0, "t_used = {}", r.t_used);
    assert!(
        r.design.certificate.pass,
        "{:?}",
        r.design.certificate.failures
    );
    // Q_c ⪰ t·Δ₁ (relative to t·Δ₁) and R_c ⪰ Γ₁, recomputed here.
    let qc = r.design.controller.qc().to_owned();
    let t = r.t_used;
    let d1 = pf.delta1[(0, 0)] * t;
    assert!(min_eig(&qc * faer::Scale(1.0 / d1) - eye(3, 1.0)) >= -1e-7);
    let rc = r.design.controller.rc().to_owned();
    assert!(min_eig(&rc * faer::Scale(1.0 / pf.gamma1[(0, 0)]) - eye(3, 1.0)) >= -1e-7);
    let a_d = phs_lmi::observer::damped_matrix(&plant, dc.as_ref()).unwrap();
    let cl = phs_lmi::certificate::closed_loop_matrix(
        a_d.as_ref(),
        plant.b(),
        plant.c().as_ref(),
        l.as_ref(),
        r.design.k.as_ref(),
        r.design.controller.a().as_ref(),
    );
    let cl_margin = phs_core::analysis::hurwitz_margin("closed loop", cl.as_ref()).unwrap();
    assert!(cl_margin > 0.0);
    eprintln!(
        "MEMS relax ({name}): certified t_c = {:.6e} (t = {:.6e} not certified, {} trials), \
         t used = {:.6e}, K = {:?}, closed-loop margin {cl_margin:.4e}",
        r.t_certified,
        r.t_upper.unwrap_or(f64::NAN),
        r.trials,
        r.t_used,
        (0..3).map(|i| r.design.k[(0, i)]).collect::<Vec<_>>(),
    );
}

#[test]
fn feedback_lmi_observer_table_v_lmi_column() {
    let (plant, _, _) = mems_linear();
    let dc = eye(1, DC);
    let p = table_iv_lmi(BPerp::Given(natural_annihilator(&plant)));
    let obs = observer_lmi(&plant, dc.as_ref(), &p, &DesignOptions::default()).unwrap();
    feedback_case("LMI observer, Table V LMI column", &obs.l, &table_v_lmi());
}

#[test]
fn feedback_lqe_observer_table_v_lqe_column() {
    let (plant, _, _) = mems_linear();
    let dc = eye(1, DC);
    let obs = observer_lqe(
        &plant,
        dc.as_ref(),
        &lqe_params(),
        &DesignOptions::default(),
    )
    .unwrap();
    assert!(obs.certificate.riccati_residual.unwrap() <= 1e-10);
    feedback_case("LQE observer, Table V LQE column", &obs.l, &table_v_lqe());
}

/// Determinism: the same design twice gives bit-identical `L` and `K` (one thread everywhere:
/// `phs_lmi::threads` pins OpenBLAS before the first BLAS call).
#[test]
fn designs_are_bit_identical_across_runs() {
    let (plant, _, _) = mems_linear();
    let dc = eye(1, DC);
    let opts = DesignOptions::default();
    let p = table_iv_lmi(BPerp::Given(natural_annihilator(&plant)));
    let run = || {
        let obs = observer_lmi(&plant, dc.as_ref(), &p, &opts).unwrap();
        let r = feedback_relax(
            &plant,
            dc.as_ref(),
            obs.l.as_ref(),
            &table_v_lmi(),
            0.9,
            &opts,
        )
        .unwrap();
        (obs.l, r.design.k, r.t_used)
    };
    let (l1, k1, t1) = run();
    let (l2, k2, t2) = run();
    let bits = |m: &Mat<f64>| {
        (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
            .map(|(i, j)| m[(i, j)].to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&l1), bits(&l2));
    assert_eq!(bits(&k1), bits(&k2));
    assert_eq!(t1.to_bits(), t2.to_bits());
}
