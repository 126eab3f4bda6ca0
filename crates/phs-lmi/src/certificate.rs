//! Solver-independent certificates, recomputed in `f64` from the returned design only.
//!
//! * **Matching** (eq. (12) for the controller, eq. (9) for the dual observer):
//!   `‖A_D − LC − BK − (J_c − R_c)Q_c‖_F / ‖A_D‖_F`, in the original units and — because a
//!   plant spanning `1e−11 … 1e10` makes the original-unit norm blind to its small entries —
//!   also in the balanced coordinates `x = Tz` of [`crate::scaling`] (`T⁻¹(·)T / ‖T⁻¹A_DT‖`).
//! * **Bounds**: for every `L ⪯ G ⪯ U` the extreme eigenvalues of `G − L` and `U − G` (in the
//!   original units) and the **relative margin** of each side measured in the metric of the
//!   bound it protects: `λ_min(V⁻¹(G − L)V⁻ᵀ)` with `L = VVᵀ` and `λ_min(V⁻¹(U − G)V⁻ᵀ)` with
//!   `U = VVᵀ` (the width `W = U − L` replaces a singular bound, e.g. `Γ₁ = 0`). It is
//!   invariant under every congruence of the state, and honest for boxes spanning many
//!   decades: `Q_c ⪰ Δ₁` with `Δ₁ = 0.83 I` is judged relative to `Δ₁`, not to
//!   `W = Δ₂ − Δ₁ = 10¹⁰ I` (which would accept `Q_c = Δ₁ − 10³ I`). A non-strict bound passes
//!   when the relative margin is `≥ −tol.bound` (`G ⪰ (1 − tol)L`), a strict one (`≺`, `≻`)
//!   when it is `> 0`.
//! * **Hurwitz margins** `−max Re λ` of `A_D − LC`, of the controller `(J_c − R_c)Q_c` and of
//!   the linear closed loop of Proposition 2 (`u = r − y_c`, `u_c = y`, `r = 0`):
//!   `[ẋ; x̂̇] = [[A_D, −BK], [LC, (J_c − R_c)Q_c]] [x; x̂]` (with `y_c = B_cᵀQ_c x̂ + D_c y`,
//!   `u = −Kx̂ − D_cCx`, so `A − BD_cC = A_D` appears in the plant block). Each must exceed
//!   [`HURWITZ_REL_MARGIN`]` = 10⁻¹²` times the spectral radius (a smaller margin is rounding).
//! * `J_c` skew (`‖J_c + J_cᵀ‖_F/‖J_c‖_F ≤ tol.matching`), `Q_c X = I`, and ISP / OSP / ZSD
//!   with the formulas of [`phs_core::PhController::passivity`] (ZSD margin shared with the
//!   Hurwitz check of `(J_c − R_c)Q_c`). Eigenvalues of general matrices by LAPACK `dgeev`.
//! * **Pole placement**: the eigenvalues of `A_D − LC` matched to the requested poles, within
//!   `pole_tol` (relative), and `A_D − LC` Hurwitz.
//!
//! A failing check makes the design an error ([`crate::LmiError::Certificate`]) naming each
//! failed check, its value and its tolerance.

use faer::{Mat, MatRef};
use phs_core::dense::{matmul, sym_eig_range, sym_part};
use phs_core::{PassivityReport, PhController};
use serde::{Deserialize, Serialize};

use crate::error::{Ctx, LmiError, LmiResult};
use crate::normalize::{inv_chol_factor, margin_metric};
use crate::placement::{format_pole, match_poles, PlaceParams, Placement, PoleCheck};
use crate::scaling::{recip, scale};

/// Certificate tolerances (all relative).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CertTol {
    /// Matching residuals, skewness and `QX = I` residuals.
    pub matching: f64,
    /// Non-strict bounds: relative margin `≥ −bound`.
    pub bound: f64,
}

impl Default for CertTol {
    fn default() -> Self {
        Self {
            matching: 1e-8,
            bound: 1e-7,
        }
    }
}

/// One bound `lower ⪯ G` or `G ⪯ upper`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundCheck {
    /// E.g. `"Qc - Delta1"`.
    pub name: String,
    /// `λ_min` of the difference, original units.
    pub min_eig: f64,
    /// `λ_max` of the difference, original units.
    pub max_eig: f64,
    /// `λ_min(V⁻¹ F V⁻ᵀ)` with `VVᵀ` the protected bound (or the width when the bound is
    /// singular; `λ_min/λ_max` without a metric).
    pub relative_margin: f64,
    /// Strict inequality (`> 0` required).
    pub strict: bool,
    /// Passed.
    pub pass: bool,
}

/// One Hurwitz margin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HurwitzCheck {
    /// E.g. `"A_D - L C"`.
    pub name: String,
    /// `−max Re λ` (> [`HURWITZ_REL_MARGIN`]` · spectral_radius` required).
    pub margin: f64,
    /// Spectral radius, for scale.
    pub spectral_radius: f64,
    /// The slowest mode `[re, im]` (the eigenvalue with the largest real part).
    #[serde(default)]
    pub slowest_mode: [f64; 2],
    /// Passed.
    pub pass: bool,
}

/// Smallest accepted Hurwitz margin relative to the spectral radius, `−max Re λ > 10⁻¹² ρ`.
///
/// A computed eigenvalue of `A` carries an error of order `ε‖A‖` times its condition number
/// (`ε ≈ 2.2·10⁻¹⁶`), so a margin below `≈ 10³ε ρ` cannot be told apart from a mode on the
/// imaginary axis: a design built on it (e.g. Corollary 2, whose LMIs degenerate as `A_L`
/// approaches the axis) hinges on rounding. Measured margins of the shipped designs are
/// `≥ 10⁻⁸ ρ`.
pub const HURWITZ_REL_MARGIN: f64 = 1e-12;

/// Certificate of an observer gain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObserverCertificate {
    /// `"Corollary 1 (dual)"`, `"LQE"` or `"pole placement"`.
    pub method: String,
    /// `‖A_Dᵀ − CᵀLᵀ − (J_d − R_d)Q_d‖_F/‖A_D‖_F` (Corollary 1 only).
    pub matching_residual: Option<f64>,
    /// The same in balanced coordinates.
    pub matching_residual_scaled: Option<f64>,
    /// `‖Q_d X − I‖_F/√n` in balanced coordinates.
    pub qx_identity_residual: Option<f64>,
    /// `‖J_d + J_dᵀ‖_F/‖J_d‖_F`.
    pub jd_skew_residual: Option<f64>,
    /// `Λ₁ ≺ Q_d ≺ Λ₂`, `Ξ₁ ⪯ M ⪯ Ξ₂`, `R_d ≻ 0`.
    pub bounds: Vec<BoundCheck>,
    /// `A_D − LC` Hurwitz.
    pub error_dynamics: HurwitzCheck,
    /// Relative residual of the Riccati equation (LQE only), as reported by the solver and
    /// recomputed here.
    pub riccati_residual: Option<f64>,
    /// Requested and achieved poles, their distances and the eigenvector conditioning (pole
    /// placement only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PoleCheck>,
    /// Tolerances used.
    pub tolerances: CertTol,
    /// All checks passed.
    pub pass: bool,
    /// Failed checks.
    pub failures: Vec<String>,
}

/// Certificate of a PH controller (Corollary 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeedbackCertificate {
    /// `"Corollary 2 (SDP)"`, `"Corollary 2 (constructive)"`, …
    pub method: String,
    /// `‖A_D − LC − BK − (J_c − R_c)Q_c‖_F/‖A_D‖_F` (eq. (12)).
    pub matching_residual: f64,
    /// The same in balanced coordinates.
    pub matching_residual_scaled: f64,
    /// `‖K − B_cᵀQ_c‖_F/‖K‖_F`.
    pub k_residual: f64,
    /// `‖Q_c X − I‖_F/√n` in balanced coordinates.
    pub qx_identity_residual: f64,
    /// `‖J_c + J_cᵀ‖_F/‖J_c‖_F` of the computed `J_c`.
    pub jc_skew_residual: f64,
    /// `Γ₁ ⪯ R_c ⪯ Γ₂`, `Δ₁ ⪯ Q_c ⪯ Δ₂`.
    pub bounds: Vec<BoundCheck>,
    /// `A_D − LC`, controller, closed loop.
    pub hurwitz: Vec<HurwitzCheck>,
    /// ISP / OSP / ZSD of the controller.
    pub passivity: PassivityReport,
    /// Tolerances used.
    pub tolerances: CertTol,
    /// All checks passed.
    pub pass: bool,
    /// Failed checks.
    pub failures: Vec<String>,
}

fn rel(num: f64, den: f64) -> f64 {
    if den > 0.0 {
        num / den
    } else {
        num
    }
}

/// Bound check of `f ⪰ 0` (strict or not) relative to the width `w ≻ 0` (if given).
pub fn bound_check(
    name: &str,
    f: MatRef<'_, f64>,
    w: Option<MatRef<'_, f64>>,
    strict: bool,
    tol: &CertTol,
) -> LmiResult<BoundCheck> {
    let (min_eig, max_eig) = sym_eig_range(name, f).ctx(name)?;
    let relative_margin = match w {
        Some(w) => {
            let vinv = inv_chol_factor(&format!("width of {name}"), w)?;
            let g = phs_core::dense::matmul3(vinv.as_ref(), f, vinv.transpose());
            sym_eig_range(name, g.as_ref()).ctx(name)?.0
        }
        None => rel(min_eig, max_eig.abs()),
    };
    let pass = if strict {
        relative_margin > 0.0
    } else {
        relative_margin >= -tol.bound
    };
    Ok(BoundCheck {
        name: name.into(),
        min_eig,
        max_eig,
        relative_margin,
        strict,
        pass,
    })
}

/// A pair of bounds `lower ⪯ G ⪯ upper` of the design parameters (`Λ₁, Λ₂`, `Ξ₁, Ξ₂`,
/// `Γ₁, Γ₂`, `Δ₁, Δ₂`), named by its letter: `"Lambda"` for `Lambda1`, `Lambda2`.
#[derive(Debug, Clone, Copy)]
pub struct BoundPair<'a> {
    /// The letter, e.g. `"Lambda"`.
    pub name: &'a str,
    /// The lower bound (`…1`).
    pub lower: MatRef<'a, f64>,
    /// The upper bound (`…2`).
    pub upper: MatRef<'a, f64>,
}

/// The two checks of `lower ⪯ G ⪯ upper` (strict: `≺`), named `"G - Lambda1"` and
/// `"Lambda2 - G"` (for `bounds.name = "Lambda"`): each side's relative margin in the metric of
/// the bound it protects, with the width `upper − lower` (see the module docs).
fn two_sided_bound(
    (g_name, g): (&str, MatRef<'_, f64>),
    bounds: BoundPair<'_>,
    strict: bool,
    tol: &CertTol,
) -> LmiResult<[BoundCheck; 2]> {
    let BoundPair { name, lower, upper } = bounds;
    let width = upper.to_owned() - lower;
    let below = bound_check(
        &format!("{g_name} - {name}1"),
        (g.to_owned() - lower).as_ref(),
        Some(margin_metric(&lower.to_owned(), &width).as_ref()),
        strict,
        tol,
    )?;
    let above = bound_check(
        &format!("{name}2 - {g_name}"),
        (upper.to_owned() - g).as_ref(),
        Some(margin_metric(&upper.to_owned(), &width).as_ref()),
        strict,
        tol,
    )?;
    Ok([below, above])
}

/// All eigenvalues of a general real matrix, `(re, im)`, by LAPACK `dgeev` without
/// eigenvectors (balancing + Hessenberg + multishift QR; about 3× faster than faer's
/// eigenvalue routine at n = 800, the closed loop of the n = 400 constructive design).
/// The general eigenvalue routine of the design layer (the CARE's closed-loop check and the
/// pole-placement diagnostics call the same `dgeev` wrapper); `phs_core::dense::eigenvalues`
/// (faer) serves the crates that do not link LAPACK.
pub fn eigenvalues(name: &str, a: MatRef<'_, f64>) -> LmiResult<Vec<(f64, f64)>> {
    phs_core::dense::check_square(name, a).ctx(name)?;
    phs_core::dense::check_finite(name, a).ctx(name)?;
    crate::lyapunov::lapack_util::eigenvalues(a, name).ctx(name)
}

/// Hurwitz margin `−max Re λ` (LAPACK [`eigenvalues`]).
pub fn hurwitz_margin(name: &str, a: MatRef<'_, f64>) -> LmiResult<f64> {
    let ev = eigenvalues(name, a)?;
    Ok(-ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max))
}

/// Hurwitz margin, spectral radius and slowest mode; passes when the margin exceeds
/// [`HURWITZ_REL_MARGIN`] times the spectral radius.
pub fn hurwitz_check(name: &str, a: MatRef<'_, f64>) -> LmiResult<HurwitzCheck> {
    let ev = eigenvalues(name, a)?;
    let slowest = ev
        .iter()
        .cloned()
        .max_by(|x, y| x.0.total_cmp(&y.0).then(y.1.abs().total_cmp(&x.1.abs())))
        .unwrap_or((f64::NEG_INFINITY, 0.0));
    let margin = -slowest.0;
    let spectral_radius = ev.iter().map(|e| e.0.hypot(e.1)).fold(0.0, f64::max);
    Ok(HurwitzCheck {
        name: name.into(),
        margin,
        spectral_radius,
        slowest_mode: [slowest.0, slowest.1.abs()],
        pass: margin > HURWITZ_REL_MARGIN * spectral_radius,
    })
}

/// The failure message of a Hurwitz check: the slowest mode, its margin and the margin
/// relative to the spectral radius.
pub fn hurwitz_failure(h: &HurwitzCheck) -> String {
    format!(
        "{} is not Hurwitz with a margin above rounding: slowest mode λ = {}, margin −Re λ = \
         {:.4e} = {:.3e} of the spectral radius {:.3e} (required > {:.0e})",
        h.name,
        format_pole(h.slowest_mode[0], h.slowest_mode[1]),
        h.margin,
        h.margin / h.spectral_radius,
        h.spectral_radius,
        HURWITZ_REL_MARGIN
    )
}

/// The error of a failed Hurwitz pre-check: [`LmiError::Marginal`] when the slowest mode is
/// within rounding of the imaginary axis (`|Re λ| ≤ 10⁻¹²ρ`), else a
/// [`phs_core::PhsError::NotHurwitz`] naming `max Re λ`.
pub fn hurwitz_error(context: &str, h: &HurwitzCheck, hint: &str) -> LmiError {
    let rho = h.spectral_radius;
    if h.margin > -HURWITZ_REL_MARGIN * rho {
        LmiError::Marginal {
            matrix: h.name.clone(),
            mode: format_pole(h.slowest_mode[0], h.slowest_mode[1]),
            margin: h.margin,
            relative: h.margin / rho,
            spectral_radius: rho,
            required: HURWITZ_REL_MARGIN,
            hint: hint.into(),
        }
    } else {
        LmiError::model(
            context,
            phs_core::PhsError::NotHurwitz {
                name: h.name.clone(),
                max_real: -h.margin,
                margin: HURWITZ_REL_MARGIN * rho,
            },
        )
    }
}

fn bound_failures(bounds: &[BoundCheck], tol: &CertTol, out: &mut Vec<String>) {
    for b in bounds {
        if !b.pass {
            out.push(format!(
                "{} {}: relative margin {:.4e} {} (λ_min = {:.4e})",
                b.name,
                if b.strict { "≻ 0" } else { "⪰ 0" },
                b.relative_margin,
                if b.strict {
                    "≤ 0".to_string()
                } else {
                    format!("< −{:.1e}", tol.bound)
                },
                b.min_eig
            ));
        }
    }
}

/// The linear closed loop of Proposition 2: `[[A_D, −BK], [LC, A_c]]`.
pub fn closed_loop_matrix(
    a_d: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    k: MatRef<'_, f64>,
    a_c: MatRef<'_, f64>,
) -> Mat<f64> {
    let n = a_d.nrows();
    let nc = a_c.nrows();
    let bk = matmul(b, k);
    let lc = matmul(l, c);
    Mat::from_fn(n + nc, n + nc, |i, j| match (i < n, j < n) {
        (true, true) => a_d[(i, j)],
        (true, false) => -bk[(i, j - n)],
        (false, true) => lc[(i - n, j)],
        (false, false) => a_c[(i - n, j - n)],
    })
}

/// Inputs of the Corollary 1 observer certificate (all in original units).
pub struct ObserverLmiInputs<'a> {
    /// `A_D = A − BD_cC`.
    pub a_d: MatRef<'a, f64>,
    /// `C = BᵀQ`.
    pub c: MatRef<'a, f64>,
    /// Observer gain.
    pub l: MatRef<'a, f64>,
    /// Dual PHS: `(J_d − R_d)Q_d = A_Dᵀ − CᵀLᵀ`.
    pub jd: MatRef<'a, f64>,
    /// `R_d`.
    pub rd: MatRef<'a, f64>,
    /// `Q_d`.
    pub qd: MatRef<'a, f64>,
    /// `X = Q_d⁻¹`.
    pub x: MatRef<'a, f64>,
    /// The annihilator used (`B⊥Cᵀ = 0`).
    pub b_perp: MatRef<'a, f64>,
    /// `Λ₁ ≺ Q_d ≺ Λ₂`.
    pub lambda: BoundPair<'a>,
    /// `Ξ₁ ⪯ M ⪯ Ξ₂`.
    pub xi: BoundPair<'a>,
    /// Balancing `d` (`x = diag(d) z`) for the scale-aware residuals.
    pub d: &'a [f64],
}

/// `λ_min` of the Jacobi-scaled `T R_d Tᵀ`, `T = [B⊥; C]` (see [`certify_observer_lmi`]);
/// `None` when a diagonal entry is not positive (the test is then inconclusive and the direct
/// one stands).
fn congruence_rd_margin(inp: &ObserverLmiInputs<'_>) -> LmiResult<Option<f64>> {
    let (n, m) = (inp.a_d.nrows(), inp.c.nrows());
    let k = inp.b_perp.nrows();
    if k + m != n {
        return Ok(None);
    }
    let bpct = matmul(inp.b_perp, inp.c.transpose()); // ≈ 0
    let cct = matmul(inp.c, inp.c.transpose());
    let lt = inp.l.transpose();
    // T G = [B⊥A_Dᵀ − (B⊥Cᵀ)Lᵀ; C A_Dᵀ − (CCᵀ)Lᵀ].
    let top = matmul(inp.b_perp, inp.a_d.transpose()) - matmul(bpct.as_ref(), lt);
    let bot = matmul(inp.c, inp.a_d.transpose()) - matmul(cct.as_ref(), lt);
    let tg = Mat::from_fn(
        n,
        n,
        |i, j| if i < k { top[(i, j)] } else { bot[(i - k, j)] },
    );
    let t = Mat::from_fn(n, n, |i, j| {
        if i < k {
            inp.b_perp[(i, j)]
        } else {
            inp.c[(i - k, j)]
        }
    });
    let w = phs_core::dense::matmul3(tg.as_ref(), inp.x, t.transpose());
    let z = Mat::from_fn(n, n, |i, j| -0.5 * (w[(i, j)] + w[(j, i)]));
    if (0..n).any(|i| !(z[(i, i)] > 0.0)) {
        return Ok(None);
    }
    let s: Vec<f64> = (0..n).map(|i| 1.0 / z[(i, i)].sqrt()).collect();
    let zs = Mat::from_fn(n, n, |i, j| s[i] * z[(i, j)] * s[j]);
    Ok(Some(
        sym_eig_range("T R_d Tᵀ (Jacobi-scaled)", zs.as_ref())
            .ctx("observer certificate")?
            .0,
    ))
}

/// Certificate of a Corollary 1 (dual) observer design.
pub fn certify_observer_lmi(
    inp: &ObserverLmiInputs<'_>,
    tol: &CertTol,
) -> LmiResult<ObserverCertificate> {
    let n = inp.a_d.nrows();
    let ctx = "observer certificate";
    let adt = inp.a_d.transpose().to_owned();
    let jr = inp.jd.to_owned() - inp.rd;
    let res = &adt - matmul(inp.c.transpose(), inp.l.transpose()) - matmul(jr.as_ref(), inp.qd);
    let matching = rel(res.norm_l2(), inp.a_d.norm_l2());
    // Balanced coordinates of the dual (primal-form) problem: T_p = T⁻¹.
    let di = recip(inp.d);
    let res_z = scale(res.as_ref(), inp.d, &di);
    let adt_z = scale(adt.as_ref(), inp.d, &di);
    let matching_z = rel(res_z.norm_l2(), adt_z.norm_l2());
    // Q_d X = I in balanced coordinates: Q_dz X_z = T⁻¹ Q_d X T.
    let qx = matmul(inp.qd, inp.x);
    let qx_z = scale(qx.as_ref(), &di, inp.d) - Mat::<f64>::identity(n, n);
    let qx_res = qx_z.norm_l2() / (n as f64).sqrt();
    let jd_skew = rel(
        (inp.jd.to_owned() + inp.jd.transpose()).norm_l2(),
        inp.jd.norm_l2(),
    );
    let mut bounds = Vec::new();
    bounds.extend(two_sided_bound(("Qd", inp.qd), inp.lambda, true, tol)?);
    // M = −(E⊥XB⊥ᵀ + B⊥XE⊥ᵀ), E⊥ = B⊥A_Dᵀ (dual of eq. (12)); T R_d Tᵀ = blkdiag(M/2, γCCᵀ).
    let e = matmul(inp.b_perp, adt.as_ref());
    let exb = phs_core::dense::matmul3(e.as_ref(), inp.x, inp.b_perp.transpose());
    let m = -(exb.clone() + exb.transpose());
    bounds.extend(two_sided_bound(("M", m.as_ref()), inp.xi, false, tol)?);
    // R_d ≻ 0, judged in balanced coordinates (R_dz = T R_d T) where it is well scaled.
    let rd_z = scale(inp.rd, &di, &di);
    let mut rdc = bound_check("Rd", rd_z.as_ref(), None, true, tol)?;
    if !rdc.pass {
        // On badly scaled plants (the MEMS: ‖R_d‖ ~ γ‖C‖² ~ 1e13 while M/2 ~ 1) the smallest
        // eigenvalue of the stored R_d is below its own rounding level, so a direct test can
        // neither confirm nor refute R_d ≻ 0. Use the congruence of Corollary 1 instead:
        // R_d ≻ 0 ⇔ T R_d Tᵀ ≻ 0 for T = [B⊥; C] (nonsingular since B⊥Cᵀ = 0, B⊥ full rank),
        // where T R_d Tᵀ = −sym(T G X Tᵀ), G = A_Dᵀ − CᵀLᵀ (R_d = −sym(G X) by definition),
        // evaluated with B⊥Cᵀ and CCᵀ formed first so that the L-terms do not cancel, and
        // judged after Jacobi scaling.
        if let Some(m) = congruence_rd_margin(inp)? {
            rdc.relative_margin = m;
            rdc.pass = m > 0.0;
            rdc.name = "Rd (via T R_d Tᵀ, T = [B⊥; C])".into();
        }
    }
    let (rmin, rmax) = sym_eig_range("Rd", inp.rd).ctx(ctx)?;
    rdc.min_eig = rmin;
    rdc.max_eig = rmax;
    bounds.push(rdc);
    let al = inp.a_d.to_owned() - matmul(inp.l, inp.c);
    let error_dynamics = hurwitz_check("A_D - L C", al.as_ref())?;
    let mut failures = Vec::new();
    for (name, v) in [
        ("matching residual (eq. 9, dual)", matching),
        ("matching residual in balanced coordinates", matching_z),
        ("Q_d X − I (balanced)", qx_res),
        ("J_d skewness", jd_skew),
    ] {
        if !(v <= tol.matching) {
            failures.push(format!("{name} = {v:.3e} > {:.1e}", tol.matching));
        }
    }
    bound_failures(&bounds, tol, &mut failures);
    if !error_dynamics.pass {
        failures.push(hurwitz_failure(&error_dynamics));
    }
    Ok(ObserverCertificate {
        method: "Corollary 1 (dual)".into(),
        matching_residual: Some(matching),
        matching_residual_scaled: Some(matching_z),
        qx_identity_residual: Some(qx_res),
        jd_skew_residual: Some(jd_skew),
        bounds,
        error_dynamics,
        riccati_residual: None,
        placement: None,
        tolerances: *tol,
        pass: failures.is_empty(),
        failures,
    })
}

#[allow(clippy::too_many_arguments)]
/// Certificate of an observer gain given without a PH structure (LQE): `A_D − LC` Hurwitz and
/// the Riccati residual `‖A_D P + P A_Dᵀ − (PCᵀ+N)R̄⁻¹(CP+Nᵀ) + Q̄‖_F / (2‖A_D‖‖P‖ + ‖PCᵀR̄⁻¹CP‖ + ‖Q̄‖)`.
pub fn certify_observer_lqe(
    a_d: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    p: MatRef<'_, f64>,
    q_bar: MatRef<'_, f64>,
    r_bar: MatRef<'_, f64>,
    n_bar: Option<MatRef<'_, f64>>,
    riccati_tol: f64,
    tol: &CertTol,
) -> LmiResult<ObserverCertificate> {
    let ctx = "LQE certificate";
    let pct = matmul(p, c.transpose());
    let g = match n_bar {
        Some(nb) => &pct + nb,
        None => pct,
    };
    let rinv = phs_core::dense::spd_inverse("Rbar", r_bar).ctx(ctx)?;
    let quad = phs_core::dense::matmul3(g.as_ref(), rinv.as_ref(), g.transpose());
    let ap = matmul(a_d, p);
    let res = &ap + ap.transpose() - &quad + q_bar;
    let den = 2.0 * a_d.norm_l2() * p.norm_l2() + quad.norm_l2() + q_bar.norm_l2();
    let ric = rel(res.norm_l2(), den);
    // L = (PCᵀ + N) R̄⁻¹.
    let l_ref = matmul(g.as_ref(), rinv.as_ref());
    let lres = rel((l.to_owned() - &l_ref).norm_l2(), l_ref.norm_l2());
    let al = a_d.to_owned() - matmul(l, c);
    let error_dynamics = hurwitz_check("A_D - L C", al.as_ref())?;
    let pb = bound_check("P", sym_part(p).as_ref(), None, true, tol)?;
    let mut failures = Vec::new();
    if !(ric <= riccati_tol) {
        failures.push(format!(
            "Riccati relative residual {ric:.3e} > {riccati_tol:.1e}"
        ));
    }
    if !(lres <= tol.matching) {
        failures.push(format!(
            "‖L − (PCᵀ+N)R̄⁻¹‖/‖L‖ = {lres:.3e} > {:.1e}",
            tol.matching
        ));
    }
    if !error_dynamics.pass {
        failures.push(hurwitz_failure(&error_dynamics));
    }
    bound_failures(std::slice::from_ref(&pb), tol, &mut failures);
    Ok(ObserverCertificate {
        method: "LQE".into(),
        matching_residual: None,
        matching_residual_scaled: None,
        qx_identity_residual: None,
        jd_skew_residual: None,
        bounds: vec![pb],
        error_dynamics,
        riccati_residual: Some(ric),
        placement: None,
        tolerances: *tol,
        pass: failures.is_empty(),
        failures,
    })
}

/// Certificate of a pole-placement observer: `A_D − LC` Hurwitz and its eigenvalues, recomputed
/// here by LAPACK, within `pole_tol` (relative) of the requested ones.
pub fn certify_observer_place(
    a_d: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    params: &PlaceParams,
    placement: &Placement,
    tol: &CertTol,
) -> LmiResult<ObserverCertificate> {
    let al = a_d.to_owned() - matmul(l, c);
    let error_dynamics = hurwitz_check("A_D - L C", al.as_ref())?;
    let ev = eigenvalues("A_D - L C", al.as_ref())?;
    let achieved = match_poles(&params.poles, &ev);
    let distance: Vec<f64> = params
        .poles
        .iter()
        .zip(&achieved)
        .map(|(r, a)| (a.0 - r.0).hypot(a.1 - r.1))
        .collect();
    let max_relative_distance = params
        .poles
        .iter()
        .zip(&distance)
        .map(|(r, d)| d / r.0.hypot(r.1).max(f64::MIN_POSITIVE))
        .fold(
            0.0,
            |acc: f64, v| if v.is_nan() { f64::NAN } else { acc.max(v) },
        );
    let mut failures = Vec::new();
    if !(max_relative_distance <= params.pole_tol) {
        let worst = distance
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |w| w.0);
        failures.push(format!(
            "achieved poles differ from the requested ones: max relative distance {:.3e} > \
             {:.1e} (worst: requested {}, achieved {}; eigenvector condition {:.3e})",
            max_relative_distance,
            params.pole_tol,
            format_pole(params.poles[worst].0, params.poles[worst].1),
            format_pole(achieved[worst].0, achieved[worst].1),
            placement.eigenvector_condition
        ));
    }
    if !error_dynamics.pass {
        failures.push(hurwitz_failure(&error_dynamics));
    }
    Ok(ObserverCertificate {
        method: "pole placement".into(),
        matching_residual: None,
        matching_residual_scaled: None,
        qx_identity_residual: None,
        jd_skew_residual: None,
        bounds: vec![],
        error_dynamics,
        riccati_residual: None,
        placement: Some(PoleCheck {
            requested: params.poles.iter().map(|p| [p.0, p.1]).collect(),
            achieved: achieved.iter().map(|p| [p.0, p.1]).collect(),
            distance,
            max_relative_distance,
            tolerance: params.pole_tol,
            eigenvector_condition: placement.eigenvector_condition,
            iterations: placement.iterations,
            converged: placement.converged,
        }),
        tolerances: *tol,
        pass: failures.is_empty(),
        failures,
    })
}

/// Inputs of the Corollary 2 certificate (original units).
pub struct FeedbackInputs<'a> {
    /// `A_D`.
    pub a_d: MatRef<'a, f64>,
    /// `B`.
    pub b: MatRef<'a, f64>,
    /// `C`.
    pub c: MatRef<'a, f64>,
    /// Observer gain `L = B_c`.
    pub l: MatRef<'a, f64>,
    /// `K`.
    pub k: MatRef<'a, f64>,
    /// The controller (validated PHS).
    pub controller: &'a PhController,
    /// `J_c` as computed (before the exact skew projection of `PhController::new`).
    pub jc_raw: MatRef<'a, f64>,
    /// `X = Q_c⁻¹`.
    pub x: MatRef<'a, f64>,
    /// `Γ₁ ⪯ R_c ⪯ Γ₂`.
    pub gamma: BoundPair<'a>,
    /// `Δ₁ ⪯ Q_c ⪯ Δ₂`.
    pub delta: BoundPair<'a>,
    /// Balancing `d`.
    pub d: &'a [f64],
    /// Require OSP (Corollary 2 (ii) promises it when `Γ₁ ≻ 0`).
    pub require_osp: bool,
}

/// Certificate of a Corollary 2 design.
pub fn certify_feedback(
    method: &str,
    inp: &FeedbackInputs<'_>,
    tol: &CertTol,
) -> LmiResult<FeedbackCertificate> {
    let n = inp.a_d.nrows();
    let ctl = inp.controller;
    let ctx = "feedback certificate";
    let a_c = ctl.a();
    let al = inp.a_d.to_owned() - matmul(inp.l, inp.c);
    let res = &al - matmul(inp.b, inp.k) - &a_c;
    let matching = rel(res.norm_l2(), inp.a_d.norm_l2());
    let di = recip(inp.d);
    let matching_z = rel(
        scale(res.as_ref(), &di, inp.d).norm_l2(),
        scale(inp.a_d, &di, inp.d).norm_l2(),
    );
    let kref = matmul(ctl.bc().transpose(), ctl.qc());
    let k_res = rel((inp.k.to_owned() - &kref).norm_l2(), kref.norm_l2());
    let qx = matmul(ctl.qc(), inp.x);
    // Q_cz X_z = T Q_c X T⁻¹.
    let qx_z = scale(qx.as_ref(), inp.d, &di) - Mat::<f64>::identity(n, n);
    let qx_res = qx_z.norm_l2() / (n as f64).sqrt();
    let jc_skew = rel(
        (inp.jc_raw.to_owned() + inp.jc_raw.transpose()).norm_l2(),
        inp.jc_raw.norm_l2(),
    );
    let mut bounds = Vec::new();
    bounds.extend(two_sided_bound(("Rc", ctl.rc()), inp.gamma, false, tol)?);
    bounds.extend(two_sided_bound(("Qc", ctl.qc()), inp.delta, false, tol)?);
    let cl = closed_loop_matrix(inp.a_d, inp.b, inp.c, inp.l, inp.k, a_c.as_ref());
    let hurwitz = vec![
        hurwitz_check("A_D - L C", al.as_ref())?,
        hurwitz_check("(Jc - Rc) Qc", a_c.as_ref())?,
        hurwitz_check("closed loop [[A_D, -BK], [LC, (Jc-Rc)Qc]]", cl.as_ref())?,
    ];
    // ZSD margin from the Hurwitz check above (one eigenvalue computation: 0.3–0.6 s at n = 400).
    let passivity = ctl.passivity_with_zsd_margin(hurwitz[1].margin).ctx(ctx)?;
    let mut failures = Vec::new();
    for (name, v) in [
        ("matching residual (eq. 12)", matching),
        ("matching residual in balanced coordinates", matching_z),
        ("K − B_cᵀQ_c", k_res),
        ("Q_c X − I (balanced)", qx_res),
        ("J_c skewness", jc_skew),
    ] {
        if !(v <= tol.matching) {
            failures.push(format!("{name} = {v:.3e} > {:.1e}", tol.matching));
        }
    }
    bound_failures(&bounds, tol, &mut failures);
    for h in &hurwitz {
        if !h.pass {
            failures.push(hurwitz_failure(h));
        }
    }
    if !passivity.isp {
        failures.push(format!(
            "controller is not ISP: δ = λ_min(D_c) = {:.4e}",
            passivity.isp_delta
        ));
    }
    if !passivity.zsd {
        failures.push(format!(
            "controller is not ZSD: Hurwitz margin {:.4e}",
            passivity.zsd_hurwitz_margin
        ));
    }
    if inp.require_osp && !passivity.osp {
        failures.push(format!(
            "controller is not OSP: ε = {:.4e}",
            passivity.osp_epsilon
        ));
    }
    Ok(FeedbackCertificate {
        method: method.into(),
        matching_residual: matching,
        matching_residual_scaled: matching_z,
        k_residual: k_res,
        qx_identity_residual: qx_res,
        jc_skew_residual: jc_skew,
        bounds,
        hurwitz,
        passivity,
        tolerances: *tol,
        pass: failures.is_empty(),
        failures,
    })
}

/// Turns a failed certificate into an error.
pub(crate) fn require(design: &str, pass: bool, failures: &[String]) -> LmiResult<()> {
    if pass {
        Ok(())
    } else {
        Err(LmiError::Certificate {
            design: design.into(),
            failures: failures.to_vec(),
        })
    }
}
