//! Sequential dense kernels used by the structured solver (every call runs with `Par::Seq`, so a
//! solve is bit-for-bit reproducible whatever the thread pool).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::threads::single_threaded_blas;

/// `A·B`, by BLAS `dgemm` (OpenBLAS, single-threaded) when both operands are plain or
/// transposed column-major views — 1.8 µs vs 4.8 µs for faer 0.21 at 40×40 on this machine,
/// and an interior-point iteration makes a few hundred such products — else by faer.
pub(crate) fn mm(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let (m, k, n) = (a.nrows(), a.ncols(), b.ncols());
    let mut c = Mat::zeros(m, n);
    if m == 0 || n == 0 || k == 0 {
        return c;
    }
    match (blas_operand(a), blas_operand(b)) {
        (Some((ta, pa, la)), Some((tb, pb, lb))) => {
            single_threaded_blas();
            let ldc = c.col_stride() as usize;
            let (ea, eb) = (
                extent(a.nrows(), a.ncols(), ta, la),
                extent(b.nrows(), b.ncols(), tb, lb),
            );
            let pc = c.as_ptr_mut();
            // SAFETY: `blas_operand` returned each operand's base pointer, its transposition
            // flag and leading dimension for a column-major layout; `extent` is the number of
            // elements such a layout spans, all inside the views' allocations. `c` is a fresh
            // column-major m×n matrix with column stride `ldc ≥ m`.
            unsafe {
                let sa = std::slice::from_raw_parts(pa, ea);
                let sb = std::slice::from_raw_parts(pb, eb);
                let sc = std::slice::from_raw_parts_mut(pc, (n - 1) * ldc + m);
                blas::dgemm(
                    ta,
                    tb,
                    lapack_int(m),
                    lapack_int(n),
                    lapack_int(k),
                    1.0,
                    sa,
                    lapack_int(la),
                    sb,
                    lapack_int(lb),
                    0.0,
                    sc,
                    lapack_int(ldc),
                );
            }
        }
        _ => matmul(c.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq),
    }
    c
}

/// `(trans, base pointer, leading dimension)` of a view as a BLAS operand: `'N'` for a
/// column-major view (row stride 1), `'T'` for the transpose of one (column stride 1).
fn blas_operand(a: MatRef<'_, f64>) -> Option<(u8, *const f64, usize)> {
    let (rs, cs) = (a.row_stride(), a.col_stride());
    if rs == 1 && cs >= a.nrows().max(1) as isize {
        Some((b'N', a.as_ptr(), cs as usize))
    } else if cs == 1 && rs >= a.ncols().max(1) as isize {
        Some((b'T', a.as_ptr(), rs as usize))
    } else {
        None
    }
}

/// Elements spanned by an operand stored column-major with leading dimension `ld`.
fn extent(rows: usize, cols: usize, trans: u8, ld: usize) -> usize {
    // Stored shape: rows×cols for 'N', cols×rows for 'T'.
    let (sr, sc) = if trans == b'N' {
        (rows, cols)
    } else {
        (cols, rows)
    };
    (sc - 1) * ld + sr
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

/// In-place sequential Cholesky of the lower triangle (upper triangle untouched), by LAPACK
/// `dpotrf` (OpenBLAS). Measured on this machine (AVX-512): 6.2 ms vs 12.7 ms for faer 0.21 at
/// m = 821 and 0.26 s vs 0.67 s at m = 3241 (faer's `gemm` uses its AVX2 kernels here), and the
/// Schur Cholesky is the largest cost of an iteration. `Err(i)`: the pivot of column `i` is not
/// positive.
pub(crate) fn chol_in_place(a: MatMut<'_, f64>) -> Result<(), usize> {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "chol_in_place needs a square matrix");
    if n == 0 {
        return Ok(());
    }
    if a.row_stride() != 1 || a.col_stride() < n as isize {
        // Not a LAPACK-compatible view: factor a column-major copy.
        let mut c = a.to_owned();
        chol_in_place(c.as_mut())?;
        let mut a = a;
        a.copy_from_triangular_lower(c.as_ref());
        return Ok(());
    }
    single_threaded_blas();
    let lda = a.col_stride() as usize;
    let ptr = SendPtr(a.as_ptr_mut());
    if n < CHOL_PARALLEL_MIN {
        // SAFETY: the view is column-major (row stride 1) with column stride `lda ≥ n`, owned
        // exclusively by this call.
        unsafe { potrf(ptr, 0, n, lda) }
    } else {
        // SAFETY: as above.
        unsafe { blocked_chol(ptr, n, lda) }
    }
}

/// Below this size the Schur Cholesky is one `dpotrf` call. Measured (`dpotrf` vs the blocked
/// two-task version, 2 cores): 6.3 vs 6.6 ms at m = 821 (too little trailing work to share),
/// 0.25 vs 0.19 s at m = 3241.
const CHOL_PARALLEL_MIN: usize = 2000;
/// Block width of [`blocked_chol`].
const CHOL_BLOCK: usize = 128;

/// A pointer into the matrix being factored, shared by the two halves of a trailing update,
/// which write disjoint column ranges.
#[derive(Clone, Copy)]
struct SendPtr(*mut f64);
// SAFETY: only used by `blocked_chol`, whose concurrent tasks touch disjoint columns (writes)
// or the finished panel (reads only).
unsafe impl Send for SendPtr {}
unsafe impl Sync for SendPtr {}

impl SendPtr {
    /// Element `(i, j)` of the column-major matrix with leading dimension `lda`.
    fn at(self, i: usize, j: usize, lda: usize) -> *mut f64 {
        self.0.wrapping_add(i + j * lda)
    }
}

/// `dpotrf('L')` of the `b×b` diagonal block at `(k, k)`; `Err(i)` as [`chol_in_place`].
///
/// # Safety
/// `p` points to a column-major matrix with leading dimension `lda` containing that block.
unsafe fn potrf(p: SendPtr, k: usize, b: usize, lda: usize) -> Result<(), usize> {
    let buf = std::slice::from_raw_parts_mut(p.at(k, k, lda), (b - 1) * lda + b);
    let mut info = 0i32;
    lapack::dpotrf(b'L', lapack_int(b), buf, lapack_int(lda), &mut info);
    match info {
        0 => Ok(()),
        i if i > 0 => Err(k + i as usize - 1),
        i => panic!("dpotrf: argument {} has an illegal value", -i),
    }
}

/// Right-looking blocked Cholesky (`A = L Lᵀ`, lower triangle) on both cores: per block
/// column, `dpotrf` of the diagonal block, `dtrsm` of the panel, and the trailing update
/// `A₂₂ −= L₂₁L₂₁ᵀ` (`dsyrk` + `dgemm`) split into two **fixed** column ranges of equal work run
/// by `rayon::join`. The split depends only on the sizes, never on the thread count, and each
/// range is computed by the same single-threaded BLAS calls either way, so the factor is
/// bit-for-bit the same on one thread or two (test `blocked_cholesky_is_thread_count_independent`).
///
/// # Safety
/// `p` points to an `n×n` column-major matrix with leading dimension `lda ≥ n`, exclusively
/// borrowed for the call.
unsafe fn blocked_chol(p: SendPtr, n: usize, lda: usize) -> Result<(), usize> {
    let ld = lapack_int(lda);
    let mut kb = 0;
    while kb < n {
        let b = CHOL_BLOCK.min(n - kb);
        potrf(p, kb, b, lda)?;
        let r = n - kb - b;
        if r > 0 {
            let c0 = kb + b;
            // L₂₁ = A₂₁ L₁₁⁻ᵀ.
            let l11 = std::slice::from_raw_parts(p.at(kb, kb, lda), (b - 1) * lda + b);
            let a21 = std::slice::from_raw_parts_mut(p.at(c0, kb, lda), (b - 1) * lda + r);
            blas::dtrsm(
                b'R',
                b'L',
                b'T',
                b'N',
                lapack_int(r),
                lapack_int(b),
                1.0,
                l11,
                ld,
                a21,
                ld,
            );
            // Columns [c0, split) hold about half of the trailing triangle's area.
            let split =
                c0 + ((r as f64) * (1.0 - std::f64::consts::FRAC_1_SQRT_2)).round() as usize;
            let update = move |lo: usize, hi: usize| {
                if lo >= hi {
                    return;
                }
                let w = hi - lo;
                // SAFETY: columns [lo, hi) from row lo down are written by this task only; the
                // panel L₂₁ (columns kb..kb+b, rows ≥ c0) is read-only here.
                unsafe {
                    let lw =
                        std::slice::from_raw_parts(p.at(lo, kb, lda), (b - 1) * lda + (n - lo));
                    let cdiag =
                        std::slice::from_raw_parts_mut(p.at(lo, lo, lda), (w - 1) * lda + (n - lo));
                    blas::dsyrk(
                        b'L',
                        b'N',
                        lapack_int(w),
                        lapack_int(b),
                        -1.0,
                        lw,
                        ld,
                        1.0,
                        cdiag,
                        ld,
                    );
                    let h = n - hi;
                    if h > 0 {
                        let lh = std::slice::from_raw_parts(p.at(hi, kb, lda), (b - 1) * lda + h);
                        let cb =
                            std::slice::from_raw_parts_mut(p.at(hi, lo, lda), (w - 1) * lda + h);
                        blas::dgemm(
                            b'N',
                            b'T',
                            lapack_int(h),
                            lapack_int(w),
                            lapack_int(b),
                            -1.0,
                            lh,
                            ld,
                            lw,
                            ld,
                            1.0,
                            cb,
                            ld,
                        );
                    }
                }
            };
            rayon::join(|| update(c0, split), || update(split, n));
        }
        kb += b;
    }
    Ok(())
}

fn lapack_int(n: usize) -> i32 {
    // The Schur matrices here have m ≤ ~13 000 (n = 160); beyond i32 the dense m×m Cholesky
    // would need > 10¹⁹ bytes anyway.
    i32::try_from(n).expect("dimension exceeds the LAPACK integer range")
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

/// Smallest eigenvalue of a symmetric matrix (lower triangle read), by LAPACK `dsyevr` with
/// `range = 'I'` (tridiagonal reduction + bisection for the one eigenvalue): the step-length
/// rule needs only `λ_min`, and a full faer eigendecomposition was ~15 % of an iteration.
pub(crate) fn lambda_min(a: MatRef<'_, f64>) -> Option<f64> {
    let n = a.nrows();
    if n == 0 {
        return Some(f64::INFINITY);
    }
    single_threaded_blas();
    let ni = lapack_int(n);
    let mut buf: Vec<f64> = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            buf.push(if i >= j { a[(i, j)] } else { 0.0 });
        }
    }
    if buf.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (mut m_found, mut info) = (0i32, 0i32);
    let mut w = vec![0.0; n];
    let mut z = [0.0f64; 1];
    let mut isuppz = [0i32; 2];
    // First pass: workspace query (lwork = liwork = −1); second pass: the computation.
    let (mut lwork, mut liwork) = (-1i32, -1i32);
    let (mut work, mut iwork) = (vec![0.0f64; 1], vec![0i32; 1]);
    for pass in 0..2 {
        // SAFETY: `buf` is n×n column-major (lda = n), `w` has n entries, `work`/`iwork` have
        // `lwork`/`liwork` entries (or 1 for the query); with jobz = 'N' the eigenvector array
        // is not referenced (ldz = 1 is allowed).
        unsafe {
            lapack::dsyevr(
                b'N',
                b'I',
                b'L',
                ni,
                &mut buf,
                ni,
                0.0,
                0.0,
                1,
                1,
                0.0,
                &mut m_found,
                &mut w,
                &mut z,
                1,
                &mut isuppz,
                &mut work,
                lwork,
                &mut iwork,
                liwork,
                &mut info,
            )
        };
        if info != 0 {
            return None;
        }
        if pass == 0 {
            lwork = (work[0] as i32).max(1);
            liwork = iwork[0].max(1);
            work = vec![0.0; lwork as usize];
            iwork = vec![0; liwork as usize];
        }
    }
    (info == 0 && m_found == 1 && w[0].is_finite()).then_some(w[0])
}

/// SVD `A = U Σ Vᵀ` of a square matrix, singular values descending, `U` only (the NT scaling
/// needs `U` and `Σ`), by LAPACK `dgesvd(jobu = 'A', jobvt = 'N')`: measured ~3× faster than
/// faer 0.21's full SVD at the 40×40 blocks of the beam design.
pub(crate) fn svd_u(a: MatRef<'_, f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "svd_u needs a square matrix");
    if n == 0 {
        return Some((Vec::new(), Mat::zeros(0, 0)));
    }
    single_threaded_blas();
    let ni = lapack_int(n);
    let mut buf: Vec<f64> = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            buf.push(a[(i, j)]);
        }
    }
    if buf.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut sv = vec![0.0; n];
    let mut u = vec![0.0; n * n];
    let mut vt = [0.0f64; 1];
    let mut info = 0i32;
    let mut wq = [0.0f64; 1];
    // SAFETY (both calls): `buf` and `u` are n×n column-major (lda = ldu = n), `sv` has n
    // entries, `vt` is not referenced for jobvt = 'N' (ldvt = 1); the first call is a
    // workspace query.
    unsafe {
        lapack::dgesvd(
            b'A', b'N', ni, ni, &mut buf, ni, &mut sv, &mut u, ni, &mut vt, 1, &mut wq, -1,
            &mut info,
        )
    };
    if info != 0 {
        return None;
    }
    let lwork = wq[0] as i32;
    let mut work = vec![0.0; lwork.max(1) as usize];
    unsafe {
        lapack::dgesvd(
            b'A', b'N', ni, ni, &mut buf, ni, &mut sv, &mut u, ni, &mut vt, 1, &mut work, lwork,
            &mut info,
        )
    };
    if info != 0 || sv.iter().any(|x| !x.is_finite()) {
        return None;
    }
    Some((sv, Mat::from_fn(n, n, |i, j| u[i + j * n])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pseudo(r: usize, c: usize, seed: u64) -> Mat<f64> {
        let mut s = seed;
        Mat::from_fn(r, c, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    fn reference(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
        Mat::from_fn(a.nrows(), b.ncols(), |i, j| {
            (0..a.ncols()).map(|k| a[(i, k)] * b[(k, j)]).sum()
        })
    }

    /// The BLAS path of `mm` against a plain triple loop, for every transposition, rectangular
    /// shapes, column sub-views (leading dimension > rows) and a row-strided view (faer path).
    #[test]
    fn mm_matches_the_definition_for_all_layouts() {
        let a = pseudo(7, 5, 1);
        let b = pseudo(5, 9, 2);
        let at = pseudo(5, 7, 3);
        let bt = pseudo(9, 5, 4);
        let big = pseudo(12, 11, 5);
        let cases: Vec<(MatRef<'_, f64>, MatRef<'_, f64>)> = vec![
            (a.as_ref(), b.as_ref()),
            (at.transpose(), b.as_ref()),
            (a.as_ref(), bt.transpose()),
            (at.transpose(), bt.transpose()),
            (big.as_ref().submatrix(2, 1, 7, 5), b.as_ref()),
            (a.as_ref(), big.as_ref().submatrix(3, 2, 5, 9)),
            (big.as_ref().submatrix(1, 1, 5, 7).transpose(), b.as_ref()),
            (a.as_ref().reverse_rows(), b.as_ref()),
        ];
        for (i, (x, y)) in cases.into_iter().enumerate() {
            let got = mm(x, y);
            let want = reference(x, y);
            assert!((&got - &want).norm_max() <= 1e-14, "case {i}");
        }
        assert_eq!(
            mm(pseudo(3, 0, 6).as_ref(), pseudo(0, 4, 7).as_ref()).norm_max(),
            0.0
        );
    }

    #[test]
    fn lambda_min_and_svd_u_match_their_definitions() {
        let g = pseudo(9, 9, 8);
        let s = &g * g.transpose() - Mat::<f64>::identity(9, 9) * faer::Scale(0.7);
        let (vals, _) = sym_eig(s.as_ref(), false).unwrap();
        let lmin = lambda_min(s.as_ref()).unwrap();
        assert!(
            (lmin - vals[0]).abs() <= 1e-12 * vals[8].abs(),
            "{lmin} vs {}",
            vals[0]
        );
        let (sv, u) = svd_u(g.as_ref()).unwrap();
        // U orthonormal and UᵀG has rows of norm σ_i.
        let utg = mm(u.transpose(), g.as_ref());
        for i in 0..9 {
            let rn: f64 = (0..9).map(|j| utg[(i, j)].powi(2)).sum::<f64>().sqrt();
            assert!((rn - sv[i]).abs() <= 1e-12 * sv[0], "row {i}");
        }
        assert!(sv.windows(2).all(|w| w[0] >= w[1]));
        let utu = mm(u.transpose(), u.as_ref());
        assert!((&utu - Mat::<f64>::identity(9, 9)).norm_max() <= 1e-13);
    }

    #[test]
    fn chol_in_place_reports_the_failing_pivot_and_handles_strided_views() {
        let g = pseudo(6, 6, 9);
        let spd = &g * g.transpose() + Mat::<f64>::identity(6, 6);
        let mut l = spd.clone();
        chol_in_place(l.as_mut()).unwrap();
        let lo = Mat::from_fn(6, 6, |i, j| if i >= j { l[(i, j)] } else { 0.0 });
        assert!((&lo * lo.transpose() - &spd).norm_max() <= 1e-12 * spd.norm_max());
        // Upper triangle untouched.
        assert_eq!(l[(0, 5)], spd[(0, 5)]);
        let mut bad = spd.clone();
        bad[(3, 3)] = -100.0;
        assert_eq!(chol_in_place(bad.as_mut()), Err(3));
        // A transposed (row-major) view takes the copy path and gives the same factor.
        let mut t = spd.transpose().to_owned();
        let mut tv = t.as_mut().transpose_mut();
        chol_in_place(tv.as_mut()).unwrap();
        for j in 0..6 {
            for i in j..6 {
                assert!((tv[(i, j)] - l[(i, j)]).abs() <= 1e-13 * spd.norm_max());
            }
        }
    }

    /// The blocked two-task Cholesky (three full blocks and a narrower last one) gives the same
    /// bits on a 1-thread and a 2-thread pool, and `L Lᵀ = A`.
    #[test]
    fn blocked_cholesky_is_thread_count_independent() {
        let n = 3 * CHOL_BLOCK + 77;
        let g = pseudo(n, n, 10);
        let spd = &g * g.transpose() + Mat::<f64>::identity(n, n) * faer::Scale(n as f64);
        let factor = |l: &mut Mat<f64>| {
            let lda = l.col_stride() as usize;
            let p = SendPtr(l.as_ptr_mut());
            // SAFETY: `l` is an owned n×n column-major matrix.
            unsafe { blocked_chol(p, n, lda) }
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut l = spd.clone();
            pool.install(|| factor(&mut l)).unwrap();
            l
        };
        let (l1, l2) = (run(1), run(2));
        for j in 0..n {
            for i in j..n {
                assert_eq!(l1[(i, j)].to_bits(), l2[(i, j)].to_bits(), "({i}, {j})");
            }
        }
        let lo = Mat::from_fn(n, n, |i, j| if i >= j { l1[(i, j)] } else { 0.0 });
        let res = (&lo * lo.transpose() - &spd).norm_max();
        assert!(res <= 1e-12 * spd.norm_max(), "residual {res:e}");
        // Upper triangle untouched; a failing pivot past the first block is located.
        assert_eq!(l1[(0, n - 1)], spd[(0, n - 1)]);
        let mut bad = spd.clone();
        bad[(300, 300)] = -1.0;
        assert_eq!(factor(&mut bad), Err(300));
    }
}
