//! Continuous algebraic Riccati equation (CARE) with its LQR gain, and the LQE observer gain.
//!
//! The LQE observer of the paper's examples (Section III, Tables "Observer design parameters")
//! minimizes `J = ∫ (x̃ᵀ Q̄ x̃ + yᵀ R̄ y + 2 x̃ᵀ N̄ y) dt`; its gain is `L = (P Cᵀ + N̄) R̄⁻¹` with `P`
//! the stabilizing solution of
//! `A_D P + P A_Dᵀ − (P Cᵀ + N̄) R̄⁻¹ (C P + N̄ᵀ) + Q̄ = 0`, which is the CARE
//! `Aᵀ P + P A − (P B + N) R⁻¹ (Bᵀ P + Nᵀ) + Q = 0` with `A = A_Dᵀ`, `B = Cᵀ` (duality).
//!
//! Method ([`solve_care`]):
//! 1. remove the cross term: `Ā = A − B R⁻¹ Nᵀ`, `Q̄ = Q − N R⁻¹ Nᵀ`, `G = B R⁻¹ Bᵀ`, so that
//!    `Āᵀ P + P Ā − P G P + Q̄ = 0`;
//! 2. scale: a symplectic diagonal similarity `diag(D, D⁻¹)` of the Hamiltonian
//!    `H = [Ā, −G; −Q̄, −Āᵀ]` (state scaling `x = D x̂`, `D` the powers of two closest to
//!    the geometric mean of `dgebal`'s row/column balancing of `H`), then `ρ` (a power of two)
//!    with `‖ρ Ĝ‖ = ‖Q̂ / ρ‖`; the scaled solution is `P̂ = D P D / ρ`;
//! 3. Laub's method: ordered real Schur form `Ĥ = U T Uᵀ` with the `n` eigenvalues of
//!    `Re λ < 0` first; `P̂ = U₂₁ U₁₁⁻¹`, symmetrized;
//! 4. Newton–Kleinman refinement in defect-correction form: with `Â_k = Â − Ĝ P̂`, solve the
//!    Lyapunov equation `Â_kᵀ Δ + Δ Â_k + Res(P̂) = 0` and set `P̂ ← P̂ + Δ`, while the relative
//!    residual is above `1e−12` and decreases;
//! 5. map back `P = ρ D⁻¹ P̂ D⁻¹` and certify in the original units: the relative residual
//!    `‖Aᵀ P + P A − (P B + N) R⁻¹ (Bᵀ P + Nᵀ) + Q‖_F /
//!    (‖Q‖_F + 2‖A‖_F‖P‖_F + ‖(P B + N) R⁻¹ (Bᵀ P + Nᵀ)‖_F)` and the Hurwitz margin
//!    `−max Re λ(A − B K)`, `K = R⁻¹ (Bᵀ P + Nᵀ)` (eigenvalues by LAPACK `dgeev`).
//!
//! `P ⪰ 0` when `Q − N R⁻¹ Nᵀ ⪰ 0`.

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use phs_core::dense::{
    check_finite, check_shape, check_square, matmul, sym_eigenvalues, sym_part, RELTOL,
};
use phs_core::linear::check_symmetric;
use phs_core::{PhsError, Result};

use crate::lyapunov::lapack_util::{balance_scaling, eigenvalues, schur, SchurOrder};
use crate::lyapunov::{diag_scale, solve_continuous_lyapunov};

/// Stabilizing solution of the CARE `Aᵀ P + P A − (P B + N) R⁻¹ (Bᵀ P + Nᵀ) + Q = 0` and its
/// gain `K = R⁻¹ (Bᵀ P + Nᵀ)`, the LQR state feedback (control `u = −K x`).
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// `P = Pᵀ`, stabilizing (`A − B K` Hurwitz); `P ⪰ 0` when `Q − N R⁻¹ Nᵀ ⪰ 0`.
    pub p: Mat<f64>,
    /// `K = R⁻¹ (Bᵀ P + Nᵀ)` (m×n).
    pub k: Mat<f64>,
    /// Relative residual in the original units (see the module documentation).
    pub relative_residual: f64,
    /// `−max Re λ(A − B K)`; positive.
    pub closed_loop_hurwitz_margin: f64,
    /// Number of accepted Newton–Kleinman refinement steps after the Schur solution.
    pub newton_steps: usize,
}

/// LQE observer gain (the paper's LQE design of `L`): `L = (P Cᵀ + N̄) R̄⁻¹` with
/// `A_D P + P A_Dᵀ − (P Cᵀ + N̄) R̄⁻¹ (C P + N̄ᵀ) + Q̄ = 0`.
#[derive(Debug, Clone)]
pub struct LqeGain {
    /// Observer gain `L` (n×p).
    pub l: Mat<f64>,
    /// Error covariance `P` (n×n, symmetric).
    pub p: Mat<f64>,
    /// Relative residual of the filter Riccati equation in the original units.
    pub relative_residual: f64,
    /// `−max Re λ(A_D − L C)`; positive.
    pub error_hurwitz_margin: f64,
}

/// Relative residual at which Newton–Kleinman refinement stops.
const NEWTON_TOL: f64 = 1e-12;
/// Maximum number of Newton–Kleinman refinement steps.
const MAX_NEWTON_STEPS: usize = 10;
/// A returned solution must have at least this relative residual.
const ACCEPT_TOL: f64 = 1e-8;
/// `σ_min(U₁₁)` below which the stable invariant subspace is not a graph `[I; P]`.
const U11_TOL: f64 = 1e-12;
/// A Hamiltonian eigenvalue with `|Re λ| ≤ AXIS_TOL·‖H‖` is "within rounding of" the imaginary
/// axis: an uncontrollable (undetectable) mode on the axis is a repeated eigenvalue of `H`, which
/// rounding moves by `O(√ε·‖H‖)`, not `O(ε·‖H‖)`.
const AXIS_TOL: f64 = 1e-6;

/// Names of the arguments in error messages.
struct Names {
    a: &'static str,
    b: &'static str,
    q: &'static str,
    r: &'static str,
    n: &'static str,
    pair: &'static str,
    /// The property a failed Hamiltonian test disproves.
    property: &'static str,
    /// What an offending unstable mode is.
    bad_mode: &'static str,
    closed_loop: &'static str,
}

const CARE_NAMES: Names = Names {
    a: "A",
    b: "B",
    q: "Q",
    r: "R",
    n: "N",
    pair: "A, B",
    property: "stabilizable (or the Hamiltonian has imaginary-axis eigenvalues)",
    bad_mode: "an unstable mode of A is uncontrollable from B",
    closed_loop: "A − B K (closed loop of the CARE solution)",
};

const LQE_NAMES: Names = Names {
    a: "A_D",
    b: "C",
    q: "Q̄",
    r: "R̄",
    n: "N̄",
    pair: "A_D, C",
    property: "detectable (or the Hamiltonian has imaginary-axis eigenvalues)",
    bad_mode: "an unstable mode of A_D is unobservable from C",
    closed_loop: "A_D − L C (observer error dynamics)",
};

/// Checks shapes, finiteness and symmetry in the CARE orientation (`A` n×n, `B` n×m, `Q` n×n,
/// `R` m×m, `N` n×m). `transposed` tells that `A`, `B`, `N` are transposes of the user's
/// `A_D`, `C`, `N̄ᵀ`, so shape errors are reported in the user's orientation.
fn validate(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
    names: &Names,
    transposed: bool,
) -> Result<()> {
    let nx = check_square(names.a, a)?;
    if transposed {
        // B = Cᵀ: the caller checked C (p×n) in its own orientation.
        check_shape(names.b, b.transpose(), b.ncols(), nx)?;
    } else {
        check_shape(names.b, b, nx, b.ncols())?;
    }
    let m = b.ncols();
    check_shape(names.q, q, nx, nx)?;
    check_shape(names.r, r, m, m)?;
    if let Some(nm) = n {
        // N̄ is n×p in both orientations (it enters as P Cᵀ + N̄ for the LQE).
        check_shape(names.n, nm, nx, m)?;
    }
    check_finite(names.a, a)?;
    check_finite(names.b, b)?;
    check_finite(names.q, q)?;
    check_finite(names.r, r)?;
    if let Some(nm) = n {
        check_finite(names.n, nm)?;
    }
    check_symmetric(names.q, q, RELTOL)?;
    check_symmetric(names.r, r, RELTOL)?;
    Ok(())
}

struct CareCore {
    p: Mat<f64>,
    k: Mat<f64>,
    relative_residual: f64,
    margin: f64,
    newton_steps: usize,
}

/// `Āᵀ P + P Ā − P G P + Q̄` (symmetrized) and its relative size.
fn reduced_residual(
    a: MatRef<'_, f64>,
    g: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    p: MatRef<'_, f64>,
) -> (Mat<f64>, f64) {
    let n = a.nrows();
    let pa = matmul(p, a);
    let gp = matmul(g, p);
    let pgp = matmul(p, gp.as_ref());
    let res = Mat::from_fn(n, n, |i, j| {
        let rij = pa[(j, i)] + pa[(i, j)] - pgp[(i, j)] + q[(i, j)];
        let rji = pa[(i, j)] + pa[(j, i)] - pgp[(j, i)] + q[(j, i)];
        0.5 * (rij + rji)
    });
    let denom = q.norm_l2() + 2.0 * a.norm_l2() * p.norm_l2() + pgp.norm_l2();
    let rel = res.norm_l2() / denom.max(f64::MIN_POSITIVE);
    (res, rel)
}

/// The original-units relative residual of the CARE and the gain `K = R⁻¹ (Bᵀ P + Nᵀ)`.
fn original_residual(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r_llt: &faer::linalg::solvers::Llt<f64>,
    n: Option<MatRef<'_, f64>>,
    p: MatRef<'_, f64>,
) -> (f64, Mat<f64>) {
    let nx = a.nrows();
    let mut pb_n = matmul(p, b);
    if let Some(nm) = n {
        pb_n = &pb_n + nm;
    }
    let k = r_llt.solve(pb_n.transpose());
    let quad = matmul(pb_n.as_ref(), k.as_ref());
    let pa = matmul(p, a);
    let res = Mat::from_fn(nx, nx, |i, j| {
        pa[(j, i)] + pa[(i, j)] - quad[(i, j)] + q[(i, j)]
    });
    let denom = q.norm_l2() + 2.0 * a.norm_l2() * p.norm_l2() + quad.norm_l2();
    let rel = if denom > 0.0 {
        res.norm_l2() / denom
    } else {
        0.0
    };
    (rel, k)
}

fn pow2_nearest(log2: f64) -> f64 {
    let e = log2.round().clamp(-1000.0, 1000.0);
    2f64.powi(e as i32)
}

/// The CARE as given (original units), with the Cholesky factor of `R`.
struct Care<'a> {
    a: MatRef<'a, f64>,
    b: MatRef<'a, f64>,
    q: MatRef<'a, f64>,
    r_llt: faer::linalg::solvers::Llt<f64>,
    n: Option<MatRef<'a, f64>>,
    names: &'a Names,
}

/// The Hamiltonian `[[A, −G], [−Q, −Aᵀ]]`.
fn hamiltonian(a: MatRef<'_, f64>, g: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Mat<f64> {
    let nx = a.nrows();
    Mat::from_fn(2 * nx, 2 * nx, |i, j| match (i < nx, j < nx) {
        (true, true) => a[(i, j)],
        (true, false) => -g[(i, j - nx)],
        (false, true) => -q[(i - nx, j)],
        (false, false) => -a[(j - nx, i - nx)],
    })
}

/// The reduced CARE `Āᵀ P + P Ā − P G P + Q̄ = 0` in the scaled coordinates
/// `Â = D⁻¹ĀD`, `Ĝ = ρ D⁻¹GD⁻¹`, `Q̂ = ρ⁻¹ DQ̄D`, `P = ρ D⁻¹ P̂ D⁻¹`.
struct ScaledCare {
    a_hat: Mat<f64>,
    g_hat: Mat<f64>,
    q_hat: Mat<f64>,
    d_inv: Vec<f64>,
    d_inv_rho: Vec<f64>,
}

impl ScaledCare {
    /// `P = ρ D⁻¹ P̂ D⁻¹`, symmetrized.
    fn to_original(&self, p_hat: MatRef<'_, f64>) -> Mat<f64> {
        let nx = p_hat.nrows();
        let mut p = diag_scale(p_hat, &self.d_inv_rho, &self.d_inv);
        for j in 0..nx {
            for i in 0..j {
                let v = 0.5 * (p[(i, j)] + p[(j, i)]);
                p[(i, j)] = v;
                p[(j, i)] = v;
            }
        }
        p
    }
}

/// Step 1: removes the cross term, `Ā = A − BR⁻¹Nᵀ`, `Q̄ = Q − NR⁻¹Nᵀ`, `G = BR⁻¹Bᵀ`;
/// returns `(Ā, G, Q̄)`.
fn remove_cross_term(care: &Care<'_>) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    let (a, b) = (care.a, care.b);
    let q_sym = sym_part(care.q);
    let rinv_bt = care.r_llt.solve(b.transpose());
    let g = sym_part(matmul(b, rinv_bt.as_ref()).as_ref());
    let (a_bar, q_bar) = match care.n {
        Some(nm) => {
            let rinv_nt = care.r_llt.solve(nm.transpose());
            let a_bar = a - matmul(b, rinv_nt.as_ref());
            let q_bar = &q_sym - sym_part(matmul(nm, rinv_nt.as_ref()).as_ref());
            (a_bar, q_bar)
        }
        None => (a.to_owned(), q_sym.clone()),
    };
    (a_bar, g, q_bar)
}

/// Step 2: symplectic diagonal scaling `D` of the Hamiltonian (powers of two from LAPACK's
/// balancing), then the power-of-two `ρ` balancing `‖Ĝ‖` against `‖Q̂‖`.
fn scale_care(a_bar: &Mat<f64>, g: &Mat<f64>, q_bar: &Mat<f64>) -> Result<ScaledCare> {
    let nx = a_bar.nrows();
    let h = hamiltonian(a_bar.as_ref(), g.as_ref(), q_bar.as_ref());
    let s = balance_scaling(h.as_ref(), "the Hamiltonian matrix")?;
    let d: Vec<f64> = (0..nx)
        .map(|i| pow2_nearest(0.5 * (s[i].log2() - s[nx + i].log2())))
        .collect();
    let d_inv: Vec<f64> = d.iter().map(|v| 1.0 / v).collect();
    let a_hat = diag_scale(a_bar.as_ref(), &d_inv, &d);
    let mut g_hat = diag_scale(g.as_ref(), &d_inv, &d_inv);
    let mut q_hat = diag_scale(q_bar.as_ref(), &d, &d);
    let (ng, nq) = (g_hat.norm_l2(), q_hat.norm_l2());
    let rho = if ng > 0.0 && nq > 0.0 {
        pow2_nearest(0.5 * (nq / ng).log2())
    } else {
        1.0
    };
    let rho_inv = 1.0 / rho;
    g_hat = Mat::from_fn(nx, nx, |i, j| rho * g_hat[(i, j)]);
    q_hat = Mat::from_fn(nx, nx, |i, j| rho_inv * q_hat[(i, j)]);
    let d_inv_rho: Vec<f64> = d_inv.iter().map(|v| v * rho).collect();
    Ok(ScaledCare {
        a_hat,
        g_hat,
        q_hat,
        d_inv,
        d_inv_rho,
    })
}

/// What the Schur step found: `P̂` from the stable invariant subspace, the smallest `|Re λ|`
/// of the scaled Hamiltonian and its norm.
struct SchurSolution {
    p_hat: Mat<f64>,
    min_abs_re: f64,
    h_norm: f64,
}

/// Step 3: ordered real Schur form of the scaled Hamiltonian (Laub): the stable invariant
/// subspace `[U₁₁; U₂₁]` gives `P̂ = U₂₁U₁₁⁻¹`. Errors when fewer than `n` eigenvalues are
/// stable or `U₁₁` is singular (no stabilizing solution).
fn schur_solution(sc: &ScaledCare, names: &Names) -> Result<SchurSolution> {
    let nx = sc.a_hat.nrows();
    let h_hat = hamiltonian(sc.a_hat.as_ref(), sc.g_hat.as_ref(), sc.q_hat.as_ref());
    let sch = schur(
        h_hat.as_ref(),
        SchurOrder::StableFirst,
        "the Hamiltonian matrix",
    )?;
    let min_abs_re = sch.wr.iter().map(|v| v.abs()).fold(f64::INFINITY, f64::min);
    if sch.sdim != nx {
        return Err(PhsError::Uncontrollable {
            what: names.pair.into(),
            property: names.property.into(),
            detail: format!(
                "the Hamiltonian matrix has {} eigenvalues with Re λ < 0 instead of {nx}: \
                 eigenvalues on (or within rounding of) the imaginary axis, smallest |Re λ| = \
                 {min_abs_re:.3e} (scaled units); no stabilizing solution exists",
                sch.sdim
            ),
        });
    }
    let two_n = 2 * nx;
    let u11 = Mat::from_fn(nx, nx, |i, j| sch.z[i + j * two_n]);
    let u21 = Mat::from_fn(nx, nx, |i, j| sch.z[nx + i + j * two_n]);
    let sv = phs_core::dense::singular_values("U₁₁", u11.as_ref())?;
    let smin = sv.last().copied().unwrap_or(0.0);
    if smin.is_nan() || smin <= U11_TOL {
        return Err(PhsError::Uncontrollable {
            what: names.pair.into(),
            property: names.property.into(),
            detail: format!(
                "the stable invariant subspace of the Hamiltonian is not a graph [I; P]: \
                 σ_min(U₁₁) = {smin:.3e} ≤ {U11_TOL:.0e} ({})",
                names.bad_mode
            ),
        });
    }
    let p_t = u11.transpose().partial_piv_lu().solve(u21.transpose());
    let p_hat = sym_part(p_t.transpose());
    check_finite("Riccati solution from the Schur vectors", p_hat.as_ref())?;
    Ok(SchurSolution {
        p_hat,
        min_abs_re,
        h_norm: h_hat.norm_l2(),
    })
}

/// Step 4: Newton–Kleinman refinement in the scaled coordinates, each step a Lyapunov solve
/// `(Â − ĜP̂)ᵀ X + X (Â − ĜP̂) = −res`; a step is kept while the larger of the scaled and
/// original relative residuals falls by 10 %. Returns `P̂` and the steps kept.
fn newton_kleinman(care: &Care<'_>, sc: &ScaledCare, mut p_hat: Mat<f64>) -> (Mat<f64>, usize) {
    let merit = |p_hat: MatRef<'_, f64>| -> (Mat<f64>, f64) {
        let (res, rel_hat) = reduced_residual(
            sc.a_hat.as_ref(),
            sc.g_hat.as_ref(),
            sc.q_hat.as_ref(),
            p_hat,
        );
        let p = sc.to_original(p_hat);
        let (rel, _) = original_residual(care.a, care.b, care.q, &care.r_llt, care.n, p.as_ref());
        (res, rel_hat.max(rel))
    };
    let (mut res, mut cur) = merit(p_hat.as_ref());
    let mut newton_steps = 0;
    while newton_steps < MAX_NEWTON_STEPS && cur > NEWTON_TOL && cur.is_finite() {
        let a_k = &sc.a_hat - matmul(sc.g_hat.as_ref(), p_hat.as_ref());
        let Ok(step) = solve_continuous_lyapunov(a_k.transpose(), res.as_ref()) else {
            break;
        };
        let p_new = sym_part((&p_hat + &step.x).as_ref());
        let (res_new, new) = merit(p_new.as_ref());
        if new.is_nan() || new >= 0.9 * cur {
            break;
        }
        p_hat = p_new;
        res = res_new;
        cur = new;
        newton_steps += 1;
    }
    (p_hat, newton_steps)
}

/// Step 5: back to the original units; certifies the residual (`≤ ACCEPT_TOL`, else an error
/// naming a mode on the imaginary axis or the lack of convergence) and the closed loop
/// `A − BK` (Hurwitz beyond rounding).
fn certify_care(
    care: &Care<'_>,
    sc: &ScaledCare,
    sol: &SchurSolution,
    p_hat: &Mat<f64>,
    newton_steps: usize,
) -> Result<CareCore> {
    let (a, b, names) = (care.a, care.b, care.names);
    let nx = a.nrows();
    let p = sc.to_original(p_hat.as_ref());
    check_finite("Riccati solution P", p.as_ref())?;
    let (relative_residual, k) = original_residual(a, b, care.q, &care.r_llt, care.n, p.as_ref());
    if relative_residual.is_nan() || relative_residual > ACCEPT_TOL {
        let (min_abs_re, h_norm) = (sol.min_abs_re, sol.h_norm);
        if min_abs_re <= AXIS_TOL * h_norm {
            return Err(PhsError::Uncontrollable {
                what: names.pair.into(),
                property: names.property.into(),
                detail: format!(
                    "the CARE residual stays at {relative_residual:.3e} > {ACCEPT_TOL:.0e} and \
                     the Hamiltonian matrix has an eigenvalue within rounding of the imaginary \
                     axis (|Re λ| = {min_abs_re:.3e} ≤ {AXIS_TOL:.0e}·‖H‖, ‖H‖ = {h_norm:.3e}, \
                     scaled units): {}",
                    names.bad_mode
                ),
            });
        }
        return Err(PhsError::NoConvergence {
            method: "CARE (ordered Schur + Newton–Kleinman)".into(),
            detail: format!(
                "relative residual {relative_residual:.3e} > {ACCEPT_TOL:.0e} after \
                 {newton_steps} Newton steps"
            ),
        });
    }
    let a_cl = a - matmul(b, k.as_ref());
    let ev = eigenvalues(a_cl.as_ref(), names.closed_loop)?;
    let max_real = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
    let margin = -max_real;
    let tol = 64.0 * nx as f64 * f64::EPSILON * a_cl.norm_l2();
    if margin.is_nan() || margin <= tol {
        return Err(PhsError::NotHurwitz {
            name: names.closed_loop.into(),
            max_real,
            margin: tol,
        });
    }
    Ok(CareCore {
        p,
        k,
        relative_residual,
        margin,
        newton_steps,
    })
}

/// The CARE by the steps of the module docs: cross term removed (1), Hamiltonian scaled (2),
/// ordered Schur (3), Newton–Kleinman (4), certified in the original units (5).
fn care_core(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
    names: &Names,
) -> Result<CareCore> {
    let nx = a.nrows();
    let r_sym = sym_part(r);
    let r_llt = r_sym.llt(Side::Lower).map_err(|_| PhsError::NotPd {
        name: names.r.into(),
        eig: sym_eigenvalues(names.r, r)
            .map(|e| e.first().copied().unwrap_or(0.0))
            .unwrap_or(0.0),
        tol: 0.0,
    })?;
    if nx == 0 {
        return Ok(CareCore {
            p: Mat::zeros(0, 0),
            k: Mat::zeros(b.ncols(), 0),
            relative_residual: 0.0,
            margin: f64::INFINITY,
            newton_steps: 0,
        });
    }
    let care = Care {
        a,
        b,
        q,
        r_llt,
        n,
        names,
    };
    let (a_bar, g, q_bar) = remove_cross_term(&care);
    let sc = scale_care(&a_bar, &g, &q_bar)?;
    let sol = schur_solution(&sc, names)?;
    let (p_hat, newton_steps) = newton_kleinman(&care, &sc, sol.p_hat.clone());
    certify_care(&care, &sc, &sol, &p_hat, newton_steps)
}

/// Stabilizing solution of the CARE `Aᵀ P + P A − (P B + N) R⁻¹ (Bᵀ P + Nᵀ) + Q = 0`
/// (`A` n×n, `B` n×m, `Q = Qᵀ` n×n, `R = Rᵀ ≻ 0` m×m, `N` n×m or `None` for 0), by the ordered
/// Schur method on the scaled Hamiltonian with Newton–Kleinman refinement (module docs), and
/// the LQR gain `K`: the control `u = −K x` minimizes `∫ (xᵀ Q x + uᵀ R u + 2 xᵀ N u) dt`.
///
/// Errors: shapes, non-finite entries, `Q`/`R` not symmetric, `R` not positive definite,
/// `(A, B)` not stabilizable or Hamiltonian eigenvalues on the imaginary axis
/// ([`PhsError::Uncontrollable`]), closed loop not Hurwitz, residual above `1e−8`.
pub fn solve_care(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
) -> Result<CareSolution> {
    validate(a, b, q, r, n, &CARE_NAMES, false)?;
    let c = care_core(a, b, q, r, n, &CARE_NAMES)?;
    Ok(CareSolution {
        p: c.p,
        k: c.k,
        relative_residual: c.relative_residual,
        closed_loop_hurwitz_margin: c.margin,
        newton_steps: c.newton_steps,
    })
}

/// LQE observer gain (the paper's LQE alternative to Corollary 1 for `L`):
/// `A_D P + P A_Dᵀ − (P Cᵀ + N̄) R̄⁻¹ (C P + N̄ᵀ) + Q̄ = 0`, `L = (P Cᵀ + N̄) R̄⁻¹`, so that
/// `A_D − L C` is Hurwitz. `A_D` n×n, `C` p×n, `Q̄` n×n, `R̄` p×p, `N̄` n×p (or `None`).
/// Solved as the dual CARE with `A = A_Dᵀ`, `B = Cᵀ`.
pub fn lqe(
    a_d: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    q_bar: MatRef<'_, f64>,
    r_bar: MatRef<'_, f64>,
    n_bar: Option<MatRef<'_, f64>>,
) -> Result<LqeGain> {
    let nx = check_square(LQE_NAMES.a, a_d)?;
    if c.ncols() != nx {
        check_shape(LQE_NAMES.b, c, c.nrows(), nx)?;
    }
    validate(
        a_d.transpose(),
        c.transpose(),
        q_bar,
        r_bar,
        n_bar,
        &LQE_NAMES,
        true,
    )?;
    let s = care_core(
        a_d.transpose(),
        c.transpose(),
        q_bar,
        r_bar,
        n_bar,
        &LQE_NAMES,
    )?;
    Ok(LqeGain {
        l: s.k.transpose().to_owned(),
        p: s.p,
        relative_residual: s.relative_residual,
        error_hurwitz_margin: s.margin,
    })
}
