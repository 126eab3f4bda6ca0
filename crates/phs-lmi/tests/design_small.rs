//! Corollaries 1 and 2 on small random PHS (n = 5, m = 2): certificates, bounds, infeasibility,
//! relax, constructive design, rescaling invariance.

mod common;
use common::{close, independent_margins, random_phs, scaled_eye};
use phs_lmi::design::DesignOptions;
use phs_lmi::feedback::{
    feedback_constructive, feedback_lmi, feedback_relax, AlphaChoice, Corollary2Params,
};
use phs_lmi::observer::{observer_lmi, observer_lqe, Corollary1Params, LqeParams};
use phs_lmi::LmiError;

const N: usize = 5;
const M: usize = 2;

fn obs_params() -> Corollary1Params {
    Corollary1Params::scaled_identity(N, M, 0.01, 1000.0, 0.01, 1000.0, 1.0)
}

fn fb_params() -> Corollary2Params {
    Corollary2Params::scaled_identity(N, 1e-3, 1e3, 1e-3, 1e3)
}

fn min_eig(m: faer::MatRef<'_, f64>) -> f64 {
    phs_core::dense::sym_eig_range("m", m).unwrap().0
}

#[test]
fn corollary1_observer_and_corollary2_feedback() {
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let opts = DesignOptions::default();
    let p = obs_params();
    let obs = observer_lmi(&plant, dc.as_ref(), &p, &opts).unwrap();
    let dual = obs.dual.as_ref().unwrap();
    // Λ₁ < Q_d < Λ₂ checked here independently of the certificate code.
    assert!(min_eig((&dual.qd - &p.lambda1).as_ref()) > 0.0);
    assert!(min_eig((&p.lambda2 - &dual.qd).as_ref()) > 0.0);
    assert!(min_eig(dual.rd.as_ref()) > 0.0);
    // A_D − LC = Q_d(−J_d − R_d) (Remark 2).
    let a_d = phs_lmi::observer::damped_matrix(&plant, dc.as_ref()).unwrap();
    let al = &a_d - phs_core::dense::matmul(obs.l.as_ref(), plant.c().as_ref());
    let rhs = phs_core::dense::matmul(dual.qd.as_ref(), (-&dual.jd - &dual.rd).as_ref());
    assert!((&al - &rhs).norm_l2() < 1e-8 * a_d.norm_l2());
    assert!(obs.certificate.error_dynamics.margin > 0.0);

    let fb = feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &fb_params(), &opts).unwrap();
    let cert = &fb.certificate;
    // The margins of the error dynamics and of the closed loop, recomputed from L, K and the
    // controller by another eigenvalue routine, agree with the certificate's.
    let (m_obs, m_cl) = independent_margins(&plant, dc.as_ref(), obs.l.as_ref(), &fb);
    assert!(m_obs > 0.0 && m_cl > 0.0, "{m_obs:.3e} {m_cl:.3e}");
    assert!(close(m_obs, obs.certificate.error_dynamics.margin, 1e-8));
    assert!(
        close(m_cl, cert.hurwitz[2].margin, 1e-8),
        "{m_cl} {:?}",
        cert.hurwitz[2]
    );
    assert!(cert.matching_residual < 1e-8);
    assert!(cert.passivity.isp && cert.passivity.osp && cert.passivity.zsd);
    assert!(cert.hurwitz.iter().all(|h| h.margin > 0.0));
    // Matching (eq. 12) recomputed here.
    let bk = phs_core::dense::matmul(plant.b(), fb.k.as_ref());
    let res = &al - &bk - fb.controller.a();
    assert!(res.norm_l2() < 1e-8 * a_d.norm_l2());

    // JSON record round trip.
    let rec = phs_lmi::design::DesignRecord::new(&plant, dc.as_ref(), &obs, &fb);
    let js = serde_json::to_value(&rec).unwrap();
    for key in [
        "A",
        "B",
        "C",
        "Dc",
        "L",
        "K",
        "Jc",
        "Rc",
        "Qc",
        "Bc",
        "certificate",
        "solver",
    ] {
        assert!(js.get(key).is_some(), "missing {key}");
    }
    assert_eq!(js["solver"]["status"], "Solved");
    assert_eq!(js["L"].as_array().unwrap().len(), N);
}

#[test]
fn constructive_design_matches_the_proof() {
    let plant = random_phs(N, M, 11);
    let dc = scaled_eye(M, 0.5);
    let opts = DesignOptions::default();
    let lqe = observer_lqe(
        &plant,
        dc.as_ref(),
        &LqeParams {
            q_bar: scaled_eye(N, 1.0),
            r_bar: scaled_eye(M, 1.0),
            n_bar: None,
        },
        &opts,
    )
    .unwrap();
    assert!(lqe.certificate.riccati_residual.unwrap() <= 1e-10);
    let p = Corollary2Params::scaled_identity(N, 1e-3, 1e3, 1e-4, 1e4);
    let fb = feedback_constructive(
        &plant,
        dc.as_ref(),
        lqe.l.as_ref(),
        &p,
        AlphaChoice::default(),
        &opts,
    )
    .unwrap();
    let (_, m_cl) = independent_margins(&plant, dc.as_ref(), lqe.l.as_ref(), &fb);
    assert!(m_cl > 0.0 && close(m_cl, fb.certificate.hurwitz[2].margin, 1e-8));
    // R_c = α/2·I exactly (proof of Corollary 2).
    let alpha = fb.alpha.unwrap();
    let rc = fb.controller.rc().to_owned();
    assert!((&rc - scaled_eye(N, alpha / 2.0)).norm_max() < 1e-8 * alpha);
    let (lo, hi) = fb.alpha_interval.unwrap();
    assert!(lo <= alpha && alpha <= hi);
    // A value outside the interval is rejected with the interval in the message.
    let e = feedback_constructive(
        &plant,
        dc.as_ref(),
        lqe.l.as_ref(),
        &p,
        AlphaChoice::Value(hi * 2.0),
        &opts,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("outside the admissible interval"),
        "{e}"
    );
}

#[test]
fn infeasible_parameters_and_relax() {
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let opts = DesignOptions::default();
    let obs = observer_lmi(&plant, dc.as_ref(), &obs_params(), &opts).unwrap();
    // Q_c ⪰ 1e4·I forces X tiny, so 2R_c ≈ BLᵀ + LBᵀ, which is indefinite: infeasible.
    let p = Corollary2Params::scaled_identity(N, 1e-3, 1e3, 1e4, 1e5);
    let e = feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &p, &opts).unwrap_err();
    match &e {
        LmiError::Infeasible { max_margin, .. } => {
            assert!(max_margin.is_none_or(|t| t < 0.0), "{e}");
        }
        other => panic!("expected Infeasible, got {other}"),
    }
    let r = feedback_relax(&plant, dc.as_ref(), obs.l.as_ref(), &p, 0.9, &opts).unwrap();
    assert!(!r.original_feasible);
    let hi = r
        .t_upper
        .expect("t = 1 is infeasible, so the bracket has an upper end");
    assert!(
        r.t_certified > 0.0 && r.t_certified < 1.0,
        "t_c = {}",
        r.t_certified
    );
    // The bracket is resolved to RELAX_RTOL, and the design sits at 0.9·t_c.
    assert!(
        hi > r.t_certified
            && hi <= (1.0 + phs_lmi::feedback::RELAX_RTOL) * r.t_certified * (1.0 + 1e-12)
    );
    assert_eq!(r.t_used, 0.9 * r.t_certified);
    let (_, m_cl) = independent_margins(&plant, dc.as_ref(), obs.l.as_ref(), &r.design);
    assert!(m_cl > 0.0 && close(m_cl, r.design.certificate.hurwitz[2].margin, 1e-8));
    // Q_c ⪰ t_used·Δ₁ in the certified design.
    assert!(min_eig((r.design.controller.qc().to_owned() - &r.delta1_used).as_ref()) >= -1e-9);
    // Above the bracket: no certified design (t_upper is not certified, and the set only
    // shrinks as t grows); at t_c: certified.
    let at = |t: f64| {
        let mut p2 = p.clone();
        p2.delta1 = &p.delta1 * faer::Scale(t);
        feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &p2, &opts)
    };
    assert!(at(hi * 1.05).is_err());
    assert!(at(r.t_certified).is_ok());
}

#[test]
fn pre_checks_name_the_field() {
    let plant = random_phs(N, M, 3);
    let dc = scaled_eye(M, 0.5);
    let opts = DesignOptions::default();
    let mut p = obs_params();
    p.lambda2 = scaled_eye(N, 0.001);
    let e = observer_lmi(&plant, dc.as_ref(), &p, &opts).unwrap_err();
    assert!(e.to_string().contains("Lambda2 - Lambda1"), "{e}");
    let mut p = obs_params();
    p.gamma = -1.0;
    assert!(observer_lmi(&plant, dc.as_ref(), &p, &opts)
        .unwrap_err()
        .to_string()
        .contains("gamma"));
    let mut p = obs_params();
    p.b_perp =
        phs_lmi::observer::BPerp::Given(faer::Mat::from_fn(N - M, N, |i, j| (i == j) as u8 as f64));
    let e = observer_lmi(&plant, dc.as_ref(), &p, &opts).unwrap_err();
    assert!(e.to_string().contains("does not annihilate"), "{e}");
    // L = 0: A_L = A_D may be fine; an unstable L is rejected before any SDP.
    let l_bad = faer::Mat::from_fn(N, M, |i, j| if i == j { -100.0 } else { 0.0 });
    let e = feedback_lmi(&plant, dc.as_ref(), l_bad.as_ref(), &fb_params(), &opts).unwrap_err();
    assert!(e.to_string().contains("Hurwitz"), "{e}");
    let mut q = fb_params();
    q.delta2 = scaled_eye(N, 1e-4);
    let e = feedback_lmi(
        &plant,
        dc.as_ref(),
        faer::Mat::zeros(N, M).as_ref(),
        &q,
        &opts,
    )
    .unwrap_err();
    assert!(e.to_string().contains("Delta2 - Delta1"), "{e}");
    let e = observer_lmi(&plant, scaled_eye(M, -1.0).as_ref(), &obs_params(), &opts).unwrap_err();
    assert!(e.to_string().contains("D_c"), "{e}");
}
