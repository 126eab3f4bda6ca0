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
use crate::margin::{
    note_with, report_of, require_solved, scaling_desc, solve_margin, try_normalizations, MarginLmi,
};
use crate::normalize::{inv_chol_factor, lower_normalizer, margin_metric, Normalization};
use crate::observer::{check_definite, damped_matrix};
use crate::options::{solve_problem, Centering, DesignOptions, SolverReport};
use crate::problem::{LmiBlock, Objective, SolveStatus};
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

/// The blocks of eq. (14) in z-coordinates, normalized by their widths; `relax_delta1 = true`
/// replaces `X ⪯ Δ₁⁻¹` by `X ⪯ sΔ₁⁻¹` (the `relax` SDP, see [`feedback_relax`]).
fn build_lmi(
    pr: &Prepared,
    l: MatRef<'_, f64>,
    p: &Corollary2Params,
    d: &[f64],
    centering: Centering,
    relax_delta1: bool,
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
    // normalized by normalize::lower_normalizer (lower sides) and the width (upper sides); no margins in relax mode.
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
    let on = |r: &Mat<f64>| if relax_delta1 { None } else { Some(r.clone()) };
    let (mg_lo, mg_hi, md_lo, md_hi) = (on(&mg_lo), on(&mg_hi), on(&md_lo), on(&md_hi));
    let mut lmi = MarginLmi::new(n, centering);
    // 2Γ₁ − BLᵀ − LBᵀ + A_L X + X A_Lᵀ ⪯ 0  ⟺  (BLᵀ+LBᵀ − 2Γ₁) + (−A_L)X + X(−A_L)ᵀ ⪰ 0.
    lmi.add(
        "2Rc - 2Gamma1 >= 0 (eq. 14a)",
        &vg_lo,
        &(&k0 - &g1x2),
        &[(-&alz, id.clone())],
        mg_lo.as_ref(),
    );
    lmi.add(
        "2Gamma2 - 2Rc >= 0 (eq. 14b)",
        &vg_hi,
        &(&g2x2 - &k0),
        &[(alz.clone(), id.clone())],
        mg_hi.as_ref(),
    );
    lmi.add(
        "X - Delta2^{-1} >= 0 (eq. 14d)",
        &vd_lo,
        &(-&d2i),
        &[(half.clone(), id.clone())],
        md_lo.as_ref(),
    );
    if relax_delta1 {
        // s·Δ₁⁻¹ − X ⪰ 0, normalized by Δ₁⁻¹ = V Vᵀ: s·I − V⁻¹XV⁻ᵀ ⪰ 0.
        let v1 = inv_chol_factor("Delta1^{-1}", d1i.as_ref())?;
        let s = lmi.problem.add_scalar("s");
        lmi.problem.objective = Objective::Minimize(vec![(s, 1.0)]);
        lmi.problem.add_block(
            LmiBlock::new("s Delta1^{-1} - X >= 0 (relax)", Mat::zeros(n, n))
                .congruence(lmi.x, &v1 * faer::Scale(-0.5), v1.clone())
                .scalar(s, id.clone()),
        );
    } else {
        lmi.add(
            "Delta1^{-1} - X >= 0 (eq. 14c)",
            &vd_hi,
            &d1i,
            &[(-&half, id.clone())],
            md_hi.as_ref(),
        );
    }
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
        let lmi = build_lmi(&pr, l, params, &d, opts.centering, false, nm)?;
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
                 [{:.4e}, {:.4e}], the Δ box gives [{lo_delta:.4e}, {hi_delta:.4e}]; the SDP \
                 (feedback_lmi) or `relax` may still succeed",
                2.0 * g1max,
                2.0 * g2min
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

/// Result of the `relax` mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelaxReport {
    /// The relax SDP's value `t* = 1/s*`: the largest `t` such that eq. (14) with
    /// `Δ₁ → tΔ₁` is feasible, to the solver's accuracy (on badly scaled plants — the MEMS —
    /// it can be optimistic; `t_used` is the certified value).
    pub t_max: f64,
    /// The `t` of the returned certified design: `min(backoff·t*, 1)`, or that value divided
    /// by 10, 100 or 1000 when the design at the larger `t` could not be certified (see
    /// `relax_solver.note`).
    pub t_used: f64,
    /// Backoff factor (`0 < backoff < 1`).
    pub backoff: f64,
    /// Whether a certified design exists at the original parameters (`t = 1`).
    pub original_feasible: bool,
    /// The relax SDP.
    pub relax_solver: SolverReport,
    /// `t_used·Δ₁`.
    #[serde(rename = "Delta1_used", with = "phs_core::serde_mat")]
    pub delta1_used: Mat<f64>,
    /// A certified design at `Δ₁ = t_used·Δ₁`.
    pub design: FeedbackDesign,
}

/// `relax` mode: one SDP `min s` s.t. eq. (14) with `X ⪯ sΔ₁⁻¹` (`Q_c ⪰ Δ₁/s`), reporting
/// `t* = 1/s*`, then a certified design at `Δ₁ → min(backoff·t*, 1)·Δ₁`.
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
    let pr = prepare(plant, dc, l, params)?;
    let d = resolve(&opts.scaling, pr.a_d.as_ref(), pr.b.as_ref(), pr.c.as_ref())?;
    try_normalizations(opts, |nm| {
        let (t_max, mut report) = relax_sdp(&pr, l, params, &d, nm, opts)?;
        let stage = Stage {
            plant,
            dc,
            l,
            params,
            opts,
        };
        let found = stage.largest_certified(t_max, backoff)?;
        if let Some(note) = &found.note {
            report.note = format!("{}; {note}", report.note);
        }
        Ok(RelaxReport {
            t_max,
            t_used: found.t_used,
            backoff,
            original_feasible: found.original_feasible,
            relax_solver: report,
            delta1_used: found.delta1_used,
            design: found.design,
        })
    })
}

/// Name of the relax SDP in reports and errors.
const RELAX_WHAT: &str = "Corollary 2 relax (min s: X ⪯ sΔ₁⁻¹)";

/// The relax SDP with block normalization `nm`: `t* = 1/s*` and its solver report. Errors:
/// certified infeasibility (the Γ bounds and `X ⪰ Δ₂⁻¹` conflict for every scaling of Δ₁), a
/// failed solve or a non-positive `s*` (with the diagnosis of `A_L`).
fn relax_sdp(
    pr: &Prepared,
    l: MatRef<'_, f64>,
    params: &Corollary2Params,
    d: &[f64],
    nm: Normalization,
    opts: &DesignOptions,
) -> LmiResult<(f64, SolverReport)> {
    let what = RELAX_WHAT;
    let lmi = build_lmi(
        pr,
        l,
        params,
        d,
        Centering::Feasibility { margin: 0.0 },
        true,
        nm,
    )?;
    let sol = solve_problem(&lmi.problem, opts)?;
    let mut report = report_of(
        what,
        &lmi.problem,
        &sol,
        None,
        scaling_desc(&opts.scaling, d),
    );
    report.note = note_with(&report.note, nm);
    let detail = format!(
        "{} iterations, {:.2} s, residuals {:.2e}/{:.2e}",
        sol.iterations, sol.seconds, sol.primal_residual, sol.dual_residual
    );
    require_solved(
        what,
        sol.status,
        || {
            format!(
                "infeasible for every scaling of Δ₁: the Γ bounds and X ⪰ Δ₂⁻¹ conflict \
                 ({detail})"
            )
        },
        || format!("{detail}; {}", al_diagnosis(pr)),
    )?;
    let s = sol.objective;
    if !(s > 0.0 && s.is_finite()) {
        return Err(LmiError::SolverFailed {
            problem: what.into(),
            status: sol.status,
            detail: format!("s* = {s} is not positive ({detail}); {}", al_diagnosis(pr)),
        });
    }
    Ok((1.0 / s, report))
}

/// The data of a Corollary 2 design at a scaled `Δ₁`.
struct Stage<'a> {
    plant: &'a LinearPhs,
    dc: MatRef<'a, f64>,
    l: MatRef<'a, f64>,
    params: &'a Corollary2Params,
    opts: &'a DesignOptions,
}

/// The largest certified design found below the relax SDP's `t*`.
struct Certified {
    t_used: f64,
    delta1_used: Mat<f64>,
    design: FeedbackDesign,
    original_feasible: bool,
    /// What the search did when `t*` itself was not certifiable.
    note: Option<String>,
}

impl Stage<'_> {
    /// A certified design at `Δ₁ → tΔ₁`: the SDP design, else the constructive one.
    fn certified_at(&self, t: f64) -> Result<(Mat<f64>, FeedbackDesign), String> {
        let (plant, dc, l, opts) = (self.plant, self.dc, self.l, self.opts);
        let mut p2 = self.params.clone();
        p2.delta1 = &self.params.delta1 * faer::Scale(t);
        match feedback_lmi(plant, dc, l, &p2, opts).or_else(|e1| {
            feedback_constructive(plant, dc, l, &p2, AlphaChoice::default(), opts)
                .map_err(|e2| format!("t = {t:.4e}: SDP: {e1}; constructive: {e2}"))
        }) {
            Ok(dsg) => Ok((p2.delta1, dsg)),
            Err(msg) => Err(msg),
        }
    }

    /// Certified design at `t = min(backoff·t*, 1)`, then at `t/10`, `t/100`, `t/1000` if the
    /// design at `t` fails (`t*` comes from a margin-free SDP and may be optimistic to solver
    /// accuracy); after a failure, 6 bisection steps in `log t` between the certified `t` and
    /// the failed one keep the largest certified design.
    fn largest_certified(&self, t_max: f64, backoff: f64) -> LmiResult<Certified> {
        let mut t_used = (backoff * t_max).min(1.0);
        let mut attempts = Vec::new();
        let mut found = None;
        let mut t_fail: Option<f64> = None;
        for _ in 0..4 {
            match self.certified_at(t_used) {
                Ok(v) => {
                    found = Some(v);
                    break;
                }
                Err(msg) => {
                    attempts.push(msg);
                    t_fail = Some(t_used);
                }
            }
            t_used *= 0.1;
        }
        let Some((mut delta1_used, mut design)) = found else {
            return Err(LmiError::Infeasible {
                problem: RELAX_WHAT.into(),
                status: SolveStatus::Infeasible,
                max_margin: None,
                detail: format!(
                    "the relax SDP gave t* = {t_max:.4e} but no certified design was found at \
                     min(0.9t*, 1), …, /1000: {}",
                    attempts.join(" | ")
                ),
            });
        };
        let mut note = None;
        if let Some(mut hi) = t_fail {
            for _ in 0..6 {
                let mid = (t_used * hi).sqrt();
                match self.certified_at(mid) {
                    Ok((d1, dsg)) => {
                        t_used = mid;
                        delta1_used = d1;
                        design = dsg;
                    }
                    Err(_) => hi = mid,
                }
            }
            note = Some(format!(
                "the relax SDP's t* = {t_max:.4e} was not certifiable: largest certified t = \
                 {t_used:.4e} (bisection against the failed t = {hi:.4e}); first failure: {}",
                attempts.first().map(String::as_str).unwrap_or("")
            ));
        }
        Ok(Certified {
            t_used,
            delta1_used,
            design,
            original_feasible: t_fail.is_none() && t_used >= 1.0,
            note,
        })
    }
}

/// Hurwitz margin of `A_L` measured by the pre-check (for reports).
pub fn error_margin(plant: &LinearPhs, dc: MatRef<'_, f64>, l: MatRef<'_, f64>) -> LmiResult<f64> {
    let a_d = damped_matrix(plant, dc)?;
    let al = &a_d - matmul(l, plant.c().as_ref());
    certificate::hurwitz_margin("A_D - L C", al.as_ref())
}
