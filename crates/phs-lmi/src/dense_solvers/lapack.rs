//! Thin, checked wrappers around the LAPACK routines used by the dense solvers
//! (`dgebal`, `dgees`, `dgeev`, `dtrsyl`). Arrays are column-major with leading dimension equal
//! to the number of rows; every routine reports `info ≠ 0` as a [`PhsError`].

use faer::{Mat, MatRef};
use phs_core::dense::check_square;
use phs_core::{PhsError, Result};

use crate::threads::single_threaded_blas;

/// Copies a matrix into a dense column-major buffer (`lda = nrows`).
pub(crate) fn to_col_major(m: MatRef<'_, f64>) -> Vec<f64> {
    let (r, c) = (m.nrows(), m.ncols());
    let mut v = Vec::with_capacity(r * c);
    for j in 0..c {
        for i in 0..r {
            v.push(m[(i, j)]);
        }
    }
    v
}

/// Builds a matrix from a dense column-major buffer (`lda = nrows`).
pub(crate) fn from_col_major(v: &[f64], r: usize, c: usize) -> Mat<f64> {
    debug_assert_eq!(v.len(), r * c);
    Mat::from_fn(r, c, |i, j| v[i + j * r])
}

fn lapack_int(n: usize, what: &str) -> Result<i32> {
    i32::try_from(n).map_err(|_| PhsError::Invalid {
        name: what.into(),
        reason: format!("dimension {n} exceeds the LAPACK integer range"),
    })
}

/// A square matrix handed to LAPACK: its order, the order as a LAPACK integer, and its entries
/// column-major (`lda = n`).
struct ColMajor {
    n: usize,
    ni: i32,
    buf: Vec<f64>,
}

/// The start of every LAPACK call on a square `a` (BLAS pinned to one thread first): `None`
/// for `n = 0`, else `a` as a [`ColMajor`] (the `unsafe` calls rely on it being n×n).
fn square_input(a: MatRef<'_, f64>, what: &str) -> Result<Option<ColMajor>> {
    single_threaded_blas();
    let n = check_square(what, a)?;
    if n == 0 {
        return Ok(None);
    }
    Ok(Some(ColMajor {
        n,
        ni: lapack_int(n, what)?,
        buf: to_col_major(a),
    }))
}

/// Diagonal scaling of `dgebal(job = 'S')`: `D⁻¹ A D` has rows and columns of comparable norms.
/// Returns the diagonal of `D` (exact powers of two, so scaling introduces no rounding).
pub(crate) fn balance_scaling(a: MatRef<'_, f64>, what: &str) -> Result<Vec<f64>> {
    let Some(ColMajor { n, ni, mut buf }) = square_input(a, what)? else {
        return Ok(vec![]);
    };
    let (mut ilo, mut ihi, mut info) = (0i32, 0i32, 0i32);
    let mut scale = vec![1.0; n];
    // SAFETY: `buf` is n×n column-major with lda = n and `scale` has length n, as dgebal needs.
    unsafe {
        lapack::dgebal(
            b'S', ni, &mut buf, ni, &mut ilo, &mut ihi, &mut scale, &mut info,
        )
    };
    if info != 0 {
        return Err(PhsError::Decomposition {
            what: format!("balancing of {what} (dgebal)"),
            detail: format!("info = {info}"),
        });
    }
    if scale.iter().any(|s| !s.is_finite() || *s <= 0.0) {
        return Err(PhsError::Decomposition {
            what: format!("balancing of {what} (dgebal)"),
            detail: "non-positive or non-finite scale factor".into(),
        });
    }
    Ok(scale)
}

/// Which eigenvalues `dgees` moves to the top-left of the Schur form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SchurOrder {
    /// LAPACK's own order.
    Unordered,
    /// Eigenvalues with `Re λ < 0` first.
    StableFirst,
}

/// A real Schur factorization `A = Z T Zᵀ` in column-major buffers.
pub(crate) struct Schur {
    /// Orthogonal Schur vectors `Z` (n×n, column-major).
    pub z: Vec<f64>,
    /// Quasi-upper-triangular `T` (n×n, column-major).
    pub t: Vec<f64>,
    /// Real parts of the eigenvalues, in the order of `T`'s diagonal.
    pub wr: Vec<f64>,
    /// Number of selected eigenvalues (with [`SchurOrder::StableFirst`]: `Re λ < 0`).
    pub sdim: usize,
}

extern "C" fn select_open_left_half_plane(wr: *const f64, _wi: *const f64) -> i32 {
    // SAFETY: dgees passes valid pointers to the real and imaginary parts of one eigenvalue.
    let re = unsafe { *wr };
    i32::from(re < 0.0)
}

/// Real Schur form by `dgees` (Hessenberg reduction + multishift QR, optional reordering).
pub(crate) fn schur(a: MatRef<'_, f64>, order: SchurOrder, what: &str) -> Result<Schur> {
    let Some(ColMajor { n, ni, buf: mut t }) = square_input(a, what)? else {
        return Ok(Schur {
            z: vec![],
            t: vec![],
            wr: vec![],
            sdim: 0,
        });
    };
    let mut z = vec![0.0; n * n];
    let mut wr = vec![0.0; n];
    let mut wi = vec![0.0; n];
    let mut bwork = vec![0i32; n];
    let mut sdim = 0i32;
    let mut info = 0i32;
    let (sort, select): (u8, lapack::Select2F64) = match order {
        SchurOrder::Unordered => (b'N', None),
        SchurOrder::StableFirst => (b'S', Some(select_open_left_half_plane)),
    };
    // Workspace query.
    let mut wq = [0.0f64];
    // SAFETY: all buffers have the sizes dgees documents (n×n with lda = n, n-vectors); lwork = −1
    // only writes the optimal workspace size into `wq`.
    unsafe {
        lapack::dgees(
            b'V', sort, select, ni, &mut t, ni, &mut sdim, &mut wr, &mut wi, &mut z, ni, &mut wq,
            -1, &mut bwork, &mut info,
        )
    };
    if info != 0 {
        return Err(PhsError::Decomposition {
            what: format!("real Schur form of {what} (dgees workspace query)"),
            detail: format!("info = {info}"),
        });
    }
    let lwork = (wq[0] as usize).max(3 * n).max(1);
    let mut work = vec![0.0; lwork];
    let lw = lapack_int(lwork, what)?;
    // SAFETY: as above, with a workspace of the size LAPACK asked for.
    unsafe {
        lapack::dgees(
            b'V', sort, select, ni, &mut t, ni, &mut sdim, &mut wr, &mut wi, &mut z, ni, &mut work,
            lw, &mut bwork, &mut info,
        )
    };
    if info != 0 {
        let ni = n as i32;
        let detail = if info > 0 && info <= ni {
            format!("the QR algorithm failed to compute all eigenvalues (info = {info})")
        } else if info == ni + 1 {
            "eigenvalues could not be reordered (too close to each other / ill-conditioned)"
                .to_string()
        } else if info == ni + 2 {
            "after reordering, rounding changed which eigenvalues satisfy Re λ < 0 \
             (eigenvalues too close to the imaginary axis)"
                .to_string()
        } else {
            format!("info = {info}")
        };
        return Err(if info > 0 && info <= ni {
            PhsError::NoConvergence {
                method: format!("real Schur form of {what} (dgees)"),
                detail,
            }
        } else {
            PhsError::Decomposition {
                what: format!("real Schur form of {what} (dgees)"),
                detail,
            }
        });
    }
    Ok(Schur {
        z,
        t,
        wr,
        sdim: sdim.max(0) as usize,
    })
}

/// Eigenvalues of a general real matrix by `dgeev` (with LAPACK's balancing), as `(re, im)`.
pub(crate) fn eigenvalues(a: MatRef<'_, f64>, what: &str) -> Result<Vec<(f64, f64)>> {
    let Some(ColMajor { n, ni, mut buf }) = square_input(a, what)? else {
        return Ok(vec![]);
    };
    let mut wr = vec![0.0; n];
    let mut wi = vec![0.0; n];
    let mut vl = [0.0f64];
    let mut vr = [0.0f64];
    let mut info = 0i32;
    let mut wq = [0.0f64];
    // SAFETY: buffers sized as dgeev documents; with jobvl = jobvr = 'N' the eigenvector arrays
    // are not referenced (ld = 1 is allowed).
    unsafe {
        lapack::dgeev(
            b'N', b'N', ni, &mut buf, ni, &mut wr, &mut wi, &mut vl, 1, &mut vr, 1, &mut wq, -1,
            &mut info,
        )
    };
    let lwork = (wq[0] as usize).max(3 * n).max(1);
    let mut work = vec![0.0; lwork];
    let lw = lapack_int(lwork, what)?;
    // SAFETY: as above.
    unsafe {
        lapack::dgeev(
            b'N', b'N', ni, &mut buf, ni, &mut wr, &mut wi, &mut vl, 1, &mut vr, 1, &mut work, lw,
            &mut info,
        )
    };
    if info != 0 {
        return Err(PhsError::NoConvergence {
            method: format!("eigenvalues of {what} (dgeev)"),
            detail: format!("info = {info}"),
        });
    }
    Ok(wr.into_iter().zip(wi).collect())
}

/// Solves the quasi-triangular Sylvester equation `op(S) Y + isgn · Y op(T) = C` (`dtrsyl`),
/// with `S` m×m and `T` n×n in real Schur form; returns `Y` (already divided by LAPACK's scale).
/// `trans_t = true` uses `op(T) = Tᵀ`.
pub(crate) fn trsyl(
    s: &[f64],
    m: usize,
    t: &[f64],
    n: usize,
    trans_t: bool,
    mut c: Vec<f64>,
    what: &str,
) -> Result<Vec<f64>> {
    single_threaded_blas();
    if m == 0 || n == 0 {
        return Ok(c);
    }
    let mi = lapack_int(m, what)?;
    let ni = lapack_int(n, what)?;
    let mut scale = [1.0f64];
    let mut info = 0i32;
    let tranb = if trans_t { b'T' } else { b'N' };
    // SAFETY: S is m×m (lda = m), T is n×n (ldb = n), C is m×n (ldc = m), all column-major.
    unsafe {
        lapack::dtrsyl(
            b'N',
            tranb,
            &[1],
            mi,
            ni,
            s,
            mi,
            t,
            ni,
            &mut c,
            mi,
            &mut scale,
            &mut info,
        )
    };
    if info < 0 {
        return Err(PhsError::Decomposition {
            what: format!("triangular Sylvester solve for {what} (dtrsyl)"),
            detail: format!("illegal argument {}", -info),
        });
    }
    if info == 1 {
        return Err(PhsError::Invalid {
            name: what.into(),
            reason: "the equation is singular or nearly so: the two coefficient matrices have \
                     eigenvalues λ, μ with λ + μ ≈ 0 (dtrsyl had to perturb them)"
                .into(),
        });
    }
    let sc = scale[0];
    if sc.is_nan() || sc <= 0.0 {
        return Err(PhsError::Decomposition {
            what: format!("triangular Sylvester solve for {what} (dtrsyl)"),
            detail: format!("scale factor {sc}"),
        });
    }
    if sc != 1.0 {
        for v in &mut c {
            *v /= sc;
        }
    }
    if let Some(bad) = c.iter().find(|v| !v.is_finite()) {
        return Err(PhsError::Decomposition {
            what: format!("triangular Sylvester solve for {what} (dtrsyl)"),
            detail: format!("non-finite solution entry {bad} (overflow)"),
        });
    }
    Ok(c)
}
