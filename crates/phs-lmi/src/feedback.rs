//! PH observer-based state feedback (Section II-B): Proposition 2 and Corollary 2 (eq. (14)).
//!
//! ## Derivation of `S_c` (checked against the matching equation (12))
//! Proposition 2 requires `A_D − LC − BK = (J_c − R_c)Q_c` with `K = B_cᵀQ_c`, `B_c = L`.
//! With `Q_c = X⁻¹`: `A_L − BLᵀX⁻¹ = (J_c − R_c)X⁻¹`; multiplying by `X` on the right,
//! `J_c − R_c = A_L X − BLᵀ =: S_c`. Since `J_c = ½(S_c − S_cᵀ)` and `R_c = −½(S_c + S_cᵀ)`
//! reproduce `S_c = J_c − R_c`, the paper's `S_c = A_L X − BLᵀ` is right as printed, and
//! `2R_c = BLᵀ + LBᵀ − A_L X − X A_Lᵀ`. The LMIs (14) are then exactly
//! `2Γ₁ ⪯ 2R_c ⪯ 2Γ₂` and `Δ₂⁻¹ ⪯ X ⪯ Δ₁⁻¹ ⟺ Δ₁ ⪯ Q_c ⪯ Δ₂` (inversion is operator
//! monotone), i.e. Corollary 2 (i). (The matching residual is re-checked by the certificate.)
//!
//! ## Constructive design (the paper's proof of Corollary 2, no SDP)
//! For Hurwitz `A_L` and `Q_L = −BLᵀ − LBᵀ + αI`, the Lyapunov equation
//! `A_L X + X A_Lᵀ + Q_L = 0` gives `2R_c = BLᵀ + LBᵀ + Q_L = αI` **exactly**, and
//! `X(α) = X₁ + αP` with `A_L X₁ + X₁A_Lᵀ = BLᵀ + LBᵀ`, `A_L P + P A_Lᵀ + I = 0` (`P ≻ 0`).
//! So the LMIs (14) hold iff `α ∈ [α_lo, α_hi]`:
//! `2λ_max(Γ₁) ≤ α ≤ 2λ_min(Γ₂)` and, with `P = GGᵀ`,
//! `α ≥ λ_max(G⁻¹(Δ₂⁻¹ − X₁)G⁻ᵀ)`, `α ≤ λ_min(G⁻¹(Δ₁⁻¹ − X₁)G⁻ᵀ)` (generalized eigenvalues).
//! Two Lyapunov solves and one symmetric eigenproblem: `O(n³)`.

use faer::{Mat, MatRef};
use phs_core::dense::{
    check_finite, check_shape, matmul, skew_part, spd_inverse, sym_eig_range, sym_part,
};
use phs_core::{LinearPhs, PhController};
use serde::{Deserialize, Serialize};

use crate::certificate::{self, FeedbackCertificate};
use crate::error::{Ctx, LmiError, LmiResult};
use crate::margin::{note_with, scaling_desc, solve_margin, try_normalizations, MarginLmi};
use crate::normalize::{inv_chol_factor, lower_normalizer, margin_metric, Normalization};
use crate::observer::{check_definite, damped_matrix};
use crate::options::{Centering, DesignOptions, SolverReport};
use crate::problem::SolveStatus;
use crate::scaling::{recip, resolve, scale, scale_cols, scale_rows};

/// Parameters of Corollary 2 (eq. (14)), full symmetric `n×n` matrices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corollary2Params {
    /// `Γ₁ ⪯ R_c`.
    #[serde(rename = "Gamma1", with = "phs_core::serde_mat")]
    pub gamma1: Mat<f64>,
    /// `R_c ⪯ Γ₂`.
    #[serde(rename = "Gamma2", with = "phs_core::serde_mat")]
    pub gamma2: Mat<f64>,
    /// `Δ₁ ⪯ Q_c`.
    #[serde(rename = "Delta1", with = "phs_core::serde_mat")]
    pub delta1: Mat<f64>,
    /// `Q_c ⪯ Δ₂`.
    #[serde(rename = "Delta2", with = "phs_core::serde_mat")]
    pub delta2: Mat<f64>,
}

impl Corollary2Params {
    /// `Γ₁ = g1·I`, `Γ₂ = g2·I`, `Δ₁ = d1·I`, `Δ₂ = d2·I` (Table II, LMI column form).
    pub fn scaled_identity(n: usize, g1: f64, g2: f64, d1: f64, d2: f64) -> Self {
        let i = Mat::<f64>::identity(n, n);
        Self {
            gamma1: &i * faer::Scale(g1),
            gamma2: &i * faer::Scale(g2),
            delta1: &i * faer::Scale(d1),
            delta2: &i * faer::Scale(d2),
        }
    }
}

/// A certified PH controller `(J_c, R_c, Q_c, B_c = L, D_c)` with `K = B_cᵀQ_c`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeedbackDesign {
    /// The controller of eq. (11).
    pub controller: PhController,
    /// `K = B_cᵀQ_c` (m×n).
    #[serde(rename = "K", with = "phs_core::serde_mat")]
    pub k: Mat<f64>,
    /// `X = Q_c⁻¹`.
    #[serde(rename = "X", with = "phs_core::serde_mat")]
    pub x: Mat<f64>,
    /// `S_c = A_L X − BLᵀ`.
    #[serde(rename = "Sc", with = "phs_core::serde_mat")]
    pub sc: Mat<f64>,
    /// `"Corollary 2 (SDP)"` or `"Corollary 2 (constructive)"`.
    pub method: String,
    /// `α` of the constructive design (`R_c = α/2·I`).
    pub alpha: Option<f64>,
    /// The admissible interval `[α_lo, α_hi]` (constructive design).
    pub alpha_interval: Option<(f64, f64)>,
    /// Certificate.
    pub certificate: FeedbackCertificate,
    /// Solver report (backend `"none"` for the constructive design).
    pub solver: SolverReport,
}

/// Pre-checks of Corollary 2: shapes, symmetry, `0 ⪯ Γ₁ ≺ Γ₂`, `0 ≺ Δ₁ ≺ Δ₂`, `L` n×m.
pub fn check_corollary2_params(p: &Corollary2Params, n: usize) -> LmiResult<()> {
    for (name, m) in [
        ("Gamma1", &p.gamma1),
        ("Gamma2", &p.gamma2),
        ("Delta1", &p.delta1),
        ("Delta2", &p.delta2),
    ] {
        check_shape(name, m.as_ref(), n, n).ctx("Corollary 2 parameter")?;
        check_finite(name, m.as_ref()).ctx("Corollary 2 parameter")?;
        let r = phs_core::dense::sym_residual(m.as_ref());
        if r > 1e-12 * phs_core::dense::max_abs(m.as_ref()).max(f64::MIN_POSITIVE) {
            return Err(LmiError::param(
                name,
                format!("not symmetric: ‖M − Mᵀ‖_max = {r:.3e}"),
            ));
        }
    }
    check_definite("Gamma1", p.gamma1.as_ref(), false)?;
    check_definite("Gamma2 - Gamma1", (&p.gamma2 - &p.gamma1).as_ref(), true)?;
    check_definite("Delta1", p.delta1.as_ref(), true)?;
    check_definite("Delta2 - Delta1", (&p.delta2 - &p.delta1).as_ref(), true)?;
    Ok(())
}

/// What to change when `A_L` is marginal.
const MARGINAL_HINT: &str = "Corollary 2's LMIs degenerate as A_L approaches the imaginary \
    axis; give this mode damping (an observer whose error dynamics move it, or plant damping / \
    D_c acting on it; a mode unobservable from y cannot be moved by L)";

/// The slowest mode of `A_L`, for the diagnosis of a failed SDP.
fn al_diagnosis(pr: &Prepared) -> String {
    match certificate::hurwitz_check("A_L = A_D - L C", pr.al.as_ref()) {
        Ok(h) => format!(
            "A_L's slowest mode λ = {} has margin {:.4e} = {:.3e} of its spectral radius {:.3e}",
            crate::placement::format_pole(h.slowest_mode[0], h.slowest_mode[1]),
            h.margin,
            h.margin / h.spectral_radius,
            h.spectral_radius
        ),
        Err(e) => format!("A_L's eigenvalues could not be computed: {e}"),
    }
}

struct Prepared {
    a_d: Mat<f64>,
    b: Mat<f64>,
    c: Mat<f64>,
    al: Mat<f64>,
}

fn prepare(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    p: &Corollary2Params,
) -> LmiResult<Prepared> {
    let (n, m) = (plant.n(), plant.m());
    check_shape("L", l, n, m).ctx("Corollary 2")?;
    check_finite("L", l).ctx("Corollary 2")?;
    check_corollary2_params(p, n)?;
    let a_d = damped_matrix(plant, dc)?;
    let c = plant.c();
    let al = &a_d - matmul(l, c.as_ref());
    let h = certificate::hurwitz_check("A_L = A_D - L C", al.as_ref())?;
    if !h.pass {
        return Err(certificate::hurwitz_error(
            "Corollary 2 requires A_L = A_D − LC Hurwitz",
            &h,
            MARGINAL_HINT,
        ));
    }
    Ok(Prepared {
        a_d,
        b: plant.b().to_owned(),
        c,
        al,
    })
}

/// From `X` (in z-coordinates `x = diag(d) z`): `S_c`, `J_c`, `R_c`, `Q_c`, `K`, mapped back to
/// the original units, the controller built and certified.
#[allow(clippy::too_many_arguments)]
fn finish(
    method: &str,
    pr: &Prepared,
    l: MatRef<'_, f64>,
    dc: MatRef<'_, f64>,
    p: &Corollary2Params,
    xz: Mat<f64>,
    d: &[f64],
    alpha: Option<(f64, (f64, f64))>,
    solver: SolverReport,
    opts: &DesignOptions,
) -> LmiResult<FeedbackDesign> {
    let di = recip(d);
    let alz = scale(pr.al.as_ref(), &di, d);
    let bz = scale_rows(pr.b.as_ref(), &di);
    let lz = scale_rows(l, &di);
    let xz = sym_part(xz.as_ref());
    // S_c = A_L X − BLᵀ (derived above from eq. (12)).
    let sz = matmul(alz.as_ref(), xz.as_ref()) - matmul(bz.as_ref(), lz.transpose());
    let jz = skew_part(sz.as_ref());
    let rz = -sym_part(sz.as_ref());
    let qz = spd_inverse("X", xz.as_ref()).map_err(|e| LmiError::Certificate {
        design: method.into(),
        failures: vec![format!("X = Q_c⁻¹ ≻ 0 fails: {e}")],
    })?;
    let kz = matmul(lz.transpose(), qz.as_ref());
    // Back: X = T X_z T, J_c = T J_z T, R_c = T R_z T, Q_c = T⁻¹Q_zT⁻¹, K = K_z T⁻¹.
    let x = scale(xz.as_ref(), d, d);
    let sc = scale(sz.as_ref(), d, d);
    let jc_raw = scale(sz.as_ref(), d, d);
    let jc_raw = skew_part(jc_raw.as_ref());
    let jc = scale(jz.as_ref(), d, d);
    let rc = scale(rz.as_ref(), d, d);
    let qc = scale(qz.as_ref(), &di, &di);
    let k = scale_cols(kz.as_ref(), &di);
    // A computed (J_c, R_c, Q_c) that is not a PHS (e.g. R_c indefinite beyond the structural
    // tolerance) is a failed certificate check, not a model error.
    let controller = PhController::new(jc, rc, qc, l.to_owned(), dc.to_owned()).map_err(|e| {
        LmiError::Certificate {
            design: method.into(),
            failures: vec![format!("the computed controller is not a PHS: {e}")],
        }
    })?;
    let (g1min, _) = sym_eig_range("Gamma1", p.gamma1.as_ref()).ctx(method)?;
    let cert = certificate::certify_feedback(
        method,
        &certificate::FeedbackInputs {
            a_d: pr.a_d.as_ref(),
            b: pr.b.as_ref(),
            c: pr.c.as_ref(),
            l,
            k: k.as_ref(),
            controller: &controller,
            jc_raw: jc_raw.as_ref(),
            x: x.as_ref(),
            gamma: certificate::BoundPair {
                name: "Gamma",
                lower: p.gamma1.as_ref(),
                upper: p.gamma2.as_ref(),
            },
            delta: certificate::BoundPair {
                name: "Delta",
                lower: p.delta1.as_ref(),
                upper: p.delta2.as_ref(),
            },
            d,
            require_osp: g1min > 0.0,
        },
        &opts.tol,
    )?;
    certificate::require(method, cert.pass, &cert.failures)?;
    Ok(FeedbackDesign {
        controller,
        k,
        x,
        sc,
        method: method.into(),
        alpha: alpha.map(|a| a.0),
        alpha_interval: alpha.map(|a| a.1),
        certificate: cert,
        solver,
    })
}

/// The blocks of eq. (14) in z-coordinates, normalized by their widths.
fn build_lmi(
    pr: &Prepared,
    l: MatRef<'_, f64>,
    p: &Corollary2Params,
    d: &[f64],
    centering: Centering,
    norm: Normalization,
) -> LmiResult<MarginLmi> {
    let n = pr.a_d.nrows();
    let di = recip(d);
    let alz = scale(pr.al.as_ref(), &di, d);
    let bz = scale_rows(pr.b.as_ref(), &di);
    let lz = scale_rows(l, &di);
    let g1z = scale(p.gamma1.as_ref(), &di, &di);
    let g2z = scale(p.gamma2.as_ref(), &di, &di);
    let d1z = scale(p.delta1.as_ref(), d, d);
    let d2z = scale(p.delta2.as_ref(), d, d);
    let d1i = spd_inverse("Delta1", d1z.as_ref()).ctx("Corollary 2")?;
    let d2i = spd_inverse("Delta2", d2z.as_ref()).ctx("Corollary 2")?;
    let blt = matmul(bz.as_ref(), lz.transpose());
    let k0 = &blt + blt.transpose(); // BLᵀ + LBᵀ
    let wg = (&g2z - &g1z) * faer::Scale(2.0);
    let wd = &d1i - &d2i;
    let id = Mat::<f64>::identity(n, n);
    let half = &id * faer::Scale(0.5);
    // Margins in the metric of the bound each side protects (normalize::margin_metric); blocks
    // normalized by normalize::lower_normalizer (lower sides) and the width (upper sides).
    let g1x2 = &g1z * faer::Scale(2.0);
    let g2x2 = &g2z * faer::Scale(2.0);
    let mg_lo = margin_metric(&g1x2, &wg);
    let mg_hi = margin_metric(&g2x2, &wg);
    let md_lo = margin_metric(&d2i, &wd);
    let md_hi = margin_metric(&d1i, &wd);
    let vg_lo = lower_normalizer("2 Gamma1 # W", &g1x2, &wg, norm)?;
    let vg_hi = inv_chol_factor("Gamma2 - Gamma1", wg.as_ref())?;
    let vd_lo = lower_normalizer("Delta2^{-1} # W", &d2i, &wd, norm)?;
    let vd_hi = inv_chol_factor("Delta1^{-1} - Delta2^{-1}", wd.as_ref())?;
    let mut lmi = MarginLmi::new(n, centering);
    // 2Γ₁ − BLᵀ − LBᵀ + A_L X + X A_Lᵀ ⪯ 0  ⟺  (BLᵀ+LBᵀ − 2Γ₁) + (−A_L)X + X(−A_L)ᵀ ⪰ 0.
    lmi.add(
        "2Rc - 2Gamma1 >= 0 (eq. 14a)",
        &vg_lo,
        &(&k0 - &g1x2),
        &[(-&alz, id.clone())],
        Some(&mg_lo),
    );
    lmi.add(
        "2Gamma2 - 2Rc >= 0 (eq. 14b)",
        &vg_hi,
        &(&g2x2 - &k0),
        &[(alz.clone(), id.clone())],
        Some(&mg_hi),
    );
    lmi.add(
        "X - Delta2^{-1} >= 0 (eq. 14d)",
        &vd_lo,
        &(-&d2i),
        &[(half.clone(), id.clone())],
        Some(&md_lo),
    );
    lmi.add(
        "Delta1^{-1} - X >= 0 (eq. 14c)",
        &vd_hi,
        &d1i,
        &[(-&half, id.clone())],
        Some(&md_hi),
    );
    Ok(lmi)
}

/// Corollary 2 by SDP: given `L` with `A_L = A_D − LC` Hurwitz, find `X` satisfying eq. (14)
/// (with the centring of [`DesignOptions::centering`], in balanced coordinates), then
/// `S_c = A_L X − BLᵀ`, `J_c`, `R_c`, `Q_c = X⁻¹`, `B_c = L`, `K = B_cᵀQ_c`; certified.
pub fn feedback_lmi(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    params: &Corollary2Params,
    opts: &DesignOptions,
) -> LmiResult<FeedbackDesign> {
    let pr = prepare(plant, dc, l, params)?;
    let d = resolve(&opts.scaling, pr.a_d.as_ref(), pr.b.as_ref(), pr.c.as_ref())?;
    let what = "Corollary 2 (eq. 14)";
    try_normalizations(opts, |nm| {
        let lmi = build_lmi(&pr, l, params, &d, opts.centering, nm)?;
        let (xz, _tau, mut report) =
            solve_margin(what, &lmi, opts, scaling_desc(&opts.scaling, &d)).map_err(
                |e| match e {
                    LmiError::SolverFailed {
                        problem,
                        status,
                        detail,
                    } => LmiError::SolverFailed {
                        problem,
                        status,
                        detail: format!("{detail}; {}", al_diagnosis(&pr)),
                    },
                    other => other,
                },
            )?;
        report.note = note_with(&report.note, nm);
        finish(
            "Corollary 2 (SDP)",
            &pr,
            l,
            dc,
            params,
            xz,
            &d,
            None,
            report,
            opts,
        )
    })
}

/// How the constructive design picks `α` in `[α_lo, α_hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum AlphaChoice {
    /// `√(α_lo·α_hi)` — the centre of the interval on a log scale (default; `α` is a rate).
    #[default]
    GeometricCentre,
    /// `(α_lo + α_hi)/2`.
    Midpoint,
    /// A given value (checked against the interval).
    Value(f64),
}

/// The constructive design of the proof of Corollary 2 (no SDP, `O(n³)`): see the module docs.
/// Errors with the computed interval when no admissible `α` exists (the SDP of
/// [`feedback_lmi`] may still be feasible: this family has `R_c = α/2·I`).
pub fn feedback_constructive(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    params: &Corollary2Params,
    choice: AlphaChoice,
    opts: &DesignOptions,
) -> LmiResult<FeedbackDesign> {
    let start = std::time::Instant::now();
    let what = "Corollary 2 (constructive)";
    let pr = prepare(plant, dc, l, params)?;
    let n = pr.a_d.nrows();
    let d = resolve(&opts.scaling, pr.a_d.as_ref(), pr.b.as_ref(), pr.c.as_ref())?;
    let di = recip(&d);
    // In the original coordinates, as in the proof (Q_L = −BLᵀ − LBᵀ + αI, so R_c = α/2·I);
    // the Lyapunov solver balances internally.
    let blt = matmul(pr.b.as_ref(), l.transpose());
    let k0 = &blt + blt.transpose();
    // A_L X₁ + X₁A_Lᵀ + (−(BLᵀ+LBᵀ)) = 0;  A_L P + P A_Lᵀ + I = 0.
    let x1s =
        crate::lyapunov::solve_continuous_lyapunov(pr.al.as_ref(), (-&k0).as_ref()).ctx(what)?;
    let pps = crate::lyapunov::solve_continuous_lyapunov(
        pr.al.as_ref(),
        Mat::<f64>::identity(n, n).as_ref(),
    )
    .ctx(what)?;
    let x1 = sym_part(x1s.x.as_ref());
    let pm = sym_part(pps.x.as_ref());
    let ginv = inv_chol_factor("P (A_L P + P A_Lᵀ + I = 0)", pm.as_ref())?;
    let d1i = spd_inverse("Delta1", params.delta1.as_ref()).ctx(what)?;
    let d2i = spd_inverse("Delta2", params.delta2.as_ref()).ctx(what)?;
    let gen = |m: Mat<f64>| -> LmiResult<(f64, f64)> {
        let g = phs_core::dense::matmul3(ginv.as_ref(), m.as_ref(), ginv.transpose());
        sym_eig_range("G⁻¹(·)G⁻ᵀ", g.as_ref()).ctx(what)
    };
    let (_, lo_delta) = gen(&d2i - &x1)?;
    let (hi_delta, _) = gen(&d1i - &x1)?;
    let (_, g1max) = sym_eig_range("Gamma1", params.gamma1.as_ref()).ctx(what)?;
    let (g2min, _) = sym_eig_range("Gamma2", params.gamma2.as_ref()).ctx(what)?;
    let lo = (2.0 * g1max).max(lo_delta).max(0.0);
    let hi = (2.0 * g2min).min(hi_delta);
    if !(lo <= hi) {
        return Err(LmiError::Infeasible {
            problem: what.into(),
            status: SolveStatus::Infeasible,
            max_margin: None,
            detail: format!(
                "no α satisfies 2Γ₁ ⪯ αI ⪯ 2Γ₂ and Δ₂⁻¹ ⪯ X₁ + αP ⪯ Δ₁⁻¹: the Γ bounds give \
                 [{:.4e}, {:.4e}], the Δ box gives [{lo_delta:.4e}, {hi_delta:.4e}]; {}; \
                 method = \"lmi\" (the SDP, whose R_c is not restricted to α/2·I, and its \
                 `relax`) may also succeed",
                2.0 * g1max,
                2.0 * g2min,
                constructive_hint(&x1, &pm, &d1i, lo, 2.0 * g2min)?
            ),
        });
    }
    let alpha = match choice {
        AlphaChoice::GeometricCentre if lo > 0.0 => (lo * hi).sqrt(),
        AlphaChoice::GeometricCentre | AlphaChoice::Midpoint => 0.5 * (lo + hi),
        AlphaChoice::Value(a) => {
            if !(a >= lo && a <= hi) {
                return Err(LmiError::param(
                    "alpha",
                    format!("{a} is outside the admissible interval [{lo:.4e}, {hi:.4e}]"),
                ));
            }
            a
        }
    };
    let x = &x1 + &pm * faer::Scale(alpha);
    let report = SolverReport {
        problem: what.into(),
        backend: "none".into(),
        status: SolveStatus::Solved,
        iterations: 0,
        seconds: start.elapsed().as_secs_f64(),
        primal_residual: x1s.relative_residual.max(pps.relative_residual),
        dual_residual: 0.0,
        objective: alpha,
        margin: None,
        unknowns: 0,
        blocks: vec![],
        scaling: scaling_desc(&opts.scaling, &d),
        note: String::new(),
        centering: String::new(),
        newton_decrement: None,
        newton_iterations: 0,
        cg_iterations: 0,
    };
    // finish() works from X in balanced coordinates: X_z = T⁻¹XT⁻¹ (exact diagonal scaling).
    let xz = scale(x.as_ref(), &di, &di);
    finish(
        what,
        &pr,
        l,
        dc,
        params,
        xz,
        &d,
        Some((alpha, (lo, hi))),
        report,
        opts,
    )
}

/// What would make the constructive design feasible, from its interval: the largest `t` such
/// that `Δ₁ → tΔ₁` admits `α = lo` (`X₁ + lo·P ⪯ Δ₁⁻¹/t`, i.e.
/// `t = 1/λ_max(V⁻¹(X₁ + lo·P)V⁻ᵀ)` with `Δ₁⁻¹ = VVᵀ`), or that no `Δ₁` can when `lo` exceeds
/// the upper end `hi_gamma = 2λ_min(Γ₂)`.
fn constructive_hint(
    x1: &Mat<f64>,
    p: &Mat<f64>,
    d1i: &Mat<f64>,
    lo: f64,
    hi_gamma: f64,
) -> LmiResult<String> {
    if !(lo <= hi_gamma) {
        return Ok(format!(
            "no Δ₁ helps: the lower end {lo:.4e} (from Γ₁ and Δ₂) exceeds 2λ_min(Γ₂) = \
             {hi_gamma:.4e}; raise Γ₂ or lower Γ₁, Δ₂⁻¹"
        ));
    }
    let vinv = inv_chol_factor("Delta1^{-1}", d1i.as_ref())?;
    let m = x1 + p * faer::Scale(lo);
    let g = phs_core::dense::matmul3(vinv.as_ref(), m.as_ref(), vinv.transpose());
    let (_, mu) = sym_eig_range("V⁻¹(X₁ + α_lo P)V⁻ᵀ", g.as_ref()).ctx("constructive")?;
    if !(mu > 0.0) {
        return Ok("no scaling of Δ₁ helps (X₁ + α_lo·P is not positive definite)".into());
    }
    let t = 1.0 / mu;
    Ok(format!(
        "Δ₁ → t·Δ₁ admits α = {lo:.4e} for every t ≤ {t:.4e} (e.g. Delta1 = {:.4e} × the \
         configured Delta1, with a 10 % margin)",
        0.9 * t
    ))
}

/// Relative resolution of the `relax` bisection: it stops when the bracket
/// `[t_certified, t_upper]` satisfies `t_upper ≤ (1 + RELAX_RTOL)·t_certified`.
pub const RELAX_RTOL: f64 = 1e-3;

/// The smallest `t` the `relax` bracketing tries (`Δ₁ → 10⁻¹²Δ₁`) before it reports the
/// problem infeasible for every scaling of Δ₁.
pub const RELAX_T_MIN: f64 = 1e-12;

/// Result of the `relax` mode (see [`feedback_relax`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelaxReport {
    /// The largest `t ≤ 1` found with a certified design at `Δ₁ → tΔ₁`, to the relative
    /// resolution [`RELAX_RTOL`] (`1` when the configured Δ₁ is feasible).
    pub t_certified: f64,
    /// The smallest `t` tried that gave no certified design (the upper end of the bracket);
    /// `None` when `t = 1` is certified.
    pub t_upper: Option<f64>,
    /// The `t` of the returned design: `1` when the configured Δ₁ is feasible, else
    /// `backoff·t_certified`.
    pub t_used: f64,
    /// Backoff factor (`0 < backoff < 1`).
    pub backoff: f64,
    /// Whether a certified design exists at the configured parameters (`t = 1`).
    pub original_feasible: bool,
    /// The number of Corollary 2 designs tried by the bracketing and the bisection.
    pub trials: usize,
    /// `t_used·Δ₁`.
    #[serde(rename = "Delta1_used", with = "phs_core::serde_mat")]
    pub delta1_used: Mat<f64>,
    /// The certified design at `Δ₁ = t_used·Δ₁` (the analytic centre of Corollary 2 there,
    /// or the constructive design where the SDP gives none).
    pub design: FeedbackDesign,
}

/// `relax` mode: the largest certified scaling of Δ₁, as a well-defined point.
///
/// Feasibility of eq. (14) with `Δ₁ → tΔ₁` is monotone in `t` (`Q_c ⪰ tΔ₁` only gets
/// easier as `t` falls), so the largest feasible `t` is found by bisection on the certificate
/// itself (a design at `t` is "feasible" when it is certified: the SDP design, else the
/// constructive one):
/// 1. `t = 1` certified: the configured design is returned (`t_used = 1`);
/// 2. bracketing: `t = 10⁻¹, 10⁻², …` down to [`RELAX_T_MIN`] until a design is certified;
/// 3. bisection in `log t` until the bracket is within [`RELAX_RTOL`] relative;
/// 4. the design at `t_used = backoff·t_certified`, well inside the feasible set.
///
/// Every trial point is a fixed function of the outcomes before it, so two models that agree
/// to rounding give the same `t` unless a certificate decision flips within `RELAX_RTOL` of
/// the boundary, and the design at `t_used` is the analytic centre there: `t`, `L`-dependent
/// `K` and the certificate are functions of the problem, not of a solver's estimate.
pub fn feedback_relax(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    l: MatRef<'_, f64>,
    params: &Corollary2Params,
    backoff: f64,
    opts: &DesignOptions,
) -> LmiResult<RelaxReport> {
    if !(backoff > 0.0 && backoff < 1.0) {
        return Err(LmiError::param(
            "backoff",
            format!("must be in (0, 1), got {backoff}"),
        ));
    }
    // The pre-checks (shapes, parameters, A_L Hurwitz) once, with their own errors.
    prepare(plant, dc, l, params)?;
    let stage = Stage {
        plant,
        dc,
        l,
        params,
        opts,
    };
    let mut search = RelaxSearch::default();
    if let Some(design) = search.try_at(&stage, 1.0) {
        return Ok(RelaxReport {
            t_certified: 1.0,
            t_upper: None,
            t_used: 1.0,
            backoff,
            original_feasible: true,
            trials: search.trials,
            delta1_used: params.delta1.clone(),
            design,
        });
    }
    let (mut lo, mut hi) = search.bracket(&stage)?;
    while hi > (1.0 + RELAX_RTOL) * lo {
        let mid = (lo * hi).sqrt();
        match search.try_at(&stage, mid) {
            Some(_) => lo = mid,
            None => hi = mid,
        }
    }
    let t_used = backoff * lo;
    let design = match search.try_at(&stage, t_used) {
        Some(d) => d,
        None => {
            return Err(search.infeasible(&format!(
            "t = {lo:.6e} is certified but backoff·t = {t_used:.6e} is not (the certificate is \
             not monotone in t here)"
        )))
        }
    };
    Ok(RelaxReport {
        t_certified: lo,
        t_upper: Some(hi),
        t_used,
        backoff,
        original_feasible: false,
        trials: search.trials,
        delta1_used: &params.delta1 * faer::Scale(t_used),
        design,
    })
}

/// Name of the relax search in reports and errors.
const RELAX_WHAT: &str = "Corollary 2 relax (largest certified t: Δ₁ → tΔ₁)";

/// The data of a Corollary 2 design at a scaled `Δ₁`.
struct Stage<'a> {
    plant: &'a LinearPhs,
    dc: MatRef<'a, f64>,
    l: MatRef<'a, f64>,
    params: &'a Corollary2Params,
    opts: &'a DesignOptions,
}

impl Stage<'_> {
    /// A certified design at `Δ₁ → tΔ₁`: the SDP design, else the constructive one; the SDP's
    /// error when neither is certified.
    fn certified_at(&self, t: f64) -> LmiResult<FeedbackDesign> {
        let (plant, dc, l, opts) = (self.plant, self.dc, self.l, self.opts);
        let mut p2 = self.params.clone();
        p2.delta1 = &self.params.delta1 * faer::Scale(t);
        feedback_lmi(plant, dc, l, &p2, opts).or_else(|e1| {
            feedback_constructive(plant, dc, l, &p2, AlphaChoice::default(), opts).map_err(|_| e1)
        })
    }
}

/// The trials of the relax search: their count and the first and last failure.
#[derive(Default)]
struct RelaxSearch {
    trials: usize,
    first_failure: Option<(f64, String)>,
    last_failure: Option<(f64, String)>,
}

impl RelaxSearch {
    /// The certified design at `t`, if any (a failure is recorded).
    fn try_at(&mut self, stage: &Stage<'_>, t: f64) -> Option<FeedbackDesign> {
        self.trials += 1;
        match stage.certified_at(t) {
            Ok(d) => Some(d),
            Err(e) => {
                let f = (t, e.to_string());
                if self.first_failure.is_none() {
                    self.first_failure = Some(f.clone());
                }
                self.last_failure = Some(f);
                None
            }
        }
    }

    /// `(lo, hi)` with `lo` certified, `hi = 10·lo` not: decades down from `t = 1` (which
    /// failed) to [`RELAX_T_MIN`].
    fn bracket(&mut self, stage: &Stage<'_>) -> LmiResult<(f64, f64)> {
        let mut hi = 1.0;
        for k in 1..=12 {
            let t = 10f64.powi(-k);
            if self.try_at(stage, t).is_some() {
                return Ok((t, hi));
            }
            hi = t;
        }
        Err(self.infeasible(&format!(
            "no certified design for any t in [{RELAX_T_MIN:.0e}, 1] (decades tried)"
        )))
    }

    fn infeasible(&self, what: &str) -> LmiError {
        let fail = |f: &Option<(f64, String)>| {
            f.as_ref()
                .map(|(t, e)| format!("t = {t:.4e}: {e}"))
                .unwrap_or_default()
        };
        LmiError::Infeasible {
            problem: RELAX_WHAT.into(),
            status: SolveStatus::Infeasible,
            max_margin: None,
            detail: format!(
                "{what}; {} trials; first failure {}; last failure {}",
                self.trials,
                fail(&self.first_failure),
                fail(&self.last_failure)
            ),
        }
    }
}

/// Hurwitz margin of `A_L` measured by the pre-check (for reports).
pub fn error_margin(plant: &LinearPhs, dc: MatRef<'_, f64>, l: MatRef<'_, f64>) -> LmiResult<f64> {
    let a_d = damped_matrix(plant, dc)?;
    let al = &a_d - matmul(l, plant.c().as_ref());
    certificate::hurwitz_margin("A_D - L C", al.as_ref())
}
