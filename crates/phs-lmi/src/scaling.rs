//! Congruence scaling of the state, `x = T z` with `T = diag(d)`, `d > 0`.
//!
//! Under `x = Tz` the plant becomes `(T⁻¹A_D T, T⁻¹B, C T)` and every design object transforms
//! by a congruence, so the feasible sets of Corollaries 1 and 2 are *exactly* the same sets in
//! the new coordinates:
//!
//! | object                              | z-coordinates            |
//! |-------------------------------------|--------------------------|
//! | `L`, `B_c`                          | `T⁻¹L`                   |
//! | `K`                                 | `K T`                    |
//! | `Q_c`, `Δ₁`, `Δ₂`  (energy forms)   | `T Q_c T`                |
//! | `X = Q_c⁻¹`, `J_c`, `R_c`, `Γ₁`, `Γ₂` | `T⁻¹ X T⁻¹`            |
//! | observer `Q_d`, `Λ₁`, `Λ₂`            | `T⁻¹ Q_d T⁻¹`           |
//! | observer `X = Q_d⁻¹`, `J_d`, `R_d`     | `T X T`                 |
//! | annihilator `B⊥` of `Cᵀ`              | `B⊥ T⁻¹`                |
//! | `Ξ₁`, `Ξ₂`, `γ`, `D_c`                 | unchanged               |
//!
//! The default `T` is the diagonal **balancing** of the system matrix
//! `M = [A_D  B; C  0]` over the state indices only: `d` minimizes
//! `φ(d) = Σᵢⱼ (A_D)ᵢⱼ² dⱼ²/dᵢ² + Σᵢ ‖Bᵢ,:‖²/dᵢ² + Σⱼ ‖C:,ⱼ‖² dⱼ²`, the squared Frobenius norm
//! of the scaled `M`. `φ` is strictly convex in `log d` when the graph of `M` is connected to
//! the ports, so the minimizer is unique and **equivariant**: for the rescaled plant
//! `x' = Dx` it is `D·d`. Hence a design computed in balanced coordinates does not depend on
//! the units of the state (tested in `tests/scaling.rs`). Minimization by Osborne's exact
//! coordinate descent: `dᵢ ← (rᵢ/cᵢ)^{1/4}` with `rᵢ = Σ_{j≠i} Aᵢⱼ² dⱼ² + ‖Bᵢ,:‖²` and
//! `cᵢ = Σ_{j≠i} Aⱼᵢ²/dⱼ² + ‖C:,ᵢ‖²`, swept until the relative change is below `1e-14`.

use faer::{Mat, MatRef};

/// How the SDPs are scaled.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub enum Scaling {
    /// Solve in the original coordinates (`T = I`).
    None,
    /// Diagonal balancing of `[A_D B; C 0]` (default).
    #[default]
    Balance,
    /// A user-given diagonal `d` (`x = diag(d) z`).
    Diagonal(Vec<f64>),
}

/// Diagonal balancing of `[A B; C 0]` over the state indices (see the module docs).
/// Returns `d` with `x = diag(d) z`. Entries of rows/columns that are identically zero keep
/// `dᵢ = 1`.
pub fn balance(a: MatRef<'_, f64>, b: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![1.0f64; n];
    // Squared off-diagonal entries, once, as row and column lists of the nonzeros (in
    // ascending index order, so every sum below is the same floating-point sum as the dense
    // loop over all j: the skipped terms are exact zeros). A sweep costs O(nnz(A)).
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for j in 0..n {
        for i in 0..n {
            let v = a[(i, j)];
            if i != j && v != 0.0 {
                rows[i].push((j, v * v));
                cols[j].push((i, v * v));
            }
        }
    }
    let b2: Vec<f64> = (0..n)
        .map(|i| (0..b.ncols()).map(|k| b[(i, k)] * b[(i, k)]).sum())
        .collect();
    let c2: Vec<f64> = (0..n)
        .map(|j| (0..c.nrows()).map(|k| c[(k, j)] * c[(k, j)]).sum())
        .collect();
    for _sweep in 0..5000 {
        let mut change = 0.0f64;
        for i in 0..n {
            let mut r = b2[i];
            let mut cc = c2[i];
            for &(j, a2) in &rows[i] {
                r += a2 * d[j] * d[j];
            }
            for &(j, a2) in &cols[i] {
                cc += a2 / (d[j] * d[j]);
            }
            if r > 0.0 && cc > 0.0 && r.is_finite() && cc.is_finite() {
                let new = (r / cc).sqrt().sqrt();
                change = change.max(((new - d[i]) / d[i]).abs());
                d[i] = new;
            }
        }
        if change < 1e-14 {
            break;
        }
    }
    d
}

/// `diag(l) M diag(r)`.
pub fn scale(m: MatRef<'_, f64>, l: &[f64], r: &[f64]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| l[i] * m[(i, j)] * r[j])
}

/// `diag(l) M` (rows).
pub fn scale_rows(m: MatRef<'_, f64>, l: &[f64]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| l[i] * m[(i, j)])
}

/// `M diag(r)` (columns).
pub fn scale_cols(m: MatRef<'_, f64>, r: &[f64]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * r[j])
}

/// Entrywise reciprocal.
pub fn recip(d: &[f64]) -> Vec<f64> {
    d.iter().map(|x| 1.0 / x).collect()
}

/// Resolves a [`Scaling`] to `d` for the plant `(A_D, B, C)`; validates a user `d`.
pub fn resolve(
    scaling: &Scaling,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
) -> crate::LmiResult<Vec<f64>> {
    let n = a.nrows();
    match scaling {
        Scaling::None => Ok(vec![1.0; n]),
        Scaling::Balance => Ok(balance(a, b, c)),
        Scaling::Diagonal(d) => {
            if d.len() != n {
                return Err(crate::LmiError::param(
                    "scaling",
                    format!("diagonal scaling has {} entries for n = {n}", d.len()),
                ));
            }
            if let Some((i, v)) = d
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            {
                return Err(crate::LmiError::param(
                    "scaling",
                    format!("entry {i} = {v} is not a finite positive number"),
                ));
            }
            Ok(d.clone())
        }
    }
}
