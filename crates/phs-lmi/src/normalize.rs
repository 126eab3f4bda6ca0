//! Block normalizations and margin metrics: the congruences under which the LMI blocks of
//! Corollaries 1 and 2 are posed and certified (Cholesky factors of widths, geometric means of
//! bounds, the metric in which a margin is measured).

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, MatRef, Par, Side};
use serde::{Deserialize, Serialize};

use crate::error::{LmiError, LmiResult};

/// How each LMI block is normalized (a congruence of the block: the feasible set is the same,
/// only the solver's view of it changes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Normalization {
    /// Both sides of a box `L ⪯ G ⪯ U` normalized by the width `W = U − L`.
    Width,
    /// Lower side by the geometric mean `L # W` (when `L ≻ 0`), upper side by `W`.
    GeometricMean,
}

/// `V⁻¹` with `W = V Vᵀ` (lower Cholesky); errors name `what` if `W` is not positive definite.
pub(crate) fn inv_chol_factor(what: &str, w: MatRef<'_, f64>) -> LmiResult<Mat<f64>> {
    let n = w.nrows();
    let s = phs_core::dense::sym_part(w);
    let llt = s.llt(Side::Lower).map_err(|_| {
        let eig = phs_core::dense::sym_eig_range(what, s.as_ref())
            .map(|r| r.0)
            .unwrap_or(f64::NAN);
        LmiError::param(
            what,
            format!("must be positive definite, smallest eigenvalue {eig:.4e}"),
        )
    })?;
    let mut inv = Mat::<f64>::identity(n, n);
    solve_lower_triangular_in_place(llt.L(), inv.as_mut(), Par::Seq);
    Ok(inv)
}

/// The metric `N` in which the margin of one side of a bound `L ⪯ G ⪯ U` is measured:
/// the bound itself when it is positive definite (`G ⪰ (1 + ε)L`, `G ⪯ (1 − ε)U`), else the
/// width `W = U − L` (e.g. `Ξ₁ = 0`, `Γ₁ = 0`). Both are congruence-invariant, and the margin
/// is relative to the quantity it protects: for a box spanning twelve decades
/// (`Λ₂⁻¹ = 10⁻¹⁰ I ⪯ X ⪯ Λ₁⁻¹ = 100 I`, the MEMS) a margin `εW` at the lower side would
/// exclude every `X₀₀ < 100ε`, i.e. the whole feasible set.
pub(crate) fn margin_metric(bound: &Mat<f64>, width: &Mat<f64>) -> Mat<f64> {
    match phs_core::dense::sym_eig_range("bound", bound.as_ref()) {
        Ok((lmin, lmax)) if lmin > 1e-12 * lmax.abs() && lmax > 0.0 => bound.clone(),
        _ => width.clone(),
    }
}

/// `f(M)` for symmetric `M = U diag(λ) Uᵀ`: `U diag(f(λ)) Uᵀ`.
fn sym_fn(m: &Mat<f64>, f: impl Fn(f64) -> f64) -> LmiResult<Mat<f64>> {
    let s = phs_core::dense::sym_part(m.as_ref());
    let e = s
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| LmiError::param("metric", format!("eigendecomposition failed: {e:?}")))?;
    let u = e.U();
    let lam = e.S().column_vector();
    let n = s.nrows();
    let ud = Mat::from_fn(n, n, |i, j| u[(i, j)] * f(lam[j]));
    Ok(phs_core::dense::sym_part(
        phs_core::dense::matmul(ud.as_ref(), u.transpose()).as_ref(),
    ))
}

/// Matrix geometric mean `A # B = A^{1/2}(A^{−1/2} B A^{−1/2})^{1/2} A^{1/2}` of `A, B ≻ 0`
/// (congruence-covariant: `(TATᵀ) # (TBTᵀ) = T(A # B)Tᵀ`).
pub(crate) fn geometric_mean(a: &Mat<f64>, b: &Mat<f64>) -> LmiResult<Mat<f64>> {
    let ah = sym_fn(a, |x| x.max(0.0).sqrt())?;
    let aih = sym_fn(a, |x| 1.0 / x.sqrt())?;
    let inner = phs_core::dense::matmul3(aih.as_ref(), b.as_ref(), aih.as_ref());
    let ih = sym_fn(&inner, |x| x.max(0.0).sqrt())?;
    Ok(phs_core::dense::sym_part(
        phs_core::dense::matmul3(ah.as_ref(), ih.as_ref(), ah.as_ref()).as_ref(),
    ))
}

/// `V⁻¹` normalizing the lower side `G − L ⪰ 0` of a box `L ⪯ G ⪯ U` (width `W`):
/// `VVᵀ = L # W` when `L ≻ 0`, else `W`. The upper side is normalized by `W`. Both are
/// congruences (the feasible set is unchanged) covariant under state scalings; the geometric
/// mean keeps the block `O(1)` for solutions anywhere in boxes spanning many decades
/// (MEMS: `Γ₁ = 10⁻⁶ I`, `Γ₂ = 10¹² I`), where `W` alone makes the lower side invisible
/// to the solver's tolerances and `L` alone makes the block huge.
pub(crate) fn lower_normalizer(
    what: &str,
    lower: &Mat<f64>,
    width: &Mat<f64>,
    norm: Normalization,
) -> LmiResult<Mat<f64>> {
    let m = margin_metric(lower, width);
    if norm == Normalization::Width || m == *width {
        return inv_chol_factor(what, width.as_ref());
    }
    let g = geometric_mean(lower, width)?;
    inv_chol_factor(what, g.as_ref())
}
