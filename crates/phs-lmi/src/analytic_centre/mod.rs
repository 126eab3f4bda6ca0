//! The analytic centre of an LMI system, by damped Newton on the log-det barrier.
//!
//! For blocks `F_k(y) = C_k + Σᵢ yᵢ F_{k,i} ⪰ 0` (an [`LmiProblem`]; its objective is ignored)
//! the analytic centre is the unique minimiser of the barrier
//!
//! ```text
//! φ(y) = −Σ_k log det F_k(y)
//! ```
//!
//! over the interior of the feasible set (bounded, with non-empty interior). It is a property of
//! the set and of the block list, not of a solver: a congruence `F_k → V F_k Vᵀ` adds the
//! constant `−2 log|det V|` to `φ`, and an invertible linear change of the variables maps the
//! centre to the centre, so block normalizations, state balancing and the choice of an
//! orthonormal annihilator (which rotates a block by an orthogonal congruence when its bounds
//! are multiples of the identity) do not move it.
//!
//! ## Newton step
//! Gradient and Hessian with `W_k = F_k⁻¹`:
//!
//! ```text
//! gᵢ = −Σ_k ⟨F_{k,i}, W_k⟩,     H_ij = Σ_k tr(W_k F_{k,i} W_k F_{k,j}),
//! ```
//!
//! i.e. `g = −𝒜(W)` and `H` the Schur complement of the structured backend with the scaling
//! `W_k = F_k⁻¹` — both assembled by [`crate::structured`]'s Kronecker formulas (the `F_{k,i}`
//! are never formed) and `H` factored by LAPACK Cholesky after diagonal equilibration. The step
//! `Δ = −H⁻¹g` is refined once against the matrix-free product `H v = 𝒜(W 𝒜ᵀ(v) W)`; the
//! Newton decrement is
//! `λ = (−gᵀΔ)^{1/2} = ‖Δ‖_H`.
//!
//! ## Damping: exact line search
//! Along `Δ`, with `F_k = L_k L_kᵀ` and `μ_{k,j}` the eigenvalues of `L_k⁻¹ 𝒜ᵀ(Δ)_k L_k⁻ᵀ`,
//! `φ(y + αΔ) − φ(y) = −Σ log(1 + αμ_{k,j})` exactly: a convex scalar function on
//! `[0, α_max)`, `α_max = min 1/(−μ) over μ < 0`. Its minimiser is found by safeguarded Newton
//! on the derivative. The step decreases `φ` at least as much as the classical damped step
//! `α = 1/(1 + λ)`, so the self-concordance bound on the damped phase holds (at most
//! `(φ(y₀) − φ*)/0.0284` steps with `λ > ¼`); near the centre the exact step tends to the full
//! Newton step (`α → 1`), which converges quadratically (`λ⁺ ≤ (λ/(1 − λ))²`).
//!
//! ## Stopping
//! `λ ≤ tol_decrement` ([`NewtonSettings`], default `1e-9`): then `φ(y) − φ* ≤ λ²` (to first
//! order) and `‖y − y*‖_{H(y*)} ≲ λ`. The decrement of the returned point is reported.

pub mod matrix_free;
pub mod phase1;

use std::time::Instant;

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, Par};

use crate::problem::{BackendError, LmiProblem, Objective, VarValue};
use crate::progress::{Iteration, Progress};
use crate::structured::dense::{
    chol, chol_in_place, chol_solve_in_place, mm_tn, sym, sym_eig, wrw,
};
use crate::structured::model::{sidx, IVar, Model};
use matrix_free::{pcg, Forcing, Preconditioner};

/// How the Newton system `H Δ = −g` is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NewtonSystem {
    /// `H` assembled (`m×m`, `m` the number of scalar unknowns) and factored by Cholesky; the
    /// step refined once against the matrix-free product.
    #[default]
    Dense,
    /// Preconditioned conjugate gradients on the matrix-free product `H v = 𝒜(W 𝒜ᵀ(v) W)`
    /// with inexact-Newton forcing terms (the `matrix_free` submodule); nothing of size `m²` is
    /// allocated.
    MatrixFree,
}

/// Settings of the Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// Stop when the Newton decrement `λ = ‖Δ‖_H` is at most this.
    pub tol_decrement: f64,
    /// Iteration limit.
    pub max_iter: u32,
    /// How the Newton system is solved.
    pub system: NewtonSystem,
    /// Conjugate-gradient iteration limit per Newton step ([`NewtonSystem::MatrixFree`]).
    pub cg_max_iter: u32,
    /// Preconditioner of the CG iterations ([`NewtonSystem::MatrixFree`]).
    pub preconditioner: CgPreconditioner,
}

/// Preconditioner of the matrix-free Newton systems ([`matrix_free`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CgPreconditioner {
    /// The exact inverse of the bound blocks' part of the Hessian (scalars: their diagonal).
    #[default]
    BoundBlocks,
    /// None (plain CG; for comparison).
    Identity,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            tol_decrement: 1e-9,
            max_iter: 200,
            system: NewtonSystem::Dense,
            cg_max_iter: 500,
            preconditioner: CgPreconditioner::BoundBlocks,
        }
    }
}

/// How the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CentreStatus {
    /// `λ ≤ tol_decrement`.
    Converged,
    /// No step along the Newton direction was found (rounding floor) before
    /// `λ ≤ tol_decrement`; the reported decrement says how far from the centre the point is.
    Stalled,
    /// The iteration limit was reached.
    MaxIterations,
}

/// The analytic centre and how it was reached.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyticCentre {
    /// One value per variable, in the order of [`LmiProblem::vars`].
    pub values: Vec<VarValue>,
    /// Status.
    pub status: CentreStatus,
    /// Newton decrement `λ` at the returned point.
    pub decrement: f64,
    /// Barrier value `φ = −Σ log det F_k` at the returned point.
    pub barrier: f64,
    /// Newton iterations (steps taken).
    pub iterations: u32,
    /// Conjugate-gradient iterations over all Newton steps (0 with [`NewtonSystem::Dense`]);
    /// each is one matrix-free Hessian product.
    pub cg_iterations: u32,
    /// Wall-clock seconds (reporting only).
    pub seconds: f64,
}

/// Why no centre was computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CentreError {
    /// The problem data are invalid (shapes, variables, finiteness).
    #[error("analytic centre: {0}")]
    Problem(#[from] BackendError),
    /// The start values do not match the problem's variables.
    #[error("analytic centre: start point: {0}")]
    StartShape(String),
    /// The start is not strictly feasible: block `block` is not positive definite there.
    #[error("analytic centre: the start point is not strictly feasible (block {block}: {name} is not positive definite)")]
    StartNotInterior {
        /// Index of the block.
        block: usize,
        /// Its name.
        name: String,
    },
    /// The Hessian is singular: the blocks do not determine every variable (a direction along
    /// which every `F_k` is constant).
    #[error("analytic centre: the barrier Hessian is singular at iteration {iteration} (some direction leaves every block unchanged)")]
    SingularHessian {
        /// Iteration at which the Cholesky failed.
        iteration: u32,
    },
    /// The barrier decreases without bound along a Newton direction: the feasible set is
    /// unbounded and has no analytic centre.
    #[error("analytic centre: the feasible set is unbounded along the Newton direction at iteration {iteration} (no analytic centre)")]
    Unbounded {
        /// Iteration.
        iteration: u32,
    },
    /// The phase-1 problem (a strictly feasible start) found none and could not decide.
    #[error("analytic centre: phase 1: {0}")]
    Phase1(String),
}

/// Computes the analytic centre of `problem`'s blocks (its objective is ignored) by damped
/// Newton from the strictly feasible `start` (values in the order of `problem.vars`).
pub fn analytic_centre(
    problem: &LmiProblem,
    start: &[VarValue],
    settings: &NewtonSettings,
) -> Result<AnalyticCentre, CentreError> {
    analytic_centre_observed(problem, start, settings, &Progress::none())
}

/// [`analytic_centre`], reporting each Newton step to `progress` (solver `"newton"`, the
/// Newton decrement in [`Iteration::gap_rel`], the step's CG iterations in
/// [`Iteration::cg_iterations`]).
pub fn analytic_centre_observed(
    problem: &LmiProblem,
    start: &[VarValue],
    settings: &NewtonSettings,
    progress: &Progress,
) -> Result<AnalyticCentre, CentreError> {
    let t0 = Instant::now();
    let bar = Barrier::unit(barrier_model(problem)?);
    let y = pack(&bar.model, problem, start)?;
    let fac = factor_blocks(&bar, &y).map_err(|block| CentreError::StartNotInterior {
        block,
        name: problem.blocks[block].name.clone(),
    })?;
    let run = newton(&bar, y, fac, settings, progress, t0)?;
    Ok(AnalyticCentre {
        values: unpack(&bar.model, problem, &run.y),
        status: run.status,
        decrement: run.fac.decrement,
        barrier: run.fac.barrier,
        iterations: run.iterations,
        cg_iterations: run.cg_iterations,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// A weighted barrier `φ(y) = −Σ_k w_k log det F_k(y)` (`w_k ≥ 1`, so `φ` stays
/// self-concordant) over a compiled model.
pub(crate) struct Barrier {
    pub model: Model,
    pub weights: Vec<f64>,
}

impl Barrier {
    /// Every block with weight one.
    pub(crate) fn unit(model: Model) -> Self {
        let weights = vec![1.0; model.blocks.len()];
        Self { model, weights }
    }
}

/// The end of a Newton run.
pub(crate) struct NewtonRun {
    pub y: Vec<f64>,
    pub fac: Factored,
    pub status: CentreStatus,
    pub iterations: u32,
    pub cg_iterations: u32,
}

/// Damped Newton with the exact line search from the strictly feasible `y` (factored in
/// `fac`) until `λ ≤ settings.tol_decrement`.
pub(crate) fn newton(
    bar: &Barrier,
    mut y: Vec<f64>,
    mut fac: Factored,
    settings: &NewtonSettings,
    progress: &Progress,
    t0: Instant,
) -> Result<NewtonRun, CentreError> {
    let mut iterations = 0u32;
    let mut cg_total = 0u32;
    let mut forcing = Forcing::new();
    let status = loop {
        let (dir, lambda, cg) = match settings.system {
            NewtonSystem::Dense => {
                let (d, l) = newton_direction(bar, &fac, iterations)?;
                (d, l, 0)
            }
            NewtonSystem::MatrixFree => {
                matrix_free_direction(bar, &fac, iterations, settings, &mut forcing)?
            }
        };
        cg_total += cg;
        fac.decrement = lambda;
        log::debug!(
            "newton {iterations}: λ = {lambda:.3e}, φ = {:.15e}, CG {cg}",
            fac.barrier
        );
        progress.report(&Iteration {
            solver: "newton",
            iteration: iterations,
            max_iter: settings.max_iter,
            gap_rel: lambda,
            res_primal: 0.0,
            res_dual: 0.0,
            elapsed: t0.elapsed().as_secs_f64(),
            cg_iterations: cg,
        });
        if lambda <= settings.tol_decrement {
            break CentreStatus::Converged;
        }
        if iterations >= settings.max_iter {
            break CentreStatus::MaxIterations;
        }
        let Some(alpha) = line_search(bar, &fac, &dir, lambda, iterations)? else {
            break CentreStatus::Stalled;
        };
        let trial: Vec<f64> = y.iter().zip(&dir).map(|(a, d)| a + alpha * d).collect();
        // The decrease `−Σ log(1 + αμ) > 0` is guaranteed by the line search (comparing two
        // barrier values instead would stop at `λ ≈ (ε|φ|)^{1/2}`, far above the tolerance).
        match factor_blocks(bar, &trial) {
            Ok(f) => {
                y = trial;
                fac = f;
                iterations += 1;
            }
            Err(_) => break CentreStatus::Stalled,
        }
    };
    Ok(NewtonRun {
        y,
        fac,
        status,
        iterations,
        cg_iterations: cg_total,
    })
}

/// The structured backend's compiled model of the blocks alone (no objective, so no internal
/// margin variable; its positive per-block scale factors only add constants to `φ`).
pub(crate) fn barrier_model(problem: &LmiProblem) -> Result<Model, CentreError> {
    let blocks_only = LmiProblem {
        vars: problem.vars.clone(),
        blocks: problem.blocks.clone(),
        objective: Objective::Maximize(Vec::new()),
    };
    Ok(Model::compile(&blocks_only)?)
}

pub(crate) fn pack(
    model: &Model,
    problem: &LmiProblem,
    start: &[VarValue],
) -> Result<Vec<f64>, CentreError> {
    if start.len() != problem.vars.len() {
        return Err(CentreError::StartShape(format!(
            "{} values for {} variables",
            start.len(),
            problem.vars.len()
        )));
    }
    let mut y = vec![0.0; model.m];
    for (v, val) in start.iter().enumerate() {
        match (model.vars[v], val) {
            (IVar::Sym { off, k }, VarValue::Symmetric(x)) if x.nrows() == k && x.ncols() == k => {
                for q in 0..k {
                    for p in 0..=q {
                        y[off + sidx(p, q)] = 0.5 * (x[(p, q)] + x[(q, p)]);
                    }
                }
            }
            (IVar::Scalar { off }, VarValue::Scalar(t)) => y[off] = *t,
            _ => {
                return Err(CentreError::StartShape(format!(
                    "value {v} does not match variable {} ({:?})",
                    problem.vars[v].name, problem.vars[v].kind
                )))
            }
        }
    }
    if y.iter().any(|v| !v.is_finite()) {
        return Err(CentreError::StartShape("non-finite entry".into()));
    }
    Ok(y)
}

pub(crate) fn unpack(model: &Model, problem: &LmiProblem, y: &[f64]) -> Vec<VarValue> {
    (0..problem.vars.len())
        .map(|v| match model.vars[v] {
            IVar::Sym { .. } => VarValue::Symmetric(model.unpack(v, y)),
            IVar::Scalar { off } => VarValue::Scalar(y[off]),
        })
        .collect()
}

/// The blocks at one point: Cholesky factors `F_k = L_k L_kᵀ`, `W_k = F_k⁻¹`, `φ`.
pub(crate) struct Factored {
    pub l: Vec<Mat<f64>>,
    pub w: Vec<Mat<f64>>,
    pub barrier: f64,
    pub decrement: f64,
}

/// Factors every `F_k(y)`; `Err(k)` names the first block that is not positive definite.
pub(crate) fn factor_blocks(bar: &Barrier, y: &[f64]) -> Result<Factored, usize> {
    let model = &bar.model;
    let lin = model.lin(y);
    let mut l = Vec::with_capacity(lin.len());
    let mut w = Vec::with_capacity(lin.len());
    let mut barrier = 0.0;
    for (k, ((blk, lk), wt)) in model.blocks.iter().zip(&lin).zip(&bar.weights).enumerate() {
        let f = sym((&blk.c + lk).as_ref());
        let lf = chol(f.as_ref()).ok_or(k)?;
        let s = lf.nrows();
        barrier -= wt * 2.0 * (0..s).map(|i| lf[(i, i)].ln()).sum::<f64>();
        let mut linv = Mat::<f64>::identity(s, s);
        solve_lower_triangular_in_place(lf.as_ref(), linv.as_mut(), Par::Seq);
        w.push(sym(mm_tn(linv.as_ref(), linv.as_ref()).as_ref()));
        l.push(lf);
    }
    if !barrier.is_finite() {
        return Err(0);
    }
    Ok(Factored {
        l,
        w,
        barrier,
        decrement: f64::INFINITY,
    })
}

/// `−g = 𝒜(w·W)`.
pub(crate) fn neg_gradient(bar: &Barrier, fac: &Factored) -> Vec<f64> {
    let ww: Vec<Mat<f64>> = fac
        .w
        .iter()
        .zip(&bar.weights)
        .map(|(w, &c)| w * faer::Scale(c))
        .collect();
    bar.model.adj(&ww)
}

/// `Δ = H⁻¹𝒜(W)` (one refinement step against the matrix-free `H`) and
/// `λ = (𝒜(W)ᵀΔ)^{1/2}`.
fn newton_direction(
    bar: &Barrier,
    fac: &Factored,
    iteration: u32,
) -> Result<(Vec<f64>, f64), CentreError> {
    let model = &bar.model;
    let m = model.m;
    let rhs = neg_gradient(bar, fac);
    let mut h = Mat::<f64>::zeros(m, m);
    let sw: Vec<Mat<f64>> = fac
        .w
        .iter()
        .zip(&bar.weights)
        .map(|(w, &c)| w * faer::Scale(c.sqrt()))
        .collect();
    model.assemble_schur(&sw, h.as_mut());
    let dinv = crate::structured::equilibrate(h.as_mut());
    chol_in_place(h.as_mut()).map_err(|_| CentreError::SingularHessian { iteration })?;
    let solve = |r: &[f64]| -> Vec<f64> {
        let mut x = Mat::from_fn(m, 1, |i, _| r[i] * dinv[i]);
        chol_solve_in_place(h.as_ref(), x.as_mut());
        (0..m).map(|i| x[(i, 0)] * dinv[i]).collect()
    };
    let mut dir = solve(&rhs);
    let hd = hessian_apply(bar, &fac.w, &dir);
    let res: Vec<f64> = rhs.iter().zip(&hd).map(|(r, a)| r - a).collect();
    for (d, c) in dir.iter_mut().zip(solve(&res)) {
        *d += c;
    }
    if dir.iter().any(|v| !v.is_finite()) {
        return Err(CentreError::SingularHessian { iteration });
    }
    let lam2: f64 = rhs.iter().zip(&dir).map(|(r, d)| r * d).sum();
    Ok((dir, lam2.max(0.0).sqrt()))
}

/// `Δ ≈ H⁻¹𝒜(W)` by preconditioned CG on the matrix-free product, to the relative
/// (preconditioned) residual of the forcing term; `λ = (𝒜(W)ᵀΔ)^{1/2}` and the CG count.
fn matrix_free_direction(
    bar: &Barrier,
    fac: &Factored,
    iteration: u32,
    settings: &NewtonSettings,
    forcing: &mut Forcing,
) -> Result<(Vec<f64>, f64, u32), CentreError> {
    let rhs = neg_gradient(bar, fac);
    let pre = match settings.preconditioner {
        CgPreconditioner::BoundBlocks => Preconditioner::build(bar, fac),
        CgPreconditioner::Identity => Preconditioner::identity(bar.model.m),
    };
    let apply = |v: &[f64]| hessian_apply(bar, &fac.w, v);
    let out = pcg(&apply, &pre, &rhs, forcing, settings.cg_max_iter);
    if out.x.iter().any(|v| !v.is_finite()) || !(out.x.iter().any(|v| *v != 0.0)) {
        if rhs.iter().all(|v| *v == 0.0) {
            return Ok((out.x, 0.0, out.iterations));
        }
        return Err(CentreError::SingularHessian { iteration });
    }
    let lam2: f64 = rhs.iter().zip(&out.x).map(|(r, d)| r * d).sum();
    Ok((out.x, lam2.max(0.0).sqrt(), out.iterations))
}

/// `H v = 𝒜(w·W 𝒜ᵀ(v) W)` matrix-free (`O(s³)` per block; no copy of the `m×m` matrix).
pub(crate) fn hessian_apply(bar: &Barrier, w: &[Mat<f64>], v: &[f64]) -> Vec<f64> {
    let r: Vec<Mat<f64>> = bar
        .model
        .lin(v)
        .iter()
        .zip(w)
        .zip(&bar.weights)
        .map(|((lk, wk), &c)| {
            let mut t = wrw(wk.as_ref(), lk.as_ref());
            if c != 1.0 {
                t *= faer::Scale(c);
            }
            t
        })
        .collect();
    bar.model.adj(&r)
}

/// The step length minimising `φ(y + αΔ)` exactly (see the module docs), or `None` when no
/// step decreases it in floating point.
fn line_search(
    bar: &Barrier,
    fac: &Factored,
    dir: &[f64],
    lambda: f64,
    iteration: u32,
) -> Result<Option<f64>, CentreError> {
    let mu = step_eigenvalues(bar, fac, dir).ok_or(CentreError::SingularHessian { iteration })?;
    let alpha_max = mu
        .iter()
        .filter(|&&(v, _)| v < 0.0)
        .map(|&(v, _)| -1.0 / v)
        .fold(f64::INFINITY, f64::min);
    if !alpha_max.is_finite() {
        return Err(CentreError::Unbounded { iteration });
    }
    let dphi = |a: f64| -> f64 { -mu.iter().map(|&(v, c)| c * v / (1.0 + a * v)).sum::<f64>() };
    let d2phi = |a: f64| -> f64 {
        mu.iter()
            .map(|&(v, c)| {
                let q = v / (1.0 + a * v);
                c * q * q
            })
            .sum::<f64>()
    };
    // φ' is increasing on [0, α_max) from −λ² to +∞: bracket its root and polish by Newton.
    let (mut lo, mut hi) = (0.0f64, alpha_max);
    let mut a = (1.0 / (1.0 + lambda)).min(0.5 * alpha_max);
    if lambda < 0.25 && 1.0 < alpha_max {
        a = 1.0;
    }
    for _ in 0..100 {
        let d = dphi(a);
        if d < 0.0 {
            lo = a;
        } else {
            hi = a;
        }
        let next = a - d / d2phi(a);
        a = if next > lo && next < hi && next.is_finite() {
            next
        } else {
            0.5 * (lo + hi)
        };
        if (hi - lo) <= 1e-14 * hi || d.abs() <= 1e-14 * lambda * lambda {
            break;
        }
    }
    Ok((a > 0.0 && a < alpha_max).then_some(a))
}

/// Eigenvalues of `L_k⁻¹ 𝒜ᵀ(Δ)_k L_k⁻ᵀ` of every block with the block's weight, concatenated.
fn step_eigenvalues(bar: &Barrier, fac: &Factored, dir: &[f64]) -> Option<Vec<(f64, f64)>> {
    let d = bar.model.lin(dir);
    let mut mu = Vec::new();
    for ((lk, dk), &c) in fac.l.iter().zip(&d).zip(&bar.weights) {
        let mut t = dk.clone();
        solve_lower_triangular_in_place(lk.as_ref(), t.as_mut(), Par::Seq);
        let mut u = t.transpose().to_owned();
        solve_lower_triangular_in_place(lk.as_ref(), u.as_mut(), Par::Seq);
        let (vals, _) = sym_eig(u.as_ref(), false)?;
        mu.extend(vals.into_iter().map(|v| (v, c)));
    }
    Some(mu)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::LmiBlock;

    fn sym_rand(n: usize, seed: &mut u64) -> Mat<f64> {
        let g = Mat::from_fn(n, n, |_, _| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        });
        sym((&g + g.transpose()).as_ref())
    }

    fn rand_mat(r: usize, c: usize, seed: &mut u64) -> Mat<f64> {
        Mat::from_fn(r, c, |_, _| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    /// `V (X − A) Vᵀ ⪰ 0` and `U (B − X) Uᵀ ⪰ 0` as congruence terms.
    fn box_problem(a: &Mat<f64>, b: &Mat<f64>, v: &Mat<f64>, u: &Mat<f64>) -> LmiProblem {
        let n = a.nrows();
        let mut p = LmiProblem::new(Objective::Feasibility);
        let x = p.add_symmetric("X", n);
        let vav = crate::structured::dense::mm(
            crate::structured::dense::mm(v.as_ref(), a.as_ref()).as_ref(),
            v.transpose(),
        );
        let ubu = crate::structured::dense::mm(
            crate::structured::dense::mm(u.as_ref(), b.as_ref()).as_ref(),
            u.transpose(),
        );
        p.add_block(LmiBlock::new("X - A", -sym(vav.as_ref())).congruence(
            x,
            v * faer::Scale(0.5),
            v.clone(),
        ));
        p.add_block(LmiBlock::new("B - X", sym(ubu.as_ref())).congruence(
            x,
            u * faer::Scale(-0.5),
            u.clone(),
        ));
        p
    }

    fn max_rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        (a - b).norm_max() / b.norm_max()
    }

    /// `a ≤ x ≤ b`: the centre of `log(x − a) + log(b − x)` is `(a + b)/2`.
    #[test]
    fn scalar_interval_centre_is_midpoint() {
        let one = Mat::<f64>::identity(1, 1);
        let a = &one * faer::Scale(-3.0);
        let b = &one * faer::Scale(7.0);
        let p = box_problem(&a, &b, &one, &one);
        let c = analytic_centre(
            &p,
            &[VarValue::Symmetric(&one * faer::Scale(6.9))],
            &NewtonSettings::default(),
        )
        .unwrap();
        assert_eq!(c.status, CentreStatus::Converged);
        let x = c.values[0].as_matrix().unwrap()[(0, 0)];
        assert!((x - 2.0).abs() < 1e-12, "x = {x}");
        assert!(c.decrement <= 1e-9);
    }

    /// Matrix box `A ⪯ X ⪯ B` (`A ≺ B` arbitrary symmetric): stationarity
    /// `(X − A)⁻¹ = (B − X)⁻¹` gives `X = (A + B)/2`, whatever congruences `V`, `U` pose the
    /// blocks and whatever strictly feasible start is used.
    #[test]
    fn matrix_box_centre_is_midpoint_under_congruences() {
        let mut seed = 11u64;
        let n = 5;
        let a = sym_rand(n, &mut seed);
        let b = &a
            + sym_rand(n, &mut seed) * faer::Scale(0.1)
            + Mat::<f64>::identity(n, n) * faer::Scale(4.0);
        let want = (&a + &b) * faer::Scale(0.5);
        let id = Mat::<f64>::identity(n, n);
        // A start near the lower boundary: X = A + 0.01 (B − A).
        let start = &a + (&b - &a) * faer::Scale(0.01);
        let mut centres = Vec::new();
        for (v, u) in [
            (id.clone(), id.clone()),
            (
                rand_mat(n, n, &mut seed) + &id * faer::Scale(3.0),
                rand_mat(n, n, &mut seed) * faer::Scale(1e3),
            ),
        ] {
            let p = box_problem(&a, &b, &v, &u);
            let c = analytic_centre(
                &p,
                &[VarValue::Symmetric(start.clone())],
                &NewtonSettings::default(),
            )
            .unwrap();
            assert_eq!(c.status, CentreStatus::Converged, "{c:?}");
            let x = c.values[0].as_matrix().unwrap().clone();
            let e = max_rel(&x, &want);
            assert!(e < 1e-10, "relative error {e:.3e}");
            centres.push(x);
        }
        assert!(max_rel(&centres[0], &centres[1]) < 1e-10);
    }

    /// Weights come from block sizes: `diag(x, x) ⪰ 0` and `1 − x ≥ 0` is
    /// `2 log x + log(1 − x)`, maximised at `x = 2/3`; a scalar variable and a matrix
    /// variable in the same problem.
    #[test]
    fn block_size_weights_and_scalars() {
        let mut p = LmiProblem::new(Objective::Maximize(vec![]));
        let t = p.add_scalar("t");
        let y = p.add_symmetric("Y", 1);
        p.add_block(
            LmiBlock::new("t >= 0 (twice)", Mat::zeros(2, 2)).scalar(t, Mat::identity(2, 2)),
        );
        p.add_block(
            LmiBlock::new("1 - t >= 0", Mat::from_fn(1, 1, |_, _| 1.0))
                .scalar(t, Mat::from_fn(1, 1, |_, _| -1.0)),
        );
        // 0 ≤ y ≤ t: with t fixed, y = t/2; jointly 2 log t + log(1 − t) + log y + log(t − y).
        // ∂y: y = t/2; then φ(t) = 2 log t + log(1 − t) + 2 log(t/2): 4/t = 1/(1 − t) ⇒ t = 4/5.
        let one = Mat::from_fn(1, 1, |_, _| 1.0);
        p.add_block(LmiBlock::new("y >= 0", Mat::zeros(1, 1)).congruence(
            y,
            &one * faer::Scale(0.5),
            one.clone(),
        ));
        p.add_block(
            LmiBlock::new("t - y >= 0", Mat::zeros(1, 1))
                .congruence(y, &one * faer::Scale(-0.5), one.clone())
                .scalar(t, one.clone()),
        );
        let c = analytic_centre(
            &p,
            &[
                VarValue::Scalar(0.01),
                VarValue::Symmetric(&one * faer::Scale(0.001)),
            ],
            &NewtonSettings::default(),
        )
        .unwrap();
        let tv = c.values[0].as_scalar().unwrap();
        let yv = c.values[1].as_matrix().unwrap()[(0, 0)];
        assert!((tv - 0.8).abs() < 1e-10, "t = {tv}");
        assert!((yv - 0.4).abs() < 1e-10, "y = {yv}");
    }

    #[test]
    fn infeasible_start_and_unbounded_set_are_errors() {
        let one = Mat::<f64>::identity(1, 1);
        let p = box_problem(&(&one * faer::Scale(0.0)), &one, &one, &one);
        let e = analytic_centre(
            &p,
            &[VarValue::Symmetric(&one * faer::Scale(2.0))],
            &NewtonSettings::default(),
        )
        .unwrap_err();
        assert!(
            matches!(e, CentreError::StartNotInterior { block: 1, .. }),
            "{e}"
        );
        // x ≥ 0 only: φ = −log x decreases without bound.
        let mut q = LmiProblem::new(Objective::Feasibility);
        let x = q.add_symmetric("X", 1);
        q.add_block(LmiBlock::new("x >= 0", Mat::zeros(1, 1)).congruence(
            x,
            &one * faer::Scale(0.5),
            one.clone(),
        ));
        let e = analytic_centre(
            &q,
            &[VarValue::Symmetric(one.clone())],
            &NewtonSettings::default(),
        )
        .unwrap_err();
        assert!(matches!(e, CentreError::Unbounded { .. }), "{e}");
    }
}
