//! Design options, solver selection, the margin ("which point") formulation shared by
//! Corollaries 1 and 2, and the serializable [`DesignRecord`].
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
//! **Default: `Feasibility { margin: 1e-6 }`.** Measured on the beam with the paper's Table I
//! observer parameters: the central point gives `‖L‖_F = 30.0` and Table II's Corollary 2 is
//! then feasible; the capped max-margin point (`cap = 1e-3`) gives `‖L‖_F = 341` and Table II's
//! Corollary 2 becomes infeasible (`τ* = −7.9·10⁻³`). Both are deterministic (one thread).

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, MatRef, Par, Side};
use serde::{Deserialize, Serialize};

use crate::clarabel_backend::{self, ClarabelSettings};
use crate::error::{LmiError, LmiResult};
use crate::problem::{LmiBlock, LmiProblem, LmiSolution, Objective, SolveStatus, VarId};
use crate::scaling::Scaling;

/// Which SDP backend solves the LMIs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Solver {
    /// Clarabel 0.11 (faer sparse KKT), via [`crate::clarabel_backend`].
    #[default]
    Clarabel,
    /// The structured interior-point solver of [`crate::structured`].
    Structured,
}

/// Which feasible point to return (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Centering {
    /// Maximize the uniform relative margin `τ` up to `cap` (default `cap = 1e-3`).
    MaxMargin {
        /// `τ ≤ cap` (`cap ≥ ½` means "no cap").
        cap: f64,
    },
    /// Feasibility problem (`Objective::Feasibility`) with the fixed relative margin `margin`
    /// on every block.
    Feasibility {
        /// Fixed relative margin (e.g. `1e-6`).
        margin: f64,
    },
}

impl Default for Centering {
    /// `Feasibility { margin: 1e-6 }` — measured on the beam (Table I/II): this point gives
    /// `‖L‖_F = 30` and a feasible Corollary 2, while `MaxMargin { cap: 1e-3 }` gives
    /// `‖L‖_F = 341` for which Corollary 2 (Table II) is infeasible (τ* = −7.9e−3).
    fn default() -> Self {
        Centering::Feasibility { margin: 1e-6 }
    }
}

/// Options of every design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignOptions {
    /// SDP backend.
    pub solver: Solver,
    /// Clarabel settings.
    pub clarabel: ClarabelSettings,
    /// Which point.
    pub centering: Centering,
    /// Coordinates in which the SDP is solved.
    pub scaling: Scaling,
    /// A margin formulation is accepted as feasible only if `τ* ≥ min_margin`.
    pub min_margin: f64,
    /// Certificate tolerances.
    pub tol: crate::certificate::CertTol,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            solver: Solver::Clarabel,
            clarabel: ClarabelSettings::default(),
            centering: Centering::default(),
            scaling: Scaling::Balance,
            min_margin: 1e-9,
            tol: crate::certificate::CertTol::default(),
        }
    }
}

/// What the SDP solver did (serialized into the design record as `"solver"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverReport {
    /// Which SDP (e.g. `"Corollary 1 (dual, eq. 12)"`).
    pub problem: String,
    /// Backend (`"clarabel"`, `"structured"`, or `"none"` for closed-form designs).
    pub backend: String,
    /// Status.
    pub status: SolveStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall-clock seconds of the solve.
    pub seconds: f64,
    /// Primal residual at termination.
    pub primal_residual: f64,
    /// Dual residual at termination.
    pub dual_residual: f64,
    /// Objective reached (τ* for the margin formulation, s* for `relax`).
    pub objective: f64,
    /// Relative margin τ* (margin formulation only).
    pub margin: Option<f64>,
    /// Scalar unknowns.
    pub unknowns: usize,
    /// LMI blocks and their sizes.
    pub blocks: Vec<usize>,
    /// Coordinates: `"balanced"`, `"none"` or `"diagonal"`, with `max dᵢ / min dᵢ`.
    pub scaling: String,
}

/// Solves with the selected backend.
pub fn solve_problem(problem: &LmiProblem, opts: &DesignOptions) -> LmiResult<LmiSolution> {
    match opts.solver {
        Solver::Clarabel => clarabel_backend::solve(problem, &opts.clarabel)
            .map_err(|e| LmiError::backend("clarabel", e)),
        Solver::Structured => {
            crate::structured::solve(problem, &crate::structured::StructuredSettings::default())
                .map_err(|e| LmiError::backend("structured", e))
        }
    }
}

/// `V⁻¹` with `W = V Vᵀ` (lower Cholesky); errors name `what` if `W` is not positive definite.
pub(crate) fn inv_chol_factor(what: &str, w: MatRef<'_, f64>) -> LmiResult<Mat<f64>> {
    let n = w.nrows();
    let s = phs_core::dense::sym_part(w);
    let llt = s.llt(Side::Lower).map_err(|_| {
        let eig = phs_core::dense::sym_eig_range(what, s.as_ref())
            .map(|r| r.0)
            .unwrap_or(f64::NAN);
        LmiError::param(
            what,
            format!("must be positive definite, smallest eigenvalue {eig:.4e}"),
        )
    })?;
    let mut inv = Mat::<f64>::identity(n, n);
    solve_lower_triangular_in_place(llt.L(), inv.as_mut(), Par::Seq);
    Ok(inv)
}

/// Builder of margin-formulated LMI problems in one symmetric matrix variable `X`.
pub(crate) struct MarginLmi {
    pub problem: LmiProblem,
    pub x: VarId,
    pub tau: Option<VarId>,
    margin: f64,
}

impl MarginLmi {
    pub fn new(n: usize, centering: Centering) -> Self {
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
        };
        Self {
            problem,
            x,
            tau,
            margin,
        }
    }

    /// Adds `V⁻¹(C + Σ(A X Bᵀ + B X Aᵀ))V⁻ᵀ − (τ + margin) I ⪰ 0` where `W = VVᵀ`; `vinv = V⁻¹`.
    /// With `with_margin = false` the block has no margin (`⪰ 0`).
    pub fn add(
        &mut self,
        name: &str,
        vinv: &Mat<f64>,
        c: &Mat<f64>,
        terms: &[(Mat<f64>, Mat<f64>)],
        with_margin: bool,
    ) {
        let s = vinv.nrows();
        let cc = phs_core::dense::matmul3(vinv.as_ref(), c.as_ref(), vinv.transpose());
        let mut cc = phs_core::dense::sym_part(cc.as_ref());
        if with_margin {
            for i in 0..s {
                cc[(i, i)] -= self.margin;
            }
        }
        let mut blk = LmiBlock::new(name, cc);
        for (a, b) in terms {
            blk = blk.congruence(
                self.x,
                phs_core::dense::matmul(vinv.as_ref(), a.as_ref()),
                phs_core::dense::matmul(vinv.as_ref(), b.as_ref()),
            );
        }
        if with_margin {
            if let Some(t) = self.tau {
                blk = blk.scalar(t, -Mat::<f64>::identity(s, s));
            }
        }
        self.problem.add_block(blk);
    }
}

/// Solves a margin problem and returns `(X, τ*)` after mapping the status honestly to errors.
pub(crate) fn solve_margin(
    what: &str,
    lmi: &MarginLmi,
    opts: &DesignOptions,
    scaling_desc: String,
) -> LmiResult<(Mat<f64>, Option<f64>, SolverReport)> {
    let sol = solve_problem(&lmi.problem, opts)?;
    let tau = lmi
        .tau
        .and_then(|t| sol.values.get(t.0).and_then(|v| v.as_scalar()));
    let report = report_of(what, &lmi.problem, &sol, tau, scaling_desc);
    let detail = format!(
        "{} iterations, {:.2} s, primal residual {:.2e}, dual residual {:.2e}",
        sol.iterations, sol.seconds, sol.primal_residual, sol.dual_residual
    );
    match sol.status {
        SolveStatus::Solved | SolveStatus::AlmostSolved => {}
        SolveStatus::Infeasible => {
            return Err(LmiError::Infeasible {
                problem: what.into(),
                status: sol.status,
                max_margin: None,
                detail: format!("the solver certified primal infeasibility ({detail})"),
            })
        }
        st => {
            return Err(LmiError::SolverFailed {
                problem: what.into(),
                status: st,
                detail,
            })
        }
    }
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

/// Certificates of both stages of an OBSF design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordCertificate {
    /// Observer gain certificate.
    pub observer: crate::certificate::ObserverCertificate,
    /// PH controller certificate.
    pub feedback: crate::certificate::FeedbackCertificate,
    /// Both passed.
    pub pass: bool,
}

/// Solver summary of an OBSF design (`"solver"` of the record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordSolver {
    /// Worst status over the stages (`Solved` if every stage solved).
    pub status: SolveStatus,
    /// Total interior-point iterations.
    pub iterations: u32,
    /// Total seconds of the SDP / closed-form solves.
    pub seconds: f64,
    /// Per-stage reports (observer SDP if any, then feedback).
    pub stages: Vec<SolverReport>,
}

/// The serializable record of one OBSF design (`{"designs": {NAME: record}}` in the CLI output).
/// Matrices are row-major nested arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignRecord {
    /// Plant `A = (J − R)Q`.
    #[serde(rename = "A", with = "phs_core::serde_mat")]
    pub a: Mat<f64>,
    /// Plant `B`.
    #[serde(rename = "B", with = "phs_core::serde_mat")]
    pub b: Mat<f64>,
    /// Plant `C = BᵀQ`.
    #[serde(rename = "C", with = "phs_core::serde_mat")]
    pub c: Mat<f64>,
    /// `D_c`.
    #[serde(rename = "Dc", with = "phs_core::serde_mat")]
    pub dc: Mat<f64>,
    /// Observer gain `L`.
    #[serde(rename = "L", with = "phs_core::serde_mat")]
    pub l: Mat<f64>,
    /// `K = B_cᵀQ_c`.
    #[serde(rename = "K", with = "phs_core::serde_mat")]
    pub k: Mat<f64>,
    /// `J_c`.
    #[serde(rename = "Jc", with = "phs_core::serde_mat")]
    pub jc: Mat<f64>,
    /// `R_c`.
    #[serde(rename = "Rc", with = "phs_core::serde_mat")]
    pub rc: Mat<f64>,
    /// `Q_c`.
    #[serde(rename = "Qc", with = "phs_core::serde_mat")]
    pub qc: Mat<f64>,
    /// `B_c = L`.
    #[serde(rename = "Bc", with = "phs_core::serde_mat")]
    pub bc: Mat<f64>,
    /// Design parameters as given (free-form JSON).
    pub params: serde_json::Value,
    /// Certificates.
    pub certificate: RecordCertificate,
    /// Solver summary.
    pub solver: RecordSolver,
}

fn severity(s: SolveStatus) -> u8 {
    match s {
        SolveStatus::Solved => 0,
        SolveStatus::AlmostSolved => 1,
        _ => 2,
    }
}

impl DesignRecord {
    /// Assembles the record of a certified observer + controller pair.
    pub fn new(
        plant: &phs_core::LinearPhs,
        dc: MatRef<'_, f64>,
        observer: &crate::observer::ObserverGain,
        feedback: &crate::feedback::FeedbackDesign,
        params: serde_json::Value,
    ) -> Self {
        let ctl = &feedback.controller;
        let mut stages = Vec::new();
        if let Some(s) = &observer.solver {
            stages.push(s.clone());
        }
        stages.push(feedback.solver.clone());
        let status = stages
            .iter()
            .map(|s| s.status)
            .max_by_key(|s| severity(*s))
            .unwrap_or(SolveStatus::Solved);
        DesignRecord {
            a: plant.a(),
            b: plant.b().to_owned(),
            c: plant.c(),
            dc: dc.to_owned(),
            l: observer.l.clone(),
            k: feedback.k.clone(),
            jc: ctl.jc().to_owned(),
            rc: ctl.rc().to_owned(),
            qc: ctl.qc().to_owned(),
            bc: ctl.bc().to_owned(),
            params,
            certificate: RecordCertificate {
                observer: observer.certificate.clone(),
                feedback: feedback.certificate.clone(),
                pass: observer.certificate.pass && feedback.certificate.pass,
            },
            solver: RecordSolver {
                status,
                iterations: stages.iter().map(|s| s.iterations).sum(),
                seconds: stages.iter().map(|s| s.seconds).sum(),
                stages,
            },
        }
    }
}
