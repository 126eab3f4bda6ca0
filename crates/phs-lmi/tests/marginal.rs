//! Marginal error dynamics: a mode of `A_L = A_D − LC` within rounding of the imaginary axis
//! (a lightly damped oscillator unobservable from `y`, max Re λ ≈ −6·10⁻¹⁵) is a clear error
//! naming the mode and its margin, for Corollary 2, its constructive form and `relax`; a
//! margin just above the threshold is not rejected by the pre-check.

use faer::Mat;
use phs_core::LinearPhs;
use phs_lmi::certificate::HURWITZ_REL_MARGIN;
use phs_lmi::design::DesignOptions;
use phs_lmi::feedback::{
    feedback_constructive, feedback_lmi, feedback_relax, AlphaChoice, Corollary2Params,
};
use phs_lmi::LmiError;

/// States (x₁, x₂): an oscillator seen by both outputs (damped by `D_c`); (x₃, x₄): an
/// oscillator with damping `r` on x₃ and no port, so `A_L` has the modes `−r/2 ± i·√(1 − r²/4)`
/// for every `L`.
fn plant(r: f64) -> LinearPhs {
    let mut j = Mat::<f64>::zeros(4, 4);
    j[(0, 1)] = 1.0;
    j[(1, 0)] = -1.0;
    j[(2, 3)] = 1.0;
    j[(3, 2)] = -1.0;
    let mut rr = Mat::<f64>::zeros(4, 4);
    rr[(2, 2)] = r;
    let mut b = Mat::<f64>::zeros(4, 2);
    b[(0, 0)] = 1.0;
    b[(1, 1)] = 1.0;
    LinearPhs::new(j, rr, Mat::identity(4, 4), b).unwrap()
}

fn params() -> Corollary2Params {
    Corollary2Params::scaled_identity(4, 1e-3, 1e3, 1e-3, 1e3)
}

fn assert_marginal(e: &LmiError) {
    let msg = e.to_string();
    match e {
        LmiError::Marginal {
            margin, relative, ..
        } => {
            assert!((margin - 6e-15).abs() < 1e-17, "{msg}");
            assert!(*relative < HURWITZ_REL_MARGIN, "{msg}");
        }
        _ => panic!("expected a Marginal error, got: {msg}"),
    }
    // The message names the mode (≈ −6e−15 ± 1i) and its margin.
    assert!(msg.contains("marginally stable: mode λ = -5.99"), "{msg}");
    assert!(msg.contains("e-15 + 1.000000e0i"), "{msg}");
    assert!(msg.contains("margin −Re λ = 5.99"), "{msg}");
    assert!(!msg.contains("NumericalError"), "{msg}");
}

#[test]
fn marginal_error_dynamics_are_named() {
    let p = plant(1.2e-14);
    let dc = Mat::<f64>::identity(2, 2);
    let l = Mat::<f64>::zeros(4, 2);
    let opts = DesignOptions::default();
    assert_marginal(&feedback_lmi(&p, dc.as_ref(), l.as_ref(), &params(), &opts).unwrap_err());
    assert_marginal(
        &feedback_constructive(
            &p,
            dc.as_ref(),
            l.as_ref(),
            &params(),
            AlphaChoice::default(),
            &opts,
        )
        .unwrap_err(),
    );
    assert_marginal(
        &feedback_relax(&p, dc.as_ref(), l.as_ref(), &params(), 0.9, &opts).unwrap_err(),
    );
}

#[test]
fn unstable_error_dynamics_stay_not_hurwitz() {
    // L = −3·[I₂; 0] adds +3 to the observed oscillator's diagonal: A_L unstable.
    let p = plant(1e-2);
    let dc = Mat::<f64>::identity(2, 2);
    let mut l = Mat::<f64>::zeros(4, 2);
    l[(0, 0)] = -3.0;
    l[(1, 1)] = -3.0;
    let e = feedback_lmi(
        &p,
        dc.as_ref(),
        l.as_ref(),
        &params(),
        &DesignOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(e, LmiError::Model { .. }) && e.to_string().contains("not Hurwitz"),
        "{e}"
    );
}

/// Above the threshold the pre-check passes, and whatever `relax` does it never ends in a bare
/// solver status: a failure names A_L's slowest mode.
#[test]
fn small_but_resolvable_margins_pass_the_pre_check() {
    for r in [1e-9, 1e-6] {
        let p = plant(r);
        let dc = Mat::<f64>::identity(2, 2);
        let l = Mat::<f64>::zeros(4, 2);
        let opts = DesignOptions::default();
        match feedback_relax(&p, dc.as_ref(), l.as_ref(), &params(), 0.9, &opts) {
            Ok(rep) => {
                eprintln!("r = {r:.0e}: relax t_used = {:.3e}", rep.t_used);
                // The closed loop of the returned design, rebuilt from K and the controller
                // (L = 0, D_c = I), is Hurwitz.
                let ac = rep.design.controller.a();
                let a_d = &p.a() - phs_core::dense::matmul(p.b(), p.c().as_ref());
                let bk = phs_core::dense::matmul(p.b(), rep.design.k.as_ref());
                let (n, nc) = (a_d.nrows(), ac.nrows());
                let cl = Mat::from_fn(n + nc, n + nc, |i, j| match (i < n, j < n) {
                    (true, true) => a_d[(i, j)],
                    (true, false) => -bk[(i, j - n)],
                    (false, true) => 0.0,
                    (false, false) => ac[(i - n, j - n)],
                });
                let m = phs_core::analysis::hurwitz_margin("closed loop", cl.as_ref()).unwrap();
                assert!(m > 0.0, "{m:.3e}");
            }
            Err(e) => {
                let msg = e.to_string();
                eprintln!("r = {r:.0e}: {msg}");
                assert!(!matches!(e, LmiError::Marginal { .. }), "{msg}");
                if matches!(e, LmiError::SolverFailed { .. }) {
                    assert!(msg.contains("slowest mode"), "{msg}");
                }
            }
        }
    }
}
