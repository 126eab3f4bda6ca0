//! Independent check of a Farkas certificate of infeasibility of an [`LmiProblem`].
//!
//! If `Z_k ⪰ 0` and `(X, t)` satisfied every block, then
//! `0 ≤ Σ_k ⟨F_k(X, t), Z_k⟩ = Σ_k ⟨C_k, Z_k⟩ + Σ_v ⟨G_v, X_v⟩ + Σ_j g_j t_j` with the
//! gradients `G_v = Σ (AᵀZB + BᵀZA)` (congruence terms of `X_v`) and `g_j = Σ ⟨M, Z⟩`. Hence with
//! `c = Σ_k ⟨C_k, Z_k⟩ < 0` no feasible point has `‖(X, t)‖ < |c| / ‖(G, g)‖` (Cauchy–Schwarz,
//! Frobenius norms). The check projects each `Z_k` onto the PSD cone first, so the bound holds for
//! the matrices actually tested.

use faer::Mat;

use super::dense::{fro, inner, mm, sym, sym_eig};
use crate::problem::{LmiProblem, Term, VarKind};

/// Radius below which [`verify_farkas`] refuses a certificate: it must exclude every point with
/// `‖(X, t)‖ < 10⁶` (Frobenius norm over all variables).
pub const FARKAS_MIN_RADIUS: f64 = 1e6;

/// Outcome of [`verify_farkas`] (all numbers for the duals normalised to `Σ_k tr Z_k = 1` and
/// projected onto the PSD cone).
#[derive(Debug, Clone, PartialEq)]
pub struct FarkasCheck {
    /// `constant_inner < 0` and `radius ≥` the required radius.
    pub valid: bool,
    /// `c = Σ_k ⟨C_k, Z_k⟩` (must be negative).
    pub constant_inner: f64,
    /// `‖(G, g)‖`: how far `Σ_k ⟨F_{k,i}, Z_k⟩ = 0` is from holding.
    pub adjoint_residual: f64,
    /// `|c| / ‖(G, g)‖`: no point with `‖(X, t)‖` below it satisfies the LMIs.
    pub radius: f64,
    /// Smallest eigenvalue of the normalised duals before projection (negative values were
    /// clipped to zero for the test).
    pub min_eigenvalue: f64,
    /// Human-readable verdict.
    pub message: String,
}

fn invalid(message: String) -> FarkasCheck {
    FarkasCheck {
        valid: false,
        constant_inner: f64::NAN,
        adjoint_residual: f64::NAN,
        radius: 0.0,
        min_eigenvalue: f64::NAN,
        message,
    }
}

/// Checks that `duals` (one `Z_k` per block of `problem`) certify that the LMIs have no solution
/// (requiring radius [`FARKAS_MIN_RADIUS`]). Independent of any solver.
pub fn verify_farkas(problem: &LmiProblem, duals: &[Mat<f64>]) -> FarkasCheck {
    verify_farkas_with_radius(problem, duals, FARKAS_MIN_RADIUS)
}

/// [`verify_farkas`] with an explicit required radius.
pub fn verify_farkas_with_radius(
    problem: &LmiProblem,
    duals: &[Mat<f64>],
    min_radius: f64,
) -> FarkasCheck {
    let checked = dual_trace(problem, duals).and_then(|trace| {
        let (zp, min_eig) = normalized_psd_parts(duals, trace)?;
        let grads = adjoint(problem, &zp)?;
        Ok((zp, min_eig, grads))
    });
    let (zp, min_eig, grads) = match checked {
        Ok(v) => v,
        Err(e) => return e,
    };
    let c: f64 = problem
        .blocks
        .iter()
        .zip(&zp)
        .map(|(b, z)| inner(b.constant.as_ref(), z.as_ref()))
        .sum();
    let res = grads
        .iter()
        .map(|g| fro(g.as_ref()).powi(2))
        .sum::<f64>()
        .sqrt();
    let radius = if c < 0.0 {
        if res > 0.0 {
            -c / res
        } else {
            f64::INFINITY
        }
    } else {
        0.0
    };
    let valid = c < 0.0 && radius >= min_radius;
    let message = if valid {
        format!(
            "certificate valid: Σ⟨C_k,Z_k⟩ = {c:.3e} < 0, ‖Σ⟨F_k,i,Z_k⟩‖ = {res:.3e}: no feasible point with ‖(X,t)‖ < {radius:.3e}"
        )
    } else if c >= 0.0 {
        format!("not a certificate: Σ⟨C_k,Z_k⟩ = {c:.3e} is not negative")
    } else {
        format!("certificate too weak: it only excludes ‖(X,t)‖ < {radius:.3e} (required {min_radius:.1e})")
    };
    FarkasCheck {
        valid,
        constant_inner: c,
        adjoint_residual: res,
        radius,
        min_eigenvalue: min_eig,
        message,
    }
}

/// The total trace of the duals, after checking their number, shapes and finiteness; it must be
/// positive.
fn dual_trace(problem: &LmiProblem, duals: &[Mat<f64>]) -> Result<f64, FarkasCheck> {
    if duals.len() != problem.blocks.len() {
        return Err(invalid(format!(
            "{} dual matrices for {} blocks",
            duals.len(),
            problem.blocks.len()
        )));
    }
    let mut trace = 0.0;
    for (k, (z, blk)) in duals.iter().zip(&problem.blocks).enumerate() {
        let s = blk.size();
        if z.nrows() != s || z.ncols() != s {
            return Err(invalid(format!(
                "dual {k} ({}) is {}×{}, block is {s}×{s}",
                blk.name,
                z.nrows(),
                z.ncols()
            )));
        }
        if (0..s).any(|i| (0..s).any(|j| !z[(i, j)].is_finite())) {
            return Err(invalid(format!(
                "dual {k} ({}) has non-finite entries",
                blk.name
            )));
        }
        trace += (0..s).map(|i| z[(i, i)]).sum::<f64>();
    }
    if !(trace > 0.0) {
        return Err(invalid(format!(
            "total trace of the duals is {trace}, must be positive"
        )));
    }
    Ok(trace)
}

/// The positive semidefinite parts of the trace-normalized duals `sym(Z_k)/trace` (negative
/// eigenvalues clipped) and the smallest eigenvalue before clipping.
fn normalized_psd_parts(
    duals: &[Mat<f64>],
    trace: f64,
) -> Result<(Vec<Mat<f64>>, f64), FarkasCheck> {
    let mut min_eig = f64::INFINITY;
    let mut zp = Vec::with_capacity(duals.len());
    for (k, z) in duals.iter().enumerate() {
        let zs = sym(z.as_ref()) * faer::Scale(1.0 / trace);
        let Some((vals, Some(u))) = sym_eig(zs.as_ref(), true) else {
            return Err(invalid(format!("eigen-decomposition of dual {k} failed")));
        };
        let n = vals.len();
        min_eig = vals.iter().copied().fold(min_eig, f64::min);
        let ud = Mat::from_fn(n, n, |i, j| u[(i, j)] * vals[j].max(0.0));
        zp.push(sym(mm(ud.as_ref(), u.transpose()).as_ref()));
    }
    Ok((zp, min_eig))
}

/// The adjoint `Σ_k ⟨F_{k,i}, Z_k⟩` per variable (`Σ AᵀZB + BᵀZA` for congruence terms,
/// `⟨M, Z⟩` for scalar terms), after checking each term's shapes against its variable.
fn adjoint(problem: &LmiProblem, zp: &[Mat<f64>]) -> Result<Vec<Mat<f64>>, FarkasCheck> {
    let mut grads: Vec<Mat<f64>> = problem
        .vars
        .iter()
        .map(|v| match v.kind {
            VarKind::Symmetric(k) => Mat::zeros(k, k),
            VarKind::Scalar => Mat::zeros(1, 1),
        })
        .collect();
    for (kb, (blk, z)) in problem.blocks.iter().zip(zp).enumerate() {
        for (it, t) in blk.terms.iter().enumerate() {
            let shape_error = || {
                invalid(format!(
                    "block {kb} term {it}: shapes do not match the variable"
                ))
            };
            match t {
                Term::Congruence { var, a, b } => {
                    let ok = matches!(problem.vars.get(var.0).map(|d| d.kind), Some(VarKind::Symmetric(k))
                        if a.nrows() == blk.size() && b.nrows() == blk.size() && a.ncols() == k && b.ncols() == k);
                    if !ok {
                        return Err(shape_error());
                    }
                    let h = mm(a.transpose(), mm(z.as_ref(), b.as_ref()).as_ref());
                    let g = &mut grads[var.0];
                    *g += &h;
                    *g += h.transpose();
                }
                Term::Scalar { var, m } => {
                    let ok = matches!(
                        problem.vars.get(var.0).map(|d| d.kind),
                        Some(VarKind::Scalar)
                    ) && m.nrows() == blk.size()
                        && m.ncols() == blk.size();
                    if !ok {
                        return Err(shape_error());
                    }
                    grads[var.0][(0, 0)] += inner(m.as_ref(), z.as_ref());
                }
            }
        }
    }
    Ok(grads)
}
