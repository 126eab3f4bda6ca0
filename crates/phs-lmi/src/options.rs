//! Design options (backend, centring, coordinates, block normalizations, tolerances, solver
//! settings), the solver report of one stage, and the backend dispatch. Which point the
//! centrings select is described in [`crate::margin`].

use serde::{Deserialize, Serialize};

use crate::clarabel_backend::{self, ClarabelSettings};
use crate::error::{LmiError, LmiResult};
use crate::normalize::Normalization;
use crate::problem::{LmiProblem, LmiSolution, SolveStatus};
use crate::scaling::Scaling;
use crate::structured::StructuredSettings;

/// Which SDP backend solves the LMIs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Solver {
    /// Clarabel 0.11 (faer sparse KKT), via [`crate::clarabel_backend`].
    #[default]
    Clarabel,
    /// The structured interior-point solver of [`crate::structured`].
    Structured,
}

/// Which feasible point to return (see [`crate::margin`]).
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
    /// The analytic centre of the LMIs without margins (each block with weight one), by
    /// damped Newton ([`crate::analytic_centre`]) from the max-margin point
    /// (`τ ≤` [`EVIDENCE_CAP`](crate::margin::EVIDENCE_CAP)); independent of the backend, of the block normalization and of
    /// the state balancing.
    Analytic,
}

impl Default for Centering {
    /// `Analytic`: a point determined by the LMIs alone (not by a solver's stopping point),
    /// the same on every backend.
    fn default() -> Self {
        Centering::Analytic
    }
}

impl Centering {
    /// Short description for reports (`"analytic"`, `"feasibility 1e-6"`, `"max_margin 1e-3"`).
    pub fn describe(&self) -> String {
        match self {
            Centering::Analytic => "analytic".into(),
            Centering::Feasibility { margin } => format!("feasibility {margin:e}"),
            Centering::MaxMargin { cap } => format!("max_margin {cap:e}"),
        }
    }
}

/// How the analytic centring solves its Newton systems (and finds its start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NewtonPath {
    /// [`NewtonPath::Dense`] below `n =` [`MATRIX_FREE_FROM_N`] states, else
    /// [`NewtonPath::MatrixFree`] (where it is measured faster; `docs/benchmarks.md`).
    #[default]
    Auto,
    /// Start from the backend's max-margin solve, Newton systems by the assembled `m×m`
    /// Hessian (the test oracle of the matrix-free path).
    Dense,
    /// Start from the method of centres on the margin
    /// ([`crate::analytic_centre::phase1`]) and Newton systems by preconditioned CG on the
    /// matrix-free Hessian product ([`crate::analytic_centre::matrix_free`]): no SDP backend
    /// and nothing of size `m²`.
    MatrixFree,
}

/// Size `n` of `X` from which [`NewtonPath::Auto`] takes the matrix-free path.
pub const MATRIX_FREE_FROM_N: usize = 100;

impl NewtonPath {
    /// The path taken for an `n×n` unknown `X`.
    pub fn resolve(self, n: usize) -> crate::analytic_centre::NewtonSystem {
        use crate::analytic_centre::NewtonSystem;
        match self {
            NewtonPath::Dense => NewtonSystem::Dense,
            NewtonPath::MatrixFree => NewtonSystem::MatrixFree,
            NewtonPath::Auto if n >= MATRIX_FREE_FROM_N => NewtonSystem::MatrixFree,
            NewtonPath::Auto => NewtonSystem::Dense,
        }
    }
}

/// Options of every design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignOptions {
    /// SDP backend.
    pub solver: Solver,
    /// Clarabel settings.
    pub clarabel: ClarabelSettings,
    /// Settings of the structured interior-point solver ([`Solver::Structured`]).
    #[serde(default)]
    pub structured: StructuredSettings,
    /// Which point.
    pub centering: Centering,
    /// How the analytic centring solves its Newton systems ([`Centering::Analytic`] only).
    #[serde(default)]
    pub newton: NewtonPath,
    /// Coordinates in which the SDP is solved.
    pub scaling: Scaling,
    /// A margin formulation is accepted as feasible only if `τ* ≥ min_margin`.
    pub min_margin: f64,
    /// Certificate tolerances.
    pub tol: crate::certificate::CertTol,
    /// Block normalizations tried in order by every SDP design; the first one whose design
    /// passes its certificate is returned (default `[Width, GeometricMean]`; the second is
    /// needed by the MEMS, whose boxes span up to 18 decades).
    #[serde(default = "default_normalizations")]
    pub normalizations: Vec<Normalization>,
    /// Observer of the SDP solvers' iterations (not serialized; default: none).
    #[serde(skip)]
    pub progress: crate::progress::Progress,
}

fn default_normalizations() -> Vec<Normalization> {
    vec![Normalization::Width, Normalization::GeometricMean]
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            solver: Solver::Clarabel,
            clarabel: ClarabelSettings::default(),
            structured: StructuredSettings::default(),
            centering: Centering::default(),
            newton: NewtonPath::default(),
            scaling: Scaling::Balance,
            min_margin: 1e-9,
            tol: crate::certificate::CertTol::default(),
            normalizations: default_normalizations(),
            progress: crate::progress::Progress::none(),
        }
    }
}

impl DesignOptions {
    /// A builder starting from the defaults, in the style of Clarabel's settings builder:
    ///
    /// ```
    /// use phs_lmi::design::{Centering, DesignOptions, Solver};
    /// use phs_lmi::structured::StructuredSettings;
    /// let opts = DesignOptions::builder()
    ///     .solver(Solver::Structured)
    ///     .structured(StructuredSettings::builder().max_iter(60).build()?)
    ///     .centering(Centering::Analytic)
    ///     .build();
    /// assert_eq!(opts.structured.max_iter, 60);
    /// # Ok::<(), phs_lmi::problem::BackendError>(())
    /// ```
    pub fn builder() -> DesignOptionsBuilder {
        DesignOptionsBuilder(Self::default())
    }
}

/// Builder of [`DesignOptions`] (every field keeps its default unless set).
#[derive(Debug, Clone)]
pub struct DesignOptionsBuilder(DesignOptions);

impl DesignOptionsBuilder {
    /// [`DesignOptions::solver`].
    pub fn solver(mut self, solver: Solver) -> Self {
        self.0.solver = solver;
        self
    }
    /// [`DesignOptions::clarabel`].
    pub fn clarabel(mut self, settings: ClarabelSettings) -> Self {
        self.0.clarabel = settings;
        self
    }
    /// [`DesignOptions::structured`].
    pub fn structured(mut self, settings: StructuredSettings) -> Self {
        self.0.structured = settings;
        self
    }
    /// [`DesignOptions::centering`].
    pub fn centering(mut self, centering: Centering) -> Self {
        self.0.centering = centering;
        self
    }
    /// [`DesignOptions::newton`].
    pub fn newton(mut self, newton: NewtonPath) -> Self {
        self.0.newton = newton;
        self
    }
    /// [`DesignOptions::scaling`].
    pub fn scaling(mut self, scaling: Scaling) -> Self {
        self.0.scaling = scaling;
        self
    }
    /// [`DesignOptions::min_margin`].
    pub fn min_margin(mut self, min_margin: f64) -> Self {
        self.0.min_margin = min_margin;
        self
    }
    /// [`DesignOptions::tol`].
    pub fn tol(mut self, tol: crate::certificate::CertTol) -> Self {
        self.0.tol = tol;
        self
    }
    /// [`DesignOptions::normalizations`].
    pub fn normalizations(mut self, normalizations: Vec<Normalization>) -> Self {
        self.0.normalizations = normalizations;
        self
    }
    /// [`DesignOptions::progress`].
    pub fn progress(mut self, progress: crate::progress::Progress) -> Self {
        self.0.progress = progress;
        self
    }
    /// The options.
    pub fn build(self) -> DesignOptions {
        self.0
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
    /// What else was solved to reach this result (e.g. the max-margin fallback of
    /// the feasibility solve); empty when the first solve succeeded.
    #[serde(default)]
    pub note: String,
    /// Which point was returned ([`Centering::describe`]; empty for closed-form designs).
    #[serde(default)]
    pub centering: String,
    /// Newton decrement `λ` of the returned point (analytic centring only).
    #[serde(default)]
    pub newton_decrement: Option<f64>,
    /// Newton iterations of the analytic centring (0 otherwise).
    #[serde(default)]
    pub newton_iterations: u32,
    /// Conjugate-gradient iterations (matrix-free Hessian products) of the matrix-free path,
    /// phase 1 and centring together (0 otherwise).
    #[serde(default)]
    pub cg_iterations: u32,
}

/// Solves with the selected backend.
pub fn solve_problem(problem: &LmiProblem, opts: &DesignOptions) -> LmiResult<LmiSolution> {
    match opts.solver {
        Solver::Clarabel => {
            clarabel_backend::solve_observed(problem, &opts.clarabel, &opts.progress)
                .map(|(s, _)| s)
                .map_err(|e| LmiError::backend("clarabel", e))
        }
        Solver::Structured => {
            crate::structured::solve_observed(problem, &opts.structured, &opts.progress)
                .map_err(|e| LmiError::backend("structured", e))
        }
    }
}
