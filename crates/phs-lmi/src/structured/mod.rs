//! # The structured SDP backend
//!
//! A primal–dual interior-point solver for [`LmiProblem`]s whose blocks are
//! `F_k = C_k + Σ (A X Bᵀ + B X Aᵀ) + Σ t·M ⪰ 0` — the LMIs of Corollaries 1 and 2 (eqs.
//! (Ineq:LMIDesign), (Ineq:LMI1)) and the relax mode.
//!
//! The LMI is the dual-standard form `max bᵀy s.t. S = C + Σᵢ yᵢ Fᵢ ⪰ 0`, `y` the packed entries
//! of the matrix variables and the scalars. Each iteration (NT direction, Mehrotra
//! predictor–corrector, infeasible start) solves the Schur complement system
//! `M Δy = r`, `M_ij = Σ_k ⟨F_{k,i}, W_k F_{k,j} W_k⟩`, on the `m = Σ k(k+1)/2 + #scalars` unknowns.
//! `M` is assembled from the congruence terms with the identity
//! `(B⊗A)ᵀ(W⊗W)(D⊗C) = (BᵀWD)⊗(AᵀWC)`: its entries are sums of products of entries of the
//! `k×k` matrices `AᵀWA`, `AᵀWB`, `BᵀWA`, `BᵀWB` (O(k⁴) per block and pair of terms), then
//! factored by one dense sequential Cholesky (O(m³/3)); the `Fᵢ` are never formed. Right-hand
//! sides use the adjoint `Σ (AᵀZB + BᵀZA)` in O(k³), and every solve is refined against the
//! matrix-free product `M v = 𝒜(W 𝒜ᵀ(v) W)`.
//!
//! Infeasibility: the solver detects `Z / (−⟨C, Z⟩)` approaching a Farkas certificate
//! (`Z ⪰ 0`, `Σ⟨F_{k,i}, Z_k⟩ = 0`, `Σ⟨C_k, Z_k⟩ < 0`); for [`Objective::Feasibility`] it solves
//! the phase-I problem `max τ s.t. F_k − τ I ⪰ 0, τ ≤ 1` (always strictly feasible) and an optimum
//! `τ* < 0` yields the certificate. Either way the certificate is re-checked by
//! [`verify_farkas`] on the user's problem before `Infeasible` is reported.
//!
//! Deterministic: sequential faer kernels only (`Par::Seq`), fixed iteration logic.
//! See `docs/structured-solver.md` for the formulas, complexity and measured timings.

pub(crate) mod dense;
mod farkas;
mod ipm;
pub(crate) mod model;

use std::time::Instant;

use faer::Mat;

use crate::progress::Progress;

pub use farkas::{verify_farkas, verify_farkas_with_radius, FarkasCheck, FARKAS_MIN_RADIUS};

use crate::problem::{
    BackendError, LmiProblem, LmiSolution, Objective, SolveStatus, VarKind, VarValue,
};
pub(crate) use ipm::equilibrate;
use ipm::Exit;
use model::{IVar, Model};

/// Backend name reported in [`LmiSolution::backend`].
pub const BACKEND: &str = "structured";

/// Settings of the structured solver (build with [`StructuredSettings::builder`], or start
/// from [`Default`]; [`solve`] checks them). The iteration trace goes to the [`log`] facade:
/// one line per iteration and the kernels' timings at `debug`, the CG steps at `trace`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct StructuredSettings {
    /// Iteration limit.
    pub max_iter: u32,
    /// Relative duality gap `g / max(1, min(|bᵀy|, |⟨C,Z⟩|))` to stop at, with
    /// `g = max(|⟨C,Z⟩ − bᵀy|, ⟨S,Z⟩)` (Clarabel's `tol_gap_rel`); stopping also needs the
    /// residuals below `tol_feas`.
    pub tol_gap_rel: f64,
    /// Absolute duality gap `g` that also stops the iteration (Clarabel's `tol_gap_abs`).
    pub tol_gap_abs: f64,
    /// Relative primal `‖C + 𝒜ᵀy − S‖ / max(1, ‖C‖_∞ + ‖y‖ + ‖S‖)` and dual
    /// `‖𝒜Z + b‖ / max(1, ‖b‖_∞ + ‖y‖ + ‖Z‖)` residuals to stop at — Clarabel's normalisation,
    /// evaluated in the solver's block-normalised data.
    pub tol_feas: f64,
    /// Threshold for the infeasibility / unboundedness detection.
    pub tol_infeas: f64,
    /// Reduced gap tolerance: a stopped iteration meeting it reports `AlmostSolved`.
    pub reduced_tol_gap_rel: f64,
    /// Reduced feasibility tolerance.
    pub reduced_tol_feas: f64,
}

impl Default for StructuredSettings {
    fn default() -> Self {
        Self {
            max_iter: 100,
            tol_gap_rel: 1e-8,
            tol_gap_abs: 1e-8,
            tol_feas: 1e-8,
            tol_infeas: 1e-8,
            reduced_tol_gap_rel: 5e-5,
            reduced_tol_feas: 1e-4,
        }
    }
}

impl StructuredSettings {
    /// A builder starting from the defaults, in the style of Clarabel's
    /// `DefaultSettingsBuilder`:
    ///
    /// ```
    /// use phs_lmi::structured::StructuredSettings;
    /// let st = StructuredSettings::builder().max_iter(50).tol_feas(1e-9).build()?;
    /// assert_eq!(st.max_iter, 50);
    /// assert!(StructuredSettings::builder().tol_gap_rel(-1.0).build().is_err());
    /// # Ok::<(), phs_lmi::problem::BackendError>(())
    /// ```
    pub fn builder() -> StructuredSettingsBuilder {
        StructuredSettingsBuilder(Self::default())
    }
}

/// Builder of [`StructuredSettings`]; [`build`](StructuredSettingsBuilder::build) checks the
/// tolerances.
#[derive(Debug, Clone)]
pub struct StructuredSettingsBuilder(StructuredSettings);

macro_rules! setters {
    ($($(#[$doc:meta])* $field:ident: $ty:ty),* $(,)?) => {
        impl StructuredSettingsBuilder {
            $(
                $(#[$doc])*
                pub fn $field(mut self, v: $ty) -> Self {
                    self.0.$field = v;
                    self
                }
            )*
        }
    };
}

setters! {
    /// [`StructuredSettings::max_iter`].
    max_iter: u32,
    /// [`StructuredSettings::tol_gap_rel`].
    tol_gap_rel: f64,
    /// [`StructuredSettings::tol_gap_abs`].
    tol_gap_abs: f64,
    /// [`StructuredSettings::tol_feas`].
    tol_feas: f64,
    /// [`StructuredSettings::tol_infeas`].
    tol_infeas: f64,
    /// [`StructuredSettings::reduced_tol_gap_rel`].
    reduced_tol_gap_rel: f64,
    /// [`StructuredSettings::reduced_tol_feas`].
    reduced_tol_feas: f64,
}

impl StructuredSettingsBuilder {
    /// The settings, or the first tolerance that is not finite and positive.
    pub fn build(self) -> Result<StructuredSettings, BackendError> {
        check_settings(&self.0)?;
        Ok(self.0)
    }
}

fn check_settings(st: &StructuredSettings) -> Result<(), BackendError> {
    let bad = |field: &str, v: f64| BackendError {
        backend: BACKEND,
        message: format!("settings.{field} = {v}: must be finite and positive"),
    };
    for (f, v) in [
        ("tol_gap_rel", st.tol_gap_rel),
        ("tol_gap_abs", st.tol_gap_abs),
        ("tol_feas", st.tol_feas),
        ("tol_infeas", st.tol_infeas),
        ("reduced_tol_gap_rel", st.reduced_tol_gap_rel),
        ("reduced_tol_feas", st.reduced_tol_feas),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(f, v));
        }
    }
    Ok(())
}

/// Solves an LMI problem with the structured interior-point method.
///
/// `values` are in the order of `problem.vars`; `dual` holds the block multipliers `Z_k ⪰ 0`
/// (for `Infeasible`, a Farkas certificate that passed [`verify_farkas`]).
pub fn solve(
    problem: &LmiProblem,
    settings: &StructuredSettings,
) -> Result<LmiSolution, BackendError> {
    solve_observed(problem, settings, &Progress::none())
}

/// [`solve`], reporting every iteration to `progress`.
pub fn solve_observed(
    problem: &LmiProblem,
    settings: &StructuredSettings,
    progress: &Progress,
) -> Result<LmiSolution, BackendError> {
    let t0 = Instant::now();
    check_settings(settings)?;
    let model = Model::compile(problem)?;
    let res = ipm::run(&model, settings, progress);

    let values: Vec<VarValue> = problem
        .vars
        .iter()
        .enumerate()
        .map(|(v, decl)| match (decl.kind, model.vars[v]) {
            (VarKind::Symmetric(_), IVar::Sym { .. }) => {
                VarValue::Symmetric(model.unpack(v, &res.y))
            }
            (_, var) => VarValue::Scalar(res.y[var.off()]),
        })
        .collect();
    // Multipliers of the user's blocks: Z_k = scale_k · Z̃_k.
    let user_duals = |z: &[Mat<f64>]| -> Vec<Mat<f64>> {
        model
            .blocks
            .iter()
            .zip(z)
            .filter(|(b, _)| b.user.is_some())
            .map(|(b, zk)| zk * faer::Scale(b.scale))
            .collect()
    };
    let margin = model.margin.map(|tv| res.y[model.vars[tv].off()]);
    let mut dual = Some(user_duals(&res.z));
    let status = match res.exit {
        Exit::FeasiblePoint => SolveStatus::Solved,
        Exit::Optimal | Exit::AlmostOptimal => match margin {
            Some(tau) if tau < 0.0 => {
                // Phase-I optimum below zero: Z is a Farkas certificate.
                let zs = user_duals(&res.z);
                if verify_farkas(problem, &zs).valid {
                    dual = Some(zs);
                    SolveStatus::Infeasible
                } else {
                    SolveStatus::NumericalError
                }
            }
            _ if res.exit == Exit::Optimal => SolveStatus::Solved,
            _ => SolveStatus::AlmostSolved,
        },
        Exit::Infeasible => {
            let zs = user_duals(&res.z);
            if verify_farkas(problem, &zs).valid {
                dual = Some(zs);
                SolveStatus::Infeasible
            } else {
                SolveStatus::NumericalError
            }
        }
        Exit::Unbounded => SolveStatus::Unbounded,
        Exit::MaxIterations => SolveStatus::MaxIterations,
        Exit::Numerical => SolveStatus::NumericalError,
    };
    let objective = match &problem.objective {
        Objective::Feasibility => 0.0,
        _ => model.obj_sign * res.pobj,
    };
    Ok(LmiSolution {
        status,
        values,
        objective,
        iterations: res.iterations,
        seconds: t0.elapsed().as_secs_f64(),
        primal_residual: res.pres,
        dual_residual: res.dres,
        backend: BACKEND,
        dual,
    })
}
