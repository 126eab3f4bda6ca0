#![allow(dead_code)]
//! Test plants: a random small PHS and the paper's Timoshenko beam design model (n_d = 10).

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
