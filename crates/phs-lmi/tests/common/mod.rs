#![allow(dead_code, unreachable_pub)]
//! Test plants: a random small PHS and the paper's Timoshenko beam design model (n_d = 10).

pub mod invariance;

use faer::Mat;
use phs_core::LinearPhs;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random PHS: J skew, R = 0.1·GGᵀ (rank 2), Q = I + 0.3/n·HHᵀ, B random n×m.
pub fn random_phs(n: usize, m: usize, seed: u64) -> LinearPhs {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut r = |r: usize, c: usize| Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0));
    let w = r(n, n);
    let j = Mat::from_fn(n, n, |i, k| w[(i, k)] - w[(k, i)]);
    let g = r(n, 2);
    let rr = phs_core::dense::matmul(g.as_ref(), g.transpose()) * faer::Scale(0.1);
    let h = r(n, n);
    let q = Mat::<f64>::identity(n, n)
        + phs_core::dense::matmul(h.as_ref(), h.transpose()) * faer::Scale(0.3 / n as f64);
    let b = r(n, m);
    LinearPhs::new(j, rr, q, b).unwrap()
}

pub fn scaled_eye(n: usize, s: f64) -> Mat<f64> {
    Mat::<f64>::identity(n, n) * faer::Scale(s)
}

/// The paper's staggered-grid Timoshenko beam design model (Section III-A) with
/// T = ρ = EI = I_ρ = 1 on [0, 1], h = 2/(2n_d + 1), state (x₁, x₂, x₃, x₄) ∈ ℝ^{4n_d}:
/// J = [[0, D, 0, −F], [−Dᵀ, 0, 0, 0], [0, 0, 0, D], [Fᵀ, 0, −Dᵀ, 0]], R = 0, Q = h·I,
/// D = (1/h²)·bidiag(1 on the diagonal, −1 below), F = (1/2h)·bidiag(1, 1).
/// The printed B has one column per boundary port; with the left end clamped the inputs are
/// u = (T z₁(b), EI z₃(b)), i.e. the columns (0; b₂₃; 0; b₄₃) and (0; 0; 0; b₄₄) with
/// b₂₃ = b₄₄ = (1/h)e_{n_d}, b₄₃ = ½e_{n_d}.
pub fn beam(nd: usize) -> LinearPhs {
    let h = 2.0 / (2.0 * nd as f64 + 1.0);
    let n = 4 * nd;
    let dmat = |i: usize, j: usize| {
        if i == j {
            1.0 / (h * h)
        } else if i == j + 1 {
            -1.0 / (h * h)
        } else {
            0.0
        }
    };
    let fmat = |i: usize, j: usize| {
        if i == j || i == j + 1 {
            1.0 / (2.0 * h)
        } else {
            0.0
        }
    };
    let mut j = Mat::<f64>::zeros(n, n);
    for r in 0..nd {
        for c in 0..nd {
            j[(r, nd + c)] = dmat(r, c);
            j[(nd + c, r)] = -dmat(r, c);
            j[(r, 3 * nd + c)] = -fmat(r, c);
            j[(3 * nd + c, r)] = fmat(r, c);
            j[(2 * nd + r, 3 * nd + c)] = dmat(r, c);
            j[(3 * nd + c, 2 * nd + r)] = -dmat(r, c);
        }
    }
    let q = Mat::<f64>::identity(n, n) * faer::Scale(h);
    let mut b = Mat::<f64>::zeros(n, 2);
    b[(2 * nd - 1, 0)] = 1.0 / h;
    b[(4 * nd - 1, 0)] = 0.5;
    b[(4 * nd - 1, 1)] = 1.0 / h;
    LinearPhs::new(j, Mat::zeros(n, n), q, b).unwrap()
}

/// Hurwitz margins recomputed from a design's matrices alone, with faer's eigenvalues (the
/// certificates use LAPACK's `dgeev`): `(A_D − LC, closed loop of Proposition 2)` with
/// `A_D = A − BD_cC` and the loop `[[A_D, −BK], [LC, (J_c − R_c)Q_c]]`.
pub fn independent_margins(
    plant: &LinearPhs,
    dc: faer::MatRef<'_, f64>,
    l: faer::MatRef<'_, f64>,
    fb: &phs_lmi::feedback::FeedbackDesign,
) -> (f64, f64) {
    use phs_core::analysis::hurwitz_margin;
    use phs_core::dense::matmul;
    let (a, b, c) = (plant.a(), plant.b(), plant.c());
    let a_d = &a - matmul(matmul(b, dc).as_ref(), c.as_ref());
    let lc = matmul(l, c.as_ref());
    let al = &a_d - &lc;
    let bk = matmul(b, fb.k.as_ref());
    let ac = fb.controller.a();
    let n = a.nrows();
    let nc = ac.nrows();
    let cl = Mat::from_fn(n + nc, n + nc, |i, j| match (i < n, j < n) {
        (true, true) => a_d[(i, j)],
        (true, false) => -bk[(i, j - n)],
        (false, true) => lc[(i - n, j)],
        (false, false) => ac[(i - n, j - n)],
    });
    (
        hurwitz_margin("A_D - L C", al.as_ref()).unwrap(),
        hurwitz_margin("closed loop", cl.as_ref()).unwrap(),
    )
}

/// `|a − b| ≤ rel·max(|a|, |b|)`.
pub fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}
