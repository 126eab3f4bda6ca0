//! Backend-neutral description of an LMI problem.
//!
//! An [`LmiProblem`] has decision variables — symmetric matrices `X = Xᵀ ∈ ℝ^{k×k}` and scalars
//! `t` — and a list of [`LmiBlock`]s, each an affine symmetric matrix function required to be
//! positive semidefinite:
//!
//! ```text
//! F(X, t) = C + Σ_terms ( A X Bᵀ + B X Aᵀ )  +  Σ_scalar_terms t·M   ⪰ 0
//! ```
//!
//! This is exactly the class of Corollaries 1 and 2 (and of the `relax` mode): e.g.
//! `Ξ₁ + E⊥XB⊥ᵀ + B⊥XE⊥ᵀ ⪯ 0` is the block `C = −Ξ₁`, one congruence term `(A, B) = (−E⊥, B⊥)`;
//! `X ⪯ Δ₁⁻¹` is `C = Δ₁⁻¹`, term `(A, B) = (−½I, I)`. Strict inequalities get an explicit
//! margin in `C` (or a margin variable), never an implicit `≻`.
//!
//! Both backends — Clarabel ([`crate::clarabel_backend`]) and the structured interior-point
//! solver ([`crate::structured`]) — take this type, so a design can switch solver without
//! changing its formulation.

use faer::Mat;

/// Index of a decision variable in [`LmiProblem::vars`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarId(pub usize);

/// The kind of a decision variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarKind {
    /// A symmetric `k×k` matrix (`k(k+1)/2` unknowns).
    Symmetric(usize),
    /// A scalar.
    Scalar,
}

/// A decision variable.
#[derive(Debug, Clone, PartialEq)]
pub struct VarDecl {
    /// Name, for messages (e.g. `"X"`, `"t"`).
    pub name: String,
    /// Kind and size.
    pub kind: VarKind,
}

/// One term of an LMI block.
#[derive(Debug, Clone, PartialEq)]
pub enum Term {
    /// `A X Bᵀ + B X Aᵀ` with `X` symmetric `k×k`, `A`, `B` of size `s×k` (`s` the block size).
    Congruence {
        /// The symmetric variable `X`.
        var: VarId,
        /// `A` (`s×k`).
        a: Mat<f64>,
        /// `B` (`s×k`).
        b: Mat<f64>,
    },
    /// `t · M` with `t` a scalar variable and `M` symmetric `s×s`.
    Scalar {
        /// The scalar variable `t`.
        var: VarId,
        /// `M` (`s×s`, symmetric).
        m: Mat<f64>,
    },
}

/// One constraint `F = C + Σ terms ⪰ 0` of size `s×s`.
#[derive(Debug, Clone, PartialEq)]
pub struct LmiBlock {
    /// Name, for messages and certificates (e.g. `"Λ₂⁻¹ − X ≺ 0"`).
    pub name: String,
    /// Symmetric constant `C`, `s×s`.
    pub constant: Mat<f64>,
    /// Affine terms.
    pub terms: Vec<Term>,
}

impl LmiBlock {
    /// Block size `s`.
    pub fn size(&self) -> usize {
        self.constant.nrows()
    }
}

/// What to optimize.
#[derive(Debug, Clone, PartialEq)]
pub enum Objective {
    /// Any feasible point (backends return their central point; not recommended for designs,
    /// see [`Objective::Maximize`] with a capped margin).
    Feasibility,
    /// Maximize `Σ cᵢ tᵢ` over scalar variables.
    Maximize(Vec<(VarId, f64)>),
    /// Minimize `Σ cᵢ tᵢ` over scalar variables.
    Minimize(Vec<(VarId, f64)>),
}

/// A complete LMI problem.
#[derive(Debug, Clone, PartialEq)]
pub struct LmiProblem {
    /// Decision variables.
    pub vars: Vec<VarDecl>,
    /// Constraints, each `⪰ 0`.
    pub blocks: Vec<LmiBlock>,
    /// Objective.
    pub objective: Objective,
}

/// The value of one decision variable at a solution.
#[derive(Debug, Clone, PartialEq)]
pub enum VarValue {
    /// A symmetric matrix.
    Symmetric(Mat<f64>),
    /// A scalar.
    Scalar(f64),
}

/// Termination status of an SDP backend, saying exactly what happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SolveStatus {
    /// Converged to the requested tolerances.
    Solved,
    /// Converged to reduced tolerances only.
    AlmostSolved,
    /// Certified primal infeasible: no point satisfies the LMIs.
    Infeasible,
    /// Certified dual infeasible (objective unbounded).
    Unbounded,
    /// Iteration limit reached.
    MaxIterations,
    /// Time limit reached.
    MaxTime,
    /// Numerical breakdown (ill-conditioning).
    NumericalError,
    /// Solved only inaccurately (Clarabel's "insufficient progress").
    InsufficientProgress,
}

/// Result of a backend solve.
#[derive(Debug, Clone, PartialEq)]
pub struct LmiSolution {
    /// Status.
    pub status: SolveStatus,
    /// One value per variable, in the order of [`LmiProblem::vars`] (meaningful only when
    /// `status` is `Solved` or `AlmostSolved`).
    pub values: Vec<VarValue>,
    /// Objective value reached (0 for feasibility problems).
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall-clock seconds of the solve (reporting only; never used in a computation).
    pub seconds: f64,
    /// Primal and dual residuals at termination, as reported by the backend.
    pub primal_residual: f64,
    /// Dual residual.
    pub dual_residual: f64,
    /// Backend name (`"clarabel"`, `"structured"`).
    pub backend: &'static str,
    /// Dual matrices `Z_k ⪰ 0`, one per block, when the backend provides them. For an
    /// `Infeasible` status they form a Farkas certificate that can be checked independently:
    /// `Σ_k ⟨F_k,i, Z_k⟩ = 0` for every variable direction `i`, and `Σ_k ⟨C_k, Z_k⟩ < 0`.
    pub dual: Option<Vec<Mat<f64>>>,
}

/// A backend failed before producing a status (bad problem data, internal error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{backend} backend: {message}")]
pub struct BackendError {
    /// `"clarabel"` or `"structured"`.
    pub backend: &'static str,
    /// What went wrong.
    pub message: String,
}

impl LmiProblem {
    /// Evaluates every block `F_k(X, t)` at the given variable values (in the order of
    /// [`LmiProblem::vars`]). Used by certificates, independently of any backend.
    pub fn evaluate(&self, values: &[VarValue]) -> Result<Vec<Mat<f64>>, BackendError> {
        let err = |m: String| BackendError {
            backend: "evaluate",
            message: m,
        };
        if values.len() != self.vars.len() {
            return Err(err(format!(
                "{} values for {} variables",
                values.len(),
                self.vars.len()
            )));
        }
        let mut out = Vec::with_capacity(self.blocks.len());
        for blk in &self.blocks {
            let mut f = blk.constant.clone();
            for term in &blk.terms {
                match term {
                    Term::Congruence { var, a, b } => {
                        let VarValue::Symmetric(x) = &values[var.0] else {
                            return Err(err(format!(
                                "block {}: variable {} is not a matrix",
                                blk.name, var.0
                            )));
                        };
                        let axb = phs_core::dense::matmul3(a.as_ref(), x.as_ref(), b.transpose());
                        f += &axb;
                        f += axb.transpose();
                    }
                    Term::Scalar { var, m } => {
                        let VarValue::Scalar(t) = values[var.0] else {
                            return Err(err(format!(
                                "block {}: variable {} is not a scalar",
                                blk.name, var.0
                            )));
                        };
                        f += m * faer::Scale(t);
                    }
                }
            }
            out.push(f);
        }
        Ok(out)
    }
}

// ---------------------------------------------------------------------------------------------
// Compatible extensions: builders, validation and accessors (nothing above is renamed/removed).
// ---------------------------------------------------------------------------------------------

impl LmiProblem {
    /// An empty problem with the given objective.
    pub fn new(objective: Objective) -> Self {
        Self {
            vars: Vec::new(),
            blocks: Vec::new(),
            objective,
        }
    }

    /// Declares a symmetric `k×k` matrix variable.
    pub fn add_symmetric(&mut self, name: &str, k: usize) -> VarId {
        self.vars.push(VarDecl {
            name: name.into(),
            kind: VarKind::Symmetric(k),
        });
        VarId(self.vars.len() - 1)
    }

    /// Declares a scalar variable.
    pub fn add_scalar(&mut self, name: &str) -> VarId {
        self.vars.push(VarDecl {
            name: name.into(),
            kind: VarKind::Scalar,
        });
        VarId(self.vars.len() - 1)
    }

    /// Appends a block `F ⪰ 0`.
    pub fn add_block(&mut self, block: LmiBlock) {
        self.blocks.push(block);
    }

    /// Number of scalar unknowns (`k(k+1)/2` per symmetric variable, 1 per scalar).
    pub fn num_unknowns(&self) -> usize {
        self.vars
            .iter()
            .map(|v| match v.kind {
                VarKind::Symmetric(k) => k * (k + 1) / 2,
                VarKind::Scalar => 1,
            })
            .sum()
    }

    /// Checks shapes, variable references, finiteness and symmetry of every constant and
    /// scalar coefficient (relative tolerance `1e-12·‖M‖_max`).
    pub fn validate(&self, backend: &'static str) -> Result<(), BackendError> {
        let err = |m: String| BackendError {
            backend,
            message: m,
        };
        let finite = |what: &str, m: &Mat<f64>| -> Result<(), BackendError> {
            phs_core::dense::check_finite(what, m.as_ref()).map_err(|e| err(e.to_string()))
        };
        let symmetric = |what: &str, m: &Mat<f64>| -> Result<(), BackendError> {
            let r = phs_core::dense::sym_residual(m.as_ref());
            let s = phs_core::dense::max_abs(m.as_ref());
            if r > 1e-12 * s.max(f64::MIN_POSITIVE) {
                return Err(err(format!(
                    "{what} is not symmetric (‖M − Mᵀ‖_max = {r:.3e})"
                )));
            }
            Ok(())
        };
        for (bi, blk) in self.blocks.iter().enumerate() {
            let s = blk.constant.nrows();
            let what = format!("block {bi} ({})", blk.name);
            if blk.constant.ncols() != s || s == 0 {
                return Err(err(format!(
                    "{what}: constant is {}×{}, expected a non-empty square matrix",
                    blk.constant.nrows(),
                    blk.constant.ncols()
                )));
            }
            finite(&format!("{what}: constant"), &blk.constant)?;
            symmetric(&format!("{what}: constant"), &blk.constant)?;
            for (ti, term) in blk.terms.iter().enumerate() {
                let tw = format!("{what}, term {ti}");
                match term {
                    Term::Congruence { var, a, b } => {
                        let Some(decl) = self.vars.get(var.0) else {
                            return Err(err(format!("{tw}: unknown variable {}", var.0)));
                        };
                        let VarKind::Symmetric(k) = decl.kind else {
                            return Err(err(format!("{tw}: variable {} is a scalar", decl.name)));
                        };
                        for (nm, m) in [("A", a), ("B", b)] {
                            if m.nrows() != s || m.ncols() != k {
                                return Err(err(format!(
                                    "{tw}: {nm} is {}×{}, expected {s}×{k}",
                                    m.nrows(),
                                    m.ncols()
                                )));
                            }
                            finite(&format!("{tw}: {nm}"), m)?;
                        }
                    }
                    Term::Scalar { var, m } => {
                        let Some(decl) = self.vars.get(var.0) else {
                            return Err(err(format!("{tw}: unknown variable {}", var.0)));
                        };
                        if decl.kind != VarKind::Scalar {
                            return Err(err(format!("{tw}: variable {} is a matrix", decl.name)));
                        }
                        if m.nrows() != s || m.ncols() != s {
                            return Err(err(format!(
                                "{tw}: M is {}×{}, expected {s}×{s}",
                                m.nrows(),
                                m.ncols()
                            )));
                        }
                        finite(&format!("{tw}: M"), m)?;
                        symmetric(&format!("{tw}: M"), m)?;
                    }
                }
            }
        }
        let obj = match &self.objective {
            Objective::Feasibility => &[][..],
            Objective::Maximize(c) | Objective::Minimize(c) => &c[..],
        };
        for (v, c) in obj {
            match self.vars.get(v.0) {
                Some(d) if d.kind == VarKind::Scalar => {}
                _ => {
                    return Err(err(format!(
                        "objective refers to variable {} (not a scalar)",
                        v.0
                    )))
                }
            }
            if !c.is_finite() {
                return Err(err(format!("objective coefficient {c} is not finite")));
            }
        }
        Ok(())
    }
}

impl LmiBlock {
    /// A block `F = C (+ terms) ⪰ 0` with the given constant.
    pub fn new(name: &str, constant: Mat<f64>) -> Self {
        Self {
            name: name.into(),
            constant,
            terms: Vec::new(),
        }
    }
    /// Adds `A X Bᵀ + B X Aᵀ`.
    pub fn congruence(mut self, var: VarId, a: Mat<f64>, b: Mat<f64>) -> Self {
        self.terms.push(Term::Congruence { var, a, b });
        self
    }
    /// Adds `t · M`.
    pub fn scalar(mut self, var: VarId, m: Mat<f64>) -> Self {
        self.terms.push(Term::Scalar { var, m });
        self
    }
}

impl VarValue {
    /// The matrix value, if this is a matrix variable.
    pub fn as_matrix(&self) -> Option<&Mat<f64>> {
        match self {
            VarValue::Symmetric(m) => Some(m),
            VarValue::Scalar(_) => None,
        }
    }
    /// The scalar value, if this is a scalar variable.
    pub fn as_scalar(&self) -> Option<f64> {
        match self {
            VarValue::Scalar(t) => Some(*t),
            VarValue::Symmetric(_) => None,
        }
    }
}

impl SolveStatus {
    /// `Solved` or `AlmostSolved`: the values are a (possibly reduced-accuracy) solution.
    pub fn has_solution(&self) -> bool {
        matches!(self, SolveStatus::Solved | SolveStatus::AlmostSolved)
    }
}
