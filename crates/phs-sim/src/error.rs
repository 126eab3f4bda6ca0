//! Errors of the simulators. Every variant names the object or the step that failed.

use phs_core::PhsError;
use thiserror::Error;

/// Result alias for this crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// Why a simulation could not be set up or carried out.
#[derive(Debug, Error)]
pub enum SimError {
    /// A model was rejected by `phs-core`.
    #[error(transparent)]
    Model(#[from] PhsError),
    /// Invalid argument: names the field and the reason.
    #[error("invalid {name}: {reason}")]
    Invalid {
        /// The offending field (e.g. `"plant.Q"`, `"x0"`, `"recording.probes[2]"`).
        name: String,
        /// Why it was rejected.
        reason: String,
    },
    /// A matrix that must be factorized is (numerically) singular.
    #[error("{what} is singular: {detail}")]
    Singular {
        /// Which matrix.
        what: String,
        /// Where the factorization broke down.
        detail: String,
    },
    /// The Newton iteration of an implicit step did not reach the tolerance.
    #[error(
        "Newton did not converge at step {step} (t = {time:.9e} s): scaled residual \
         {residual:.3e} > tol {tol:.1e} after {iterations} iterations"
    )]
    NewtonFailed {
        /// Index of the step `k` (the step from `t_k` to `t_{k+1}`).
        step: usize,
        /// `t_k`.
        time: f64,
        /// `max_i |F_i| / scale_i` at the last iterate.
        residual: f64,
        /// Requested tolerance.
        tol: f64,
        /// Iterations performed.
        iterations: usize,
    },
    /// The state left the model's domain or became non-finite.
    #[error("state invalid at step {step} (t = {time:.9e} s): {detail}")]
    InvalidState {
        /// Step index.
        step: usize,
        /// Time.
        time: f64,
        /// What is wrong.
        detail: String,
    },
    /// Writing an output file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// File path.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
}

pub(crate) fn invalid(name: impl Into<String>, reason: impl Into<String>) -> SimError {
    SimError::Invalid {
        name: name.into(),
        reason: reason.into(),
    }
}
