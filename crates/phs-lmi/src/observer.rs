//! Observer gain `L` (Section II-A): Proposition 1 / Corollary 1 (Prajna, van der Schaft,
//! Meinsma 2002) applied to the dual problem (Remark 2), and the two alternatives: the LQE
//! observer and the pole-placement observer (its eigenvalue assignment: [`crate::placement`]).
//!
//! ## Corollary 1 in primal form (`(J_d − R_d)Q_d = A + BF`)
//! With `B⊥` a full-rank `(n−m)×n` annihilator (`B⊥B = 0`) and `E⊥ = B⊥A` (Proposition 1),
//! find `X = Xᵀ` with (eq. (12))
//!
//! ```text
//! Λ₂⁻¹ − X ≺ 0,   X − Λ₁⁻¹ ≺ 0,   Ξ₁ ⪯ M(X) ⪯ Ξ₂,   M(X) = −(E⊥XB⊥ᵀ + B⊥XE⊥ᵀ),
//! ```
//! then (eq. (13)) `S_d = [B⊥; Bᵀ]⁻¹ [E⊥X; −BᵀXE⊥ᵀ(B⊥B⊥ᵀ)⁻¹B⊥ − γBᵀ]` and (eq. (9))
//! `J_d = ½(S_d − S_dᵀ)`, `R_d = −½(S_d + S_dᵀ)`, `Q_d = X⁻¹`,
//! `F = (BᵀB)⁻¹Bᵀ(S_dX⁻¹ − A)`.
//!
//! Why it works: `B⊥S_d = E⊥X = B⊥AX`, so `S_dX⁻¹ − A ∈ range B` and `A + BF = S_dX⁻¹ =
//! (J_d − R_d)Q_d` exactly. With `T = [B⊥; Bᵀ]`,
//! `T S_d Tᵀ = [[E⊥XB⊥ᵀ, E⊥XB], [−BᵀXE⊥ᵀ, −γBᵀB]]`, whose symmetric part is block diagonal:
//! `T R_d Tᵀ = blkdiag(M/2, γBᵀB)`. Hence `R_d ≻ 0 ⟺ M ≻ 0` (for `γ > 0`), and **`Ξ₁, Ξ₂`
//! bound `2×` the damping** seen through `B⊥`. `Λ₂⁻¹ ≺ X ≺ Λ₁⁻¹ ⟺ Λ₁ ≺ Q_d ≺ Λ₂`.
//!
//! ## The choice of `B⊥`
//! Every full-rank annihilator has the same row space, `B⊥ = G·B⊥,orth` with `G` invertible,
//! so `M = G M_orth Gᵀ`: the choice of `B⊥` is the choice of the metric in which `Ξ₁, Ξ₂` are
//! read, and it decides feasibility (measured: the paper's MEMS observer parameters are
//! infeasible with the orthonormal annihilator and feasible with `[0 1 0; c₃ 0 −c₁]`).
//! Default: orthonormal rows from the SVD (in the original units); or user-given, validated.
//!
//! ## Dual problem (Remark 2)
//! `A → A_Dᵀ`, `B → Cᵀ`, `F → −Lᵀ`: `(J_d − R_d)Q_d = A_Dᵀ − CᵀLᵀ = (A_D − LC)ᵀ`, so
//! `A_D − LC = Q_d(−J_d − R_d)` is Hurwitz (`R_d ≻ 0`, `Q_d ≻ 0`).

use faer::{Mat, MatRef};
use phs_core::dense::{
    check_finite, check_shape, matmul, numerical_rank, skew_part, solve, spd_inverse, sym_part,
    sym_residual,
};
use phs_core::LinearPhs;
use serde::{Deserialize, Serialize};

use crate::certificate::{self, ObserverCertificate};
use crate::error::{Ctx, LmiError, LmiResult};
use crate::margin::{note_with, scaling_desc, solve_margin, try_normalizations, MarginLmi};
use crate::normalize::{inv_chol_factor, lower_normalizer, margin_metric, Normalization};
use crate::options::{DesignOptions, SolverReport};
use crate::placement::{
    check_poles, place_poles, require_controllable, PlaceParams, PlacementError,
};
use crate::scaling::{recip, resolve, scale, scale_cols, scale_rows};

/// The annihilator `B⊥` of Proposition 1 (for the observer: of `Cᵀ`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum BPerp {
    /// Orthonormal rows spanning the left null space (SVD), in the original units.
    #[default]
    Orthonormal,
    /// A user-given `(n−m)×n` matrix (validated: full rank, `B⊥B = 0`).
    Given(#[serde(with = "phs_core::serde_mat")] Mat<f64>),
}

/// Parameters of Corollary 1 (eq. (12)–(13)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corollary1Params {
    /// `Λ₁` (n×n): `Λ₁ ≺ Q_d`.
    #[serde(rename = "Lambda1", with = "phs_core::serde_mat")]
    pub lambda1: Mat<f64>,
    /// `Λ₂` (n×n): `Q_d ≺ Λ₂`.
    #[serde(rename = "Lambda2", with = "phs_core::serde_mat")]
    pub lambda2: Mat<f64>,
    /// `Ξ₁` ((n−m)×(n−m)).
    #[serde(rename = "Xi1", with = "phs_core::serde_mat")]
    pub xi1: Mat<f64>,
    /// `Ξ₂` ((n−m)×(n−m)).
    #[serde(rename = "Xi2", with = "phs_core::serde_mat")]
    pub xi2: Mat<f64>,
    /// `γ > 0` of eq. (13).
    pub gamma: f64,
    /// Annihilator choice.
    #[serde(default)]
    pub b_perp: BPerp,
}

impl Corollary1Params {
    /// Scalar multiples of identities: `Λ₁ = l1·I_n`, `Λ₂ = l2·I_n`, `Ξ₁ = x1·I_{n−m}`,
    /// `Ξ₂ = x2·I_{n−m}` (the paper's Table I form).
    pub fn scaled_identity(
        n: usize,
        m: usize,
        l1: f64,
        l2: f64,
        x1: f64,
        x2: f64,
        gamma: f64,
    ) -> Self {
        let k = n.saturating_sub(m);
        Self {
            lambda1: Mat::<f64>::identity(n, n) * faer::Scale(l1),
            lambda2: Mat::<f64>::identity(n, n) * faer::Scale(l2),
            xi1: Mat::<f64>::identity(k, k) * faer::Scale(x1),
            xi2: Mat::<f64>::identity(k, k) * faer::Scale(x2),
            gamma,
            b_perp: BPerp::Orthonormal,
        }
    }
}

/// Result of Corollary 1 in primal form: `(J_d − R_d)Q_d = A + BF`, original units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corollary1Design {
    /// `X = Q_d⁻¹`.
    #[serde(rename = "X", with = "phs_core::serde_mat")]
    pub x: Mat<f64>,
    /// `S_d` (eq. (13)).
    #[serde(rename = "Sd", with = "phs_core::serde_mat")]
    pub sd: Mat<f64>,
    /// `J_d`.
    #[serde(rename = "Jd", with = "phs_core::serde_mat")]
    pub jd: Mat<f64>,
    /// `R_d`.
    #[serde(rename = "Rd", with = "phs_core::serde_mat")]
    pub rd: Mat<f64>,
    /// `Q_d`.
    #[serde(rename = "Qd", with = "phs_core::serde_mat")]
    pub qd: Mat<f64>,
    /// `F` (eq. (9)).
    #[serde(rename = "F", with = "phs_core::serde_mat")]
    pub f: Mat<f64>,
    /// The annihilator used.
    #[serde(rename = "Bperp", with = "phs_core::serde_mat")]
    pub b_perp: Mat<f64>,
    /// Relative margin τ* reached (margin formulation).
    pub margin: Option<f64>,
    /// The parameters `Λ₁, Λ₂, Ξ₁, Ξ₂, γ` the design satisfies.
    #[serde(default)]
    pub params: Option<Corollary1Params>,
}

/// An observer gain with its certificate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObserverGain {
    /// `L` (n×m).
    #[serde(rename = "L", with = "phs_core::serde_mat")]
    pub l: Mat<f64>,
    /// `"Corollary 1 (dual)"`, `"LQE"` or `"pole placement"`.
    pub method: String,
    /// The dual PHS `(J_d − R_d)Q_d = A_Dᵀ − CᵀLᵀ` (Corollary 1 only).
    pub dual: Option<Corollary1Design>,
    /// The Riccati solution `P` (LQE only).
    #[serde(rename = "P", with = "phs_core::serde_mat::opt")]
    pub p: Option<Mat<f64>>,
    /// Certificate.
    pub certificate: ObserverCertificate,
    /// SDP report (Corollary 1 only).
    pub solver: Option<SolverReport>,
}

/// `A_D = A − B D_c C` (eq. (2)); validates `D_c = D_cᵀ ≻ 0` (m×m).
pub fn damped_matrix(plant: &LinearPhs, dc: MatRef<'_, f64>) -> LmiResult<Mat<f64>> {
    let m = plant.m();
    check_shape("Dc", dc, m, m).ctx("D_c")?;
    check_finite("Dc", dc).ctx("D_c")?;
    phs_core::linear::check_pd("Dc", dc, 1e-10, 0.0)
        .ctx("D_c must be symmetric positive definite")?;
    let bdc = matmul(plant.b(), dc);
    Ok(plant.a() - matmul(bdc.as_ref(), plant.c().as_ref()))
}

/// Orthonormal `(n−m)×n` annihilator of the `n×m` full-rank `b` (`B⊥ b = 0`, `B⊥B⊥ᵀ = I`).
pub fn orthonormal_annihilator(b: MatRef<'_, f64>) -> LmiResult<Mat<f64>> {
    let (n, m) = (b.nrows(), b.ncols());
    let (rank, ratio) = numerical_rank("B", b, 1e-12).ctx("annihilator")?;
    if rank < m {
        return Err(LmiError::model(
            "annihilator",
            phs_core::PhsError::RankDeficient {
                name: "B".into(),
                rank,
                expected: m,
                ratio,
            },
        ));
    }
    let svd = b
        .svd()
        .map_err(|e| LmiError::param("B", format!("SVD failed: {e:?}")))?;
    let u = svd.U();
    Ok(Mat::from_fn(n - m, n, |i, j| u[(j, m + i)]))
}

/// Validates a user annihilator: shape `(n−m)×n`, `‖B⊥b‖ ≤ 1e-10‖B⊥‖‖b‖`, full row rank.
pub fn validate_annihilator(bp: MatRef<'_, f64>, b: MatRef<'_, f64>) -> LmiResult<()> {
    let (n, m) = (b.nrows(), b.ncols());
    check_shape("Bperp", bp, n - m, n).ctx("b_perp")?;
    check_finite("Bperp", bp).ctx("b_perp")?;
    let r = matmul(bp, b).norm_l2();
    if r > 1e-10 * bp.norm_l2() * b.norm_l2() {
        return Err(LmiError::param(
            "b_perp",
            format!(
                "does not annihilate: ‖B⊥B‖_F = {r:.3e} (‖B⊥‖ = {:.3e}, ‖B‖ = {:.3e})",
                bp.norm_l2(),
                b.norm_l2()
            ),
        ));
    }
    let (rank, ratio) = numerical_rank("Bperp", bp, 1e-12).ctx("b_perp")?;
    if rank < n - m {
        return Err(LmiError::param(
            "b_perp",
            format!(
                "rank {rank} < n − m = {} (σ_min/σ_max = {ratio:.3e})",
                n - m
            ),
        ));
    }
    Ok(())
}

fn check_sym_param(name: &str, m: MatRef<'_, f64>, k: usize) -> LmiResult<()> {
    check_shape(name, m, k, k).ctx("design parameter")?;
    check_finite(name, m).ctx("design parameter")?;
    let r = sym_residual(m);
    if r > 1e-12 * phs_core::dense::max_abs(m).max(f64::MIN_POSITIVE) {
        return Err(LmiError::param(
            name,
            format!("not symmetric: ‖M − Mᵀ‖_max = {r:.3e}"),
        ));
    }
    Ok(())
}

/// Errors unless `λ_min(M) > 0` (strict) or `≥ 0`.
pub(crate) fn check_definite(name: &str, m: MatRef<'_, f64>, strict: bool) -> LmiResult<()> {
    let (lmin, lmax) = phs_core::dense::sym_eig_range(name, m).ctx(name)?;
    let tol = 1e-12 * lmax.abs();
    let ok = if strict { lmin > tol } else { lmin >= -tol };
    if !ok {
        return Err(LmiError::param(
            name,
            format!(
                "must be positive {}definite; smallest eigenvalue {lmin:.4e}",
                if strict { "" } else { "semi" }
            ),
        ));
    }
    Ok(())
}

/// Pre-checks of Corollary 1: shapes, symmetry, `0 ≺ Λ₁ ≺ Λ₂`, `0 ⪯ Ξ₁ ≺ Ξ₂`, `γ > 0`.
pub fn check_corollary1_params(p: &Corollary1Params, n: usize, m: usize) -> LmiResult<()> {
    check_sym_param("Lambda1", p.lambda1.as_ref(), n)?;
    check_sym_param("Lambda2", p.lambda2.as_ref(), n)?;
    check_sym_param("Xi1", p.xi1.as_ref(), n - m)?;
    check_sym_param("Xi2", p.xi2.as_ref(), n - m)?;
    check_definite("Lambda1", p.lambda1.as_ref(), true)?;
    check_definite(
        "Lambda2 - Lambda1",
        (&p.lambda2 - &p.lambda1).as_ref(),
        true,
    )?;
    check_definite("Xi1", p.xi1.as_ref(), false)?;
    check_definite("Xi2 - Xi1", (&p.xi2 - &p.xi1).as_ref(), true)?;
    if !(p.gamma.is_finite() && p.gamma > 0.0) {
        return Err(LmiError::param(
            "gamma",
            format!("must be finite and > 0, got {}", p.gamma),
        ));
    }
    Ok(())
}

/// Corollary 1 in z-coordinates `x_p = diag(dp) z` of the primal problem, mapped back.
#[allow(clippy::too_many_arguments)]
fn corollary1_core(
    what: &str,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    p: &Corollary1Params,
    b_perp: &Mat<f64>,
    dp: &[f64],
    opts: &DesignOptions,
    scaling: String,
    norm: Normalization,
) -> LmiResult<(Corollary1Design, SolverReport)> {
    let n = a.nrows();
    let di = recip(dp);
    // z-coordinates: A_z = T⁻¹AT, B_z = T⁻¹B, Λ_z = TΛT, B⊥_z = B⊥T, X_z = T⁻¹XT⁻¹.
    let az = scale(a, &di, dp);
    let l1z = scale(p.lambda1.as_ref(), dp, dp);
    let l2z = scale(p.lambda2.as_ref(), dp, dp);
    let bpz = scale_cols(b_perp.as_ref(), dp);
    let ez = matmul(bpz.as_ref(), az.as_ref());
    let l1i = spd_inverse("Lambda1", l1z.as_ref()).ctx(what)?;
    let l2i = spd_inverse("Lambda2", l2z.as_ref()).ctx(what)?;
    let w_l = &l1i - &l2i;
    let w_x = &p.xi2 - &p.xi1;
    let id = Mat::<f64>::identity(n, n);
    let half = &id * faer::Scale(0.5);
    let mhalf = &id * faer::Scale(-0.5);
    // Margins in the metric of the bound each side protects (normalize::margin_metric); blocks
    // normalized by normalize::lower_normalizer (lower sides) and the width (upper sides): X ⪰ (1+ε)Λ₂⁻¹, X ⪯ (1−ε)Λ₁⁻¹, M ⪰ (1+ε)Ξ₁ (Ξ₁ + εW
    // if Ξ₁ is singular), M ⪯ (1−ε)Ξ₂.
    let n_lo = margin_metric(&l2i, &w_l);
    let n_hi = margin_metric(&l1i, &w_l);
    let n_xlo = margin_metric(&p.xi1, &w_x);
    let n_xhi = margin_metric(&p.xi2, &w_x);
    let v_lo = lower_normalizer("Lambda2^{-1} # W", &l2i, &w_l, norm)?;
    let v_hi = inv_chol_factor("Lambda1^{-1} - Lambda2^{-1}", w_l.as_ref())?;
    let v_xlo = lower_normalizer("Xi1 # W", &p.xi1, &w_x, norm)?;
    let v_xhi = inv_chol_factor("Xi2 - Xi1", w_x.as_ref())?;
    let mut lmi = MarginLmi::new(n, opts.centering);
    lmi.add(
        "X - Lambda2^{-1} > 0",
        &v_lo,
        &(-&l2i),
        &[(half.clone(), id.clone())],
        Some(&n_lo),
    );
    lmi.add(
        "Lambda1^{-1} - X > 0",
        &v_hi,
        &l1i,
        &[(mhalf, id.clone())],
        Some(&n_hi),
    );
    lmi.add(
        "M(X) - Xi1 >= 0",
        &v_xlo,
        &(-&p.xi1),
        &[(-&ez, bpz.clone())],
        Some(&n_xlo),
    );
    lmi.add(
        "Xi2 - M(X) >= 0",
        &v_xhi,
        &p.xi2,
        &[(ez.clone(), bpz.clone())],
        Some(&n_xhi),
    );
    let (xz, tau, mut report) = solve_margin(what, &lmi, opts, scaling)?;
    report.note = note_with(&report.note, norm);
    // X maps back exactly (X = T X_z T); the completion of eq. (13) and (9) is evaluated in
    // the model's own coordinates with the user's B⊥ and γ (see `completion`).
    let x = scale(sym_part(xz.as_ref()).as_ref(), dp, dp);
    let mut design = completion(what, a, b, b_perp, p.gamma, x)?;
    design.margin = tau;
    design.params = Some(p.clone());
    Ok((design, report))
}

/// The completion of Corollary 1 from `X`, in the coordinates of `a`, `b` and `b_perp` (the
/// model's own): eq. (13)
/// `S_d = [B⊥; Bᵀ]⁻¹ [E⊥X; −BᵀXE⊥ᵀ(B⊥B⊥ᵀ)⁻¹B⊥ − γBᵀ]` with `E⊥ = B⊥A`, then eq. (9)
/// `J_d = ½(S_d − S_dᵀ)`, `R_d = −½(S_d + S_dᵀ)`, `Q_d = X⁻¹` and
/// `F = (BᵀB)⁻¹Bᵀ(S_dQ_d − A)`.
///
/// The lower block of eq. (13) is not covariant under a change of coordinates `x = Tz` (`γBᵀ`
/// and `(B⊥B⊥ᵀ)⁻¹` change with `T`), so it is evaluated here, never in the solver's scaled
/// coordinates: `L` is then a function of the problem (`A`, `B`, `B⊥`, `γ` and the analytic
/// centre `X`) alone. `F` is independent of the left inverse used: `S_dQ_d − A ∈ range B`
/// exactly (`B⊥S_d = E⊥X`).
pub fn completion(
    what: &str,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    b_perp: &Mat<f64>,
    gamma: f64,
    x: Mat<f64>,
) -> LmiResult<Corollary1Design> {
    let n = a.nrows();
    let k = b_perp.nrows();
    let m = b.ncols();
    let e = matmul(b_perp.as_ref(), a);
    let tm = Mat::from_fn(
        n,
        n,
        |i, j| {
            if i < k {
                b_perp[(i, j)]
            } else {
                b[(j, i - k)]
            }
        },
    );
    let ex = matmul(e.as_ref(), x.as_ref());
    let bbt = matmul(b_perp.as_ref(), b_perp.transpose());
    let pinv = solve("B⊥B⊥ᵀ", bbt.as_ref(), b_perp.as_ref()).ctx(what)?; // (B⊥B⊥ᵀ)⁻¹B⊥
    let lower = -phs_core::dense::matmul3(b.transpose(), ex.transpose(), pinv.as_ref())
        - b.transpose() * faer::Scale(gamma);
    let rhs = Mat::from_fn(
        n,
        n,
        |i, j| {
            if i < k {
                ex[(i, j)]
            } else {
                lower[(i - k, j)]
            }
        },
    );
    let sd = solve("[B⊥; Bᵀ]", tm.as_ref(), rhs.as_ref()).ctx(what)?;
    let jd = skew_part(sd.as_ref());
    let rd = -sym_part(sd.as_ref());
    let qd = spd_inverse("X", x.as_ref()).ctx(what)?;
    let btb = matmul(b.transpose(), b);
    let sq = matmul(sd.as_ref(), qd.as_ref()) - a;
    let f = solve(
        "BᵀB",
        btb.as_ref(),
        matmul(b.transpose(), sq.as_ref()).as_ref(),
    )
    .ctx(what)?;
    debug_assert_eq!(f.nrows(), m);
    Ok(Corollary1Design {
        x,
        sd,
        jd,
        rd,
        qd,
        f,
        b_perp: b_perp.clone(),
        margin: None,
        params: None,
    })
}

fn resolve_annihilator(bp: &BPerp, b: MatRef<'_, f64>) -> LmiResult<Mat<f64>> {
    match bp {
        BPerp::Orthonormal => orthonormal_annihilator(b),
        BPerp::Given(m) => {
            validate_annihilator(m.as_ref(), b)?;
            Ok(m.clone())
        }
    }
}

/// Corollary 1 in primal form: `(J_d − R_d)Q_d = A + BF` (eq. (12)–(13), (9)). The SDP is
/// solved in the coordinates chosen by `opts.scaling` (balancing of `[A B; Bᵀ 0]`).
pub fn corollary1(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    params: &Corollary1Params,
    opts: &DesignOptions,
) -> LmiResult<(Corollary1Design, SolverReport)> {
    let n = phs_core::dense::check_square("A", a).ctx("Corollary 1")?;
    check_shape("B", b, n, b.ncols()).ctx("Corollary 1")?;
    let m = b.ncols();
    if m == 0 || m >= n {
        return Err(LmiError::param(
            "B",
            format!("needs 1 ≤ m < n, got m = {m}, n = {n}"),
        ));
    }
    check_corollary1_params(params, n, m)?;
    let bp = resolve_annihilator(&params.b_perp, b)?;
    let dp = resolve(&opts.scaling, a, b, b.transpose())?;
    let sd = scaling_desc(&opts.scaling, &dp);
    try_normalizations(opts, |nm| {
        corollary1_core(
            "Corollary 1 (eq. 12)",
            a,
            b,
            params,
            &bp,
            &dp,
            opts,
            sd.clone(),
            nm,
        )
    })
}

/// Observer gain by the dual of Corollary 1 (Remark 2): `A → A_Dᵀ`, `B → Cᵀ`, `L = −Fᵀ`,
/// with `A_D = A − BD_cC`. `params.b_perp` annihilates `Cᵀ` (`(n−m)×n`). The SDP is solved in
/// the balanced coordinates of the plant and the result is certified in the original units.
pub fn observer_lmi(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    params: &Corollary1Params,
    opts: &DesignOptions,
) -> LmiResult<ObserverGain> {
    let (n, m) = (plant.n(), plant.m());
    if m >= n {
        return Err(LmiError::param(
            "B",
            format!("Corollary 1 needs m < n, got m = {m}, n = {n}"),
        ));
    }
    let a_d = damped_matrix(plant, dc)?;
    let c = plant.c();
    check_corollary1_params(params, n, m)?;
    let ct = c.transpose().to_owned();
    let bp = resolve_annihilator(&params.b_perp, ct.as_ref())?;
    let d = resolve(&opts.scaling, a_d.as_ref(), plant.b(), c.as_ref())?;
    let dp = recip(&d);
    let what = "Corollary 1 (dual, observer, eq. 12)";
    try_normalizations(opts, |nm| {
        let (dual, report) = corollary1_core(
            what,
            a_d.transpose(),
            ct.as_ref(),
            params,
            &bp,
            &dp,
            opts,
            scaling_desc(&opts.scaling, &d),
            nm,
        )?;
        let l = -dual.f.transpose().to_owned();
        let cert = certificate::certify_observer_lmi(
            &certificate::ObserverLmiInputs {
                a_d: a_d.as_ref(),
                c: c.as_ref(),
                l: l.as_ref(),
                jd: dual.jd.as_ref(),
                rd: dual.rd.as_ref(),
                qd: dual.qd.as_ref(),
                x: dual.x.as_ref(),
                b_perp: bp.as_ref(),
                lambda: certificate::BoundPair {
                    name: "Lambda",
                    lower: params.lambda1.as_ref(),
                    upper: params.lambda2.as_ref(),
                },
                xi: certificate::BoundPair {
                    name: "Xi",
                    lower: params.xi1.as_ref(),
                    upper: params.xi2.as_ref(),
                },
                d: &d,
            },
            &opts.tol,
        )?;
        certificate::require("observer (Corollary 1, dual)", cert.pass, &cert.failures)?;
        Ok(ObserverGain {
            l,
            method: "Corollary 1 (dual)".into(),
            dual: Some(dual),
            p: None,
            certificate: cert,
            solver: Some(report),
        })
    })
}

/// Parameters of the LQE observer (Table I, LQE column): `Q̄` (n×n, ⪰ 0), `R̄` (m×m, ≻ 0),
/// `N̄` (n×m, optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LqeParams {
    /// `Q̄`.
    #[serde(rename = "Qbar", with = "phs_core::serde_mat")]
    pub q_bar: Mat<f64>,
    /// `R̄`.
    #[serde(rename = "Rbar", with = "phs_core::serde_mat")]
    pub r_bar: Mat<f64>,
    /// `N̄`.
    #[serde(rename = "Nbar", with = "phs_core::serde_mat::opt", default)]
    pub n_bar: Option<Mat<f64>>,
}

/// Required relative Riccati residual of an LQE design.
pub const RICCATI_TOL: f64 = 1e-10;

/// LQE observer: `A_D P + P A_Dᵀ − (PCᵀ + N̄)R̄⁻¹(CP + N̄ᵀ) + Q̄ = 0`, `L = (PCᵀ + N̄)R̄⁻¹`,
/// solved by [`crate::riccati::lqe`] and certified independently (residual recomputed here,
/// `≤ 1e-10` relative; `A_D − LC` Hurwitz).
pub fn observer_lqe(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    params: &LqeParams,
    opts: &DesignOptions,
) -> LmiResult<ObserverGain> {
    let a_d = damped_matrix(plant, dc)?;
    let c = plant.c();
    let g = crate::riccati::lqe(
        a_d.as_ref(),
        c.as_ref(),
        params.q_bar.as_ref(),
        params.r_bar.as_ref(),
        params.n_bar.as_ref().map(|m| m.as_ref()),
    )
    .ctx("LQE (riccati::lqe)")?;
    let cert = certificate::certify_observer_lqe(
        a_d.as_ref(),
        c.as_ref(),
        g.l.as_ref(),
        g.p.as_ref(),
        params.q_bar.as_ref(),
        params.r_bar.as_ref(),
        params.n_bar.as_ref().map(|m| m.as_ref()),
        RICCATI_TOL,
        &opts.tol,
    )?;
    certificate::require("observer (LQE)", cert.pass, &cert.failures)?;
    Ok(ObserverGain {
        l: g.l,
        method: "LQE".into(),
        dual: None,
        p: Some(g.p),
        certificate: cert,
        solver: None,
    })
}

/// Observer gain by pole placement on the dual pair: `K = place(A_Dᵀ, Cᵀ, poles)`, `L = Kᵀ`, so
/// that `eig(A_D − LC) = eig(A_Dᵀ − CᵀK)` = `poles`. Solved in the balanced coordinates of
/// the plant, whatever `opts.scaling` says (the eigenvalues do not depend on the coordinates;
/// the eigenvector conditioning that KNV optimizes does, and the balancing is equivariant, so
/// the gain does not depend on the state's units), certified in the original units.
pub fn observer_place(
    plant: &LinearPhs,
    dc: MatRef<'_, f64>,
    params: &PlaceParams,
    opts: &DesignOptions,
) -> LmiResult<ObserverGain> {
    let what = "observer (pole placement)";
    let place_err = |e: PlacementError| LmiError::Placement {
        context: what.into(),
        source: e,
    };
    let a_d = damped_matrix(plant, dc)?;
    let c = plant.c();
    let (n, m) = (plant.n(), plant.m());
    check_poles(&params.poles, n, m).map_err(place_err)?;
    if let Some(&(re, im)) = params.poles.iter().find(|p| !(p.0 < 0.0)) {
        return Err(place_err(PlacementError::NotStable { re, im }));
    }
    // Always the balancing, whatever `opts.scaling` says: KNV maximises the eigenvector
    // conditioning in the coordinates it works in, so its gain (for m > 1) depends on them.
    // The balancing is equivariant under a change of state units (`scaling` module docs), so
    // the gain is a function of the problem alone; a user scaling would make it a function of
    // that choice.
    let d = crate::scaling::balance(a_d.as_ref(), plant.b(), c.as_ref());
    let di = recip(&d);
    // Dual pair in z-coordinates x = diag(d) z: A_z = T⁻¹A_DT, C_z = CT, so (A_zᵀ, C_zᵀ).
    let adz_t = scale(a_d.as_ref(), &di, &d).transpose().to_owned();
    let cz_t = scale_cols(c.as_ref(), &d).transpose().to_owned();
    require_controllable(
        "(A_Dᵀ, Cᵀ) (i.e. (A_D, C) observable)",
        adz_t.as_ref(),
        cz_t.as_ref(),
    )
    .map_err(place_err)?;
    let pl = place_poles(
        adz_t.as_ref(),
        cz_t.as_ref(),
        &params.poles,
        &params.options,
    )
    .map_err(place_err)?;
    // L_z = Kᵀ; L = T L_z.
    let l = scale_rows(pl.k.transpose(), &d);
    let cert = certificate::certify_observer_place(
        a_d.as_ref(),
        c.as_ref(),
        l.as_ref(),
        params,
        &pl,
        &opts.tol,
    )
    .map_err(|e| match e {
        LmiError::Model { context, source } => LmiError::Model {
            context: format!("{what}: {context}"),
            source,
        },
        other => other,
    })?;
    certificate::require(what, cert.pass, &cert.failures)?;
    Ok(ObserverGain {
        l,
        method: "pole placement".into(),
        dual: None,
        p: None,
        certificate: cert,
        solver: None,
    })
}
