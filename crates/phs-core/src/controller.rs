//! The PH controller of eq. (11): a PHS with feedthrough
//!
//! ```text
//! x̂̇ = (J_c − R_c) Q_c x̂ + B_c u_c (+ B r),    y_c = B_cᵀ Q_c x̂ + D_c u_c
//! ```
//!
//! Its passivity properties (Appendix; Corollary 2 (ii)) follow from matrix conditions. With
//! `e = Q_c x̂`, `dH_c/dt = −eᵀR_c e + u_cᵀ(y_c − D_c u_c)`, hence
//!
//! * **ISP** with `δ = λ_min(sym D_c)`: `u_cᵀy_c ≥ dH_c/dt + δ‖u_c‖²`;
//! * **OSP** with `ε = 1/λ_max(N G⁻¹ Nᵀ)`, `G = blkdiag(R_c, sym D_c)`, `N = [B_cᵀ  D_c]`:
//!   `u_cᵀy_c ≥ dH_c/dt + ε‖y_c‖²` (requires `R_c ≻ 0`, `D_c ≻ 0`);
//! * **ZSD**: `u_c = 0` gives `x̂̇ = (J_c − R_c)Q_c x̂`, which is Hurwitz when `R_c ≻ 0`,
//!   `Q_c ≻ 0` (margin: `−max Re λ`).

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::analysis::hurwitz_margin;
use crate::dense::{
    block_diag, check_finite, check_rows, check_shape, check_square, matmul, spd_inverse,
    sym_eig_range, sym_part,
};
use crate::error::{PhsError, Result};
use crate::linear::{check_pd, check_psd, check_skew, StructureTol};

/// A validated PH controller `(J_c, R_c, Q_c, B_c, D_c)` (eq. (11)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PhControllerRaw", into = "PhControllerRaw")]
pub struct PhController {
    jc: Mat<f64>,
    rc: Mat<f64>,
    qc: Mat<f64>,
    bc: Mat<f64>,
    dc: Mat<f64>,
}

/// Unvalidated serde form of a [`PhController`].
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhControllerRaw {
    #[serde(rename = "Jc", with = "crate::serde_mat")]
    /// `J_c`.
    pub jc: Mat<f64>,
    #[serde(rename = "Rc", with = "crate::serde_mat")]
    /// `R_c`.
    pub rc: Mat<f64>,
    #[serde(rename = "Qc", with = "crate::serde_mat")]
    /// `Q_c`.
    pub qc: Mat<f64>,
    #[serde(rename = "Bc", with = "crate::serde_mat")]
    /// `B_c`.
    pub bc: Mat<f64>,
    #[serde(rename = "Dc", with = "crate::serde_mat")]
    /// `D_c`.
    pub dc: Mat<f64>,
}

impl TryFrom<PhControllerRaw> for PhController {
    type Error = PhsError;
    fn try_from(r: PhControllerRaw) -> Result<Self> {
        PhController::new(r.jc, r.rc, r.qc, r.bc, r.dc)
    }
}

impl From<PhController> for PhControllerRaw {
    fn from(c: PhController) -> Self {
        PhControllerRaw {
            jc: c.jc,
            rc: c.rc,
            qc: c.qc,
            bc: c.bc,
            dc: c.dc,
        }
    }
}

/// ISP / OSP / ZSD of a controller, each with its margin (positive = property holds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PassivityReport {
    /// `λ_min(R_c)`.
    pub rc_min_eig: f64,
    /// `λ_min(Q_c)`.
    pub qc_min_eig: f64,
    /// ISP index `δ = λ_min(sym D_c)`.
    pub isp_delta: f64,
    /// OSP index `ε` (0 when `R_c` or `D_c` is not positive definite).
    pub osp_epsilon: f64,
    /// `−max Re λ((J_c − R_c)Q_c)`: positive means the unforced controller is exponentially
    /// stable, hence zero-state detectable.
    pub zsd_hurwitz_margin: f64,
    /// `δ > 0`.
    pub isp: bool,
    /// `ε > 0`.
    pub osp: bool,
    /// Hurwitz margin > 0.
    pub zsd: bool,
}

impl PhController {
    /// Validates and builds a controller: `J_c` skew, `R_c ⪰ 0`, `Q_c ≻ 0`, `B_c` n×m,
    /// `D_c` m×m symmetric.
    pub fn new(
        jc: Mat<f64>,
        rc: Mat<f64>,
        qc: Mat<f64>,
        bc: Mat<f64>,
        dc: Mat<f64>,
    ) -> Result<Self> {
        let tol = StructureTol::default();
        let n = check_square("Jc", jc.as_ref())?;
        check_shape("Rc", rc.as_ref(), n, n)?;
        check_shape("Qc", qc.as_ref(), n, n)?;
        let m = check_rows("Bc", bc.as_ref(), n)?;
        check_shape("Dc", dc.as_ref(), m, m)?;
        for (name, mat) in [
            ("Jc", &jc),
            ("Rc", &rc),
            ("Qc", &qc),
            ("Bc", &bc),
            ("Dc", &dc),
        ] {
            check_finite(name, mat.as_ref())?;
        }
        check_skew("Jc", jc.as_ref(), tol.skew)?;
        check_psd("Rc", rc.as_ref(), tol.sym, tol.psd)?;
        check_pd("Qc", qc.as_ref(), tol.sym, tol.pd)?;
        check_psd("Dc", dc.as_ref(), tol.sym, tol.psd)?;
        Ok(Self {
            jc: crate::dense::skew_part(jc.as_ref()),
            rc: sym_part(rc.as_ref()),
            qc: sym_part(qc.as_ref()),
            bc,
            dc: sym_part(dc.as_ref()),
        })
    }

    /// Controller state dimension.
    pub fn n(&self) -> usize {
        self.jc.nrows()
    }
    /// Port dimension.
    pub fn m(&self) -> usize {
        self.bc.ncols()
    }
    /// `J_c`.
    pub fn jc(&self) -> MatRef<'_, f64> {
        self.jc.as_ref()
    }
    /// `R_c`.
    pub fn rc(&self) -> MatRef<'_, f64> {
        self.rc.as_ref()
    }
    /// `Q_c`.
    pub fn qc(&self) -> MatRef<'_, f64> {
        self.qc.as_ref()
    }
    /// `B_c` (= `L`, Proposition 2).
    pub fn bc(&self) -> MatRef<'_, f64> {
        self.bc.as_ref()
    }
    /// `D_c`.
    pub fn dc(&self) -> MatRef<'_, f64> {
        self.dc.as_ref()
    }
    /// `A_c = (J_c − R_c) Q_c`.
    pub fn a(&self) -> Mat<f64> {
        let jr = &self.jc - &self.rc;
        matmul(jr.as_ref(), self.qc.as_ref())
    }
    /// `K = B_cᵀ Q_c` (Proposition 2).
    pub fn k(&self) -> Mat<f64> {
        matmul(self.bc.transpose(), self.qc.as_ref())
    }

    /// ISP / OSP / ZSD with margins (the ZSD margin `−max Re λ((J_c − R_c)Q_c)` computed here).
    pub fn passivity(&self) -> Result<PassivityReport> {
        let zsd_margin = hurwitz_margin("(Jc - Rc) Qc", self.a().as_ref())?;
        self.passivity_with_zsd_margin(zsd_margin)
    }

    /// ISP / OSP / ZSD (Appendix; Corollary 2 (ii)) with the ZSD margin
    /// `−max Re λ((J_c − R_c)Q_c)` supplied by the caller (e.g. from a certificate's own
    /// eigenvalue computation of `(J_c − R_c)Q_c`): `δ = λ_min(sym D_c)`,
    /// `ε = 1/λ_max(N G⁻¹ Nᵀ)` with `G = blkdiag(R_c, D_c)`, `N = [B_cᵀ D_c]` (0 unless
    /// `R_c ≻ 0` and `D_c ≻ 0`).
    pub fn passivity_with_zsd_margin(&self, zsd_margin: f64) -> Result<PassivityReport> {
        let (rc_min, _) = sym_eig_range("Rc", self.rc.as_ref())?;
        let (qc_min, _) = sym_eig_range("Qc", self.qc.as_ref())?;
        let (dmin, _) = sym_eig_range("Dc", self.dc.as_ref())?;
        let osp_epsilon = if rc_min > 0.0 && dmin > 0.0 {
            let g = block_diag(&[self.rc.as_ref(), self.dc.as_ref()]);
            let ginv = spd_inverse("blkdiag(Rc, Dc)", g.as_ref())?;
            let n = self.n();
            let m = self.m();
            let nmat = Mat::from_fn(m, n + m, |i, j| {
                if j < n {
                    self.bc[(j, i)]
                } else {
                    self.dc[(i, j - n)]
                }
            });
            let ngn = matmul(
                matmul(nmat.as_ref(), ginv.as_ref()).as_ref(),
                nmat.transpose(),
            );
            let (_, lmax) = sym_eig_range("N G⁻¹ Nᵀ", ngn.as_ref())?;
            if lmax > 0.0 {
                1.0 / lmax
            } else {
                f64::INFINITY
            }
        } else {
            0.0
        };
        Ok(PassivityReport {
            rc_min_eig: rc_min,
            qc_min_eig: qc_min,
            isp_delta: dmin,
            osp_epsilon,
            zsd_hurwitz_margin: zsd_margin,
            isp: dmin > 0.0,
            osp: osp_epsilon > 0.0,
            zsd: zsd_margin > 0.0,
        })
    }
}
