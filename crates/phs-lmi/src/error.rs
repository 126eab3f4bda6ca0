//! Errors of the design layer. Every variant says which design, which quantity and by how much.

use crate::problem::{BackendError, SolveStatus};
use phs_core::PhsError;

/// Result alias of the design layer.
pub type LmiResult<T> = std::result::Result<T, LmiError>;

/// Why a design was not produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LmiError {
    /// A model or matrix computation failed (shape, definiteness, decomposition, …).
    #[error("{context}: {source}")]
    Model {
        /// Where (e.g. `"Corollary 2: A_L = A_D − LC"`).
        context: String,
        /// The underlying error.
        #[source]
        source: PhsError,
    },
    /// The SDP backend failed before producing a status.
    #[error("{context}: {source}")]
    Backend {
        /// Which SDP.
        context: String,
        /// The backend's message.
        #[source]
        source: BackendError,
    },
    /// A design parameter is invalid (pre-check of Corollary 1 / 2).
    #[error("invalid design parameter {name}: {reason}")]
    Parameter {
        /// Field name (e.g. `"Gamma1"`).
        name: String,
        /// What is wrong, with the measured value.
        reason: String,
    },
    /// The LMIs have no solution (certified by the solver, or the maximal margin is ≤ 0).
    #[error("{problem} is infeasible: {detail}")]
    Infeasible {
        /// Which LMI system (e.g. `"Corollary 2 (eq. 14)"`).
        problem: String,
        /// Backend status.
        status: SolveStatus,
        /// The largest relative margin τ* reached, when the margin formulation was used.
        max_margin: Option<f64>,
        /// Explanation with numbers.
        detail: String,
    },
    /// The solver stopped without a usable answer (iteration limit, numerical error, …).
    #[error("{problem}: solver stopped with status {status:?}: {detail}")]
    SolverFailed {
        /// Which LMI system.
        problem: String,
        /// Backend status.
        status: SolveStatus,
        /// Residuals and iterations.
        detail: String,
    },
    /// A design was computed but its independent certificate failed.
    #[error("certificate of {design} failed: {}", failures.join("; "))]
    Certificate {
        /// Which design.
        design: String,
        /// One message per failed check, each with the measured value and the tolerance.
        failures: Vec<String>,
    },
    /// A pole-placement request cannot be met (see [`crate::placement::PlacementError`]).
    #[error("{context}: {source}")]
    Placement {
        /// Which design.
        context: String,
        /// What is impossible about the request, with the values.
        #[source]
        source: crate::placement::PlacementError,
    },
    /// A Hurwitz pre-check found a mode whose stability margin is below the rounding level of
    /// the matrix (relative to its spectral radius): the design would hinge on rounding.
    #[error(
        "{matrix} is marginally stable: mode λ = {mode} has margin −Re λ = {margin:.3e}, \
         {relative:.3e} of the spectral radius {spectral_radius:.3e} (required > {required:.1e}); \
         {hint}"
    )]
    Marginal {
        /// Which matrix (e.g. `"A_L = A_D − LC"`).
        matrix: String,
        /// The slowest mode, formatted `re ± im i`.
        mode: String,
        /// `−Re λ` of that mode.
        margin: f64,
        /// `margin / spectral_radius`.
        relative: f64,
        /// Spectral radius.
        spectral_radius: f64,
        /// The relative margin required.
        required: f64,
        /// What to change.
        hint: String,
    },
    /// The requested backend is not available in this build.
    #[error("solver {0} is not available: {1}")]
    Unavailable(String, String),
}

impl LmiError {
    /// Wraps a [`PhsError`] with a context.
    pub fn model(context: impl Into<String>, source: PhsError) -> Self {
        LmiError::Model {
            context: context.into(),
            source,
        }
    }
    /// Wraps a [`BackendError`] with a context.
    pub fn backend(context: impl Into<String>, source: BackendError) -> Self {
        LmiError::Backend {
            context: context.into(),
            source,
        }
    }
    /// An invalid parameter.
    pub fn param(name: impl Into<String>, reason: impl Into<String>) -> Self {
        LmiError::Parameter {
            name: name.into(),
            reason: reason.into(),
        }
    }
}

impl From<PhsError> for LmiError {
    fn from(e: PhsError) -> Self {
        LmiError::Model {
            context: "phs-lmi".into(),
            source: e,
        }
    }
}

/// Adds a context to a `phs_core::Result`.
pub(crate) trait Ctx<T> {
    fn ctx(self, context: &str) -> LmiResult<T>;
}

impl<T> Ctx<T> for phs_core::Result<T> {
    fn ctx(self, context: &str) -> LmiResult<T> {
        self.map_err(|e| LmiError::model(context, e))
    }
}
