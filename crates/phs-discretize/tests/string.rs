//! The vibrating string / 1-D wave equation fixed at one end, force-actuated at the other.

mod common;

use common::{discrete_frequencies, order, rk4, roots};
use phs_discretize::{Coefficient, End};
use phs_examples::StringParams;

/// Uniform fixed-free string: ω_k = (k − ½)π√(T/ρ)/L, second order in h, both orientations.
#[test]
fn uniform_fixed_free_string() {
    let (t, rho, len): (f64, f64, f64) = (2.0, 0.5, 1.5);
    let c = (t / rho).sqrt();
    let exact: Vec<f64> = (1..=5)
        .map(|k| (k as f64 - 0.5) * std::f64::consts::PI * c / len)
        .collect();
    for end in [End::Left, End::Right] {
        let mut errs = Vec::new();
        for nd in [20, 40, 80] {
            let mut p = StringParams::uniform(t, rho, len, nd);
            p.fixed_end = end;
            let d = p.discretize().unwrap();
            assert_eq!(d.n(), 2 * nd);
            let w = discrete_frequencies(&d, 5);
            let e: Vec<f64> = w
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs() / b)
                .collect();
            errs.push((e, d.h()));
        }
        for k in 0..5 {
            let p = order(errs[1].0[k], errs[2].0[k], errs[1].1, errs[2].1);
            assert!(
                (1.9..2.1).contains(&p),
                "{end:?} mode {k}: order {p}, {errs:?}"
            );
        }
        eprintln!(
            "uniform string ({end:?}): n_d = 80 relative errors {:?}",
            errs[2].0
        );
    }
}

/// Non-uniform string (piecewise-linear T and ρ): the discrete frequencies converge to a
/// shooting reference for `w' = S/T, S' = −ρω²w`, `w(fixed) = 0`, `S(free) = 0`.
#[test]
fn nonuniform_string_converges_to_shooting() {
    let t = Coefficient::Table(vec![[0.0, 1.0], [0.25, 1.5], [1.0, 3.0]]);
    let rho = Coefficient::Table(vec![[0.0, 2.0], [0.5, 1.0], [1.0, 1.0]]);
    for end in [End::Left, End::Right] {
        let (t2, r2) = (t.clone(), rho.clone());
        let g = move |w: f64| {
            let (t3, r3) = (t2.clone(), r2.clone());
            let f = move |z: f64, y: &[f64; 2]| [y[1] / t3.eval(z), -r3.eval(z) * w * w * y[0]];
            match end {
                // fixed at 0: shoot forward from (w, S) = (0, 1), need S(1) = 0
                End::Left => rk4(&f, [0.0, 1.0], 0.0, 1.0, 400)[1],
                // fixed at 1: shoot backward from (0, 1), need S(0) = 0
                End::Right => rk4(&f, [0.0, 1.0], 1.0, 0.0, 400)[1],
            }
        };
        let exact = roots(&g, 0.05, 30.0, 0.01, 4);
        assert_eq!(exact.len(), 4);
        let mut errs = Vec::new();
        for nd in [20, 40, 80] {
            let p = StringParams {
                t: t.clone(),
                rho: rho.clone(),
                domain: [0.0, 1.0],
                n_d: nd,
                fixed_end: end,
                fixed_end_actuated: false,
                damping: None,
            };
            let d = p.discretize().unwrap();
            let w = discrete_frequencies(&d, 4);
            let e = w
                .iter()
                .zip(&exact)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / b));
            errs.push((e, d.h()));
        }
        let p = order(errs[1].0, errs[2].0, errs[1].1, errs[2].1);
        eprintln!("non-uniform string ({end:?}): exact {exact:?}, errors {errs:?}, order {p}");
        assert!(p > 1.5, "{end:?}: order {p}, {errs:?}");
        assert!(errs[2].0 < 2e-3);
    }
}

/// A string under a constant end force F: static solution `w_ζ = F/T`; it is an equilibrium
/// of the discrete model and the tip displacement row gives F·L/T (fixed at either end).
#[test]
fn static_string_under_end_force() {
    let (t, rho, len, f) = (2.0, 1.0, 1.5, 0.3);
    for end in [End::Left, End::Right] {
        let mut p = StringParams::uniform(t, rho, len, 12);
        p.fixed_end = end;
        let d = p.discretize().unwrap();
        assert_eq!(
            d.input_names(),
            [if end == End::Left {
                "force@b"
            } else {
                "force@a"
            }]
        );
        let x0 = d.sample(|name, _| if name == "z1" { f / t } else { 0.0 });
        let res = d.rhs(&x0, &[f]).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(res < 1e-13, "{end:?}: residual {res}");
        let cw: f64 = d
            .output_row("C_w")
            .unwrap()
            .iter()
            .zip(&x0)
            .map(|(a, b)| a * b)
            .sum();
        // displacement at the force end, w(fixed) = 0
        let want = if end == End::Left {
            f * len / t
        } else {
            -f * len / t
        };
        assert!((cw - want).abs() < 1e-14, "{end:?}: {cw} vs {want}");
    }
}
