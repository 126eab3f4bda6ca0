//! Errors of expression models. Each names the config key (`hamiltonian`, `J`, …), the entry,
//! and for expressions the 1-based character position in the string.

use thiserror::Error;

pub use crate::graph::{DomainKind, Limit};

/// Why an expression model was rejected or could not be evaluated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExprError {
    /// The text is not an expression.
    #[error("{item}: {reason} at position {pos} of \"{text}\"")]
    Syntax {
        /// The key of the model table (`hamiltonian`, `J`, `parameters`, …).
        key: String,
        /// The entry (`J[0][1]`, `parameters.k1`, …).
        item: String,
        /// The expression (an excerpt around the position when it is long).
        text: String,
        /// 1-based character position.
        pos: usize,
        /// What is wrong.
        reason: String,
    },
    /// A name that is neither a state, a parameter, `pi` nor a function.
    #[error("{item}: unknown symbol `{name}` at position {pos} of \"{text}\" (known: {known})")]
    UnknownSymbol {
        /// The key of the model table.
        key: String,
        /// The entry.
        item: String,
        /// The expression (an excerpt around the position when it is long).
        text: String,
        /// 1-based character position.
        pos: usize,
        /// The unknown name.
        name: String,
        /// The names that are defined there.
        known: String,
    },
    /// An operation outside its domain (division by zero, log or sqrt of a negative number, …),
    /// while parsing (constants) or at a state.
    #[error("{item}: {kind} at position {pos} of \"{text}\" (in `{part}`){at}")]
    Domain {
        /// The key of the model table.
        key: String,
        /// The entry.
        item: String,
        /// The expression (an excerpt around the position when it is long).
        text: String,
        /// 1-based character position of the offending operation.
        pos: usize,
        /// The offending part of the text.
        part: String,
        /// What went wrong.
        kind: DomainKind,
        /// `" at x = (q = …, …)"`, or empty for constants.
        at: String,
    },
    /// An expression beyond a bound of [`crate::Limits`] (nesting depth, nodes with its
    /// derivatives, differentiation steps, length).
    #[error("{item}: {limit} at position {pos} of \"{text}\"; simplify it or split it into parameters and outputs")]
    TooLarge {
        /// The key of the model table.
        key: String,
        /// The entry.
        item: String,
        /// The expression (an excerpt around the position when it is long).
        text: String,
        /// 1-based character position where the bound was exceeded.
        pos: usize,
        /// The bound.
        limit: Limit,
    },
    /// A model that is not a port-Hamiltonian system at a state (J not skew, R not symmetric
    /// positive semidefinite, a domain condition violated) or is malformed (shapes, names).
    #[error("{item}: {reason}")]
    Invalid {
        /// The key of the model table.
        key: String,
        /// The entry.
        item: String,
        /// What is wrong.
        reason: String,
    },
}

impl ExprError {
    /// The key of the model table the error is about (`hamiltonian`, `J`, `R`, `g`,
    /// `parameters`, `states`, `outputs`, `positive`, `scale`).
    pub fn key(&self) -> &str {
        match self {
            ExprError::Syntax { key, .. }
            | ExprError::UnknownSymbol { key, .. }
            | ExprError::Domain { key, .. }
            | ExprError::TooLarge { key, .. }
            | ExprError::Invalid { key, .. } => key,
        }
    }

    /// The entry the error is about (`hamiltonian`, `J[0][1]`, `parameters.k1`, …).
    pub fn item(&self) -> &str {
        match self {
            ExprError::Syntax { item, .. }
            | ExprError::UnknownSymbol { item, .. }
            | ExprError::Domain { item, .. }
            | ExprError::TooLarge { item, .. }
            | ExprError::Invalid { item, .. } => item,
        }
    }

    pub(crate) fn invalid(key: &str, item: impl Into<String>, reason: impl Into<String>) -> Self {
        ExprError::Invalid {
            key: key.into(),
            item: item.into(),
            reason: reason.into(),
        }
    }
}
