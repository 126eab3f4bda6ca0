//! Compiles an [`LmiProblem`] to Clarabel's conic form and solves it.
//!
//! Clarabel solves `min ½xᵀPx + qᵀx` s.t. `Ax + s = b`, `s ∈ K`. The unknowns `x` are the
//! upper triangles (column by column) of every symmetric matrix variable, unscaled
//! (`x = (X₀₀, X₀₁, X₁₁, X₀₂, …)`), followed by the scalar variables — no redundant unknowns.
//! Each block `F_k(X, t) = C_k + Σ(AXBᵀ + BXAᵀ) + Σ t M ⪰ 0` of size `s > 1` becomes one
//! `PSDTriangleConeT(s)` with slack `s_k = svec(F_k)`, i.e. `b = svec(C_k)` and
//! `A = −∂svec(F_k)/∂x`. Clarabel's `svec` is the upper triangle column by column with the
//! off-diagonal entries multiplied by `√2` (`mat_to_svec` in Clarabel's
//! `algebra/dense/matrix_math.rs`; checked by known-answer tests in `tests/clarabel_backend.rs`).
//! Consecutive `1×1` blocks are merged into one `NonnegativeConeT`.
//!
//! The KKT system is factored by faer's sparse LDLᵀ (`direct_solve_method = "faer"`) with one
//! thread (`max_threads = 1`, i.e. `Par::Seq`), so results do not depend on the machine's
//! thread count.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultInfo, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use faer::Mat;

use crate::progress::{Iteration, Progress};

use crate::problem::{
    BackendError, LmiProblem, LmiSolution, Objective, SolveStatus, Term, VarKind, VarValue,
};

/// Settings of the Clarabel backend (defaults: Clarabel's own tolerances `1e-8`, faer KKT
/// solver, one thread, 200 iterations).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClarabelSettings {
    /// Maximal interior-point iterations.
    pub max_iter: u32,
    /// Time limit in seconds (`f64::INFINITY` for none).
    pub time_limit: f64,
    /// Absolute / relative duality gap and feasibility tolerances.
    pub tol_gap_abs: f64,
    /// Relative duality gap tolerance.
    pub tol_gap_rel: f64,
    /// Primal/dual feasibility tolerance.
    pub tol_feas: f64,
    /// KKT solver: `"faer"` (default, sparse supernodal LDLᵀ) or `"qdldl"`.
    pub direct_solve_method: String,
    /// Print Clarabel's iteration log.
    pub verbose: bool,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            time_limit: f64::INFINITY,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            direct_solve_method: "faer".to_string(),
            verbose: false,
        }
    }
}

/// What Clarabel reported, beyond the backend-neutral [`LmiSolution`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClarabelReport {
    /// Clarabel's own status name (e.g. `"AlmostPrimalInfeasible"`).
    pub raw_status: String,
    /// Primal objective.
    pub cost_primal: f64,
    /// Dual objective.
    pub cost_dual: f64,
    /// Relative duality gap.
    pub gap_rel: f64,
    /// Unknowns `x`, conic rows, PSD cones, nonzeros of `A`.
    pub unknowns: usize,
    /// Number of rows of `A`.
    pub rows: usize,
    /// Number of PSD cones.
    pub psd_cones: usize,
    /// Nonzeros of `A`.
    pub nnz: usize,
}

/// The compiled conic data (exposed for tests and benchmarks).
#[derive(Debug, Clone)]
pub struct ConicForm {
    /// `A` in CSC.
    pub a: CscMatrix<f64>,
    /// Right-hand side `b`.
    pub b: Vec<f64>,
    /// Linear cost `q`.
    pub q: Vec<f64>,
    /// Cones, in row order.
    pub cones: Vec<SupportedConeT<f64>>,
    /// Offset of each variable in `x`.
    pub var_offset: Vec<usize>,
    /// Row offset of each block.
    pub block_offset: Vec<usize>,
    /// `+1` for minimization, `−1` for maximization (objective = sign·Clarabel cost).
    pub sign: f64,
}

/// Index of `(row, col)`, `row ≤ col`, in the column-by-column upper triangle.
#[inline]
pub fn svec_index(row: usize, col: usize) -> usize {
    debug_assert!(row <= col);
    col * (col + 1) / 2 + row
}

/// `svec(M)` in Clarabel's convention (upper triangle column by column, off-diagonal ×√2).
pub fn svec(m: &Mat<f64>) -> Vec<f64> {
    let s = m.nrows();
    let mut v = Vec::with_capacity(s * (s + 1) / 2);
    for c in 0..s {
        for r in 0..=c {
            v.push(if r == c {
                m[(r, c)]
            } else {
                std::f64::consts::SQRT_2 * 0.5 * (m[(r, c)] + m[(c, r)])
            });
        }
    }
    v
}

/// Inverse of [`svec`].
pub fn smat(v: &[f64], s: usize) -> Mat<f64> {
    let mut m = Mat::zeros(s, s);
    for c in 0..s {
        for r in 0..=c {
            let x = v[svec_index(r, c)];
            if r == c {
                m[(r, c)] = x;
            } else {
                m[(r, c)] = x * std::f64::consts::FRAC_1_SQRT_2;
                m[(c, r)] = x * std::f64::consts::FRAC_1_SQRT_2;
            }
        }
    }
    m
}

fn nonzero_rows(m: &Mat<f64>) -> Vec<Vec<(usize, f64)>> {
    (0..m.ncols())
        .map(|j| {
            (0..m.nrows())
                .filter(|&i| m[(i, j)] != 0.0)
                .map(|i| (i, m[(i, j)]))
                .collect()
        })
        .collect()
}

/// The offset of every variable among the unknowns `x` and their number.
fn var_layout(problem: &LmiProblem) -> (Vec<usize>, usize) {
    let mut var_offset = Vec::with_capacity(problem.vars.len());
    let mut nx = 0usize;
    for v in &problem.vars {
        var_offset.push(nx);
        nx += match v.kind {
            VarKind::Symmetric(k) => k * (k + 1) / 2,
            VarKind::Scalar => 1,
        };
    }
    (var_offset, nx)
}

/// Row layout: blocks in order, each an svec; consecutive 1×1 blocks are rows of one
/// Nonnegative cone. Returns the first row of every block, the cones and the number of rows.
fn row_layout(problem: &LmiProblem) -> (Vec<usize>, Vec<SupportedConeT<f64>>, usize) {
    let mut block_offset = Vec::with_capacity(problem.blocks.len());
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    let mut nrows = 0usize;
    for blk in &problem.blocks {
        let s = blk.size();
        block_offset.push(nrows);
        if s == 1 {
            if let Some(SupportedConeT::NonnegativeConeT(k)) = cones.last_mut() {
                *k += 1;
            } else {
                cones.push(SupportedConeT::NonnegativeConeT(1));
            }
        } else {
            cones.push(SupportedConeT::PSDTriangleConeT(s));
        }
        nrows += s * (s + 1) / 2;
    }
    (block_offset, cones, nrows)
}

/// One congruence term `A X Bᵀ + B X Aᵀ` of a block: the nonzero pattern of the columns of
/// `A` and `B`.
struct TermData {
    block: usize,
    a: Vec<Vec<(usize, f64)>>,
    b: Vec<Vec<(usize, f64)>>,
}

/// The terms of every variable: congruence terms, and `(block, svec(M))` of scalar terms.
type VarTerms = (Vec<Vec<TermData>>, Vec<Vec<(usize, Vec<f64>)>>);

fn terms_by_variable(problem: &LmiProblem) -> VarTerms {
    let mut cong: Vec<Vec<TermData>> = (0..problem.vars.len()).map(|_| Vec::new()).collect();
    let mut scal: Vec<Vec<(usize, Vec<f64>)>> =
        (0..problem.vars.len()).map(|_| Vec::new()).collect();
    for (bi, blk) in problem.blocks.iter().enumerate() {
        for term in &blk.terms {
            match term {
                Term::Congruence { var, a, b } => cong[var.0].push(TermData {
                    block: bi,
                    a: nonzero_rows(a),
                    b: nonzero_rows(b),
                }),
                Term::Scalar { var, m } => scal[var.0].push((bi, svec(m))),
            }
        }
    }
    (cong, scal)
}

/// Column-wise assembly of `A` (CSC, one column per unknown, entries `−svec(∂F_k/∂x_col)`),
/// with a dense accumulator over all rows and the list of rows touched by the current column.
struct Columns {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    acc: Vec<f64>,
    touched: Vec<usize>,
    mark: Vec<bool>,
}

impl Columns {
    fn new(nrows: usize, nx: usize) -> Self {
        let mut colptr = Vec::with_capacity(nx + 1);
        colptr.push(0);
        Columns {
            colptr,
            rowval: Vec::new(),
            nzval: Vec::new(),
            acc: vec![0.0f64; nrows],
            touched: Vec::new(),
            mark: vec![false; nrows],
        }
    }

    /// Contribution `val` to `F_ij` and `F_ji` of the block starting at row `off`.
    fn add(&mut self, off: usize, i: usize, j: usize, val: f64) {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        let idx = off + svec_index(r, c);
        let w = if r == c {
            val
        } else {
            std::f64::consts::SQRT_2 * 0.5 * val
        };
        if !self.mark[idx] {
            self.mark[idx] = true;
            self.touched.push(idx);
        }
        self.acc[idx] += w;
    }

    /// The column of the entry `(kk, l)`, `kk ≤ l`, of a symmetric variable:
    /// `∂X/∂x_{kk,l} = e_kk e_lᵀ + e_l e_kkᵀ` (`kk ≠ l`) or `e_k e_kᵀ`, through every
    /// congruence term of the variable.
    fn congruence_column(
        &mut self,
        terms: &[TermData],
        block_offset: &[usize],
        kk: usize,
        l: usize,
    ) {
        for td in terms {
            let off = block_offset[td.block];
            // term = A E Bᵀ + B E Aᵀ with E = e_k e_lᵀ (+ e_l e_kᵀ if k ≠ l).
            // A e_k e_lᵀ Bᵀ = a_k b_lᵀ; its symmetric completion with the
            // transpose term gives F = a_k b_lᵀ + b_l a_kᵀ (+ k↔l).
            let pairs: &[(usize, usize)] = if kk == l {
                &[(kk, kk)]
            } else {
                &[(kk, l), (l, kk)]
            };
            for &(p, q) in pairs {
                for &(i, ai) in &td.a[p] {
                    for &(j, bj) in &td.b[q] {
                        // a_p b_qᵀ + (a_p b_qᵀ)ᵀ: entry (i,j) and (j,i).
                        if i == j {
                            self.add(off, i, j, 2.0 * ai * bj);
                        } else {
                            self.add(off, i, j, ai * bj);
                            self.add(off, j, i, ai * bj);
                        }
                    }
                }
            }
        }
        self.touched.sort_unstable();
        for &idx in &self.touched {
            let val = self.acc[idx];
            if val != 0.0 {
                self.rowval.push(idx);
                self.nzval.push(-val);
            }
            self.acc[idx] = 0.0;
            self.mark[idx] = false;
        }
        self.touched.clear();
        self.colptr.push(self.rowval.len());
    }

    /// The column of a scalar variable: its scalar terms, duplicates (several terms of one
    /// variable in one block) merged.
    fn scalar_column(&mut self, terms: &[(usize, Vec<f64>)], block_offset: &[usize]) {
        let mut entries: Vec<(usize, f64)> = Vec::new();
        for (bi, sv) in terms {
            let off = block_offset[*bi];
            for (r, &val) in sv.iter().enumerate() {
                if val != 0.0 {
                    entries.push((off + r, val));
                }
            }
        }
        entries.sort_by_key(|e| e.0);
        let mut merged: Vec<(usize, f64)> = Vec::new();
        for (r, v) in entries {
            match merged.last_mut() {
                Some(last) if last.0 == r => last.1 += v,
                _ => merged.push((r, v)),
            }
        }
        for (r, v) in merged {
            if v != 0.0 {
                self.rowval.push(r);
                self.nzval.push(-v);
            }
        }
        self.colptr.push(self.rowval.len());
    }
}

/// Clarabel minimizes `qᵀx`: the objective's coefficients and the sign that maps Clarabel's
/// objective back (`−1` for a maximization).
fn objective(problem: &LmiProblem, var_offset: &[usize], nx: usize) -> (Vec<f64>, f64) {
    let mut q = vec![0.0; nx];
    let sign = match &problem.objective {
        Objective::Feasibility => 1.0,
        Objective::Minimize(c) => {
            for (v, ci) in c {
                q[var_offset[v.0]] += ci;
            }
            1.0
        }
        Objective::Maximize(c) => {
            for (v, ci) in c {
                q[var_offset[v.0]] -= ci;
            }
            -1.0
        }
    };
    (q, sign)
}

/// Compiles `problem` to Clarabel's conic form: unknowns and rows laid out, `b` the svec of
/// the constants, `A` assembled column by column, the objective.
pub fn compile(problem: &LmiProblem) -> Result<ConicForm, BackendError> {
    problem.validate("clarabel")?;
    let (var_offset, nx) = var_layout(problem);
    let (block_offset, cones, nrows) = row_layout(problem);
    let mut b = Vec::with_capacity(nrows);
    for blk in &problem.blocks {
        b.extend(svec(&blk.constant));
    }
    let (cong, scal) = terms_by_variable(problem);
    let mut cols = Columns::new(nrows, nx);
    for (vi, v) in problem.vars.iter().enumerate() {
        match v.kind {
            VarKind::Symmetric(k) => {
                for l in 0..k {
                    for kk in 0..=l {
                        cols.congruence_column(&cong[vi], &block_offset, kk, l);
                    }
                }
            }
            VarKind::Scalar => cols.scalar_column(&scal[vi], &block_offset),
        }
    }
    let a = CscMatrix::new(nrows, nx, cols.colptr, cols.rowval, cols.nzval);
    let (q, sign) = objective(problem, &var_offset, nx);
    Ok(ConicForm {
        a,
        b,
        q,
        cones,
        var_offset,
        block_offset,
        sign,
    })
}

fn map_status(s: SolverStatus) -> SolveStatus {
    match s {
        SolverStatus::Solved => SolveStatus::Solved,
        SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            SolveStatus::Infeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => SolveStatus::Unbounded,
        SolverStatus::MaxIterations => SolveStatus::MaxIterations,
        SolverStatus::MaxTime => SolveStatus::MaxTime,
        SolverStatus::InsufficientProgress => SolveStatus::InsufficientProgress,
        SolverStatus::NumericalError
        | SolverStatus::Unsolved
        | SolverStatus::CallbackTerminated => SolveStatus::NumericalError,
    }
}

/// Solves `problem` with Clarabel.
pub fn solve(
    problem: &LmiProblem,
    settings: &ClarabelSettings,
) -> Result<LmiSolution, BackendError> {
    solve_with_report(problem, settings).map(|(s, _)| s)
}

/// Solves `problem` with Clarabel and also returns Clarabel's own report.
pub fn solve_with_report(
    problem: &LmiProblem,
    settings: &ClarabelSettings,
) -> Result<(LmiSolution, ClarabelReport), BackendError> {
    solve_observed(problem, settings, &Progress::none())
}

/// [`solve_with_report`], reporting every iteration to `progress`.
pub fn solve_observed(
    problem: &LmiProblem,
    settings: &ClarabelSettings,
    progress: &Progress,
) -> Result<(LmiSolution, ClarabelReport), BackendError> {
    let err = |m: String| BackendError {
        backend: "clarabel",
        message: m,
    };
    let start = std::time::Instant::now();
    let form = compile(problem)?;
    let nx = form.q.len();
    let p = CscMatrix::<f64>::zeros((nx, nx));
    let cs = DefaultSettingsBuilder::<f64>::default()
        .verbose(settings.verbose)
        .max_iter(settings.max_iter)
        .time_limit(settings.time_limit)
        .tol_gap_abs(settings.tol_gap_abs)
        .tol_gap_rel(settings.tol_gap_rel)
        .tol_feas(settings.tol_feas)
        .direct_solve_method(settings.direct_solve_method.clone())
        .max_threads(1)
        .presolve_enable(false)
        .chordal_decomposition_enable(false)
        .build()
        .map_err(|e| err(format!("settings: {e}")))?;
    crate::threads::single_threaded_blas();
    let mut solver = DefaultSolver::new(&p, &form.q, &form.a, &form.b, &form.cones, cs)
        .map_err(|e| err(format!("setup: {e}")))?;
    if progress.is_some() {
        let (progress, max_iter) = (progress.clone(), settings.max_iter);
        // The termination callback runs once per iteration; returning `false` never stops it.
        solver.set_termination_callback(move |info: &DefaultInfo<f64>| {
            progress.report(&Iteration {
                solver: "clarabel",
                iteration: info.iterations,
                max_iter,
                gap_rel: info.gap_rel,
                res_primal: info.res_primal,
                res_dual: info.res_dual,
                elapsed: start.elapsed().as_secs_f64(),
                cg_iterations: 0,
            });
            false
        });
    }
    solver.solve();
    let sol = &solver.solution;
    let status = map_status(sol.status);
    let mut values = Vec::with_capacity(problem.vars.len());
    for (vi, v) in problem.vars.iter().enumerate() {
        let off = form.var_offset[vi];
        values.push(match v.kind {
            VarKind::Symmetric(k) => {
                let mut m = Mat::zeros(k, k);
                for c in 0..k {
                    for r in 0..=c {
                        let x = sol.x[off + svec_index(r, c)];
                        m[(r, c)] = x;
                        m[(c, r)] = x;
                    }
                }
                VarValue::Symmetric(m)
            }
            VarKind::Scalar => VarValue::Scalar(sol.x[off]),
        });
    }
    let dual = problem
        .blocks
        .iter()
        .enumerate()
        .map(|(bi, blk)| {
            let s = blk.size();
            let off = form.block_offset[bi];
            smat(&sol.z[off..off + s * (s + 1) / 2], s)
        })
        .collect();
    let objective = match problem.objective {
        Objective::Feasibility => 0.0,
        _ => form.sign * sol.obj_val,
    };
    let report = ClarabelReport {
        raw_status: format!("{:?}", sol.status),
        cost_primal: solver.info.cost_primal,
        cost_dual: solver.info.cost_dual,
        gap_rel: solver.info.gap_rel,
        unknowns: nx,
        rows: form.b.len(),
        psd_cones: form
            .cones
            .iter()
            .filter(|c| matches!(c, SupportedConeT::PSDTriangleConeT(_)))
            .count(),
        nnz: form.a.nnz(),
    };
    let solution = LmiSolution {
        status,
        values,
        objective,
        iterations: sol.iterations,
        seconds: start.elapsed().as_secs_f64(),
        primal_residual: sol.r_prim,
        dual_residual: sol.r_dual,
        backend: "clarabel",
        dual: Some(dual),
    };
    Ok((solution, report))
}
