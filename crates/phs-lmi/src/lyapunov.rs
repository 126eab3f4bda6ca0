//! Dense Lyapunov and Sylvester solvers (Bartels–Stewart on the real Schur form).
//!
//! * [`solve_continuous_lyapunov`] — `A X + X Aᵀ + Q = 0` for Hurwitz `A`; this is the equation
//!   `A_L X + X A_Lᵀ + Q_L = 0` of the constructive design in the proof of Corollary 2.
//! * [`solve_sylvester`] — `A X + X B = C`.
//! * [`real_schur`] — `A = U T Uᵀ`.
//!
//! Method: `A` is first balanced by an exact (power-of-two) diagonal similarity `Ã = D⁻¹ A D`
//! (LAPACK `dgebal`), which leaves the equation invariant under `X̃ = D⁻¹ X D⁻¹`,
//! `Q̃ = D⁻¹ Q D⁻¹`; then `Ã = U T Uᵀ` (`dgees`), `T Y + Y Tᵀ = −Uᵀ Q̃ U` (`dtrsyl`),
//! `X = D U Y Uᵀ D`. The residual is measured in the original units and, when it is not at
//! rounding level, reduced by iterative refinement steps that reuse the Schur factorization.
//! Cost: about `25 n³` flops for the Schur form plus `~10 n³` for the rest.

use faer::{Mat, MatRef};
use phs_core::dense::{check_finite, check_shape, check_square, matmul, max_abs, sym_residual};
use phs_core::{PhsError, Result};

#[path = "dense_solvers/lapack.rs"]
pub(crate) mod lapack_util;

use lapack_util::{balance_scaling, from_col_major, schur, to_col_major, trsyl, SchurOrder};

/// Solution of `A X + X Aᵀ + Q = 0`.
#[derive(Debug, Clone)]
pub struct LyapunovSolution {
    /// The solution `X` (symmetric when `Q` is).
    pub x: Mat<f64>,
    /// `‖A X + X Aᵀ + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F)`, evaluated in the original units.
    pub relative_residual: f64,
}

/// Relative residual below which the refinement stops (a few units of rounding).
const ROUNDING_LEVEL: f64 = 8.0 * f64::EPSILON;
/// Maximum number of iterative-refinement steps.
const MAX_REFINEMENT_STEPS: usize = 3;

/// `diag(l) · M · diag(r)`.
pub(crate) fn diag_scale(m: MatRef<'_, f64>, l: &[f64], r: &[f64]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| l[i] * m[(i, j)] * r[j])
}

/// A balanced real Schur factorization `A = D U T Uᵀ D⁻¹`.
pub(crate) struct BalancedSchur {
    n: usize,
    /// Diagonal of `D` (powers of two).
    d: Vec<f64>,
    /// `1 / d`.
    d_inv: Vec<f64>,
    u: Mat<f64>,
    /// `T` column-major (n×n).
    t: Vec<f64>,
    /// Largest real part of the eigenvalues.
    pub max_real: f64,
}

impl BalancedSchur {
    pub(crate) fn new(a: MatRef<'_, f64>, name: &str) -> Result<Self> {
        let n = a.nrows();
        let d = balance_scaling(a, name)?;
        let d_inv: Vec<f64> = d.iter().map(|v| 1.0 / v).collect();
        let a_bal = diag_scale(a, &d_inv, &d);
        let s = schur(a_bal.as_ref(), SchurOrder::Unordered, name)?;
        let max_real = s.wr.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(Self {
            n,
            d,
            d_inv,
            u: from_col_major(&s.z, n, n),
            t: s.t,
            max_real,
        })
    }

    /// Solves `A X + X Aᵀ + Q = 0` with this factorization of `A`.
    fn solve_lyapunov(&self, q: MatRef<'_, f64>, name: &str) -> Result<Mat<f64>> {
        let n = self.n;
        let q_bal = diag_scale(q, &self.d_inv, &self.d_inv);
        let c = matmul(
            matmul(self.u.transpose(), q_bal.as_ref()).as_ref(),
            self.u.as_ref(),
        );
        let mut rhs = to_col_major(c.as_ref());
        for v in &mut rhs {
            *v = -*v;
        }
        let y = trsyl(&self.t, n, &self.t, n, true, rhs, name)?;
        let y = from_col_major(&y, n, n);
        let x_bal = matmul(
            matmul(self.u.as_ref(), y.as_ref()).as_ref(),
            self.u.transpose(),
        );
        Ok(diag_scale(x_bal.as_ref(), &self.d, &self.d))
    }
}

fn lyapunov_residual(a: MatRef<'_, f64>, x: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Mat<f64> {
    let ax = matmul(a, x);
    let xat = matmul(x, a.transpose());
    Mat::from_fn(a.nrows(), a.nrows(), |i, j| {
        ax[(i, j)] + xat[(i, j)] + q[(i, j)]
    })
}

fn relative(res: f64, denom: f64) -> f64 {
    if denom > 0.0 {
        res / denom
    } else if res == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

fn symmetrize_in_place(x: &mut Mat<f64>) {
    let n = x.nrows();
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
}

/// Iterative refinement of a solution `x` of a linear matrix equation with residual map
/// `residual`: `x ← correct(x, residual(x))` while the relative residual
/// `‖residual(x)‖_F / (scale·‖x‖_F + norm_rhs)` is above [`ROUNDING_LEVEL`], at most
/// [`MAX_REFINEMENT_STEPS`] times; a step that does not halve it ends the refinement and is kept
/// only when it lowers it. Returns `x` and its relative residual.
fn refine(
    mut x: Mat<f64>,
    residual: impl Fn(MatRef<'_, f64>) -> Mat<f64>,
    correct: impl Fn(&Mat<f64>, MatRef<'_, f64>) -> Result<Mat<f64>>,
    scale: f64,
    norm_rhs: f64,
) -> Result<(Mat<f64>, f64)> {
    let rel_of =
        |res: &Mat<f64>, x: &Mat<f64>| relative(res.norm_l2(), scale * x.norm_l2() + norm_rhs);
    let mut res = residual(x.as_ref());
    let mut rel = rel_of(&res, &x);
    for _ in 0..MAX_REFINEMENT_STEPS {
        if rel <= ROUNDING_LEVEL {
            break;
        }
        let x_new = correct(&x, res.as_ref())?;
        let res_new = residual(x_new.as_ref());
        let rel_new = rel_of(&res_new, &x_new);
        if rel_new.is_nan() || rel_new >= 0.5 * rel {
            if rel_new < rel {
                x = x_new;
                rel = rel_new;
            }
            break;
        }
        x = x_new;
        res = res_new;
        rel = rel_new;
    }
    Ok((x, rel))
}

/// Solves the continuous Lyapunov equation `A X + X Aᵀ + Q = 0` (Bartels–Stewart on the real
/// Schur form of the balanced `A`), as needed by the constructive design of Corollary 2
/// (`A_L X + X A_Lᵀ + Q_L = 0`).
///
/// Requires `A` Hurwitz (error [`PhsError::NotHurwitz`] otherwise): then the solution is unique
/// and `X = ∫₀^∞ e^{At} Q e^{Aᵀt} dt`, positive (semi)definite when `Q` is. When `Q` is symmetric
/// the returned `X` is exactly symmetric. Errors: [`PhsError::Shape`], [`PhsError::NonFinite`],
/// [`PhsError::NotHurwitz`], LAPACK failures as [`PhsError::Decomposition`] /
/// [`PhsError::NoConvergence`].
pub fn solve_continuous_lyapunov(
    a: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
) -> Result<LyapunovSolution> {
    let n = check_square("A", a)?;
    check_shape("Q", q, n, n)?;
    check_finite("A", a)?;
    check_finite("Q", q)?;
    if n == 0 {
        return Ok(LyapunovSolution {
            x: Mat::zeros(0, 0),
            relative_residual: 0.0,
        });
    }
    let f = BalancedSchur::new(a, "A")?;
    if f.max_real >= 0.0 {
        return Err(PhsError::NotHurwitz {
            name: "A".into(),
            max_real: f.max_real,
            margin: 0.0,
        });
    }
    lyapunov_with_factor(&f, a, q)
}

/// Lyapunov solve with a given factorization of `A` (Hurwitz already checked), with refinement.
pub(crate) fn lyapunov_with_factor(
    f: &BalancedSchur,
    a: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
) -> Result<LyapunovSolution> {
    let symmetric = sym_residual(q) <= 4.0 * f64::EPSILON * max_abs(q);
    let name = "Lyapunov equation A X + X Aᵀ + Q = 0";
    let mut x = f.solve_lyapunov(q, name)?;
    if symmetric {
        symmetrize_in_place(&mut x);
    }
    let (x, rel) = refine(
        x,
        |x| lyapunov_residual(a, x, q),
        |x, res| {
            let e = f.solve_lyapunov(res, name)?;
            let mut x_new = x + &e;
            if symmetric {
                symmetrize_in_place(&mut x_new);
            }
            Ok(x_new)
        },
        2.0 * a.norm_l2(),
        q.norm_l2(),
    )?;
    check_finite("Lyapunov solution X", x.as_ref())?;
    Ok(LyapunovSolution {
        x,
        relative_residual: rel,
    })
}

/// Solves the Sylvester equation `A X + X B = C` (Bartels–Stewart: real Schur forms of the
/// balanced `A` (m×m) and `B` (n×n), `dtrsyl`, one or more refinement steps).
///
/// The solution is unique iff `λ_i(A) + μ_j(B) ≠ 0` for all eigenvalue pairs; a (numerically)
/// singular equation gives [`PhsError::Invalid`].
pub fn solve_sylvester(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
) -> Result<Mat<f64>> {
    let m = check_square("A", a)?;
    let n = check_square("B", b)?;
    check_shape("C", c, m, n)?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    check_finite("C", c)?;
    if m == 0 || n == 0 {
        return Ok(Mat::zeros(m, n));
    }
    let fa = BalancedSchur::new(a, "A")?;
    let fb = BalancedSchur::new(b, "B")?;
    let name = "Sylvester equation A X + X B = C";
    // A = Dₐ U S Uᵀ Dₐ⁻¹, B = D_b V T Vᵀ D_b⁻¹, X = Dₐ U Y Vᵀ D_b⁻¹ with S Y + Y T = Uᵀ Dₐ⁻¹ C D_b V.
    let solve = |rhs: MatRef<'_, f64>| -> Result<Mat<f64>> {
        let r = diag_scale(rhs, &fa.d_inv, &fb.d);
        let r = matmul(matmul(fa.u.transpose(), r.as_ref()).as_ref(), fb.u.as_ref());
        let y = trsyl(&fa.t, m, &fb.t, n, false, to_col_major(r.as_ref()), name)?;
        let y = from_col_major(&y, m, n);
        let x = matmul(matmul(fa.u.as_ref(), y.as_ref()).as_ref(), fb.u.transpose());
        Ok(diag_scale(x.as_ref(), &fa.d, &fb.d_inv))
    };
    let residual = |x: MatRef<'_, f64>| -> Mat<f64> {
        let ax = matmul(a, x);
        let xb = matmul(x, b);
        Mat::from_fn(m, n, |i, j| c[(i, j)] - ax[(i, j)] - xb[(i, j)])
    };
    let (x, _) = refine(
        solve(c)?,
        residual,
        |x, res| Ok(x + &solve(res)?),
        a.norm_l2() + b.norm_l2(),
        c.norm_l2(),
    )?;
    check_finite("Sylvester solution X", x.as_ref())?;
    Ok(x)
}

/// Real Schur form `A = U T Uᵀ`: `U` orthogonal, `T` quasi-upper-triangular with 1×1 blocks for
/// real eigenvalues and 2×2 blocks (equal diagonal, off-diagonal product < 0) for complex pairs
/// (LAPACK `dgees`, no balancing, no reordering). Returns `(U, T)`.
pub fn real_schur(a: MatRef<'_, f64>) -> Result<(Mat<f64>, Mat<f64>)> {
    let n = check_square("A", a)?;
    check_finite("A", a)?;
    let s = schur(a, SchurOrder::Unordered, "A")?;
    let u = from_col_major(&s.z, n, n);
    let t = Mat::from_fn(n, n, |i, j| if i > j + 1 { 0.0 } else { s.t[i + j * n] });
    Ok((u, t))
}
