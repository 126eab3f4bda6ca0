//! Small dense-matrix helpers on top of faer, shared by every crate of the workspace.
//!
//! All products here run with `Par::Seq`: the same inputs give bit-identical outputs whatever
//! the number of threads (the Δ₁ sweeps run designs in parallel with rayon, one per thread).

use faer::linalg::matmul::matmul as faer_matmul;
use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Accum, Mat, MatRef, Par, Side};

use crate::error::{PhsError, Result};

/// `A·B` computed sequentially.
pub fn matmul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::zeros(a.nrows(), b.ncols());
    faer_matmul(c.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    c
}

/// `A·B·C` computed sequentially.
pub fn matmul3(a: MatRef<'_, f64>, b: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Mat<f64> {
    matmul(matmul(a, b).as_ref(), c)
}

/// `(M + Mᵀ)/2`.
pub fn sym_part(m: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// `(M − Mᵀ)/2`.
pub fn skew_part(m: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] - m[(j, i)]))
}

/// Largest absolute entry, `‖M‖_max`.
pub fn max_abs(m: MatRef<'_, f64>) -> f64 {
    let mut r = 0.0f64;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            r = r.max(m[(i, j)].abs());
        }
    }
    r
}

/// `max_i |v_i| / s_i` (`s = None`: `max_i |v_i|`), **NaN if any term is NaN**.
///
/// `f64::max` silently drops NaN (`a.max(NaN) = a`), so a plain fold would let a residual that
/// contains NaN pass a convergence test; every convergence test in the workspace uses this.
pub fn scaled_max_abs(v: &[f64], s: Option<&[f64]>) -> f64 {
    let mut r = 0.0f64;
    for (i, x) in v.iter().enumerate() {
        let t = (x / s.map_or(1.0, |s| s[i])).abs();
        if t.is_nan() {
            return f64::NAN;
        }
        r = r.max(t);
    }
    r
}

/// Frobenius norm.
pub fn norm_fro(m: MatRef<'_, f64>) -> f64 {
    m.norm_l2()
}

/// `‖M + Mᵀ‖_max` (zero for a skew matrix).
pub fn skew_residual(m: MatRef<'_, f64>) -> f64 {
    let mut r = 0.0f64;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            r = r.max((m[(i, j)] + m[(j, i)]).abs());
        }
    }
    r
}

/// `‖M − Mᵀ‖_max` (zero for a symmetric matrix).
pub fn sym_residual(m: MatRef<'_, f64>) -> f64 {
    let mut r = 0.0f64;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            r = r.max((m[(i, j)] - m[(j, i)]).abs());
        }
    }
    r
}

/// The [`PhsError::Shape`] of `m`, which should be `expected` (e.g. `"4×m"`).
pub(crate) fn shape_error(name: &str, m: MatRef<'_, f64>, expected: String) -> PhsError {
    PhsError::Shape {
        name: name.into(),
        got_rows: m.nrows(),
        got_cols: m.ncols(),
        expected,
    }
}

/// Errors if `m` is not `rows × cols`.
pub fn check_shape(name: &str, m: MatRef<'_, f64>, rows: usize, cols: usize) -> Result<()> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(shape_error(name, m, format!("{rows}×{cols}")));
    }
    Ok(())
}

/// Errors if `m` does not have `rows` rows (any column count, `m` in the message); returns the
/// column count.
pub fn check_rows(name: &str, m: MatRef<'_, f64>, rows: usize) -> Result<usize> {
    if m.nrows() != rows {
        return Err(shape_error(name, m, format!("{rows}×m")));
    }
    Ok(m.ncols())
}

/// Errors if `m` does not have `cols` columns (any row count, `p` in the message); returns the
/// row count.
pub fn check_cols(name: &str, m: MatRef<'_, f64>, cols: usize) -> Result<usize> {
    if m.ncols() != cols {
        return Err(shape_error(name, m, format!("p×{cols}")));
    }
    Ok(m.nrows())
}

/// Errors if `m` is not square.
pub fn check_square(name: &str, m: MatRef<'_, f64>) -> Result<usize> {
    if m.nrows() != m.ncols() {
        return Err(shape_error(name, m, "square".into()));
    }
    Ok(m.nrows())
}

/// Errors on the first NaN or infinite entry.
pub fn check_finite(name: &str, m: MatRef<'_, f64>) -> Result<()> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(PhsError::NonFinite {
                    name: name.into(),
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Default relative tolerance for structural checks: `tol = RELTOL · max(1, ‖M‖_max)`.
pub const RELTOL: f64 = 1e-10;

/// Tolerance relative to a matrix's size: `RELTOL · max(‖M‖_max, tiny)`; entries below it are
/// rounding.
pub fn rel_tol(m: MatRef<'_, f64>) -> f64 {
    RELTOL * max_abs(m).max(f64::MIN_POSITIVE)
}

/// Eigenvalues of the symmetric part of `m`, ascending (symmetric QR / divide and conquer).
pub fn sym_eigenvalues(name: &str, m: MatRef<'_, f64>) -> Result<Vec<f64>> {
    let s = sym_part(m);
    let mut ev = s
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|e| PhsError::Decomposition {
            what: format!("symmetric eigenvalues of {name}"),
            detail: format!("{e:?}"),
        })?;
    ev.sort_by(|a, b| a.total_cmp(b));
    Ok(ev)
}

/// `(λ_min, λ_max)` of the symmetric part of `m`.
pub fn sym_eig_range(name: &str, m: MatRef<'_, f64>) -> Result<(f64, f64)> {
    if m.nrows() == 0 {
        return Ok((f64::INFINITY, f64::NEG_INFINITY));
    }
    let ev = sym_eigenvalues(name, m)?;
    Ok((ev[0], ev[ev.len() - 1]))
}

/// Eigenvalues of a general real square matrix (Hessenberg + multishift QR), as `(re, im)`.
pub fn eigenvalues(name: &str, m: MatRef<'_, f64>) -> Result<Vec<(f64, f64)>> {
    check_finite(name, m)?;
    let ev = m
        .eigenvalues_from_real()
        .map_err(|e| PhsError::Decomposition {
            what: format!("eigenvalues of {name}"),
            detail: format!("{e:?}"),
        })?;
    Ok(ev.into_iter().map(|c| (c.re, c.im)).collect())
}

/// Singular values, descending.
pub fn singular_values(name: &str, m: MatRef<'_, f64>) -> Result<Vec<f64>> {
    check_finite(name, m)?;
    if m.nrows() == 0 || m.ncols() == 0 {
        return Ok(vec![]);
    }
    let mut s = m.singular_values().map_err(|e| PhsError::Decomposition {
        what: format!("singular values of {name}"),
        detail: format!("{e:?}"),
    })?;
    s.sort_by(|a, b| b.total_cmp(a));
    Ok(s)
}

/// Numerical rank: singular values above `rtol · σ_max`; returns `(rank, σ_min/σ_max)`.
pub fn numerical_rank(name: &str, m: MatRef<'_, f64>, rtol: f64) -> Result<(usize, f64)> {
    let s = singular_values(name, m)?;
    if s.is_empty() || s[0] == 0.0 {
        return Ok((0, 0.0));
    }
    let rank = s.iter().filter(|&&v| v > rtol * s[0]).count();
    Ok((rank, s[s.len() - 1] / s[0]))
}

/// Inverse of a square matrix by LU with partial pivoting; errors if it is numerically singular
/// (reciprocal condition estimate below `1e-14`, or non-finite result).
pub fn inverse(name: &str, m: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = check_square(name, m)?;
    check_finite(name, m)?;
    let s = singular_values(name, m)?;
    if n > 0 && (s[n - 1] <= 1e-14 * s[0] || s[0] == 0.0) {
        return Err(PhsError::RankDeficient {
            name: name.into(),
            rank: s.iter().filter(|&&v| v > 1e-14 * s[0]).count(),
            expected: n,
            ratio: if s[0] > 0.0 { s[n - 1] / s[0] } else { 0.0 },
        });
    }
    let inv = m.partial_piv_lu().inverse();
    check_finite(&format!("inverse of {name}"), inv.as_ref())?;
    Ok(inv)
}

/// Solves `M X = RHS` by LU with partial pivoting.
pub fn solve(name: &str, m: MatRef<'_, f64>, rhs: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square(name, m)?;
    let x = m.partial_piv_lu().solve(rhs);
    check_finite(&format!("solution of {name}·X = B"), x.as_ref())?;
    Ok(x)
}

/// Inverse of a symmetric positive definite matrix by Cholesky, symmetrized.
pub fn spd_inverse(name: &str, m: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square(name, m)?;
    let s = sym_part(m);
    let llt = s.llt(Side::Lower).map_err(|_| PhsError::NotPd {
        name: name.into(),
        eig: sym_eig_range(name, m).map(|r| r.0).unwrap_or(f64::NAN),
        tol: 0.0,
    })?;
    let inv = llt.inverse();
    Ok(sym_part(inv.as_ref()))
}

/// Block-diagonal concatenation.
pub fn block_diag(blocks: &[MatRef<'_, f64>]) -> Mat<f64> {
    let r: usize = blocks.iter().map(|b| b.nrows()).sum();
    let c: usize = blocks.iter().map(|b| b.ncols()).sum();
    let mut m = Mat::zeros(r, c);
    let (mut i0, mut j0) = (0, 0);
    for b in blocks {
        for j in 0..b.ncols() {
            for i in 0..b.nrows() {
                m[(i0 + i, j0 + j)] = b[(i, j)];
            }
        }
        i0 += b.nrows();
        j0 += b.ncols();
    }
    m
}

/// Builds a matrix from row-major nested vectors; errors on ragged rows.
pub fn from_rows(name: &str, rows: &[Vec<f64>]) -> Result<Mat<f64>> {
    let nr = rows.len();
    let nc = rows.first().map_or(0, |r| r.len());
    for (i, r) in rows.iter().enumerate() {
        if r.len() != nc {
            return Err(PhsError::Invalid {
                name: name.into(),
                reason: format!("row {i} has {} entries, row 0 has {nc}", r.len()),
            });
        }
    }
    Ok(Mat::from_fn(nr, nc, |i, j| rows[i][j]))
}

/// Row-major nested vectors of a matrix.
pub fn to_rows(m: MatRef<'_, f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::scaled_max_abs;

    #[test]
    fn scaled_max_abs_propagates_nan() {
        assert_eq!(scaled_max_abs(&[1.0, -3.0], None), 3.0);
        assert_eq!(scaled_max_abs(&[1.0, -3.0], Some(&[0.5, 3.0])), 2.0);
        assert!(scaled_max_abs(&[1.0, f64::NAN, 2.0], None).is_nan());
        assert!(scaled_max_abs(&[f64::NAN], Some(&[1.0])).is_nan());
        assert_eq!(scaled_max_abs(&[f64::INFINITY], None), f64::INFINITY);
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a fixed, portable pseudo-random sequence in `[−1, 1)`
/// for deterministic starts and test inputs (the same numbers on every machine and build).
#[derive(Debug, Clone)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next number of the sequence, in `[−1, 1)`.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}
