//! The clamped-free Timoshenko beam: eigenfrequencies against a shooting reference, and the
//! paper's initial condition (static deflection under a tip force).

mod common;

use common::{discrete_frequencies, order, rk4, roots};
use phs_examples::TimoshenkoParams;

/// Exact clamped-free frequencies of `ρ w_tt = (T(w_ζ − φ))_ζ`,
/// `I_ρ φ_tt = (EI φ_ζ)_ζ + T(w_ζ − φ)` with T = ρ = EI = I_ρ = 1 on [0, 1]:
/// for `w, φ ∝ cos ωt`, the state `Y = (w, φ, S = T(w_ζ − φ), M = EI φ_ζ)` obeys
/// `w' = S/T + φ, φ' = M/EI, S' = −ρω²w, M' = −I_ρω²φ − S`. Clamped at 0 (w = φ = 0):
/// shoot from `(0, 0, 1, 0)` and `(0, 0, 0, 1)`; free at 1 (S = M = 0) ⇔ the 2×2 determinant
/// of `(S, M)(1)` vanishes.
fn exact_beam_frequencies(count: usize) -> Vec<f64> {
    let det = |w: f64| {
        let f =
            move |_z: f64, y: &[f64; 4]| [y[2] + y[1], y[3], -w * w * y[0], -w * w * y[1] - y[2]];
        let y1 = rk4(&f, [0.0, 0.0, 1.0, 0.0], 0.0, 1.0, 400);
        let y2 = rk4(&f, [0.0, 0.0, 0.0, 1.0], 0.0, 1.0, 400);
        y1[2] * y2[3] - y1[3] * y2[2]
    };
    roots(&det, 0.05, 20.0, 0.01, count)
}

#[test]
fn shooting_reference_is_sane() {
    let w = exact_beam_frequencies(6);
    assert_eq!(w.len(), 6);
    // rounded values, for orientation only (the references below are the shooting ones)
    for (got, hint) in w
        .iter()
        .zip([1.27396, 1.89396, 4.64411, 4.83045, 7.81368, 7.92542])
    {
        assert!((got - hint).abs() < 1e-4, "{got} vs {hint}");
    }
}

#[test]
fn eigenfrequencies_converge_at_second_order() {
    let exact = exact_beam_frequencies(6);
    let nds = [10, 20, 40, 80];
    let mut errs = Vec::new();
    let mut hs = Vec::new();
    for &nd in &nds {
        let d = TimoshenkoParams::paper(nd).discretize().unwrap();
        let w = discrete_frequencies(&d, 6);
        errs.push(
            w.iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs() / b)
                .collect::<Vec<_>>(),
        );
        hs.push(d.h());
    }
    eprintln!("exact: {exact:?}");
    for (nd, e) in nds.iter().zip(&errs) {
        eprintln!(
            "n_d = {nd}: relative errors {:?}",
            e.iter().map(|v| format!("{v:.2e}")).collect::<Vec<_>>()
        );
    }
    for k in 0..6 {
        let p = order(errs[2][k], errs[3][k], hs[2], hs[3]);
        assert!(
            (1.8..2.3).contains(&p),
            "mode {k}: relative errors {:?}, observed order {p}",
            errs.iter().map(|e| e[k]).collect::<Vec<_>>()
        );
    }
    // and the fine model is accurate in absolute terms
    assert!(errs[3].iter().all(|e| *e < 2e-3), "{:?}", errs[3]);
}

/// z₁ = 0.01, z₂ = 0, z₃ = −0.01(ζ − 1), z₄ = 0 (Section III-A): the static deflection under a
/// tip force 0.01. Its tip displacement is 0.01 + 0.01/3 and tip angle 0.005 (w(ζ) =
/// 0.01ζ + 0.01(ζ²/2 − ζ³/6)... evaluated at 1), and it is an equilibrium of the discrete
/// model under u = (0.01, 0).
#[test]
fn papers_initial_condition() {
    let w_exact = 0.01 + 0.01 / 3.0;
    let phi_exact = 0.005;
    let mut prev: Option<(f64, f64)> = None;
    for nd in [10, 20, 40, 80, 100] {
        let d = TimoshenkoParams::paper(nd).discretize().unwrap();
        let x0 = d.sample(|name, z| match name {
            "z1" => 0.01,
            "z3" => -0.01 * (z - 1.0),
            _ => 0.0,
        });
        let dot = |row: &[f64]| row.iter().zip(&x0).map(|(a, b)| a * b).sum::<f64>();
        let ew = (dot(d.output_row("C_w").unwrap()) - w_exact).abs();
        let ephi = (dot(d.output_row("C_phi").unwrap()) - phi_exact).abs();
        assert!(
            ephi < 1e-14,
            "tip angle error {ephi} (quadrature is exact for linear z₃)"
        );
        assert!(
            ew < 0.1 * d.h() * d.h() * 0.01 + 1e-15,
            "n_d = {nd}: tip displacement error {ew}"
        );
        if let Some((ew0, h0)) = prev {
            if ew0 > 1e-15 && ew > 1e-15 {
                let p = order(ew0, ew, h0, d.h());
                assert!(p > 1.8, "order {p}");
            }
        }
        eprintln!("n_d = {nd}: |C_w x0 - w(b)| = {ew:.3e}, |C_phi x0 - phi(b)| = {ephi:.3e}");
        prev = Some((ew, d.h()));
        // equilibrium: A x₀ + B u₀ = 0 with force 0.01, torque 0
        let dx = d.rhs(&x0, &[0.01, 0.0]);
        let res = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(res < 1e-13 / d.h(), "n_d = {nd}: ‖Ax₀ + Bu₀‖∞ = {res}");
        // ... and not under other inputs
        let dx = d.rhs(&x0, &[0.0, 0.0]);
        assert!(dx.iter().fold(0.0f64, |m, v| m.max(v.abs())) > 1e-3);
        // tip velocities vanish at rest, collocated output too
        assert_eq!(dot(d.output_row("C_1").unwrap()), 0.0);
        assert!(d.output(&x0).iter().all(|v| *v == 0.0));
    }
}

/// Non-uniform beam (piecewise-linear ρ, EI): converges to its own shooting reference.
#[test]
fn nonuniform_beam_converges() {
    use phs_discretize::Coefficient;
    let rho = Coefficient::Table(vec![[0.0, 1.0], [0.4, 1.6], [1.0, 1.2]]);
    let ei = Coefficient::Table(vec![[0.0, 2.0], [1.0, 1.0]]);
    let (r2, e2) = (rho.clone(), ei.clone());
    let det = move |w: f64| {
        let (r, e) = (r2.clone(), e2.clone());
        let f = move |z: f64, y: &[f64; 4]| {
            [
                y[2] + y[1],
                y[3] / e.eval(z),
                -r.eval(z) * w * w * y[0],
                -w * w * y[1] - y[2],
            ]
        };
        // steps aligned with the kink at 0.4 (500 steps of 0.002)
        let y1 = rk4(&f, [0.0, 0.0, 1.0, 0.0], 0.0, 1.0, 500);
        let y2 = rk4(&f, [0.0, 0.0, 0.0, 1.0], 0.0, 1.0, 500);
        y1[2] * y2[3] - y1[3] * y2[2]
    };
    let exact = roots(&det, 0.05, 20.0, 0.01, 4);
    assert_eq!(exact.len(), 4);
    let mut errs = Vec::new();
    for nd in [20, 40, 80] {
        let mut p = TimoshenkoParams::paper(nd);
        p.rho = rho.clone();
        p.ei = ei.clone();
        let d = p.discretize().unwrap();
        let w = discrete_frequencies(&d, 4);
        errs.push((
            w.iter()
                .zip(&exact)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / b)),
            d.h(),
        ));
    }
    let p = order(errs[1].0, errs[2].0, errs[1].1, errs[2].1);
    eprintln!("non-uniform beam: exact {exact:?}, (max rel err, h) {errs:?}, order {p}");
    assert!(p > 1.5, "errors {errs:?}, order {p}");
    assert!(errs[2].0 < 5e-3, "{errs:?}");
}
