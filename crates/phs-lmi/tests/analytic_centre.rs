//! The analytic centre as the design point: the same `X` on both backends (the backend only
//! supplies the Newton start), and invariance under block congruences (normalizations), state
//! balancing and the choice of an orthonormal annihilator `B⊥`.

mod common;
use common::{beam, close, independent_margins, random_phs, scaled_eye};
use faer::Mat;
use phs_core::LinearPhs;
use phs_lmi::design::{Centering, DesignOptions, Normalization, Solver};
use phs_lmi::feedback::{feedback_lmi, Corollary2Params};
use phs_lmi::observer::{observer_lmi, orthonormal_annihilator, BPerp, Corollary1Params};
use phs_lmi::scaling::Scaling;

fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2()
}

fn opts(solver: Solver) -> DesignOptions {
    DesignOptions {
        solver,
        ..DesignOptions::default()
    }
}

/// Observer `X_d`, feedback `X_c` of one backend.
fn design(
    plant: &LinearPhs,
    dc: &Mat<f64>,
    po: &Corollary1Params,
    pf: &Corollary2Params,
    o: &DesignOptions,
) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    let obs = observer_lmi(plant, dc.as_ref(), po, o).unwrap();
    let s = obs.solver.as_ref().unwrap();
    assert_eq!(s.centering, "analytic");
    assert!(s.newton_decrement.unwrap() <= 1e-9, "{s:?}");
    let fb = feedback_lmi(plant, dc.as_ref(), obs.l.as_ref(), pf, o).unwrap();
    let (m_obs, m_cl) = independent_margins(plant, dc.as_ref(), obs.l.as_ref(), &fb);
    assert!(m_obs > 0.0 && close(m_obs, obs.certificate.error_dynamics.margin, 1e-8));
    assert!(m_cl > 0.0 && close(m_cl, fb.certificate.hurwitz[2].margin, 1e-8));
    assert!(fb.solver.newton_decrement.unwrap() <= 1e-9);
    eprintln!(
        "{:?}: observer {} + {} Newton steps, {:.2} s; feedback {} + {} Newton steps, {:.2} s; \
         ‖L‖_F = {:.4e}, ‖K‖_F = {:.4e}",
        o.solver,
        s.iterations,
        s.newton_iterations,
        s.seconds,
        fb.solver.iterations,
        fb.solver.newton_iterations,
        fb.solver.seconds,
        obs.l.norm_l2(),
        fb.k.norm_l2()
    );
    (obs.dual.unwrap().x, fb.x, obs.l)
}

fn both_backends_agree(
    plant: &LinearPhs,
    dc: &Mat<f64>,
    po: &Corollary1Params,
    pf: &Corollary2Params,
) {
    let (xo_c, xf_c, l_c) = design(plant, dc, po, pf, &opts(Solver::Clarabel));
    let (xo_s, xf_s, l_s) = design(plant, dc, po, pf, &opts(Solver::Structured));
    let (eo, ef, el) = (rel(&xo_s, &xo_c), rel(&xf_s, &xf_c), rel(&l_s, &l_c));
    eprintln!("relative differences: X_d {eo:.3e}, X_c {ef:.3e}, L {el:.3e}");
    assert!(eo < 1e-6 && ef < 1e-6, "X_d {eo:.3e}, X_c {ef:.3e}");
}

#[test]
fn beam_both_backends_return_the_same_centre() {
    let plant = beam(10);
    let (n, m) = (plant.n(), plant.m());
    let dc = scaled_eye(m, 0.1);
    let po = Corollary1Params::scaled_identity(n, m, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0);
    both_backends_agree(&plant, &dc, &po, &pf);
}

#[test]
fn small_system_both_backends_return_the_same_centre() {
    let plant = random_phs(6, 2, 3);
    let dc = scaled_eye(2, 0.5);
    let po = Corollary1Params::scaled_identity(6, 2, 0.01, 1000.0, 0.01, 1000.0, 1.0);
    let pf = Corollary2Params::scaled_identity(6, 1e-3, 1e3, 1e-3, 1e3);
    both_backends_agree(&plant, &dc, &po, &pf);
}

/// Block congruences (the two normalizations), the state balancing and an orthogonal change
/// of the annihilator (`B⊥ → U B⊥`, with Ξ multiples of the identity) leave the centre where
/// it is; the max-margin point (the Newton start) moves under the same changes.
#[test]
fn centre_is_invariant_under_block_congruence_balancing_and_annihilator() {
    let plant = random_phs(6, 2, 5);
    let dc = scaled_eye(2, 0.5);
    let po = Corollary1Params::scaled_identity(6, 2, 0.01, 1000.0, 0.01, 1000.0, 1.0);
    let pf = Corollary2Params::scaled_identity(6, 1e-3, 1e3, 1e-3, 1e3);
    let base = DesignOptions {
        normalizations: vec![Normalization::Width],
        ..DesignOptions::default()
    };
    // Corollary 2 with the observer gain of the base run, so that every run centres the same
    // feedback LMIs (eq. (13)'s `γBᵀ` term makes `L` itself depend on the coordinates the
    // observer SDP is solved in, although `X_d` does not).
    let l0 = observer_lmi(&plant, dc.as_ref(), &po, &base).unwrap().l;
    let run = |o: &DesignOptions, po: &Corollary1Params| {
        let obs = observer_lmi(&plant, dc.as_ref(), po, o).unwrap();
        let fb = feedback_lmi(&plant, dc.as_ref(), l0.as_ref(), &pf, o).unwrap();
        for s in [obs.solver.as_ref().unwrap(), &fb.solver] {
            assert!(s.newton_decrement.unwrap() <= 1e-9, "{}", s.note);
        }
        (obs.dual.unwrap().x, fb.x)
    };
    let (xo, xf) = run(&base, &po);
    let geo = DesignOptions {
        normalizations: vec![Normalization::GeometricMean],
        ..base.clone()
    };
    let unbalanced = DesignOptions {
        scaling: Scaling::None,
        ..base.clone()
    };
    // U B⊥ with a random orthogonal U (from a QR factorization).
    let ct = plant.c().transpose().to_owned();
    let bp = orthonormal_annihilator(ct.as_ref()).unwrap();
    let k = bp.nrows();
    let g = Mat::from_fn(k, k, |i, j| ((i * 7 + j * 3) as f64).sin());
    let u = g.qr().compute_Q();
    let po_rot = Corollary1Params {
        b_perp: BPerp::Given(phs_core::dense::matmul(u.as_ref(), bp.as_ref())),
        ..po.clone()
    };
    for (what, o, p) in [
        ("geometric-mean normalization", &geo, &po),
        ("no balancing", &unbalanced, &po),
        ("rotated annihilator", &base, &po_rot),
    ] {
        let (yo, yf) = run(o, p);
        let (eo, ef) = (rel(&yo, &xo), rel(&yf, &xf));
        eprintln!("{what}: X_d {eo:.3e}, X_c {ef:.3e}");
        assert!(eo < 1e-7 && ef < 1e-7, "{what}: X_d {eo:.3e}, X_c {ef:.3e}");
    }
    // The same changes do move the max-margin point (the Newton start), so agreement above is
    // the centring's doing.
    let mm = |o: &DesignOptions| DesignOptions {
        centering: Centering::MaxMargin { cap: 1e-3 },
        ..o.clone()
    };
    let x_mm = |o: &DesignOptions, p: &Corollary1Params| {
        observer_lmi(&plant, dc.as_ref(), p, &mm(o))
            .unwrap()
            .dual
            .unwrap()
            .x
    };
    let x0 = x_mm(&base, &po);
    let moved = [
        rel(&x_mm(&unbalanced, &po), &x0),
        rel(&x_mm(&geo, &po), &x0),
    ];
    eprintln!(
        "max-margin point moves by {:.3e} (no balancing), {:.3e} (geometric mean)",
        moved[0], moved[1]
    );
    assert!(moved.iter().any(|&m| m > 1e-4), "{moved:?}");
}
