//! A strictly feasible start without the dense path: the method of centres on the margin.
//!
//! For the margin form of an LMI system, `G_k(X, τ) = C_k + 𝒜_k(X) − τ N_k ⪰ 0` (with the cap
//! `τ ≤ τ_cap`; [`crate::margin`]'s max-margin problem), a point with `τ > 0` is strictly
//! feasible for the blocks without margin. From `X = 0` and a `τ₀ < 0` that makes every block
//! positive definite, each round computes (approximately, `λ ≤ ¼`) the centre of
//!
//! ```text
//! ψ(X, τ) = −w log(τ − t) − Σ_k log det G_k(X, τ),      w = 16 Σ_k size(G_k)
//! ```
//!
//! by the Newton iteration of [`super`] (matrix-free or dense), then raises the floor
//! `t ← t + 0.9 (τ − t)`. The weight `w = 16 N` (`N` the cone's dimension) puts the centre
//! about `16/17` of the way from `t` to the optimal margin `τ*`, so the distance `τ* − t`
//! shrinks by a fixed factor per round. At a centre, `Z_k = W_k / Σ_j⟨N_j, W_j⟩` (`W_k = G_k⁻¹`) is feasible for the dual
//! of `max τ` up to the centring residual, so `u = Σ_k⟨C_k, Z_k⟩` estimates an upper bound of
//! `τ*` (at an exact centre `u − τ = N/Σ_j⟨N_j, W_j⟩ = (τ − t)/16`).
//!
//! Stop: `τ ≥ min_margin` and `τ ≥ u/2` — a start well inside (the margin reached is certified
//! by the factorizations at the point); or `u < min_margin` — no strictly feasible point: the
//! last round is then centred to the Newton tolerance, so that `Z_k` is a Farkas certificate
//! up to rounding (checked by [`crate::structured::verify_farkas`] by the caller).

use std::time::Instant;

use faer::Mat;

use super::{barrier_model, factor_blocks, newton, pack, unpack, Barrier, CentreError};
use super::{CentreStatus, Factored, NewtonSettings};
use crate::problem::{LmiProblem, VarId, VarValue};
use crate::progress::Progress;
use crate::structured::dense::inner;
use crate::structured::model::{IBlock, ITerm, IVar};

/// Rounds of the method of centres before giving up (the distance to `τ*` shrinks by a factor
/// of about `0.15` per round: 80 rounds are far more than the 16 decades of a double).
const MAX_ROUNDS: u32 = 80;
/// Weight of `log(τ − t)` relative to the cone's dimension `N`: the centre lies about
/// `16/17` of the way from `t` to `τ*` (measured on the beam, Corollaries 1 and 2 at n = 40:
/// 106 phase-1 Newton steps with 16, 181 with 4, 231 with 1, 111 with 64; and on the bench's
/// Corollary-2-like LMI at n = 120: 18 steps with 16, 33 with 64).
const FLOOR_WEIGHT: f64 = 16.0;
/// Fraction of `τ − t` by which the floor is raised after each round.
const FLOOR_STEP: f64 = 0.9;
/// Decrement to which an infeasible round is centred before its multipliers are reported.
const POLISH_DECREMENT: f64 = 1e-6;
/// Decrement to which each round is centred.
const ROUND_DECREMENT: f64 = 0.25;

/// The outcome of [`margin_start`].
#[derive(Debug, Clone, PartialEq)]
pub struct MarginStart {
    /// Values of the problem's variables (margin included) at the last point.
    pub values: Vec<VarValue>,
    /// The margin `τ` there (every block was factored there: a certified lower bound of `τ*`).
    pub margin: f64,
    /// Dual estimate `u` of an upper bound of `τ*` at the last (approximate) centre.
    pub upper: f64,
    /// `margin ≥ min_margin`.
    pub feasible: bool,
    /// Rounds (floor raises + 1).
    pub rounds: u32,
    /// Newton steps over all rounds.
    pub newton_iterations: u32,
    /// CG iterations over all rounds.
    pub cg_iterations: u32,
    /// Wall-clock seconds (reporting only).
    pub seconds: f64,
    /// The candidate multipliers `Z_k` of the problem's blocks, in the user's block scaling,
    /// normalized by `Σ⟨N_k, Z_k⟩ = 1`.
    pub duals: Vec<Mat<f64>>,
}

/// Phase 1 of the analytic centre (see the module docs): `problem` is a margin problem whose
/// scalar variable `tau` enters every block with a negative semidefinite coefficient and is
/// capped by some block; its objective is ignored.
///
/// The first point is the last point of the same method on the *bound blocks* alone (every
/// congruence term `A X Bᵀ + B X Aᵀ` with `A ∝ B`, and the scalar blocks), where the
/// preconditioner of [`super::matrix_free`] is exact: an `X` near the middle of its bounds
/// instead of `X = 0`, which can be many decades outside them.
pub fn margin_start(
    problem: &LmiProblem,
    tau: VarId,
    min_margin: f64,
    settings: &NewtonSettings,
    progress: &Progress,
) -> Result<MarginStart, CentreError> {
    let t0 = Instant::now();
    let mut st = margin_start_from(problem, tau, min_margin, settings, progress, Some(()))?;
    st.seconds = t0.elapsed().as_secs_f64();
    Ok(st)
}

fn zero_values(problem: &LmiProblem) -> Vec<VarValue> {
    problem
        .vars
        .iter()
        .map(|v| match v.kind {
            crate::problem::VarKind::Symmetric(k) => VarValue::Symmetric(Mat::zeros(k, k)),
            crate::problem::VarKind::Scalar => VarValue::Scalar(0.0),
        })
        .collect()
}

/// The blocks of `problem` whose congruence terms are all bounds (`A ∝ B`), if they are fewer
/// than all blocks and every variable appears in one of them.
fn bound_subproblem(problem: &LmiProblem) -> Option<LmiProblem> {
    let is_bound = |b: &crate::problem::LmiBlock| {
        b.terms.iter().all(|t| match t {
            crate::problem::Term::Congruence { a, b, .. } => {
                super::matrix_free::proportional(a, b).is_some()
            }
            crate::problem::Term::Scalar { .. } => true,
        })
    };
    let blocks: Vec<_> = problem
        .blocks
        .iter()
        .filter(|b| is_bound(b))
        .cloned()
        .collect();
    if blocks.len() == problem.blocks.len() || blocks.is_empty() {
        return None;
    }
    let used = |v: usize| {
        blocks.iter().any(|b| {
            b.terms.iter().any(|t| match t {
                crate::problem::Term::Congruence { var, .. }
                | crate::problem::Term::Scalar { var, .. } => var.0 == v,
            })
        })
    };
    (0..problem.vars.len()).all(used).then(|| LmiProblem {
        vars: problem.vars.clone(),
        blocks,
        objective: problem.objective.clone(),
    })
}

/// The method of centres from the values of `sub_start` (the bound-block stage when
/// `Some`, else `X = 0`).
fn margin_start_from(
    problem: &LmiProblem,
    tau: VarId,
    min_margin: f64,
    settings: &NewtonSettings,
    progress: &Progress,
    sub_start: Option<()>,
) -> Result<MarginStart, CentreError> {
    let t0 = Instant::now();
    let mut model = barrier_model(problem)?;
    let Some(&IVar::Scalar { off: tau_off }) = model.vars.get(tau.0) else {
        return Err(CentreError::Phase1(format!(
            "variable {} is not a scalar margin",
            tau.0
        )));
    };
    let first = match sub_start.and_then(|()| bound_subproblem(problem)) {
        Some(sub) => margin_start_from(&sub, tau, min_margin, settings, progress, None)?.values,
        None => zero_values(problem),
    };
    let mut y = pack(&model, problem, &first)?;
    let tau0 = initial_margin(&model, &mut y, tau_off)?;
    let mut floor = 2.0 * tau0;
    let cone = model.cone_dim() as f64;
    model.blocks.push(IBlock {
        c: Mat::from_fn(1, 1, |_, _| -floor),
        terms: vec![ITerm::Scal {
            var: tau.0,
            m: Mat::from_fn(1, 1, |_, _| 1.0),
        }],
        scale: 1.0,
        user: None,
    });
    let mut weights = vec![1.0; model.blocks.len()];
    *weights.last_mut().expect("the floor block") = FLOOR_WEIGHT * cone;
    let mut bar = Barrier { model, weights };
    let inner_settings = NewtonSettings {
        tol_decrement: ROUND_DECREMENT,
        max_iter: 100,
        ..*settings
    };
    let (mut newton_iterations, mut cg_iterations) = (0u32, 0u32);
    for round in 1..=MAX_ROUNDS {
        let fac = factor_blocks(&bar, &y).map_err(|k| {
            CentreError::Phase1(format!("round {round}: block {k} lost definiteness"))
        })?;
        let run = newton(&bar, y, fac, &inner_settings, progress, t0)?;
        newton_iterations += run.iterations;
        cg_iterations += run.cg_iterations;
        y = run.y;
        let margin = y[tau_off];
        let (mut upper, mut duals) = dual_estimate(&bar, &run.fac, tau.0);
        let feasible = margin >= min_margin && margin >= 0.5 * upper;
        // The estimate is a bound only at a centre: an infeasibility is claimed from a
        // centred round only, and after centring it to the Newton tolerance.
        let centred = run.status == CentreStatus::Converged;
        if !feasible && centred && upper < min_margin {
            // Infeasible: centre this round exactly, so that the multipliers leave no
            // residual `𝒜(Z)` beyond rounding (a Farkas certificate, not only an estimate).
            let polish = NewtonSettings {
                tol_decrement: settings.tol_decrement,
                max_iter: settings.max_iter,
                ..*settings
            };
            let fac = factor_blocks(&bar, &y).map_err(|k| {
                CentreError::Phase1(format!("round {round}: block {k} lost definiteness"))
            })?;
            let run = newton(&bar, y, fac, &polish, progress, t0)?;
            newton_iterations += run.iterations;
            cg_iterations += run.cg_iterations;
            y = run.y;
            if !(run.fac.decrement <= POLISH_DECREMENT) {
                return Err(CentreError::Phase1(format!(
                    "round {round}: the margin estimate {upper:.4e} < {min_margin:.1e} could not \
                     be confirmed (centring stopped with decrement {:.3e})",
                    run.fac.decrement
                )));
            }
            (upper, duals) = dual_estimate(&bar, &run.fac, tau.0);
        }
        if feasible || (centred && upper < min_margin) {
            let margin = y[tau_off];
            return Ok(MarginStart {
                values: unpack(&bar.model, problem, &y),
                margin,
                upper,
                feasible: margin >= min_margin,
                rounds: round,
                newton_iterations,
                cg_iterations,
                seconds: t0.elapsed().as_secs_f64(),
                duals,
            });
        }
        log::debug!("phase 1 round {round}: τ = {margin:.6e}, u = {upper:.6e}, floor {floor:.6e}");
        floor += FLOOR_STEP * (margin - floor);
        let last = bar.model.blocks.len() - 1;
        bar.model.blocks[last].c[(0, 0)] = -floor;
    }
    Err(CentreError::Phase1(format!(
        "undecided after {MAX_ROUNDS} rounds ({newton_iterations} Newton steps): the margin \
         reached is {:.4e}, the floor {floor:.4e}",
        y[tau_off]
    )))
}

/// A margin `τ₀ ≤ −1` at which every block is positive definite at `y` (with `τ = τ₀`).
fn initial_margin(
    model: &crate::structured::model::Model,
    y: &mut [f64],
    tau_off: usize,
) -> Result<f64, CentreError> {
    let unit = Barrier::unit(model.clone());
    let mut t = -1.0f64;
    for _ in 0..40 {
        y[tau_off] = t;
        if factor_blocks(&unit, y).is_ok() {
            // Refine within (t, t/4] (or (−1, 0) for the first trial) by bisection.
            let (mut ok, mut bad) = (t, if t == -1.0 { 0.0 } else { 0.25 * t });
            for _ in 0..8 {
                let mid = 0.5 * (ok + bad);
                y[tau_off] = mid;
                if factor_blocks(&unit, y).is_ok() {
                    ok = mid;
                } else {
                    bad = mid;
                }
            }
            y[tau_off] = ok;
            return Ok(ok);
        }
        t *= 4.0;
    }
    Err(CentreError::Phase1(
        "no margin makes the blocks positive definite at X = 0 (a block without a margin term \
         is not satisfied there)"
            .into(),
    ))
}

/// `u = Σ_k⟨C_k, W_k⟩ / Σ_k⟨N_k, W_k⟩` over the problem's blocks and their multipliers
/// `Z_k = W_k/Σ⟨N, W⟩` in the user's scaling.
fn dual_estimate(bar: &Barrier, fac: &Factored, tau: usize) -> (f64, Vec<Mat<f64>>) {
    let (mut cz, mut nz) = (0.0, 0.0);
    let mut user = Vec::new();
    for (blk, w) in bar.model.blocks.iter().zip(&fac.w) {
        let Some(_) = blk.user else { continue };
        cz += inner(blk.c.as_ref(), w.as_ref());
        for t in &blk.terms {
            if let ITerm::Scal { var, m } = t {
                if *var == tau {
                    nz -= inner(m.as_ref(), w.as_ref());
                }
            }
        }
        user.push(w * faer::Scale(blk.scale));
    }
    let duals = user
        .into_iter()
        .map(|z| z * faer::Scale(1.0 / nz))
        .collect();
    (cz / nz, duals)
}
