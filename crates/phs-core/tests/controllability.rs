//! Staircase controllability / observability against closed forms and the PBH test.

use faer::Mat;
use phs_core::analysis::{
    controllability, controllability_staircase, controllability_with, observability, pbh_margin,
    StaircaseOptions,
};
use phs_core::dense::{block_diag, matmul, matmul3};
use phs_core::{LinearPhs, PhsError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn randn(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// Two identical undamped oscillators (ω = 2) driven by the same force: the difference mode
/// is uncontrollable (it is unobservable from the collocated output, too).
fn twin_oscillators() -> LinearPhs {
    let j1 = Mat::from_fn(2, 2, |i, j| match (i, j) {
        (0, 1) => 1.0,
        (1, 0) => -1.0,
        _ => 0.0,
    });
    let q1 = Mat::from_fn(2, 2, |i, j| if i == j { [4.0, 1.0][i] } else { 0.0 });
    let j = block_diag(&[j1.as_ref(), j1.as_ref()]);
    let q = block_diag(&[q1.as_ref(), q1.as_ref()]);
    let r = Mat::zeros(4, 4);
    let b = Mat::from_fn(4, 1, |i, _| if i % 2 == 1 { 1.0 } else { 0.0 });
    LinearPhs::new(j, r, q, b).unwrap()
}

#[test]
fn twin_oscillators_are_uncontrollable_and_unobservable() {
    let sys = twin_oscillators();
    let rep = controllability(sys.a().as_ref(), sys.b()).unwrap();
    assert_eq!(rep.dim_controllable, 2, "{rep:?}");
    assert!(!rep.is_controllable);
    assert!(rep.largest_rejected < 1e-14, "{rep:?}");
    let obs = observability(sys.a().as_ref(), sys.c().as_ref()).unwrap();
    assert_eq!(obs.dim_controllable, 2);
    // PBH agrees: some eigenvalue (±2i) is uncontrollable.
    assert!(pbh_margin(sys.a().as_ref(), sys.b()).unwrap() < 1e-14);
    match sys.check_controllable_observable() {
        Err(PhsError::Uncontrollable {
            what,
            property,
            detail,
        }) => {
            assert_eq!(what, "A, B");
            assert!(PhsError::Uncontrollable {
                what: what.clone(),
                property: property.clone(),
                detail: detail.clone()
            }
            .to_string()
            .starts_with("(A, B) is not controllable"));
            assert_eq!(property, "controllable");
            assert!(detail.contains("dimension 2 of n = 4"), "{detail}");
        }
        other => panic!("expected Uncontrollable, got {other:?}"),
    }
}

#[test]
fn undriven_block_is_detected_and_the_form_is_a_similarity() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // Driven 3-block and undriven 2-block, hidden by a random orthogonal change of basis.
    let a1 = randn(&mut rng, 3, 3);
    let a2 = randn(&mut rng, 2, 2);
    let mut a = block_diag(&[a1.as_ref(), a2.as_ref()]);
    a[(0, 4)] = 0.7; // the undriven block may act on the driven one
    let b = Mat::from_fn(
        5,
        1,
        |i, _| if i < 3 { rng.gen_range(0.5..1.0) } else { 0.0 },
    );
    let qr = randn(&mut rng, 5, 5).qr();
    let t = qr.compute_Q();
    let at = matmul3(t.transpose(), a.as_ref(), t.as_ref());
    let bt = matmul(t.transpose(), b.as_ref());
    let (rep, form) =
        controllability_staircase(at.as_ref(), bt.as_ref(), &Default::default()).unwrap();
    assert_eq!(rep.dim_controllable, 3, "{rep:?}");
    assert_eq!(rep.blocks, vec![1, 1, 1]);
    assert!(rep.margin > 1e-3);
    // Uᵀ D⁻¹ A D U reproduces the returned form, U is orthogonal, and the uncontrollable block
    // (rows 3.., columns ..3) is rounding-level before it was zeroed.
    let n = 5;
    let dinv_a_d = Mat::from_fn(n, n, |i, j| at[(i, j)] * form.d[j] / form.d[i]);
    let recomputed = matmul3(form.u.transpose(), dinv_a_d.as_ref(), form.u.as_ref());
    let utu = matmul(form.u.transpose(), form.u.as_ref());
    for i in 0..n {
        for j in 0..n {
            assert!((utu[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-13);
            if i >= 3 && j < 3 {
                assert!(
                    recomputed[(i, j)].abs() < 1e-13,
                    "({i},{j}) {}",
                    recomputed[(i, j)]
                );
            } else {
                assert!((recomputed[(i, j)] - form.a[(i, j)]).abs() < 1e-13);
            }
        }
    }
    // The uncontrollable block keeps the eigenvalues of a2.
    let au = form.a.as_ref().submatrix(3, 3, 2, 2);
    let tr_u = au[(0, 0)] + au[(1, 1)];
    assert!((tr_u - (a2[(0, 0)] + a2[(1, 1)])).abs() < 1e-12);
}

#[test]
fn random_systems_agree_with_pbh() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for trial in 0..40 {
        let n = rng.gen_range(2..9);
        let m = rng.gen_range(1..3);
        let a = randn(&mut rng, n, n);
        let b = randn(&mut rng, n, m);
        let rep = controllability(a.as_ref(), b.as_ref()).unwrap();
        let pbh = pbh_margin(a.as_ref(), b.as_ref()).unwrap();
        assert!(rep.is_controllable, "trial {trial}: {rep:?}, pbh {pbh:e}");
        assert!(pbh > 1e-10, "trial {trial}: pbh {pbh:e}");
        // Make it uncontrollable: an undriven block of size k in a hidden basis.
        let k = rng.gen_range(1..n);
        let mut a2 = a.clone();
        let mut b2 = b.clone();
        for i in n - k..n {
            for j in 0..n - k {
                a2[(i, j)] = 0.0;
            }
            for jj in 0..m {
                b2[(i, jj)] = 0.0;
            }
        }
        let t = randn(&mut rng, n, n).qr().compute_Q();
        let a3 = matmul3(t.transpose(), a2.as_ref(), t.as_ref());
        let b3 = matmul(t.transpose(), b2.as_ref());
        let rep = controllability(a3.as_ref(), b3.as_ref()).unwrap();
        assert!(!rep.is_controllable, "trial {trial}: {rep:?}");
        assert!(rep.dim_controllable <= n - k);
        assert!(pbh_margin(a3.as_ref(), b3.as_ref()).unwrap() < 1e-10);
    }
}

/// A string discretized by n masses/springs: tridiagonal skew J with ±c/h off the diagonal,
/// non-uniform diagonal Q (density / stiffness), light damping, force at one end.
fn string_chain(n: usize) -> LinearPhs {
    let h = 1.0 / n as f64;
    let j = Mat::from_fn(n, n, |i, k| {
        if k == i + 1 {
            1.0 / h
        } else if i == k + 1 {
            -1.0 / h
        } else {
            0.0
        }
    });
    // x = (strain₀, momentum₀, strain₁, …): Q = diag(T(ζ), 1/ρ(ζ), …) with smooth tension
    // T(ζ) = 1.5 − ζ/2 and density ρ(ζ) = 1 + 0.3ζ: the wave speed √(T/ρ) is largest at the
    // driven end ζ = 0, so no mode is evanescent there (otherwise the highest modes of the grid
    // are exponentially small at ζ = 0 and the pair is controllable only up to rounding).
    let q = Mat::from_fn(n, n, |i, k| {
        let z = (i / 2) as f64 * 2.0 * h;
        match (i == k, i % 2) {
            (true, 0) => 1.5 - 0.5 * z,
            (true, _) => 1.0 / (1.0 + 0.3 * z),
            _ => 0.0,
        }
    });
    let r = Mat::from_fn(n, n, |i, k| if i == k && i % 2 == 1 { 1e-3 } else { 0.0 });
    let b = Mat::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
    LinearPhs::new(j, r, q, b).unwrap()
}

#[test]
fn string_chain_400_is_controllable_and_observable() {
    let n = 400;
    let sys = string_chain(n);
    let a = sys.a();
    let t0 = std::time::Instant::now();
    let (ctrb, obsv) = sys.check_controllable_observable().unwrap();
    let elapsed = t0.elapsed();
    assert_eq!(ctrb.dim_controllable, n);
    assert_eq!(obsv.dim_controllable, n);
    assert_eq!(ctrb.blocks, vec![1; n]);
    eprintln!(
        "n = 400 chain: ctrb margin {:.3e}, obsv margin {:.3e}, tol {:.3e}, both in {:?}",
        ctrb.margin, obsv.margin, ctrb.rtol, elapsed
    );
    // Closed form without balancing: A is already in staircase form for B = e₁ (implicit-Q
    // theorem), so the coupling values are |A_{i+1,i}| and the margin is their minimum over ‖A‖_F.
    let opts = StaircaseOptions {
        rtol: None,
        balance: false,
    };
    let rep = controllability_with(a.as_ref(), sys.b(), &opts).unwrap();
    let mut mn = f64::INFINITY;
    for i in 0..n - 1 {
        mn = mn.min(a[(i + 1, i)].abs());
    }
    let expect = mn / a.norm_l2();
    assert!(rep.is_controllable);
    assert!(
        (rep.margin - expect).abs() < 1e-9 * expect,
        "{} vs {expect}",
        rep.margin
    );
    // Cutting one spring makes the far part undriven: detected at the exact dimension.
    let mut a_cut = a.clone();
    a_cut[(251, 250)] = 0.0;
    a_cut[(250, 251)] = 0.0;
    let rep = controllability(a_cut.as_ref(), sys.b()).unwrap();
    assert_eq!(rep.dim_controllable, 251);
}

#[test]
fn small_chain_pbh_margin_is_small_but_staircase_margin_is_not() {
    // Measured: PBH margin 3.4e−4 at n = 40, 5.4e−5 at n = 100, 1.3e−5 at n = 200 (∝ n⁻²),
    // while the staircase coupling margin stays 8e−2 … 2.5e−2.
    for n in [40, 100] {
        let sys = string_chain(n);
        let a = sys.a();
        let pbh = pbh_margin(a.as_ref(), sys.b()).unwrap();
        let rep = controllability(a.as_ref(), sys.b()).unwrap();
        eprintln!(
            "n = {n} chain: PBH margin {pbh:.3e}, staircase margin {:.3e}",
            rep.margin
        );
        assert!(pbh > 1e-6 && pbh < rep.margin);
        assert!(rep.is_controllable);
    }
}

#[test]
fn badly_scaled_pair_is_controllable_after_balancing() {
    // The MEMS linearization of the paper (eq. (22) with Table II values): entries from 1e−7
    // to 4e7, B = 1/r = 2e−6.
    let (k1, k2, m, eps, as_, qmax, b, r) =
        (0.46, 0.46, 2.4e-8, 8.854e-12, 4e-4, 1e-5, 1e-7, 0.5e6);
    let (qs, qq) = (0.5e-6, 4.0363e-11);
    let ea = eps * as_;
    let a = Mat::from_fn(3, 3, |i, j| match (i, j) {
        (0, 1) => 1.0 / m,
        (1, 0) => -3.0 * k2 * qs * qs - k1,
        (1, 1) => -b / m,
        (1, 2) => qq / ea,
        (2, 0) => qq / (ea * r),
        (2, 2) => (qs - qmax) / (ea * r),
        _ => 0.0,
    });
    let bm = Mat::from_fn(3, 1, |i, _| if i == 2 { 1.0 / r } else { 0.0 });
    let rep = controllability(a.as_ref(), bm.as_ref()).unwrap();
    assert!(rep.is_controllable, "{rep:?}");
    assert!(pbh_margin(a.as_ref(), bm.as_ref()).unwrap() > 0.0);
}

#[test]
fn shape_errors() {
    let a = Mat::<f64>::zeros(3, 3);
    let b = Mat::<f64>::zeros(2, 1);
    assert!(matches!(
        controllability(a.as_ref(), b.as_ref()),
        Err(PhsError::Shape { .. })
    ));
    let c = Mat::<f64>::zeros(1, 2);
    assert!(matches!(
        observability(a.as_ref(), c.as_ref()),
        Err(PhsError::Shape { .. })
    ));
    let mut bn = Mat::<f64>::zeros(3, 1);
    bn[(1, 0)] = f64::NAN;
    assert!(matches!(
        controllability(a.as_ref(), bn.as_ref()),
        Err(PhsError::NonFinite { .. })
    ));
    // B = 0: nothing is controllable, reported (not an error).
    let rep = controllability(a.as_ref(), Mat::<f64>::zeros(3, 1).as_ref()).unwrap();
    assert_eq!(rep.dim_controllable, 0);
}
