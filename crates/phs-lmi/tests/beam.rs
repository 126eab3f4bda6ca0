//! The paper's beam design model (n_d = 10, n = 40) with Table I (LMI) and Table II (LMI
//! column): two n = 40 SDPs through Clarabel, plus the constructive design and the LQE observer.

mod common;
use common::{beam, close, independent_margins, scaled_eye};
use phs_lmi::design::{DesignOptions, DesignRecord};
use phs_lmi::feedback::{feedback_constructive, feedback_lmi, AlphaChoice, Corollary2Params};
use phs_lmi::observer::{observer_lmi, observer_lqe, Corollary1Params, LqeParams};
use phs_lmi::LmiError;

#[test]
fn beam_table_i_and_table_ii_lmi_designs_are_certified() {
    let plant = beam(10);
    let (n, m) = (plant.n(), plant.m());
    assert_eq!((n, m), (40, 2));
    let dc = scaled_eye(2, 0.1);
    let opts = DesignOptions::default();
    // Table I, LMI: Λ₁ = 0.1I, Λ₂ = 5000I, Ξ₁ = I₃₈, Ξ₂ = 1000I₃₈, γ = 10.
    let po = Corollary1Params::scaled_identity(n, m, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    let t0 = std::time::Instant::now();
    let obs = observer_lmi(&plant, dc.as_ref(), &po, &opts).unwrap();
    let t_obs = t0.elapsed().as_secs_f64();
    eprintln!(
        "beam Corollary 1: {:.2} s, {} iterations, ‖L‖_F = {:.3e}, τ* = {:?}, error margin {:.3e}",
        t_obs,
        obs.solver.as_ref().unwrap().iterations,
        obs.l.norm_l2(),
        obs.solver.as_ref().unwrap().margin,
        obs.certificate.error_dynamics.margin
    );
    // Table II, LMI column: Γ₁ = 0.001I, Γ₂ = 1000I, Δ₁ = 0.002I, Δ₂ = I.
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0);
    let t0 = std::time::Instant::now();
    let fb = feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &pf, &opts).unwrap();
    let t_fb = t0.elapsed().as_secs_f64();
    // Margins recomputed from L, K and the controller by another eigenvalue routine.
    let (m_obs, m_cl) = independent_margins(&plant, dc.as_ref(), obs.l.as_ref(), &fb);
    assert!(
        close(m_obs, obs.certificate.error_dynamics.margin, 1e-8),
        "{m_obs:.6e}"
    );
    assert!(
        close(m_cl, fb.certificate.hurwitz[2].margin, 1e-8),
        "{m_cl:.6e}"
    );
    eprintln!("beam independent margins: observer {m_obs:.6e}, closed loop {m_cl:.6e}");
    // The analytic centre does not depend on the backend: these are the margins of the
    // structured-backend design of configs/timoshenko.toml (configs/baselines.toml,
    // design.obsf_lmi), to the baselines' default tolerance.
    assert!(close(m_obs, 0.17354506451244545, 1e-3), "{m_obs:.6e}");
    assert!(close(m_cl, 0.018602104406244546, 1e-3), "{m_cl:.6e}");
    eprintln!(
        "beam Corollary 2: {:.2} s, {} iterations, ‖K‖_F = {:.3e}, closed-loop margin {:.3e}",
        t_fb,
        fb.solver.iterations,
        fb.k.norm_l2(),
        fb.certificate.hurwitz[2].margin
    );
    let rec = DesignRecord::new(&plant, dc.as_ref(), &obs, &fb);
    assert_eq!(rec.certificate.observer, obs.certificate);
    assert_eq!(rec.certificate.feedback, fb.certificate);
    assert_eq!(rec.k, fb.k);

    // Constructive design (no SDP) with the same L: with Table II's Δ box the family
    // X₁ + αP admits no α (the Δ box alone gives the empty interval [224.8, 85.4]), while the
    // SDP above is certified.
    let e = feedback_constructive(
        &plant,
        dc.as_ref(),
        obs.l.as_ref(),
        &pf,
        AlphaChoice::default(),
        &opts,
    )
    .unwrap_err();
    assert!(matches!(e, LmiError::Infeasible { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("no α satisfies") && msg.contains("the Δ box gives [2.2479e2, 8.5431e1]"),
        "{msg}"
    );
}

/// An infeasible constructive design names the Δ₁ that would be feasible (from the α interval
/// it computed) and does not suggest `relax` as if it applied to it; the design at the proposed
/// Δ₁ is certified.
#[test]
fn constructive_infeasibility_names_a_feasible_delta1() {
    let plant = beam(10);
    let (n, m) = (plant.n(), plant.m());
    let dc = scaled_eye(2, 0.1);
    let opts = DesignOptions::default();
    let po = Corollary1Params::scaled_identity(n, m, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    let obs = observer_lmi(&plant, dc.as_ref(), &po, &opts).unwrap();
    // A narrow Δ box: Δ₁ = 0.5 I, Δ₂ = I.
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.5, 1.0);
    let e = feedback_constructive(
        &plant,
        dc.as_ref(),
        obs.l.as_ref(),
        &pf,
        AlphaChoice::default(),
        &opts,
    )
    .unwrap_err();
    assert!(matches!(e, LmiError::Infeasible { .. }), "{e}");
    let msg = e.to_string();
    // It names the Δ₁ that would be feasible, and that Δ₁ is: the design at the proposed
    // multiple of Δ₁ is certified.
    assert!(msg.contains("method = \"lmi\""), "{msg}");
    let t: f64 = msg
        .split("e.g. Delta1 = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no proposed Delta1 in: {msg}"));
    assert!(t > 0.0 && t < 1.0, "{msg}");
    let relaxed = Corollary2Params {
        delta1: &pf.delta1 * faer::Scale(t),
        ..pf.clone()
    };
    let fb = feedback_constructive(
        &plant,
        dc.as_ref(),
        obs.l.as_ref(),
        &relaxed,
        AlphaChoice::default(),
        &opts,
    )
    .unwrap_or_else(|e| panic!("at the proposed Δ₁ = {t}·Δ₁: {e}"));
    assert!(fb.certificate.pass);
}

#[test]
fn beam_lqe_observer_and_constructive_feedback() {
    let plant = beam(10);
    let n = plant.n();
    let dc = scaled_eye(2, 0.1);
    let opts = DesignOptions::default();
    // Q̄ built from the collocated output (C_1, C_2 rows of C) with γ₁ = γ₂ = 100 and a small
    // identity part so that every mode is weighted; R̄ = I₂.
    let c = plant.c();
    let q_bar = phs_core::dense::matmul(c.transpose(), c.as_ref()) * faer::Scale(100.0)
        + scaled_eye(n, 1.0);
    let lqe = observer_lqe(
        &plant,
        dc.as_ref(),
        &LqeParams {
            q_bar,
            r_bar: scaled_eye(2, 1.0),
            n_bar: None,
        },
        &opts,
    )
    .unwrap();
    assert!(lqe.certificate.riccati_residual.unwrap() <= 1e-10);
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 1e-4, 1e4);
    let fb = feedback_constructive(
        &plant,
        dc.as_ref(),
        lqe.l.as_ref(),
        &pf,
        AlphaChoice::default(),
        &opts,
    )
    .unwrap();
    let (m_obs, m_cl) = independent_margins(&plant, dc.as_ref(), lqe.l.as_ref(), &fb);
    eprintln!("beam LQE + constructive: observer {m_obs:.6e}, closed loop {m_cl:.6e}");
    assert!(m_cl > 0.0 && close(m_cl, fb.certificate.hurwitz[2].margin, 1e-8));
    assert!(close(m_obs, lqe.certificate.error_dynamics.margin, 1e-8));
}
