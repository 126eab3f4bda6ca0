//! CARE / LQE / LQR against references independent of the solver: scalar and double-integrator
//! closed forms, the matrix-sign function of the Hamiltonian and the Kleinman iteration with
//! Kronecker-vectorized Lyapunov solves (both implemented here), state-rescaling invariance, and
//! a badly scaled MEMS-like observer design.

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::Mat;
use phs_core::dense::{eigenvalues, matmul};
use phs_core::PhsError;
use phs_lmi::riccati::{lqe, solve_care};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn m_from(rows: &[&[f64]]) -> Mat<f64> {
    Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn diag(d: &[f64]) -> Mat<f64> {
    Mat::from_fn(d.len(), d.len(), |i, j| if i == j { d[i] } else { 0.0 })
}

fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

fn rel_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2().max(f64::MIN_POSITIVE)
}

fn spectral_abscissa(m: &Mat<f64>) -> f64 {
    eigenvalues("M", m.as_ref())
        .unwrap()
        .iter()
        .map(|e| e.0)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// CARE residual `Aᵀ P + P A − (P B + N) R⁻¹ (Bᵀ P + Nᵀ) + Q`, relative, computed here.
fn care_rel_residual(
    a: &Mat<f64>,
    b: &Mat<f64>,
    q: &Mat<f64>,
    r: &Mat<f64>,
    n: Option<&Mat<f64>>,
    p: &Mat<f64>,
) -> f64 {
    let mut pbn = matmul(p.as_ref(), b.as_ref());
    if let Some(n) = n {
        pbn = &pbn + n;
    }
    let rinv = r.partial_piv_lu().inverse();
    let quad = matmul(
        matmul(pbn.as_ref(), rinv.as_ref()).as_ref(),
        pbn.transpose(),
    );
    let res =
        &(&(&matmul(a.transpose(), p.as_ref()) + &matmul(p.as_ref(), a.as_ref())) - &quad) + q;
    res.norm_l2() / (q.norm_l2() + 2.0 * a.norm_l2() * p.norm_l2() + quad.norm_l2())
}

/// Independent check 1: stabilizing CARE solution from the matrix-sign function of the
/// Hamiltonian (Newton iteration with determinantal scaling), `N = 0`.
fn care_by_sign_function(a: &Mat<f64>, b: &Mat<f64>, q: &Mat<f64>, r: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let rinv = r.partial_piv_lu().inverse();
    let g = matmul(matmul(b.as_ref(), rinv.as_ref()).as_ref(), b.transpose());
    let mut z = Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => a[(i, j)],
        (true, false) => -g[(i, j - n)],
        (false, true) => -q[(i - n, j)],
        (false, false) => -a[(j - n, i - n)],
    });
    for _ in 0..100 {
        let zinv = z.partial_piv_lu().inverse();
        let det = z.determinant().abs();
        let c = det.powf(-1.0 / (2.0 * n as f64));
        let z_new = Mat::from_fn(2 * n, 2 * n, |i, j| {
            0.5 * (c * z[(i, j)] + zinv[(i, j)] / c)
        });
        let change = (&z_new - &z).norm_l2() / z_new.norm_l2();
        z = z_new;
        if change < 1e-14 {
            break;
        }
    }
    // (W + I) [I; P] = 0  ⇒  [W₁₂; W₂₂ + I] P = −[W₁₁ + I; W₂₁]; least squares by normal equations.
    let m = Mat::from_fn(2 * n, n, |i, j| {
        if i < n {
            z[(i, n + j)]
        } else {
            z[(i, n + j)] + if i - n == j { 1.0 } else { 0.0 }
        }
    });
    let rhs = Mat::from_fn(2 * n, n, |i, j| {
        if i < n {
            -(z[(i, j)] + if i == j { 1.0 } else { 0.0 })
        } else {
            -z[(i, j)]
        }
    });
    let mtm = matmul(m.transpose(), m.as_ref());
    let p = mtm
        .partial_piv_lu()
        .solve(matmul(m.transpose(), rhs.as_ref()).as_ref());
    Mat::from_fn(n, n, |i, j| 0.5 * (p[(i, j)] + p[(j, i)]))
}

/// Dense Lyapunov solve `F X + X Fᵀ + W = 0` via `(I ⊗ F + F ⊗ I) vec X = −vec W`.
fn kron_lyapunov(f: &Mat<f64>, w: &Mat<f64>) -> Mat<f64> {
    let n = f.nrows();
    let mut k = Mat::<f64>::zeros(n * n, n * n);
    for j in 0..n {
        for i in 0..n {
            for l in 0..n {
                k[(i + j * n, l + j * n)] += f[(i, l)];
                k[(i + j * n, i + l * n)] += f[(j, l)];
            }
        }
    }
    let rhs = Mat::from_fn(n * n, 1, |idx, _| -w[(idx % n, idx / n)]);
    let v = k.partial_piv_lu().solve(rhs.as_ref());
    let x = Mat::from_fn(n, n, |i, j| v[(i + j * n, 0)]);
    Mat::from_fn(n, n, |i, j| 0.5 * (x[(i, j)] + x[(j, i)]))
}

/// Independent check 2: Kleinman's iteration from a stabilizing gain `K₀`:
/// `(A − B Kₖ)ᵀ Pₖ + Pₖ (A − B Kₖ) + Q + Kₖᵀ R Kₖ = 0`, `Kₖ₊₁ = R⁻¹ Bᵀ Pₖ` (`N = 0`).
fn care_by_kleinman(
    a: &Mat<f64>,
    b: &Mat<f64>,
    q: &Mat<f64>,
    r: &Mat<f64>,
    k0: &Mat<f64>,
) -> Mat<f64> {
    let rinv = r.partial_piv_lu().inverse();
    let mut k = k0.clone();
    let mut p_prev: Option<Mat<f64>> = None;
    for _ in 0..60 {
        let acl = a - &matmul(b.as_ref(), k.as_ref());
        assert!(
            spectral_abscissa(&acl) < 0.0,
            "Kleinman iterate lost stability"
        );
        let w = q + &matmul(matmul(k.transpose(), r.as_ref()).as_ref(), k.as_ref());
        let p = kron_lyapunov(&acl.transpose().to_owned(), &w);
        k = matmul(matmul(rinv.as_ref(), b.transpose()).as_ref(), p.as_ref());
        if let Some(pp) = &p_prev {
            if rel_diff(&p, pp) < 1e-15 {
                return p;
            }
        }
        p_prev = Some(p);
    }
    p_prev.unwrap()
}

#[test]
fn scalar_closed_form() {
    for &(a, b, q, r) in &[
        (1.0, 1.0, 1.0, 1.0),
        (-2.0, 0.5, 3.0, 0.1),
        (10.0, 1e-3, 1e2, 1e4),
        (-1e-3, 2.0, 1e-6, 1.0),
        (0.0, 1.0, 1.0, 1.0),
    ] {
        let s = solve_care(
            diag(&[a]).as_ref(),
            diag(&[b]).as_ref(),
            diag(&[q]).as_ref(),
            diag(&[r]).as_ref(),
            None,
        )
        .unwrap();
        let exact = (a * r + r * (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!(
            (s.p[(0, 0)] - exact).abs() <= 1e-13 * exact.abs(),
            "(a, b, q, r) = {:?}: p = {} vs {exact}",
            (a, b, q, r),
            s.p[(0, 0)]
        );
        let closed = a - b * b * exact / r;
        assert!((s.closed_loop_hurwitz_margin + closed).abs() <= 1e-12 * closed.abs());
        assert!(s.relative_residual <= 1e-14);
    }
}

#[test]
fn scalar_with_cross_term_closed_form() {
    // With N: ā = a − b n / r, q̄ = q − n² / r, p = (ā r + r √(ā² + b² q̄ / r)) / b².
    let (a, b, q, r, n) = (0.7, 1.3, 2.0, 0.5, 0.4);
    let s = solve_care(
        diag(&[a]).as_ref(),
        diag(&[b]).as_ref(),
        diag(&[q]).as_ref(),
        diag(&[r]).as_ref(),
        Some(diag(&[n]).as_ref()),
    )
    .unwrap();
    let ab = a - b * n / r;
    let qb = q - n * n / r;
    let exact = (ab * r + r * (ab * ab + b * b * qb / r).sqrt()) / (b * b);
    assert!((s.p[(0, 0)] - exact).abs() <= 1e-13 * exact);
    let k_exact = (b * exact + n) / r;
    assert!((s.k[(0, 0)] - k_exact).abs() <= 1e-13 * k_exact);
    assert!((s.closed_loop_hurwitz_margin - (b * k_exact - a)).abs() <= 1e-12);
}

#[test]
fn double_integrator_closed_form() {
    // A = [0 1; 0 0], B = [0; 1], Q = diag(q1, q2), R = r:
    // p12 = √(q1 r), p22 = √(r (q2 + 2 p12)), p11 = p12 p22 / r.
    for &(q1, q2, r) in &[(1.0, 1.0, 1.0), (4.0, 0.0, 0.25), (1e4, 1e-2, 1e-3)] {
        let a = m_from(&[&[0.0, 1.0], &[0.0, 0.0]]);
        let b = m_from(&[&[0.0], &[1.0]]);
        let s = solve_care(
            a.as_ref(),
            b.as_ref(),
            diag(&[q1, q2]).as_ref(),
            diag(&[r]).as_ref(),
            None,
        )
        .unwrap();
        let p12 = (q1 * r).sqrt();
        let p22 = (r * (q2 + 2.0 * p12)).sqrt();
        let p11 = p12 * p22 / r;
        let exact = m_from(&[&[p11, p12], &[p12, p22]]);
        assert!(
            rel_diff(&s.p, &exact) <= 1e-13,
            "{:?}: {:.3e}",
            (q1, q2, r),
            rel_diff(&s.p, &exact)
        );
        assert!(s.relative_residual <= 1e-14);
        assert!(s.closed_loop_hurwitz_margin > 0.0);
    }
}

#[test]
fn lqe_random_observable_matches_sign_function() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for &(n, p) in &[(4usize, 1usize), (6, 2), (10, 3)] {
        // Unstable random A_D (shifted to abscissa +0.5).
        let m = random(&mut rng, n, n);
        let shift = spectral_abscissa(&m) - 0.5;
        let a_d = Mat::from_fn(n, n, |i, j| m[(i, j)] - if i == j { shift } else { 0.0 });
        let c = random(&mut rng, p, n);
        let w = random(&mut rng, n, n);
        let q_bar = &matmul(w.as_ref(), w.transpose()) + &Mat::<f64>::identity(n, n);
        let mr = random(&mut rng, p, p);
        let r_bar = &matmul(mr.as_ref(), mr.transpose()) + &diag(&vec![0.5; p]);
        let g = lqe(
            a_d.as_ref(),
            c.as_ref(),
            q_bar.as_ref(),
            r_bar.as_ref(),
            None,
        )
        .unwrap();
        assert!(
            g.relative_residual <= 1e-10,
            "n = {n}: residual {:.3e}",
            g.relative_residual
        );
        // Residual of the filter Riccati equation, recomputed here in its own orientation.
        let rel = care_rel_residual(
            &a_d.transpose().to_owned(),
            &c.transpose().to_owned(),
            &q_bar,
            &r_bar,
            None,
            &g.p,
        );
        assert!(rel <= 1e-12, "n = {n}: recomputed residual {rel:.3e}");
        // L = P Cᵀ R̄⁻¹ and A_D − L C Hurwitz (faer eigenvalues, not the solver's).
        let l_ref = r_bar
            .partial_piv_lu()
            .solve(matmul(c.as_ref(), g.p.as_ref()).as_ref())
            .transpose()
            .to_owned();
        assert!(rel_diff(&g.l, &l_ref) <= 1e-12);
        let a_l = &a_d - &matmul(g.l.as_ref(), c.as_ref());
        let abscissa = spectral_abscissa(&a_l);
        assert!(abscissa < 0.0);
        assert!((g.error_hurwitz_margin + abscissa).abs() <= 1e-8 * abscissa.abs());
        // Agreement with the matrix-sign-function solution of the dual CARE.
        let p_sign = care_by_sign_function(
            &a_d.transpose().to_owned(),
            &c.transpose().to_owned(),
            &q_bar,
            &r_bar,
        );
        let e = rel_diff(&g.p, &p_sign);
        assert!(e <= 1e-9, "n = {n}: ‖P − P_sign‖/‖P_sign‖ = {e:.3e}");
        // P ≻ 0 (Q̄ ≻ 0).
        let ev = g.p.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        assert!(ev.iter().all(|&v| v > 0.0));
    }
}

#[test]
fn lqr_matches_kleinman_iteration() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (n, m) = (6, 2);
    let a0 = random(&mut rng, n, n);
    let shift = spectral_abscissa(&a0) - 1.0;
    let a = Mat::from_fn(n, n, |i, j| a0[(i, j)] - if i == j { shift } else { 0.0 });
    let b = random(&mut rng, n, m);
    let q = diag(&[1.0, 2.0, 0.5, 1.0, 3.0, 0.1]);
    let r = diag(&[1.0, 0.3]);
    let g = solve_care(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), None).unwrap();
    // A stabilizing start: the LQR gain for heavier weights (its stability checked here).
    let k0 = solve_care(
        a.as_ref(),
        b.as_ref(),
        (&q * faer::Scale(100.0)).as_ref(),
        r.as_ref(),
        None,
    )
    .unwrap()
    .k;
    let p_kl = care_by_kleinman(&a, &b, &q, &r, &k0);
    let e = rel_diff(&g.p, &p_kl);
    assert!(e <= 1e-10, "‖P − P_Kleinman‖/‖P_Kleinman‖ = {e:.3e}");
    assert!(g.relative_residual <= 1e-12);
    assert!(care_rel_residual(&a, &b, &q, &r, None, &g.p) <= 1e-12);
    let acl = &a - &matmul(b.as_ref(), g.k.as_ref());
    assert!(spectral_abscissa(&acl) < 0.0);
    // With a cross term: the solution of the N-form equals that of the reduced problem.
    let nn = random(&mut rng, n, m) * faer::Scale(0.1);
    let s = solve_care(
        a.as_ref(),
        b.as_ref(),
        q.as_ref(),
        r.as_ref(),
        Some(nn.as_ref()),
    )
    .unwrap();
    assert!(care_rel_residual(&a, &b, &q, &r, Some(&nn), &s.p) <= 1e-12);
    let rinv = r.partial_piv_lu().inverse();
    let a_red = &a - &matmul(matmul(b.as_ref(), rinv.as_ref()).as_ref(), nn.transpose());
    let q_red = &q - &matmul(matmul(nn.as_ref(), rinv.as_ref()).as_ref(), nn.transpose());
    let k0 = solve_care(
        a_red.as_ref(),
        b.as_ref(),
        (&q * faer::Scale(100.0)).as_ref(),
        r.as_ref(),
        None,
    )
    .unwrap()
    .k;
    let p_kl = care_by_kleinman(&a_red, &b, &q_red, &r, &k0);
    assert!(
        rel_diff(&s.p, &p_kl) <= 1e-10,
        "{:.3e}",
        rel_diff(&s.p, &p_kl)
    );
}

#[test]
fn lqe_invariant_under_state_rescaling() {
    // x = T z: A_D' = T⁻¹ A_D T, C' = C T, Q̄' = T⁻¹ Q̄ T⁻ᵀ ⇒ P' = T⁻¹ P T⁻ᵀ, L' = T⁻¹ L.
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (n, p) = (5, 2);
    let a_d = random(&mut rng, n, n);
    let c = random(&mut rng, p, n);
    let q_bar = &matmul(c.transpose(), c.as_ref()) + &Mat::<f64>::identity(n, n);
    let r_bar = diag(&[1.0, 2.0]);
    let t: Vec<f64> = (0..n).map(|i| 10f64.powi([-4, 3, 0, 6, -2][i])).collect();
    let a_s = Mat::from_fn(n, n, |i, j| a_d[(i, j)] * t[j] / t[i]);
    let c_s = Mat::from_fn(p, n, |i, j| c[(i, j)] * t[j]);
    let q_s = Mat::from_fn(n, n, |i, j| q_bar[(i, j)] / (t[i] * t[j]));
    let g = lqe(
        a_d.as_ref(),
        c.as_ref(),
        q_bar.as_ref(),
        r_bar.as_ref(),
        None,
    )
    .unwrap();
    let gs = lqe(
        a_s.as_ref(),
        c_s.as_ref(),
        q_s.as_ref(),
        r_bar.as_ref(),
        None,
    )
    .unwrap();
    assert!(gs.relative_residual <= 1e-10);
    let p_back = Mat::from_fn(n, n, |i, j| gs.p[(i, j)] * t[i] * t[j]);
    let l_back = Mat::from_fn(n, p, |i, j| gs.l[(i, j)] * t[i]);
    assert!(
        rel_diff(&p_back, &g.p) <= 1e-10,
        "P: {:.3e}",
        rel_diff(&p_back, &g.p)
    );
    assert!(
        rel_diff(&l_back, &g.l) <= 1e-10,
        "L: {:.3e}",
        rel_diff(&l_back, &g.l)
    );
    // Entrywise too: the small entries of the rescaled solution are accurate, not just the norm.
    for i in 0..n {
        for j in 0..n {
            let d = (p_back[(i, j)] - g.p[(i, j)]).abs();
            assert!(d <= 1e-9 * (g.p[(i, i)] * g.p[(j, j)]).sqrt(), "P[{i},{j}]");
        }
    }
}

/// The MEMS linearization of the paper (Table "Plant parameters"), `A_D = A − B D_c C`.
fn mems_plant() -> (Mat<f64>, Mat<f64>) {
    let (k1, k2, m, eps, a_s, q_max, b, r) =
        (0.46, 0.46, 2.4e-8, 8.854e-12, 4e-4, 1e-5, 1e-7, 0.5e6);
    let (q_eq, charge_eq, d_c) = (0.5e-6, 4.0363e-11, 1e4);
    let a = m_from(&[
        &[0.0, 1.0 / m, 0.0],
        &[
            -3.0 * k2 * q_eq * q_eq - k1,
            -b / m,
            charge_eq / (a_s * eps),
        ],
        &[
            charge_eq / (a_s * eps * r),
            0.0,
            (q_eq - q_max) / (a_s * eps * r),
        ],
    ]);
    let bm = m_from(&[&[0.0], &[0.0], &[1.0 / r]]);
    let c = m_from(&[&[
        -charge_eq / (a_s * eps * r),
        0.0,
        (-q_eq - q_max) / (a_s * eps * r),
    ]]);
    let a_d = &a - &(matmul(bm.as_ref(), c.as_ref()) * faer::Scale(d_c));
    (a_d, c)
}

#[test]
fn badly_scaled_mems_like_lqe() {
    let q_bar = diag(&[8e5, 8e5, 1e3]);
    let r_bar = diag(&[1.0]);
    let cases = [
        (
            m_from(&[
                &[0.0, 4.2e7, 0.0],
                &[-0.46, -4.2, 11.4],
                &[0.023, 0.0, -5.4e4],
            ]),
            m_from(&[&[-2.3e-2, 1e-2, -5.9e3]]),
        ),
        (
            m_from(&[
                &[0.0, 4.2e7, 0.0],
                &[-0.46, -4.2, 11.4],
                &[0.023, 0.0, -5.4e4],
            ]),
            m_from(&[&[1e4, 0.0, 1e-2]]),
        ),
        mems_plant(),
    ];
    for (k, (a_d, c)) in cases.iter().enumerate() {
        let g = lqe(
            a_d.as_ref(),
            c.as_ref(),
            q_bar.as_ref(),
            r_bar.as_ref(),
            None,
        )
        .unwrap();
        let s = solve_care(
            a_d.transpose(),
            c.transpose(),
            q_bar.as_ref(),
            r_bar.as_ref(),
            None,
        )
        .unwrap();
        eprintln!(
            "MEMS-like case {k}: relative residual {:.3e}, Newton steps {}, margin {:.4e}, L = {:?}",
            g.relative_residual,
            s.newton_steps,
            g.error_hurwitz_margin,
            (0..3).map(|i| g.l[(i, 0)]).collect::<Vec<_>>()
        );
        assert!(
            g.relative_residual <= 1e-10,
            "case {k}: residual {:.3e}",
            g.relative_residual
        );
        let rel = care_rel_residual(
            &a_d.transpose().to_owned(),
            &c.transpose().to_owned(),
            &q_bar,
            &r_bar,
            None,
            &g.p,
        );
        assert!(rel <= 1e-10, "case {k}: recomputed residual {rel:.3e}");
        let a_l = a_d - &matmul(g.l.as_ref(), c.as_ref());
        assert!(spectral_abscissa(&a_l) < 0.0, "case {k}");
        assert!(g.error_hurwitz_margin > 0.0);
        // Componentwise accuracy: in the coordinates z = T⁻¹ x with T = diag(√P_ii) the problem
        // is well scaled; its residual must be small too (entries of P span many decades).
        let t: Vec<f64> = (0..3).map(|i| g.p[(i, i)].sqrt()).collect();
        let ps = Mat::from_fn(3, 3, |i, j| g.p[(i, j)] / (t[i] * t[j]));
        let as_ = Mat::from_fn(3, 3, |i, j| a_d[(i, j)] * t[j] / t[i]);
        let cs = Mat::from_fn(1, 3, |i, j| c[(i, j)] * t[j]);
        let qs = Mat::from_fn(3, 3, |i, j| q_bar[(i, j)] / (t[i] * t[j]));
        let rel_s = care_rel_residual(
            &as_.transpose().to_owned(),
            &cs.transpose().to_owned(),
            &qs,
            &r_bar,
            None,
            &ps,
        );
        assert!(rel_s <= 1e-10, "case {k}: scaled residual {rel_s:.3e}");
        // P ≻ 0.
        let ev = ps.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        assert!(ev.iter().all(|&v| v > 0.0), "case {k}: {ev:?}");
        // Same design from a rescaled state (x = T z): L' = T⁻¹ L.
        let gs = lqe(as_.as_ref(), cs.as_ref(), qs.as_ref(), r_bar.as_ref(), None).unwrap();
        let l_back = Mat::from_fn(3, 1, |i, j| gs.l[(i, j)] * t[i]);
        assert!(
            rel_diff(&l_back, &g.l) <= 1e-8,
            "case {k}: L {:.3e}",
            rel_diff(&l_back, &g.l)
        );
    }
}

#[test]
fn error_cases() {
    let one = diag(&[1.0]);
    // Unstable uncontrollable mode: (A, B) not stabilizable.
    let a = diag(&[1.0, -1.0]);
    let b = m_from(&[&[0.0], &[1.0]]);
    let q = diag(&[1.0, 1.0]);
    let e = solve_care(a.as_ref(), b.as_ref(), q.as_ref(), one.as_ref(), None).unwrap_err();
    eprintln!("expected error: {e}");
    assert!(
        matches!(
            e,
            PhsError::Uncontrollable { .. } | PhsError::NotHurwitz { .. }
        ),
        "{e}"
    );
    // Uncontrollable mode on the imaginary axis.
    let a = diag(&[0.0, -1.0]);
    let e = solve_care(a.as_ref(), b.as_ref(), q.as_ref(), one.as_ref(), None).unwrap_err();
    eprintln!("expected error: {e}");
    assert!(
        matches!(
            e,
            PhsError::Uncontrollable { .. } | PhsError::NotHurwitz { .. }
        ),
        "{e}"
    );
    // Unobservable unstable mode for the LQE (dual).
    let a_d = diag(&[1.0, -1.0]);
    let c = m_from(&[&[0.0, 1.0]]);
    let e = lqe(a_d.as_ref(), c.as_ref(), q.as_ref(), one.as_ref(), None).unwrap_err();
    eprintln!("expected error: {e}");
    assert!(
        matches!(
            e,
            PhsError::Uncontrollable { .. } | PhsError::NotHurwitz { .. }
        ),
        "{e}"
    );
    // NaN.
    let mut a = diag(&[1.0, -1.0]);
    a[(0, 1)] = f64::NAN;
    let b2 = m_from(&[&[1.0], &[1.0]]);
    let e = solve_care(a.as_ref(), b2.as_ref(), q.as_ref(), one.as_ref(), None).unwrap_err();
    assert!(
        matches!(e, PhsError::NonFinite { row: 0, col: 1, .. }),
        "{e}"
    );
    // R̄ not positive definite.
    let a_d = diag(&[1.0, -1.0]);
    let c = m_from(&[&[1.0, 1.0]]);
    let e = lqe(
        a_d.as_ref(),
        c.as_ref(),
        q.as_ref(),
        diag(&[-1.0]).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(matches!(e, PhsError::NotPd { .. }), "{e}");
    // Shapes.
    let c3 = m_from(&[&[1.0, 1.0, 1.0]]);
    let e = lqe(a_d.as_ref(), c3.as_ref(), q.as_ref(), one.as_ref(), None).unwrap_err();
    assert!(
        matches!(e, PhsError::Shape { ref name, .. } if name == "C"),
        "{e}"
    );
    let e = lqe(
        a_d.as_ref(),
        c.as_ref(),
        q.as_ref(),
        diag(&[1.0, 1.0]).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(matches!(e, PhsError::Shape { .. }), "{e}");
    let nbad = m_from(&[&[1.0, 0.0]]);
    let e = lqe(
        a_d.as_ref(),
        c.as_ref(),
        q.as_ref(),
        one.as_ref(),
        Some(nbad.as_ref()),
    )
    .unwrap_err();
    assert!(matches!(e, PhsError::Shape { .. }), "{e}");
    // Q not symmetric.
    let qn = m_from(&[&[1.0, 0.5], &[0.0, 1.0]]);
    let e = solve_care(a_d.as_ref(), b2.as_ref(), qn.as_ref(), one.as_ref(), None).unwrap_err();
    assert!(matches!(e, PhsError::NotSymmetric { .. }), "{e}");
}

/// Cayley transform `(I − S)⁻¹ (I + S)` of a random skew `S`: a dense orthogonal matrix.
fn random_orthogonal(rng: &mut ChaCha8Rng, n: usize) -> Mat<f64> {
    let m = random(rng, n, n);
    let s = Mat::from_fn(n, n, |i, j| m[(i, j)] - m[(j, i)]);
    let id = Mat::<f64>::identity(n, n);
    (&id - &s).partial_piv_lu().solve((&id + &s).as_ref())
}

#[test]
fn unstabilizable_after_dense_rotation_is_an_error() {
    // Rounding now makes the defect inexact: the checks must not rely on exact zeros.
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let osc = m_from(&[
        &[0.0, 1.0, 0.0, 0.0],
        &[-1.0, 0.0, 0.0, 0.0],
        &[0.0, 0.0, -1.0, 0.0],
        &[0.0, 0.0, 0.0, -2.0],
    ]);
    let cases = [
        (
            "unstable uncontrollable real mode",
            diag(&[1.0, 0.5, -1.0, -2.0]),
        ),
        ("uncontrollable mode at 0", diag(&[0.0, 0.5, -1.0, -2.0])),
        ("uncontrollable oscillator ±i", osc),
    ];
    let b = m_from(&[&[0.0, 0.0], &[0.0, 0.0], &[1.0, 0.0], &[0.0, 1.0]]);
    let b_first = m_from(&[&[0.0, 0.0], &[1.0, 0.0], &[1.0, 0.0], &[0.0, 1.0]]);
    for (what, a) in cases.iter() {
        // For the diagonal cases mode 2 (0.5) is controllable via `b_first`, mode 1 is not.
        let b = if what.contains("oscillator") {
            &b
        } else {
            &b_first
        };
        let t = random_orthogonal(&mut rng, 4);
        let a_r = matmul(matmul(t.transpose(), a.as_ref()).as_ref(), t.as_ref());
        let b_r = matmul(t.transpose(), b.as_ref());
        let q = Mat::<f64>::identity(4, 4);
        let r = Mat::<f64>::identity(2, 2);
        let e = solve_care(a_r.as_ref(), b_r.as_ref(), q.as_ref(), r.as_ref(), None).unwrap_err();
        eprintln!("{what}: expected error: {e}");
        assert!(
            matches!(
                e,
                PhsError::Uncontrollable { .. } | PhsError::NotHurwitz { .. }
            ),
            "{what}: {e}"
        );
        // The dual LQE with the transposed data fails the same way (not detectable).
        let e = lqe(
            a_r.transpose(),
            b_r.transpose(),
            q.as_ref(),
            r.as_ref(),
            None,
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                PhsError::Uncontrollable { .. } | PhsError::NotHurwitz { .. }
            ),
            "{what} (LQE): {e}"
        );
    }
}
