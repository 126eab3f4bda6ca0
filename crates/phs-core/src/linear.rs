//! The linear PHS of eq. (1): `ẋ = (J − R)Qx + Bu`, `y = BᵀQx`, `H(x) = ½ xᵀQx`.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::dense::{
    check_finite, check_rows, check_shape, check_square, matmul, max_abs, numerical_rank,
    shape_error, skew_residual, sym_eig_range, sym_residual, RELTOL,
};
use crate::error::{PhsError, Result};

/// Tolerances of the structural checks, relative to the norms of the matrices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StructureTol {
    /// `‖J + Jᵀ‖_max ≤ skew · max(1e-300, ‖J‖_max)`.
    pub skew: f64,
    /// `‖M − Mᵀ‖_max ≤ sym · ‖M‖_max` for R and Q.
    pub sym: f64,
    /// `λ_min(R) ≥ −psd · ‖R‖_max`.
    pub psd: f64,
    /// `λ_min(Q) > pd · λ_max(Q)`.
    pub pd: f64,
    /// `σ_min(B) > rank · σ_max(B)`.
    pub rank: f64,
}

impl Default for StructureTol {
    fn default() -> Self {
        Self {
            skew: RELTOL,
            sym: RELTOL,
            psd: 1e-9,
            pd: 1e-13,
            rank: 1e-12,
        }
    }
}

/// A validated linear port-Hamiltonian system (eq. (1)).
///
/// Invariants (checked by [`LinearPhs::new`]): `J` is `n×n` and `J = −Jᵀ`; `R = Rᵀ ⪰ 0`;
/// `Q = Qᵀ ≻ 0`; `B` is `n×m` with `rank B = m`; every entry finite. `J` and `R` are stored
/// exactly skew / symmetric (the rounding-level asymmetry accepted by the check is removed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LinearPhsRaw", into = "LinearPhsRaw")]
pub struct LinearPhs {
    j: Mat<f64>,
    r: Mat<f64>,
    q: Mat<f64>,
    b: Mat<f64>,
}

/// The unvalidated serde form of a [`LinearPhs`] (`{"J": …, "R": …, "Q": …, "B": …}`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearPhsRaw {
    #[serde(rename = "J", with = "crate::serde_mat")]
    /// `J` (unvalidated).
    pub j: Mat<f64>,
    #[serde(rename = "R", with = "crate::serde_mat")]
    /// `R` (unvalidated).
    pub r: Mat<f64>,
    #[serde(rename = "Q", with = "crate::serde_mat")]
    /// `Q` (unvalidated).
    pub q: Mat<f64>,
    #[serde(rename = "B", with = "crate::serde_mat")]
    /// `B` (unvalidated).
    pub b: Mat<f64>,
}

impl TryFrom<LinearPhsRaw> for LinearPhs {
    type Error = PhsError;
    fn try_from(r: LinearPhsRaw) -> Result<Self> {
        LinearPhs::new(r.j, r.r, r.q, r.b)
    }
}

impl From<LinearPhs> for LinearPhsRaw {
    fn from(p: LinearPhs) -> Self {
        LinearPhsRaw {
            j: p.j,
            r: p.r,
            q: p.q,
            b: p.b,
        }
    }
}

/// Checks `M = −Mᵀ` to a tolerance relative to `‖M‖_max`.
pub fn check_skew(name: &str, m: MatRef<'_, f64>, rtol: f64) -> Result<()> {
    check_square(name, m)?;
    let res = skew_residual(m);
    let tol = rtol * max_abs(m).max(1e-300);
    if res > tol {
        return Err(PhsError::NotSkew {
            name: name.into(),
            residual: res,
            tol,
        });
    }
    Ok(())
}

/// Checks `M = Mᵀ` to a tolerance relative to `‖M‖_max`.
pub fn check_symmetric(name: &str, m: MatRef<'_, f64>, rtol: f64) -> Result<()> {
    check_square(name, m)?;
    let res = sym_residual(m);
    let tol = rtol * max_abs(m).max(1e-300);
    if res > tol {
        return Err(PhsError::NotSymmetric {
            name: name.into(),
            residual: res,
            tol,
        });
    }
    Ok(())
}

/// Checks `M = Mᵀ ⪰ 0`: `λ_min ≥ −rtol · ‖M‖_max`. Returns `λ_min`.
pub fn check_psd(name: &str, m: MatRef<'_, f64>, sym_rtol: f64, rtol: f64) -> Result<f64> {
    check_symmetric(name, m, sym_rtol)?;
    let (lmin, _) = sym_eig_range(name, m)?;
    let tol = rtol * max_abs(m);
    if m.nrows() > 0 && lmin < -tol {
        return Err(PhsError::NotPsd {
            name: name.into(),
            eig: lmin,
            tol,
        });
    }
    Ok(lmin)
}

/// Checks `M = Mᵀ ≻ 0`: `λ_min > rtol · λ_max`. Returns `(λ_min, λ_max)`.
pub fn check_pd(name: &str, m: MatRef<'_, f64>, sym_rtol: f64, rtol: f64) -> Result<(f64, f64)> {
    check_symmetric(name, m, sym_rtol)?;
    let (lmin, lmax) = sym_eig_range(name, m)?;
    let tol = rtol * lmax.abs();
    if m.nrows() > 0 && !(lmin > tol) {
        return Err(PhsError::NotPd {
            name: name.into(),
            eig: lmin,
            tol,
        });
    }
    Ok((lmin, lmax))
}

impl LinearPhs {
    /// Validates and builds `(J, R, Q, B)` with the default [`StructureTol`].
    pub fn new(j: Mat<f64>, r: Mat<f64>, q: Mat<f64>, b: Mat<f64>) -> Result<Self> {
        Self::with_tol(j, r, q, b, StructureTol::default())
    }

    /// Validates and builds `(J, R, Q, B)` with explicit tolerances.
    pub fn with_tol(
        j: Mat<f64>,
        r: Mat<f64>,
        q: Mat<f64>,
        b: Mat<f64>,
        tol: StructureTol,
    ) -> Result<Self> {
        let n = check_square("J", j.as_ref())?;
        check_shape("R", r.as_ref(), n, n)?;
        check_shape("Q", q.as_ref(), n, n)?;
        let m = check_rows("B", b.as_ref(), n)?;
        if m == 0 || m > n {
            return Err(shape_error(
                "B",
                b.as_ref(),
                format!("{n}×m with 1 ≤ m ≤ {n}"),
            ));
        }
        for (name, mat) in [("J", &j), ("R", &r), ("Q", &q), ("B", &b)] {
            check_finite(name, mat.as_ref())?;
        }
        check_skew("J", j.as_ref(), tol.skew)?;
        check_psd("R", r.as_ref(), tol.sym, tol.psd)?;
        check_pd("Q", q.as_ref(), tol.sym, tol.pd)?;
        let (rank, ratio) = numerical_rank("B", b.as_ref(), tol.rank)?;
        if rank < m {
            return Err(PhsError::RankDeficient {
                name: "B".into(),
                rank,
                expected: m,
                ratio,
            });
        }
        let j = crate::dense::skew_part(j.as_ref());
        let r = crate::dense::sym_part(r.as_ref());
        let q = crate::dense::sym_part(q.as_ref());
        Ok(Self { j, r, q, b })
    }

    /// State dimension `n`.
    pub fn n(&self) -> usize {
        self.j.nrows()
    }
    /// Input dimension `m`.
    pub fn m(&self) -> usize {
        self.b.ncols()
    }
    /// Structure matrix `J = −Jᵀ`.
    pub fn j(&self) -> MatRef<'_, f64> {
        self.j.as_ref()
    }
    /// Dissipation `R = Rᵀ ⪰ 0`.
    pub fn r(&self) -> MatRef<'_, f64> {
        self.r.as_ref()
    }
    /// Energy matrix `Q = Qᵀ ≻ 0`.
    pub fn q(&self) -> MatRef<'_, f64> {
        self.q.as_ref()
    }
    /// Input matrix `B`.
    pub fn b(&self) -> MatRef<'_, f64> {
        self.b.as_ref()
    }
    /// `A = (J − R)Q`.
    pub fn a(&self) -> Mat<f64> {
        let jr = &self.j - &self.r;
        matmul(jr.as_ref(), self.q.as_ref())
    }
    /// `C = BᵀQ` (the collocated output).
    pub fn c(&self) -> Mat<f64> {
        matmul(self.b.transpose(), self.q.as_ref())
    }
    /// `H(x) = ½ xᵀQx`.
    pub fn hamiltonian(&self, x: &[f64]) -> f64 {
        let n = self.n();
        assert_eq!(x.len(), n, "state length");
        let mut h = 0.0;
        for (j, xj) in x.iter().enumerate() {
            let s: f64 = x
                .iter()
                .enumerate()
                .map(|(i, xi)| self.q[(i, j)] * xi)
                .sum();
            h += xj * s;
        }
        0.5 * h
    }
    /// Power balance `dH/dt = −(Qx)ᵀR(Qx) + uᵀy`, returned as `(dissipated ≥ 0, supplied)`
    /// with `dH/dt = supplied − dissipated`.
    pub fn power_balance(&self, x: &[f64], u: &[f64]) -> (f64, f64) {
        let n = self.n();
        let e: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k| self.q[(i, k)] * x[k]).sum())
            .collect();
        let mut diss = 0.0;
        for i in 0..n {
            for k in 0..n {
                diss += e[i] * self.r[(i, k)] * e[k];
            }
        }
        let y: Vec<f64> = (0..self.m())
            .map(|j| (0..n).map(|i| self.b[(i, j)] * e[i]).sum())
            .collect();
        let sup = u.iter().zip(&y).map(|(a, b)| a * b).sum();
        (diss, sup)
    }

    /// Controllability of `(A, B)` and observability of `(A, C)`, `A = (J − R)Q`, `C = BᵀQ`, by
    /// the orthogonal staircase reduction ([`crate::analysis::controllability`], default
    /// tolerances). The paper assumes both (Section II).
    ///
    /// Returns `(controllability report, observability report)`, or
    /// [`PhsError::Uncontrollable`] naming the pair (`A, B` / `A, C`), the property and the
    /// dimension reached.
    pub fn check_controllable_observable(
        &self,
    ) -> Result<(
        crate::analysis::ControllabilityReport,
        crate::analysis::ObservabilityReport,
    )> {
        let a = self.a();
        let ctrb = crate::analysis::controllability(a.as_ref(), self.b.as_ref())?;
        crate::analysis::require(&ctrb, "A, B", "controllable")?;
        let c = self.c();
        let obsv = crate::analysis::observability(a.as_ref(), c.as_ref())?;
        crate::analysis::require(&obsv, "A, C", "observable")?;
        Ok((ctrb, obsv))
    }
}
