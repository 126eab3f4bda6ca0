//! The margin ("which point") formulation shared by Corollaries 1 and 2: the builder of
//! margin-formulated LMI problems, the solve of one stage with an honest mapping of the
//! backend's status to errors, and the fallback over block normalizations.
//!
//! ## Which point (the default)
//! Every LMI of Corollaries 1 and 2 is a two-sided bound `L ⪯ G(X) ⪯ U` (or a one-sided bound
//! with a natural width). With the width `W = U − L ≻ 0` each side is required with a uniform
//! **relative margin** `τ`:
//!
//! ```text
//! G(X) − L ⪰ τ W,   U − G(X) ⪰ τ W,   τ ≤ τ_cap,   maximize τ.
//! ```
//!
//! Each block is solved in the normalized form `V⁻¹(·)V⁻ᵀ ⪰ τ I` with `W = V Vᵀ` (Cholesky),
//! which is the same set (a congruence) and is well conditioned. Because `W` transforms like
//! the bounds, `τ` is invariant under the state congruence of [`crate::scaling`]. `τ ≤ ½`
//! always; `τ* ≤ 0` means that the (strict) LMIs have no solution, and is reported as
//! [`LmiError::Infeasible`] with the value reached. The default cap `τ_cap = 10⁻³` keeps the
//! point away from every boundary by `10⁻³` of the box width without pushing it to the
//! Chebyshev centre of the box (which, e.g. for `Ξ₂ = 1000 I`, would ask for 500 units of
//! damping and large gains). When the cap is active Clarabel returns its central point of the
//! remaining set — deterministic for given data (one thread). [`Centering::Feasibility`] keeps
//! the plain feasibility problem with a fixed relative margin `ε` (`F_k ⪰ εW_k`), for which
//! Clarabel returns its central (analytic-centre-like) point of the set.
//!
//! **Default: [`Centering::Analytic`]** — the analytic centre of the blocks without margins
//! (each block with weight one), computed by [`crate::analytic_centre`] from the max-margin point
//! (`τ ≤` [`EVIDENCE_CAP`]). It is a point of the LMIs alone: block normalizations, the state
//! balancing and the backend do not move it (measured on the beam, Tables I/II: `X` of both
//! stages agrees to ≤ 4.4·10⁻¹² relative between Clarabel and the structured backend).
//! The other centrings depend on the solver's path: on the beam the feasibility point gives
//! `‖L‖_F = 30.0` (Clarabel), the capped max-margin point `‖L‖_F = 341` with Table II's
//! Corollary 2 infeasible (`τ* = −7.9·10⁻³`).

use faer::Mat;

use crate::analytic_centre::{CentreError, CentreStatus, NewtonSettings, NewtonSystem};
use crate::error::{LmiError, LmiResult};
use crate::normalize::Normalization;
use crate::options::{solve_problem, Centering, DesignOptions, SolverReport};
use crate::problem::{LmiBlock, LmiProblem, LmiSolution, Objective, SolveStatus, VarId};
use crate::scaling::Scaling;

/// One margin block as given to [`MarginLmi::add`] (kept so that the same LMIs can be posed
/// again with another centring, e.g. to measure the maximal margin τ* of an infeasible set).
#[derive(Clone)]
struct MarginEntry {
    name: String,
    vinv: Mat<f64>,
    c: Mat<f64>,
    terms: Vec<(Mat<f64>, Mat<f64>)>,
    margin_ref: Option<Mat<f64>>,
}

/// Builder of margin-formulated LMI problems in one symmetric matrix variable `X`.
pub(crate) struct MarginLmi {
    pub problem: LmiProblem,
    pub x: VarId,
    pub tau: Option<VarId>,
    centering: Centering,
    margin: f64,
    n: usize,
    entries: Vec<MarginEntry>,
}

impl MarginLmi {
    pub(crate) fn new(n: usize, centering: Centering) -> Self {
        let mut problem = LmiProblem::new(Objective::Feasibility);
        let x = problem.add_symmetric("X", n);
        let (tau, margin) = match centering {
            Centering::MaxMargin { cap } => {
                let t = problem.add_scalar("tau");
                problem.objective = Objective::Maximize(vec![(t, 1.0)]);
                problem.add_block(
                    LmiBlock::new("tau <= cap", Mat::from_fn(1, 1, |_, _| cap.min(0.5)))
                        .scalar(t, Mat::from_fn(1, 1, |_, _| -1.0)),
                );
                (Some(t), 0.0)
            }
            Centering::Feasibility { margin } => (None, margin),
            Centering::Analytic => (None, 0.0),
        };
        Self {
            problem,
            x,
            tau,
            centering,
            margin,
            n,
            entries: Vec::new(),
        }
    }

    /// The same margin blocks posed with another centring (blocks added directly to
    /// `problem`, e.g. the relax block, are not carried over).
    pub(crate) fn with_centering(&self, centering: Centering) -> Self {
        let mut m = MarginLmi::new(self.n, centering);
        for e in &self.entries {
            m.add(&e.name, &e.vinv, &e.c, &e.terms, e.margin_ref.as_ref());
        }
        m
    }

    /// Adds `V⁻¹(C + Σ(A X Bᵀ + B X Aᵀ))V⁻ᵀ − (τ + margin)·V⁻¹ N V⁻ᵀ ⪰ 0` where `W = VVᵀ`,
    /// `vinv = V⁻¹` and `N = margin_ref` is the metric of the margin (see [`margin_metric`]).
    /// With `margin_ref = None` the block has no margin (`⪰ 0`).
    pub(crate) fn add(
        &mut self,
        name: &str,
        vinv: &Mat<f64>,
        c: &Mat<f64>,
        terms: &[(Mat<f64>, Mat<f64>)],
        margin_ref: Option<&Mat<f64>>,
    ) {
        self.entries.push(MarginEntry {
            name: name.into(),
            vinv: vinv.clone(),
            c: c.clone(),
            terms: terms.to_vec(),
            margin_ref: margin_ref.cloned(),
        });
        let cc = phs_core::dense::matmul3(vinv.as_ref(), c.as_ref(), vinv.transpose());
        let mut cc = phs_core::dense::sym_part(cc.as_ref());
        let nref = margin_ref.map(|r| {
            let g = phs_core::dense::matmul3(vinv.as_ref(), r.as_ref(), vinv.transpose());
            phs_core::dense::sym_part(g.as_ref())
        });
        if let Some(g) = &nref {
            cc -= g * faer::Scale(self.margin);
        }
        let mut blk = LmiBlock::new(name, cc);
        for (a, b) in terms {
            blk = blk.congruence(
                self.x,
                phs_core::dense::matmul(vinv.as_ref(), a.as_ref()),
                phs_core::dense::matmul(vinv.as_ref(), b.as_ref()),
            );
        }
        if let (Some(t), Some(g)) = (self.tau, nref) {
            blk = blk.scalar(t, -g);
        }
        self.problem.add_block(blk);
    }
}

/// Appends `normalization = …` to a solver note.
pub(crate) fn note_with(note: &str, norm: Normalization) -> String {
    if note.is_empty() {
        format!("normalization {norm:?}")
    } else {
        format!("{note}; normalization {norm:?}")
    }
}

/// Runs `f` with each normalization of `opts.normalizations` in order and returns the first
/// success (its solver note names the normalization). When every attempt fails, an
/// [`LmiError::Infeasible`] (preferring one with a measured `τ*`) is returned if any attempt
/// reported infeasibility, else the first error; the detail lists every attempt.
pub(crate) fn try_normalizations<T>(
    opts: &DesignOptions,
    mut f: impl FnMut(Normalization) -> LmiResult<T>,
) -> LmiResult<T> {
    if opts.normalizations.is_empty() {
        return Err(LmiError::param(
            "normalizations",
            "at least one block normalization is needed",
        ));
    }
    let mut errs: Vec<(Normalization, LmiError)> = Vec::new();
    for &nm in &opts.normalizations {
        match f(nm) {
            Ok(v) => return Ok(v),
            Err(e) => errs.push((nm, e)),
        }
    }
    let summary = errs
        .iter()
        .map(|(nm, e)| format!("[{nm:?}] {e}"))
        .collect::<Vec<_>>()
        .join(" | ");
    let pick = errs
        .iter()
        .position(|(_, e)| {
            matches!(
                e,
                LmiError::Infeasible {
                    max_margin: Some(_),
                    ..
                }
            )
        })
        .or_else(|| {
            errs.iter()
                .position(|(_, e)| matches!(e, LmiError::Infeasible { .. }))
        })
        .unwrap_or(0);
    let (_, e) = errs.swap_remove(pick);
    if errs.is_empty() {
        return Err(e);
    }
    Err(match e {
        LmiError::Infeasible {
            problem,
            status,
            max_margin,
            detail: _,
        } => LmiError::Infeasible {
            problem,
            status,
            max_margin,
            detail: format!("every block normalization tried: {summary}"),
        },
        LmiError::SolverFailed {
            problem, status, ..
        } => LmiError::SolverFailed {
            problem,
            status,
            detail: format!("every block normalization tried: {summary}"),
        },
        LmiError::Certificate { design, .. } => LmiError::Certificate {
            design,
            failures: vec![format!("every block normalization tried: {summary}")],
        },
        other => other,
    })
}

/// Cap of the max-margin problem used as evidence / fallback by every margin solve.
pub const EVIDENCE_CAP: f64 = 1e-3;

fn solve_detail(sol: &LmiSolution) -> String {
    format!(
        "{} iterations, {:.2} s, primal residual {:.2e}, dual residual {:.2e}",
        sol.iterations, sol.seconds, sol.primal_residual, sol.dual_residual
    )
}

/// Solves a margin problem and returns `(X, τ*)` after mapping the status honestly to errors.
///
/// With the feasibility centring, any outcome other than `Solved`/`AlmostSolved` (certified
/// infeasibility, insufficient progress, iteration limit, …) is followed by **one** solve of
/// the same LMIs in the max-margin form (`max τ ≤` [`EVIDENCE_CAP`], always strictly feasible
/// in `(X, τ)`): `τ* < min_margin` is the evidence of infeasibility reported in
/// [`LmiError::Infeasible::max_margin`]; `τ* ≥ min_margin` means the set is strictly feasible
/// and the (deterministic) max-margin point is returned instead, noted in
/// [`SolverReport::note`].
pub(crate) fn solve_margin(
    what: &str,
    lmi: &MarginLmi,
    opts: &DesignOptions,
    scaling_desc: String,
) -> LmiResult<(Mat<f64>, Option<f64>, SolverReport)> {
    if lmi.centering == Centering::Analytic {
        return solve_analytic(what, lmi, opts, scaling_desc);
    }
    let sol = solve_problem(&lmi.problem, opts)?;
    let first = format!("{:?} ({})", sol.status, solve_detail(&sol));
    if lmi.tau.is_none() && !sol.status.has_solution() {
        let ev = lmi.with_centering(Centering::MaxMargin { cap: EVIDENCE_CAP });
        let sol2 = solve_problem(&ev.problem, opts)?;
        let tau = ev
            .tau
            .and_then(|t| sol2.values.get(t.0).and_then(|v| v.as_scalar()));
        let mut report = report_of(what, &ev.problem, &sol2, tau, scaling_desc);
        report.centering = lmi.centering.describe();
        report.iterations += sol.iterations;
        report.seconds += sol.seconds;
        report.note = format!(
            "feasibility solve: {first}; then max-margin solve (τ ≤ {EVIDENCE_CAP:.0e}): {:?}",
            sol2.status
        );
        return finish_margin(what, &ev, sol2, tau, report, opts, Some(&first));
    }
    let tau = lmi
        .tau
        .and_then(|t| sol.values.get(t.0).and_then(|v| v.as_scalar()));
    let mut report = report_of(what, &lmi.problem, &sol, tau, scaling_desc);
    report.centering = lmi.centering.describe();
    finish_margin(what, lmi, sol, tau, report, opts, None)
}

/// The analytic centre of `lmi`'s margin-free blocks, on the path [`DesignOptions::newton`]
/// selects for its size: dense ([`solve_analytic_dense`]) or matrix-free
/// ([`solve_analytic_matrix_free`]).
fn solve_analytic(
    what: &str,
    lmi: &MarginLmi,
    opts: &DesignOptions,
    scaling_desc: String,
) -> LmiResult<(Mat<f64>, Option<f64>, SolverReport)> {
    match opts.newton.resolve(lmi.n) {
        NewtonSystem::Dense => solve_analytic_dense(what, lmi, opts, scaling_desc),
        NewtonSystem::MatrixFree => solve_analytic_matrix_free(what, lmi, opts, scaling_desc),
    }
}

/// Dense path: the max-margin solve (`τ ≤` [`EVIDENCE_CAP`], on the selected backend) gives a
/// strictly feasible start — or, with `τ* < min_margin`, the evidence of infeasibility,
/// reported as by [`solve_margin`] — and [`crate::analytic_centre::analytic_centre`] moves it
/// to the centre. The report adds the Newton iterations and time to the start solve's and
/// records the final decrement.
fn solve_analytic_dense(
    what: &str,
    lmi: &MarginLmi,
    opts: &DesignOptions,
    scaling_desc: String,
) -> LmiResult<(Mat<f64>, Option<f64>, SolverReport)> {
    let ev = lmi.with_centering(Centering::MaxMargin { cap: EVIDENCE_CAP });
    let sol = solve_problem(&ev.problem, opts)?;
    let tau = ev
        .tau
        .and_then(|t| sol.values.get(t.0).and_then(|v| v.as_scalar()));
    let start_report = report_of(what, &ev.problem, &sol, tau, scaling_desc);
    let (x0, tau, report) = finish_margin(what, &ev, sol, tau, start_report, opts, None)?;
    let start = format!(
        "max-margin solve (τ ≤ {EVIDENCE_CAP:.0e}, τ* = {:.4e})",
        tau.unwrap_or(f64::NAN)
    );
    let from = format!(
        "start: the {} backend's max-margin point, reported τ* = {:.3e}",
        report.backend,
        tau.unwrap_or(f64::NAN)
    );
    let (x, report) = centre_from(
        what,
        lmi,
        x0,
        NewtonSystem::Dense,
        report,
        &start,
        &from,
        opts,
    )?;
    Ok((x, tau, report))
}

/// Matrix-free path: the method of centres on the margin
/// ([`crate::analytic_centre::phase1::margin_start`]) gives a strictly feasible start — or,
/// when its dual estimate of `τ*` is below `min_margin`, [`LmiError::Infeasible`] with the
/// margin reached, the estimate and a Farkas check of the multipliers — and the centring runs
/// with CG Newton systems. No SDP backend is called and nothing of size `m²` is allocated.
fn solve_analytic_matrix_free(
    what: &str,
    lmi: &MarginLmi,
    opts: &DesignOptions,
    scaling_desc: String,
) -> LmiResult<(Mat<f64>, Option<f64>, SolverReport)> {
    let ev = lmi.with_centering(Centering::MaxMargin { cap: EVIDENCE_CAP });
    let tau_var = ev
        .tau
        .ok_or_else(|| LmiError::param("tau", "the max-margin problem has no margin"))?;
    let settings = NewtonSettings {
        system: NewtonSystem::MatrixFree,
        ..NewtonSettings::default()
    };
    let failed = |e: CentreError| LmiError::SolverFailed {
        problem: what.into(),
        status: SolveStatus::NumericalError,
        detail: format!("{e} (matrix-free phase 1)"),
    };
    let st = crate::analytic_centre::phase1::margin_start(
        &ev.problem,
        tau_var,
        opts.min_margin,
        &settings,
        &opts.progress,
    )
    .map_err(failed)?;
    if !st.feasible {
        return Err(phase1_infeasible(what, lmi, &st, opts));
    }
    let x0 = st.values[ev.x.0]
        .as_matrix()
        .cloned()
        .ok_or_else(|| LmiError::param("X", "phase 1 returned no matrix value"))?;
    let report = SolverReport {
        problem: what.into(),
        backend: "matrix-free".into(),
        status: SolveStatus::Solved,
        iterations: st.newton_iterations,
        seconds: st.seconds,
        primal_residual: 0.0,
        dual_residual: 0.0,
        objective: st.margin,
        margin: Some(st.margin),
        unknowns: ev.problem.num_unknowns(),
        blocks: ev.problem.blocks.iter().map(|b| b.size()).collect(),
        scaling: scaling_desc,
        note: String::new(),
        centering: String::new(),
        newton_decrement: None,
        newton_iterations: 0,
        cg_iterations: st.cg_iterations,
    };
    let start = format!(
        "method of centres on the margin ({} rounds, {} Newton steps, {} CG iterations; τ = {:.4e} reached, dual estimate τ* ≤ {:.4e})",
        st.rounds, st.newton_iterations, st.cg_iterations, st.margin, st.upper
    );
    let from = format!("start: phase-1 point with margin τ = {:.3e}", st.margin);
    let (x, report) = centre_from(
        what,
        lmi,
        x0,
        NewtonSystem::MatrixFree,
        report,
        &start,
        &from,
        opts,
    )?;
    Ok((x, Some(st.margin), report))
}

/// [`LmiError::Infeasible`] from a phase 1 whose dual estimate is below `min_margin`: the
/// margin reached (certified by the factorizations at the point), the estimate, and
/// [`crate::structured::verify_farkas`] on the margin-free blocks with the multipliers.
fn phase1_infeasible(
    what: &str,
    lmi: &MarginLmi,
    st: &crate::analytic_centre::phase1::MarginStart,
    opts: &DesignOptions,
) -> LmiError {
    // `with_centering(MaxMargin)` puts the cap block first; the others are `lmi`'s blocks.
    let farkas = if st.duals.len() == lmi.problem.blocks.len() + 1 {
        let f = crate::structured::verify_farkas(&lmi.problem, &st.duals[1..]);
        format!(
            "Farkas check of the multipliers: {} (radius {:.3e})",
            if f.valid { "valid" } else { "not valid" },
            f.radius
        )
    } else {
        "no Farkas check (block lists differ)".into()
    };
    LmiError::Infeasible {
        problem: what.into(),
        status: SolveStatus::Infeasible,
        max_margin: Some(st.upper),
        detail: format!(
            "matrix-free phase 1: the largest relative margin is τ* ≤ {:.4e} (dual estimate at an approximate centre) < {:.1e}; best margin reached τ = {:.4e} (certified at the point) after {} rounds, {} Newton steps; {farkas}",
            st.upper, opts.min_margin, st.margin, st.rounds, st.newton_iterations
        ),
    }
}

/// Newton from the strictly feasible `x0` to the analytic centre of `lmi`'s blocks on
/// `system`; the report of the start gets the centring's iterations, time, decrement and a
/// note naming `start`. `from` describes the start in an error.
#[allow(clippy::too_many_arguments)]
fn centre_from(
    what: &str,
    lmi: &MarginLmi,
    x0: Mat<f64>,
    system: NewtonSystem,
    mut report: SolverReport,
    start: &str,
    from: &str,
    opts: &DesignOptions,
) -> LmiResult<(Mat<f64>, SolverReport)> {
    let settings = NewtonSettings {
        system,
        ..NewtonSettings::default()
    };
    let start_values = vec![crate::problem::VarValue::Symmetric(x0)];
    let centre = crate::analytic_centre::analytic_centre_observed(
        &lmi.problem,
        &start_values,
        &settings,
        &opts.progress,
    )
    .map_err(|e| LmiError::SolverFailed {
        problem: what.into(),
        status: SolveStatus::NumericalError,
        detail: format!(
            "{e} ({from}{})",
            if matches!(e, CentreError::StartNotInterior { .. }) {
                ": the start is less accurate than its reported margin"
            } else {
                ""
            }
        ),
    })?;
    if centre.status != CentreStatus::Converged && !(centre.decrement <= ANALYTIC_ACCEPT_DECREMENT)
    {
        return Err(LmiError::SolverFailed {
            problem: what.into(),
            status: SolveStatus::InsufficientProgress,
            detail: format!(
                "analytic centring stopped ({:?}) after {} Newton steps with decrement {:.3e} > {ANALYTIC_ACCEPT_DECREMENT:.0e}",
                centre.status, centre.iterations, centre.decrement
            ),
        });
    }
    report.seconds += centre.seconds;
    report.centering = Centering::Analytic.describe();
    report.newton_decrement = Some(centre.decrement);
    report.newton_iterations = centre.iterations;
    report.cg_iterations += centre.cg_iterations;
    report.note = format!(
        "start: {start}; analytic centre ({}): {:?} after {} Newton steps{}, decrement {:.3e}",
        match system {
            NewtonSystem::Dense => "dense Newton",
            NewtonSystem::MatrixFree => "matrix-free Newton",
        },
        centre.status,
        centre.iterations,
        if centre.cg_iterations > 0 {
            format!(" ({} CG iterations)", centre.cg_iterations)
        } else {
            String::new()
        },
        centre.decrement
    );
    let x = centre.values[lmi.x.0]
        .as_matrix()
        .cloned()
        .ok_or_else(|| LmiError::param("X", "analytic centre returned no matrix value"))?;
    Ok((x, report))
}

/// A Newton iteration that stalls at the rounding floor is accepted when its decrement is at
/// most this (`φ − φ* ≲ λ²`).
pub const ANALYTIC_ACCEPT_DECREMENT: f64 = 1e-6;

/// The honest reading of a backend's status: `Ok` when solved (or almost), else
/// [`LmiError::Infeasible`] with `infeasible()` as detail when the backend certified
/// infeasibility, or [`LmiError::SolverFailed`] with `failed()` for any other status.
pub(crate) fn require_solved(
    what: &str,
    status: SolveStatus,
    infeasible: impl FnOnce() -> String,
    failed: impl FnOnce() -> String,
) -> LmiResult<()> {
    if status.has_solution() {
        return Ok(());
    }
    match status {
        SolveStatus::Infeasible => Err(LmiError::Infeasible {
            problem: what.into(),
            status,
            max_margin: None,
            detail: infeasible(),
        }),
        _ => Err(LmiError::SolverFailed {
            problem: what.into(),
            status,
            detail: failed(),
        }),
    }
}

fn finish_margin(
    what: &str,
    lmi: &MarginLmi,
    sol: LmiSolution,
    tau: Option<f64>,
    report: SolverReport,
    opts: &DesignOptions,
    first: Option<&str>,
) -> LmiResult<(Mat<f64>, Option<f64>, SolverReport)> {
    let detail = match first {
        Some(f) => format!(
            "feasibility formulation: {f}; max-margin formulation: {}",
            solve_detail(&sol)
        ),
        None => solve_detail(&sol),
    };
    require_solved(
        what,
        sol.status,
        || format!("the solver certified primal infeasibility ({detail})"),
        || detail.clone(),
    )?;
    if let Some(t) = tau {
        if !(t >= opts.min_margin) {
            return Err(LmiError::Infeasible {
                problem: what.into(),
                status: SolveStatus::Infeasible,
                max_margin: Some(t),
                detail: format!(
                    "the largest relative margin over all X is τ* = {t:.4e} < {:.1e} (status \
                     {:?}, {detail}): no X satisfies the LMIs strictly",
                    opts.min_margin, sol.status
                ),
            });
        }
    }
    let x = sol.values[lmi.x.0]
        .as_matrix()
        .cloned()
        .ok_or_else(|| LmiError::param("X", "backend returned no matrix value"))?;
    Ok((x, tau, report))
}

pub(crate) fn report_of(
    what: &str,
    problem: &LmiProblem,
    sol: &LmiSolution,
    margin: Option<f64>,
    scaling: String,
) -> SolverReport {
    SolverReport {
        problem: what.into(),
        backend: sol.backend.into(),
        status: sol.status,
        iterations: sol.iterations,
        seconds: sol.seconds,
        primal_residual: sol.primal_residual,
        dual_residual: sol.dual_residual,
        objective: sol.objective,
        margin,
        unknowns: problem.num_unknowns(),
        blocks: problem.blocks.iter().map(|b| b.size()).collect(),
        scaling,
        note: String::new(),
        centering: String::new(),
        newton_decrement: None,
        newton_iterations: 0,
        cg_iterations: 0,
    }
}

pub(crate) fn scaling_desc(s: &Scaling, d: &[f64]) -> String {
    let mx = d.iter().cloned().fold(0.0, f64::max);
    let mn = d.iter().cloned().fold(f64::INFINITY, f64::min);
    let kind = match s {
        Scaling::None => "none",
        Scaling::Balance => "balanced",
        Scaling::Diagonal(_) => "diagonal",
    };
    format!("{kind} (max d / min d = {:.3e})", mx / mn)
}
