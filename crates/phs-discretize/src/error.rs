//! Errors of model description and discretization. Every variant names the offending field
//! (e.g. `variables[2].coefficient[3]`, `n_d`, `p0`) so that a config error can be traced back.

use thiserror::Error;

/// Result alias for this crate.
pub type Result<T, E = DiscretizeError> = std::result::Result<T, E>;

/// Why a model description was rejected or a discretized model could not be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DiscretizeError {
    /// The number of elements is too small.
    #[error("{field} = {value}: need at least {min} element(s)")]
    TooFewElements {
        /// The offending field (path).
        field: String,
        /// The offending value.
        value: usize,
        /// The minimum allowed.
        min: usize,
    },
    /// A number is NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NonFinite {
        /// The offending field (path).
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A coefficient that must be positive (or non-negative) is not.
    #[error("{field} must be {requirement}, got {value} at ζ = {zeta}")]
    OutOfRange {
        /// The offending field (path).
        field: String,
        /// The offending value.
        value: f64,
        /// Where (ζ).
        zeta: f64,
        /// What was required.
        requirement: &'static str,
    },
    /// The domain `[a, b]` is empty or reversed.
    #[error("{field} = [{a}, {b}] is not an interval with a < b")]
    BadDomain {
        /// The offending field (path).
        field: String,
        /// Left end.
        a: f64,
        /// Right end.
        b: f64,
    },
    /// A piecewise-linear table has abscissae that are not strictly increasing.
    #[error("{field}: abscissae must be strictly increasing, but point {index} has ζ = {zeta} after ζ = {prev}")]
    TableNotSorted {
        /// The offending field (path).
        field: String,
        /// Index of the offending point.
        index: usize,
        /// ζ of the previous point.
        prev: f64,
        /// Where (ζ).
        zeta: f64,
    },
    /// A piecewise-linear table does not cover the domain.
    #[error("{field}: table covers [{first}, {last}] but the domain is [{a}, {b}]")]
    TableDoesNotCover {
        /// The offending field (path).
        field: String,
        /// First abscissa of the table.
        first: f64,
        /// Last abscissa of the table.
        last: f64,
        /// Left end.
        a: f64,
        /// Right end.
        b: f64,
    },
    /// A piecewise-linear table has fewer than two points.
    #[error("{field}: a table needs at least 2 (ζ, value) points, got {len}")]
    TableTooShort {
        /// The offending field (path).
        field: String,
        /// Number of points.
        len: usize,
    },
    /// A structural matrix (P₁, P₀, …) or the variable list does not fit the class.
    #[error("{field}: {reason}")]
    Structure {
        /// The offending field (path).
        field: String,
        /// Explanation.
        reason: String,
    },
    /// A variable name was not found.
    #[error("{field}: no variable named {name:?} (variables: {known})")]
    UnknownVariable {
        /// The offending field (path).
        field: String,
        /// The name looked up.
        name: String,
        /// The known names.
        known: String,
    },
    /// The dense model was rejected by `phs_core` (should not happen for a valid description).
    #[error("dense model rejected: {0}")]
    Model(#[from] phs_core::PhsError),
}
