//! Sequential dense kernels used by the structured solver (every call runs with `Par::Seq`, so a
//! solve is bit-for-bit reproducible whatever the thread pool).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// `A·B`.
pub(crate) fn mm(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::zeros(a.nrows(), b.ncols());
    matmul(c.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    c
}

/// `Aᵀ·B`.
pub(crate) fn mm_tn(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    mm(a.transpose(), b)
}

/// `W·R·W` for symmetric `W`, `R`, symmetrized.
pub(crate) fn wrw(w: MatRef<'_, f64>, r: MatRef<'_, f64>) -> Mat<f64> {
    let t = mm(w, r);
    sym(mm(t.as_ref(), w).as_ref())
}

/// `(M + Mᵀ)/2`.
pub(crate) fn sym(m: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// Frobenius inner product `⟨A, B⟩ = tr(AᵀB)`.
pub(crate) fn inner(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += a[(i, j)] * b[(i, j)];
        }
    }
    s
}

/// Frobenius norm.
pub(crate) fn fro(a: MatRef<'_, f64>) -> f64 {
    inner(a, a).sqrt()
}

/// Lower Cholesky factor `L` (`A = L Lᵀ`) of a symmetric matrix (lower triangle read), or
/// `None` if `A` is not numerically positive definite.
pub(crate) fn chol(a: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let n = a.nrows();
    let mut l = Mat::zeros(n, n);
    l.copy_from_triangular_lower(a);
    chol_in_place(l.as_mut()).ok()?;
    for j in 0..n {
        for i in 0..j {
            l[(i, j)] = 0.0;
        }
    }
    if (0..n).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0) {
        Some(l)
    } else {
        None
    }
}

/// In-place sequential Cholesky of the lower triangle (upper triangle untouched).
pub(crate) fn chol_in_place(a: MatMut<'_, f64>) -> Result<(), usize> {
    use faer::linalg::cholesky::llt::factor;
    let n = a.nrows();
    // Blocking measured fastest on this machine at m = 3000 (17 vs 14 GFlop/s for the default).
    let mut params: faer::Spec<factor::LltParams, f64> = Default::default();
    params.recursion_threshold = 128;
    params.blocksize = 256;
    let mut mem = MemBuffer::new(factor::cholesky_in_place_scratch::<f64>(
        n,
        Par::Seq,
        params,
    ));
    let stack = MemStack::new(&mut mem);
    factor::cholesky_in_place(a, Default::default(), Par::Seq, stack, params)
        .map(|_| ())
        .map_err(|e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => index,
        })
}

/// Solves `L Lᵀ x = b` in place, `L` lower triangular (only its lower triangle is read).
pub(crate) fn chol_solve_in_place(l: MatRef<'_, f64>, rhs: MatMut<'_, f64>) {
    let mut rhs = rhs;
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, rhs.as_mut(), Par::Seq);
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        l.transpose(),
        rhs.as_mut(),
        Par::Seq,
    );
}

/// Solves `Lᵀ X = B` (`L` lower triangular).
pub(crate) fn solve_lt(l: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut x = b.to_owned();
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        l.transpose(),
        x.as_mut(),
        Par::Seq,
    );
    x
}

/// Eigen-decomposition of a symmetric matrix (lower triangle read): eigenvalues ascending and,
/// if requested, orthonormal eigenvectors as columns.
pub(crate) fn sym_eig(a: MatRef<'_, f64>, vectors: bool) -> Option<(Vec<f64>, Option<Mat<f64>>)> {
    use faer::linalg::evd::{self, ComputeEigenvectors};
    let n = a.nrows();
    if n == 0 {
        return Some((Vec::new(), vectors.then(|| Mat::zeros(0, 0))));
    }
    let compute = if vectors {
        ComputeEigenvectors::Yes
    } else {
        ComputeEigenvectors::No
    };
    let mut s = Mat::<f64>::zeros(n, 1);
    let mut u = if vectors {
        Some(Mat::<f64>::zeros(n, n))
    } else {
        None
    };
    let mut mem = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
        n,
        compute,
        Par::Seq,
        Default::default(),
    ));
    let stack = MemStack::new(&mut mem);
    let a_sym = sym(a);
    evd::self_adjoint_evd(
        a_sym.as_ref(),
        s.col_mut(0).as_diagonal_mut(),
        u.as_mut().map(|u| u.as_mut()),
        Par::Seq,
        stack,
        Default::default(),
    )
    .ok()?;
    let vals: Vec<f64> = (0..n).map(|i| s[(i, 0)]).collect();
    if vals.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some((vals, u))
}

/// Smallest eigenvalue of a symmetric matrix.
pub(crate) fn lambda_min(a: MatRef<'_, f64>) -> Option<f64> {
    let (v, _) = sym_eig(a, false)?;
    Some(v.iter().copied().fold(f64::INFINITY, f64::min))
}

/// Full SVD `A = U Σ Vᵀ` of a square matrix (singular values descending).
pub(crate) fn svd(a: MatRef<'_, f64>) -> Option<(Vec<f64>, Mat<f64>, Mat<f64>)> {
    use faer::linalg::svd::{self, ComputeSvdVectors};
    let n = a.nrows();
    let mut s = Mat::<f64>::zeros(n, 1);
    let mut u = Mat::<f64>::zeros(n, n);
    let mut v = Mat::<f64>::zeros(n, n);
    let mut mem = MemBuffer::new(svd::svd_scratch::<f64>(
        n,
        n,
        ComputeSvdVectors::Full,
        ComputeSvdVectors::Full,
        Par::Seq,
        Default::default(),
    ));
    let stack = MemStack::new(&mut mem);
    svd::svd(
        a,
        s.col_mut(0).as_diagonal_mut(),
        Some(u.as_mut()),
        Some(v.as_mut()),
        Par::Seq,
        stack,
        Default::default(),
    )
    .ok()?;
    let vals: Vec<f64> = (0..n).map(|i| s[(i, 0)]).collect();
    if vals.iter().any(|x| !x.is_finite()) {
        return None;
    }
    Some((vals, u, v))
}
