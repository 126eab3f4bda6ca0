//! Errors of model construction and analysis. Every variant names the object, the property and
//! the measured value, so that a config error can be traced back to its field.

use thiserror::Error;

/// Result alias for this crate.
pub type Result<T, E = PhsError> = std::result::Result<T, E>;

/// Why a model or a computation on it was rejected.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PhsError {
    /// A matrix has the wrong shape.
    #[error("{name} has shape {got_rows}×{got_cols}, expected {expected}")]
    Shape {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// Rows found.
        got_rows: usize,
        /// Columns found.
        got_cols: usize,
        /// The shape required.
        expected: String,
    },
    /// A matrix contains NaN or ±∞.
    #[error("{name} has a non-finite entry {value} at ({row}, {col})")]
    NonFinite {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The entry found.
        value: f64,
    },
    /// `M + Mᵀ ≠ 0` beyond tolerance.
    #[error(
        "{name} is not skew-symmetric: ‖{name} + {name}ᵀ‖_max = {residual:.3e} > tol {tol:.3e}"
    )]
    NotSkew {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// The measured residual.
        residual: f64,
        /// The tolerance it was compared with.
        tol: f64,
    },
    /// `M − Mᵀ ≠ 0` beyond tolerance.
    #[error("{name} is not symmetric: ‖{name} − {name}ᵀ‖_max = {residual:.3e} > tol {tol:.3e}")]
    NotSymmetric {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// The measured residual.
        residual: f64,
        /// The tolerance it was compared with.
        tol: f64,
    },
    /// A matrix required to be positive semidefinite has a negative eigenvalue.
    #[error("{name} is not positive semidefinite: it has eigenvalue {eig:.4e} (tol {tol:.3e})")]
    NotPsd {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// The offending eigenvalue.
        eig: f64,
        /// The tolerance it was compared with.
        tol: f64,
    },
    /// A matrix required to be positive definite is not.
    #[error(
        "{name} is not positive definite: its smallest eigenvalue is {eig:.4e} (tol {tol:.3e})"
    )]
    NotPd {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// The offending eigenvalue.
        eig: f64,
        /// The tolerance it was compared with.
        tol: f64,
    },
    /// A matrix does not have the rank required.
    #[error(
        "{name} is rank deficient: numerical rank {rank} < {expected} (σ_min/σ_max = {ratio:.3e})"
    )]
    RankDeficient {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// Numerical rank found.
        rank: usize,
        /// The shape required.
        expected: usize,
        /// `σ_min/σ_max`.
        ratio: f64,
    },
    /// A matrix required to be Hurwitz has an eigenvalue with non-negative real part.
    #[error("{name} is not Hurwitz: max Re λ = {max_real:.4e} (required ≤ −{margin:.3e})")]
    NotHurwitz {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// `max Re λ`.
        max_real: f64,
        /// The margin required.
        margin: f64,
    },
    /// A pair is not controllable / observable.
    #[error("({what}) is not {property}: {detail}")]
    Uncontrollable {
        /// The pair, e.g. `A, B`.
        what: String,
        /// `controllable` or `observable`.
        property: String,
        /// What was measured.
        detail: String,
    },
    /// An iterative method (Newton, eigen-solver, …) did not converge.
    #[error("{method} did not converge: {detail}")]
    NoConvergence {
        /// The method that failed.
        method: String,
        /// What was measured.
        detail: String,
    },
    /// A decomposition failed (faer reported an error).
    #[error("{what}: decomposition failed: {detail}")]
    Decomposition {
        /// The pair, e.g. `A, B`.
        what: String,
        /// What was measured.
        detail: String,
    },
    /// Any other invalid argument, with an explanation.
    #[error("invalid {name}: {reason}")]
    Invalid {
        /// Name of the offending object (matrix, vector or config field path).
        name: String,
        /// Why it is invalid.
        reason: String,
    },
}

impl PhsError {
    /// Prefixes the name of the offending object with a context (e.g. the config field path).
    pub fn in_context(self, ctx: &str) -> Self {
        fn p(ctx: &str, n: String) -> String {
            if ctx.is_empty() {
                n
            } else {
                format!("{ctx}.{n}")
            }
        }
        use PhsError::*;
        match self {
            Shape {
                name,
                got_rows,
                got_cols,
                expected,
            } => Shape {
                name: p(ctx, name),
                got_rows,
                got_cols,
                expected,
            },
            NonFinite {
                name,
                row,
                col,
                value,
            } => NonFinite {
                name: p(ctx, name),
                row,
                col,
                value,
            },
            NotSkew {
                name,
                residual,
                tol,
            } => NotSkew {
                name: p(ctx, name),
                residual,
                tol,
            },
            NotSymmetric {
                name,
                residual,
                tol,
            } => NotSymmetric {
                name: p(ctx, name),
                residual,
                tol,
            },
            NotPsd { name, eig, tol } => NotPsd {
                name: p(ctx, name),
                eig,
                tol,
            },
            NotPd { name, eig, tol } => NotPd {
                name: p(ctx, name),
                eig,
                tol,
            },
            RankDeficient {
                name,
                rank,
                expected,
                ratio,
            } => RankDeficient {
                name: p(ctx, name),
                rank,
                expected,
                ratio,
            },
            NotHurwitz {
                name,
                max_real,
                margin,
            } => NotHurwitz {
                name: p(ctx, name),
                max_real,
                margin,
            },
            Invalid { name, reason } => Invalid {
                name: p(ctx, name),
                reason,
            },
            other => other,
        }
    }
}
