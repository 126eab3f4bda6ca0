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
mod settings;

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
use settings::check_settings;
pub use settings::{StructuredSettings, StructuredSettingsBuilder, BACKEND};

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
    let dual: Vec<Mat<f64>> = model
        .blocks
        .iter()
        .zip(&res.z)
        .filter(|(b, _)| b.user.is_some())
        .map(|(b, zk)| zk * faer::Scale(b.scale))
        .collect();
    let margin = model.margin.map(|tv| res.y[model.vars[tv].off()]);
    // Infeasible only when the multipliers verify as a Farkas certificate.
    let farkas = || {
        if verify_farkas(problem, &dual).valid {
            SolveStatus::Infeasible
        } else {
            SolveStatus::NumericalError
        }
    };
    let status = match res.exit {
        Exit::FeasiblePoint => SolveStatus::Solved,
        Exit::Optimal | Exit::AlmostOptimal => match margin {
            // Phase-I optimum below zero: Z is a candidate Farkas certificate.
            Some(tau) if tau < 0.0 => farkas(),
            _ if res.exit == Exit::Optimal => SolveStatus::Solved,
            _ => SolveStatus::AlmostSolved,
        },
        Exit::Infeasible => farkas(),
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
        dual: Some(dual),
    })
}
