//! Lyapunov / Sylvester / real Schur against references independent of the solver: closed forms
//! for diagonal `A` and the Kronecker-vectorized dense solve.

use faer::linalg::solvers::Solve;
use faer::Mat;
use phs_core::dense::{eigenvalues, matmul};
use phs_core::PhsError;
use phs_lmi::lyapunov::{real_schur, solve_continuous_lyapunov, solve_sylvester};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// A random matrix shifted so that its spectral abscissa is `-gap` (faer's eigenvalues).
fn random_hurwitz(rng: &mut ChaCha8Rng, n: usize, gap: f64) -> Mat<f64> {
    let m = random(rng, n, n);
    let ev = eigenvalues("M", m.as_ref()).unwrap();
    let abscissa = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
    Mat::from_fn(n, n, |i, j| {
        m[(i, j)] - if i == j { abscissa + gap } else { 0.0 }
    })
}

fn random_spd(rng: &mut ChaCha8Rng, n: usize) -> Mat<f64> {
    let m = random(rng, n, n);
    let mut q = matmul(m.as_ref(), m.transpose());
    for i in 0..n {
        q[(i, i)] += 0.1;
    }
    q
}

/// `vec(A X B)` operator entries: returns `M` with `vec(Σₖ Lₖ X Rₖ) = M vec(X)`,
/// `M = Σₖ Rₖᵀ ⊗ Lₖ` (column-major vec).
fn kron_sum(terms: &[(&Mat<f64>, &Mat<f64>)], m: usize, n: usize) -> Mat<f64> {
    let mut k = Mat::zeros(m * n, m * n);
    for (l, r) in terms {
        for j in 0..n {
            for jj in 0..n {
                let rt = r[(jj, j)]; // (Rᵀ)_{j, jj}
                if rt == 0.0 {
                    continue;
                }
                for i in 0..m {
                    for ii in 0..m {
                        k[(i + j * m, ii + jj * m)] += rt * l[(i, ii)];
                    }
                }
            }
        }
    }
    k
}

fn vec_of(x: &Mat<f64>) -> Mat<f64> {
    let (m, n) = (x.nrows(), x.ncols());
    Mat::from_fn(m * n, 1, |k, _| x[(k % m, k / m)])
}

fn unvec(v: &Mat<f64>, m: usize, n: usize) -> Mat<f64> {
    Mat::from_fn(m, n, |i, j| v[(i + j * m, 0)])
}

fn rel_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2().max(f64::MIN_POSITIVE)
}

#[test]
fn diagonal_closed_form() {
    let d = [-1.0, -2.5, -1e-3, -40.0];
    let n = d.len();
    let a = Mat::from_fn(n, n, |i, j| if i == j { d[i] } else { 0.0 });
    let q = Mat::from_fn(n, n, |i, j| {
        1.0 + (i + 2 * j) as f64 * if i < j { 0.3 } else { 0.0 }
    });
    let q = Mat::from_fn(n, n, |i, j| if i <= j { q[(i, j)] } else { q[(j, i)] });
    let s = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap();
    for i in 0..n {
        for j in 0..n {
            let exact = -q[(i, j)] / (d[i] + d[j]);
            assert!(
                (s.x[(i, j)] - exact).abs() <= 1e-13 * exact.abs(),
                "X[{i},{j}] = {} vs {exact}",
                s.x[(i, j)]
            );
        }
    }
    assert!(s.relative_residual <= 1e-15, "{}", s.relative_residual);
}

#[test]
fn random_hurwitz_matches_kronecker_solve() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for &n in &[1usize, 2, 5, 9] {
        for _ in 0..3 {
            let a = random_hurwitz(&mut rng, n, 0.2);
            let q = random_spd(&mut rng, n);
            let s = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap();
            let id = Mat::<f64>::identity(n, n);
            // A X I + I X Aᵀ: terms (A, I) and (I, Aᵀ).
            let at = a.transpose().to_owned();
            let k = kron_sum(&[(&a, &id), (&id, &at)], n, n);
            let rhs = vec_of(&q) * faer::Scale(-1.0);
            let x_ref = unvec(&k.partial_piv_lu().solve(rhs.as_ref()), n, n);
            let e = rel_diff(&s.x, &x_ref);
            assert!(e <= 1e-10, "n = {n}: ‖X − X_kron‖/‖X_kron‖ = {e:.3e}");
            assert!(
                s.relative_residual <= 1e-14,
                "n = {n}: {}",
                s.relative_residual
            );
            // X is exactly symmetric and positive definite (Q ≻ 0).
            for i in 0..n {
                for j in 0..n {
                    assert_eq!(s.x[(i, j)], s.x[(j, i)]);
                }
            }
            let ev = s.x.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
            assert!(ev.iter().all(|&v| v > 0.0), "{ev:?}");
        }
    }
}

#[test]
fn residual_at_rounding_level_n100() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 100;
    let a = random_hurwitz(&mut rng, n, 0.05);
    let q = random_spd(&mut rng, n);
    let s = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap();
    let r = &(&matmul(a.as_ref(), s.x.as_ref()) + &matmul(s.x.as_ref(), a.transpose())) + &q;
    let rel = r.norm_l2() / (2.0 * a.norm_l2() * s.x.norm_l2() + q.norm_l2());
    assert!(
        (rel - s.relative_residual).abs() <= 1e-15,
        "{rel} vs {}",
        s.relative_residual
    );
    assert!(rel <= 1e-14, "{rel:.3e}");
}

#[test]
fn badly_scaled_mems_like_lyapunov() {
    // A_D of the MEMS linearization scale-wise (entries 1e−2 … 4e7); X spans many decades.
    let a = Mat::from_fn(3, 3, |i, j| {
        [
            [0.0, 4.2e7, 0.0],
            [-0.46, -4.2, 11.4e3],
            [0.023, 0.0, -5.4e3],
        ][i][j]
    });
    let q = Mat::from_fn(
        3,
        3,
        |i, j| if i == j { [1e-12, 1e-2, 1e-20][i] } else { 0.0 },
    );
    let s = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap();
    assert!(s.relative_residual <= 1e-14, "{:.3e}", s.relative_residual);
    // Componentwise check in the diagonally rescaled coordinates x = T z, where every entry of
    // the residual must be small relative to the scaled data.
    let t = [1e-6, 1.0, 1e-9];
    let xs = Mat::from_fn(3, 3, |i, j| s.x[(i, j)] / (t[i] * t[j]));
    let as_ = Mat::from_fn(3, 3, |i, j| a[(i, j)] * t[j] / t[i]);
    let qs = Mat::from_fn(3, 3, |i, j| q[(i, j)] / (t[i] * t[j]));
    let r = &(&matmul(as_.as_ref(), xs.as_ref()) + &matmul(xs.as_ref(), as_.transpose())) + &qs;
    let rel = r.norm_l2() / (2.0 * as_.norm_l2() * xs.norm_l2() + qs.norm_l2());
    assert!(rel <= 1e-13, "scaled residual {rel:.3e}");
}

#[test]
fn sylvester_matches_kronecker_and_residual() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (m, n) = (5, 3);
    let a = random(&mut rng, m, m);
    let b = random_hurwitz(&mut rng, n, 0.1);
    // Shift A so that λ(A) + μ(B) stays away from 0.
    let a = Mat::from_fn(m, m, |i, j| a[(i, j)] + if i == j { 3.0 } else { 0.0 });
    let c = random(&mut rng, m, n);
    let x = solve_sylvester(a.as_ref(), b.as_ref(), c.as_ref()).unwrap();
    let r = &(&matmul(a.as_ref(), x.as_ref()) + &matmul(x.as_ref(), b.as_ref())) - &c;
    let rel = r.norm_l2() / ((a.norm_l2() + b.norm_l2()) * x.norm_l2() + c.norm_l2());
    assert!(rel <= 1e-14, "Sylvester residual {rel:.3e}");
    let im = Mat::<f64>::identity(m, m);
    let in_ = Mat::<f64>::identity(n, n);
    let k = kron_sum(&[(&a, &in_), (&im, &b)], m, n);
    let x_ref = unvec(&k.partial_piv_lu().solve(vec_of(&c).as_ref()), m, n);
    assert!(
        rel_diff(&x, &x_ref) <= 1e-10,
        "{:.3e}",
        rel_diff(&x, &x_ref)
    );
}

#[test]
fn sylvester_singular_is_an_error() {
    // λ(A) = 1, μ(B) = −1: A X + X B = C is singular.
    let a = Mat::from_fn(1, 1, |_, _| 1.0);
    let b = Mat::from_fn(1, 1, |_, _| -1.0);
    let c = Mat::from_fn(1, 1, |_, _| 1.0);
    let e = solve_sylvester(a.as_ref(), b.as_ref(), c.as_ref()).unwrap_err();
    assert!(matches!(e, PhsError::Invalid { .. }), "{e}");
}

#[test]
fn real_schur_reconstructs() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 8;
    let a = random(&mut rng, n, n);
    let (u, t) = real_schur(a.as_ref()).unwrap();
    let utu = matmul(matmul(u.as_ref(), t.as_ref()).as_ref(), u.transpose());
    assert!(rel_diff(&utu, &a) <= 1e-14);
    let ortho = &matmul(u.transpose(), u.as_ref()) - &Mat::<f64>::identity(n, n);
    assert!(ortho.norm_l2() <= 1e-14);
    for j in 0..n {
        for i in j + 2..n {
            assert_eq!(t[(i, j)], 0.0);
        }
    }
    // No two consecutive subdiagonal entries (2×2 blocks only).
    for i in 1..n - 1 {
        assert!(t[(i, i - 1)] == 0.0 || t[(i + 1, i)] == 0.0);
    }
}

#[test]
fn error_cases() {
    let a = Mat::from_fn(2, 2, |i, j| [[0.1, 1.0], [0.0, -1.0]][i][j]);
    let q = Mat::<f64>::identity(2, 2);
    let e = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap_err();
    assert!(matches!(e, PhsError::NotHurwitz { .. }), "{e}");
    // Purely imaginary eigenvalues are not Hurwitz either.
    let a = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1.0, 0.0]][i][j]);
    let e = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap_err();
    assert!(matches!(e, PhsError::NotHurwitz { .. }), "{e}");
    let mut a = Mat::from_fn(2, 2, |i, j| if i == j { -1.0 } else { 0.0 });
    a[(1, 0)] = f64::NAN;
    let e = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap_err();
    assert!(
        matches!(e, PhsError::NonFinite { row: 1, col: 0, .. }),
        "{e}"
    );
    let a = Mat::<f64>::identity(2, 2) * faer::Scale(-1.0);
    let q3 = Mat::<f64>::identity(3, 3);
    let e = solve_continuous_lyapunov(a.as_ref(), q3.as_ref()).unwrap_err();
    assert!(matches!(e, PhsError::Shape { .. }), "{e}");
    let a23 = Mat::<f64>::zeros(2, 3);
    let e = solve_continuous_lyapunov(a23.as_ref(), q.as_ref()).unwrap_err();
    assert!(matches!(e, PhsError::Shape { .. }), "{e}");
    let mut qn = q.clone();
    qn[(0, 1)] = f64::INFINITY;
    let e = solve_sylvester(a.as_ref(), a.as_ref(), qn.as_ref()).unwrap_err();
    assert!(matches!(e, PhsError::NonFinite { .. }), "{e}");
}
